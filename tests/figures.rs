//! The figures (issue 10 §2): PNG files that decode structurally (chunk CRCs, zlib stored
//! blocks, Adler-32, the pixels written); the scene renderer's sphere area against π R²; the
//! γ_f colour bar's end colours; the CPU and GPU renderers against each other; `cdema plot` on
//! finished run directories (a DEM concrete case, a coupled case), on a directory whose last
//! series line is cut, and on the channel's Fig. 7 files.

use std::path::{Path, PathBuf};
use std::process::Command;

use cdema::output::canvas::Canvas;
use cdema::output::figures::{colour_bar, gamma_colour, GAMMA_0, GAMMA_1};
use cdema::output::png;
use cdema::output::render::{self, rasterise, Camera, RenderScene, BACKGROUND};
use cdema::output::vtkread::{SphereFrame, WaterFrame};

mod common;

fn cdema(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cdema")).args(args).output().expect("run cdema")
}

fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("figures").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)
}

/// LSB-first bit reader of a deflate stream (RFC 1951 §3.1.1).
struct BitReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl BitReader<'_> {
    fn bit(&mut self) -> u32 {
        let b = (self.data[self.pos / 8] >> (self.pos % 8)) & 1;
        self.pos += 1;
        b as u32
    }
    /// `n` bits as a value, least significant first.
    fn bits(&mut self, n: u32) -> u32 {
        (0..n).fold(0, |v, k| v | self.bit() << k)
    }
    /// A fixed-Huffman literal/length symbol (RFC 1951 §3.2.6): codes read most significant
    /// bit first, 7 bits for 256–279, 8 for 0–143 and 280–287, 9 for 144–255.
    fn fixed_symbol(&mut self) -> u32 {
        let mut c = 0;
        for _ in 0..7 {
            c = c << 1 | self.bit();
        }
        if c <= 0b001_0111 {
            return 256 + c;
        }
        c = c << 1 | self.bit();
        match c {
            0x30..=0xBF => return c - 0x30,
            0xC0..=0xC7 => return 280 + c - 0xC0,
            _ => {}
        }
        c = c << 1 | self.bit();
        assert!((0x190..=0x1FF).contains(&c), "bad fixed code {c:#x}");
        144 + c - 0x190
    }
}

/// Inflate a raw deflate stream of stored and fixed-Huffman blocks (what the writer may emit;
/// a dynamic block fails the test): the bytes and the stream's length in bytes. Written from
/// RFC 1951 independently of the encoder.
fn inflate(data: &[u8]) -> (Vec<u8>, usize) {
    const LEN: [(u32, u32); 29] = [
        (3, 0),
        (4, 0),
        (5, 0),
        (6, 0),
        (7, 0),
        (8, 0),
        (9, 0),
        (10, 0),
        (11, 1),
        (13, 1),
        (15, 1),
        (17, 1),
        (19, 2),
        (23, 2),
        (27, 2),
        (31, 2),
        (35, 3),
        (43, 3),
        (51, 3),
        (59, 3),
        (67, 4),
        (83, 4),
        (99, 4),
        (115, 4),
        (131, 5),
        (163, 5),
        (195, 5),
        (227, 5),
        (258, 0),
    ];
    let dist = |code: u32| -> (u32, u32) {
        // Codes 0–3: distances 1–4; then pairs of codes share an extra-bit count.
        if code < 4 {
            return (code + 1, 0);
        }
        let extra = code / 2 - 1;
        (((2 + (code & 1)) << extra) + 1, extra)
    };
    let mut r = BitReader { data, pos: 0 };
    let mut out: Vec<u8> = Vec::new();
    loop {
        let last = r.bit();
        match r.bits(2) {
            0 => {
                r.pos = r.pos.div_ceil(8) * 8;
                let at = r.pos / 8;
                let len = u16::from_le_bytes([data[at], data[at + 1]]);
                let nlen = u16::from_le_bytes([data[at + 2], data[at + 3]]);
                assert_eq!(len, !nlen, "stored block: LEN = one's complement of NLEN");
                out.extend_from_slice(&data[at + 4..at + 4 + len as usize]);
                r.pos = (at + 4 + len as usize) * 8;
            }
            1 => loop {
                let s = r.fixed_symbol();
                match s {
                    0..=255 => out.push(s as u8),
                    256 => break,
                    257..=285 => {
                        let (base, extra) = LEN[(s - 257) as usize];
                        let len = base + r.bits(extra);
                        let mut code = 0;
                        for _ in 0..5 {
                            code = code << 1 | r.bit();
                        }
                        let (dbase, dextra) = dist(code);
                        let d = (dbase + r.bits(dextra)) as usize;
                        assert!(d <= out.len(), "distance {d} before the start");
                        for _ in 0..len {
                            out.push(out[out.len() - d]);
                        }
                    }
                    _ => panic!("symbol {s}"),
                }
            },
            t => panic!("block type {t} (the writer uses stored and fixed blocks only)"),
        }
        if last == 1 {
            return (out, r.pos.div_ceil(8));
        }
    }
}

/// A decoded PNG: width, height, RGB bytes. Checks every structural rule the writer must keep:
/// signature, chunk order IHDR · IDAT · IEND, each chunk's CRC-32 (over type and data), IHDR
/// fields (8-bit RGB, no interlace), the zlib header check (CMF·256 + FLG ≡ 0 mod 31), the
/// deflate blocks (stored or fixed Huffman) inflated, the Adler-32 of the inflated bytes, filter
/// byte 0 on each scanline.
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    assert_eq!(&bytes[..8], &png::SIGNATURE, "signature");
    let mut at = 8;
    let mut chunks = Vec::new();
    while at < bytes.len() {
        let len = u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let kind: [u8; 4] = bytes[at + 4..at + 8].try_into().unwrap();
        let data = &bytes[at + 8..at + 8 + len];
        let crc = u32::from_be_bytes(bytes[at + 8 + len..at + 12 + len].try_into().unwrap());
        assert_eq!(crc, png::crc32(&bytes[at + 4..at + 8 + len]), "CRC of {}", String::from_utf8_lossy(&kind));
        chunks.push((kind, data));
        at += 12 + len;
    }
    assert_eq!(at, bytes.len(), "no bytes after the last chunk");
    let kinds: Vec<&[u8; 4]> = chunks.iter().map(|c| &c.0).collect();
    assert_eq!(kinds, [b"IHDR", b"IDAT", b"IEND"]);
    // The IEND chunk is the constant 12 bytes every PNG ends with (its CRC is 0xAE426082).
    assert_eq!(&bytes[bytes.len() - 12..], &[0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82]);
    let ihdr = chunks[0].1;
    assert_eq!(ihdr.len(), 13);
    let w = u32::from_be_bytes(ihdr[0..4].try_into().unwrap());
    let h = u32::from_be_bytes(ihdr[4..8].try_into().unwrap());
    assert_eq!(&ihdr[8..], &[8, 2, 0, 0, 0], "8-bit RGB, deflate, filter 0, no interlace");
    let z = chunks[1].1;
    assert_eq!(z[0] & 0x0f, 8, "deflate");
    assert_eq!((z[0] as u32 * 256 + z[1] as u32) % 31, 0, "zlib header check bits");
    assert_eq!(z[1] & 0x20, 0, "no preset dictionary");
    let (raw, end) = inflate(&z[2..]);
    assert_eq!(2 + end + 4, z.len(), "the Adler-32 ends the stream");
    let p = 2 + end;
    assert_eq!(u32::from_be_bytes(z[p..p + 4].try_into().unwrap()), png::adler32(&raw));
    let row = 3 * w as usize + 1;
    assert_eq!(raw.len(), row * h as usize);
    let mut rgb = Vec::new();
    for line in raw.chunks_exact(row) {
        assert_eq!(line[0], 0, "filter type 0");
        rgb.extend_from_slice(&line[1..]);
    }
    (w, h, rgb)
}

#[test]
fn png_decodes_to_the_pixels_written() {
    // 201 × 117 × 3 = 70 551 bytes of pixels: two stored blocks (65 535 at most each).
    let (w, h) = (201u32, 117u32);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    let bytes = png::encode_rgb(w, h, &rgb);
    assert_eq!(decode(&bytes), (w, h, rgb));
    // A 1 × 1 image too.
    assert_eq!(decode(&png::encode_rgb(1, 1, &[1, 2, 3])), (1, 1, vec![1, 2, 3]));
    // A figure-like image (flat fills, repeated rows) compresses and decodes to its pixels.
    let mut c = Canvas::new(640, 400, [255, 255, 255]);
    c.fill_rect(50.0, 40.0, 300.0, 380.0, [200, 30, 40]);
    c.line(0.0, 0.0, 639.0, 399.0, 2.0, [0, 0, 0]);
    c.text(320.0, 20.0, "depth (mm)", 1, cdema::output::canvas::Align::Middle, [0, 0, 0]);
    let bytes = c.to_png();
    assert!(bytes.len() * 20 < c.rgb.len(), "{} bytes for {} of pixels", bytes.len(), c.rgb.len());
    assert_eq!(decode(&bytes), (640, 400, c.rgb.clone()));
    // The stored form decodes too (blocks of at most 65 535 bytes).
    let raw: Vec<u8> = (0..150_000u32).map(|i| (i % 251) as u8).collect();
    let z = png::zlib_stored(&raw);
    let (back, end) = inflate(&z[2..]);
    assert_eq!(back, raw);
    assert_eq!(2 + end + 4, z.len());
}

/// One sphere of radius r at the origin, the camera fitted to a box 4 r wide about it.
fn one_sphere(r: f64, width: usize, height: usize) -> (Camera, SphereFrame) {
    let cam = Camera::fit([-2.0 * r; 3], [2.0 * r; 3], -60.0, 30.0, width, height);
    let s = SphereFrame {
        time: 0.0,
        centre: vec![[0.0; 3]],
        radius: vec![r],
        material: vec![0],
        active: vec![1],
        gamma: None,
        concrete_material: None,
    };
    (cam, s)
}

fn painted(c: &Canvas) -> usize {
    c.rgb.chunks(3).filter(|p| *p != BACKGROUND).count()
}

/// An orthographic sphere of radius r is a disc of radius R = r · scale px: the pixels whose
/// centres fall inside it number π R² up to the lattice-point error of the Gauss circle problem
/// (|N − π R²| = O(R^(2/3)); about 2 R in the worst case, 1 % of π R² at R ≥ 64 px). Tolerance
/// 1 % at R = 80 px, for several sub-pixel offsets of the centre.
#[test]
fn sphere_covers_its_analytic_area() {
    let (cam, mut s) = one_sphere(0.01, 400, 400);
    let big = 80.0 / (0.01 * cam.scale);
    s.radius[0] *= big;
    for shift in [0.0, 0.13, 0.37] {
        s.centre[0] =
            [shift / cam.scale * cam.right[0], shift / cam.scale * cam.right[1], shift / cam.scale * cam.right[2]];
        let scene = RenderScene::with_camera(&cam, Some(&s), &[], 0.0);
        let r_px = scene.sprites[0].centre_depth_radius[3] as f64;
        assert!((r_px - 80.0).abs() < 1e-3, "R = {r_px}");
        let n = painted(&rasterise(&scene)) as f64;
        let area = std::f64::consts::PI * r_px * r_px;
        assert!((n - area).abs() < 0.01 * area, "shift {shift}: {n} px against π R² = {area:.1}");
    }
}

/// The γ_f bar paints its top row exactly γ_f = 1's colour and its bottom row γ_f = 0's, the
/// viridis end stops; the figure of a concrete scene shows both.
#[test]
fn colour_bar_ends_are_gamma_zero_and_one() {
    let mut c = Canvas::new(120, 240, [255, 255, 255]);
    colour_bar(&mut c, 20.0, 10.0, 18.0, 200, 0.0, 1.0, "γ_f", gamma_colour);
    for x in 20..38 {
        assert_eq!(c.get(x, 10), GAMMA_1, "top row, x = {x}");
        assert_eq!(c.get(x, 209), GAMMA_0, "bottom row, x = {x}");
    }
    assert_eq!(GAMMA_0, [68, 1, 84]);
    assert_eq!(GAMMA_1, [253, 231, 37]);
    // The whole Fig. 5 of a scene with concrete (γ_f 0 and 1 spheres): the panel has the bar.
    let (cam, mut s) = one_sphere(0.01, render::VIEW_W, render::VIEW_H);
    s.centre.push([0.02, 0.0, 0.0]);
    s.radius.push(0.01);
    s.material = vec![1, 1];
    s.active = vec![1, 1];
    s.gamma = Some(vec![0.0, 1.0]);
    s.concrete_material = Some(1);
    let scene = RenderScene::with_camera(&cam, Some(&s), &[], 0.0);
    assert!(scene.has_concrete);
    let fig = render::annotate(&scene, &rasterise(&scene));
    let in_panel = |col| (0..fig.height).any(|y| (render::VIEW_W..fig.width).any(|x| fig.get(x, y) == col));
    assert!(in_panel(GAMMA_0) && in_panel(GAMMA_1));
}

/// A small scene of both kinds of primitive: a few overlapping spheres of several colours
/// (concrete with γ_f from 0 to 1, gravel) and a tilted water surface cutting through them.
fn small_scene() -> RenderScene {
    let mut s = SphereFrame { concrete_material: Some(0), ..Default::default() };
    let mut g = Vec::new();
    for k in 0..12 {
        let a = k as f64 * 0.7;
        s.centre.push([0.03 * a.cos(), 0.03 * a.sin(), 0.004 * k as f64]);
        s.radius.push(0.008 + 0.001 * (k % 4) as f64);
        s.material.push((k % 2) as u32);
        s.active.push(1);
        g.push(k as f64 / 11.0);
    }
    s.gamma = Some(g);
    let n = [10, 8, 6];
    let h = 0.01;
    let mut phi = vec![0.0; n[0] * n[1] * n[2]];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let level = 0.02 + 0.002 * i as f64 + 0.001 * j as f64;
                let z = (k as f64 + 0.5) * h;
                phi[(k * n[1] + j) * n[0] + i] = ((level - z) / h + 0.5).clamp(0.0, 1.0);
            }
        }
    }
    let w = WaterFrame { time: 0.0, n, h, origin: [-0.05, -0.04, -0.02], phi, solid: vec![0.0; n[0] * n[1] * n[2]] };
    RenderScene::build(Some(&s), Some(&w))
}

/// Same camera, same primitives: the wgpu pipeline and the CPU rasteriser agree but where
/// rasterisation may differ — pixel centres exactly on a triangle edge (the GPU's top-left
/// rule draws them once, the CPU's inclusive test twice), the last bit of √ or of the unorm8
/// rounding (≤ 2 levels), sub-ulp depth ties. Bound: at most 0.5 % of the pixels differ by
/// more than 2 levels in a channel (the scene's edges are ~3 % of its 326 400 pixels).
#[test]
fn gpu_render_matches_cpu() {
    let Some(ctx) = common::gpu::context() else { return };
    let scene = small_scene();
    assert!(scene.sprites.len() == 12 && !scene.water.is_empty());
    let cpu = rasterise(&scene);
    let gpu = cdema::output::render_gpu::render(&ctx.device, &ctx.queue, &scene).expect("GPU render");
    assert_eq!((gpu.width, gpu.height), (cpu.width, cpu.height));
    let total = cpu.width * cpu.height;
    let differ = cpu
        .rgb
        .chunks(3)
        .zip(gpu.rgb.chunks(3))
        .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
        .count();
    let fraction = differ as f64 / total as f64;
    let unequal = cpu.rgb.chunks(3).zip(gpu.rgb.chunks(3)).filter(|(a, b)| a != b).count();
    let worst = cpu.rgb.iter().zip(&gpu.rgb).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
    println!(
        "{differ} of {total} pixels differ by > 2 levels ({:.4} %); {unequal} not bit-equal; largest channel difference {worst}",
        100.0 * fraction
    );
    assert!(painted(&cpu) > total / 20, "the scene covers the view");
    assert!(fraction < 0.005, "{differ} of {total} pixels differ");
    // The GPU draws the same disc area as the CPU for a lone big sphere.
    let (cam, mut s) = one_sphere(0.01, 400, 400);
    s.radius[0] *= 80.0 / (0.01 * cam.scale);
    let one = RenderScene::with_camera(&cam, Some(&s), &[], 0.0);
    let (a, b) = (
        painted(&rasterise(&one)),
        painted(&cdema::output::render_gpu::render(&ctx.device, &ctx.queue, &one).expect("GPU render")),
    );
    println!("disc of R = 80 px: CPU {a} px, GPU {b} px, π R² = {:.1}", std::f64::consts::PI * 6400.0);
    assert!(a.abs_diff(b) <= 4, "disc: CPU {a} px, GPU {b} px");
}

/// The water surface is the φ = 0.5 level: a column holding water to half a cell (φ = ½ in that
/// cell, 1 below, 0 above) has its surface there exactly (the interpolation between the cell
/// centres either side is exact at φ = ½ and at φ = 1); a full column reads its top; a dry one
/// none.
#[test]
fn surface_is_the_half_level() {
    let n = [3, 1, 4];
    let h = 0.02;
    // column 0: water to z = 1.5 h; column 1: to 2 h (φ = 1, 1, 0, 0); column 2: dry.
    let mut phi = vec![0.0; 12];
    for (k, v) in [1.0, 0.5, 0.0, 0.0].iter().enumerate() {
        phi[k * 3] = *v;
    }
    for (k, v) in [1.0, 1.0, 0.0, 0.0].iter().enumerate() {
        phi[k * 3 + 1] = *v;
    }
    let mut w = WaterFrame { time: 0.0, n, h, origin: [0.0, 0.0, 0.1], phi, solid: vec![0.0; 12] };
    let z = render::surface_heights(&w);
    assert!((z[0] - (0.1 + 1.5 * h)).abs() < 1e-15, "{}", z[0]);
    assert!((z[1] - (0.1 + 2.0 * h)).abs() < 1e-15, "{}", z[1]);
    assert!(z[2].is_nan());
    // Two wet columns: two quads, four triangles.
    assert_eq!(render::surface_triangles(&w).len(), 4);
    w.phi.iter_mut().for_each(|p| *p = 1.0);
    assert!(render::surface_heights(&w).iter().all(|&z| (z - (0.1 + 4.0 * h)).abs() < 1e-15));
}

fn run_ok(args: &[&str]) -> String {
    let o = cdema(args);
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "cdema {args:?}: {text}");
    text
}

/// Each named figure exists and is a valid PNG (decoded), its SVG twin (when listed) an SVG.
fn assert_figures(dir: &Path, pngs: &[&str], svgs: &[&str]) {
    for f in pngs {
        let p = dir.join("figures").join(f);
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let (w, h, _) = decode(&bytes);
        assert!(w > 100 && h > 100, "{f}: {w} × {h}");
    }
    for f in svgs {
        let t = std::fs::read_to_string(dir.join("figures").join(f)).unwrap();
        assert!(t.contains("<svg") && t.trim_end().ends_with("</svg>"), "{f}");
    }
}

/// A DEM concrete case (concrete_rain, 2900 steps: past the first impacts, frames every 0.01 s): `cdema run` writes the
/// figures at the end (output.figures defaults to "end"); `cdema plot` rewrites them from the
/// directory alone; Fig. 6 reads depth.csv back to the same map (its CSV written again is the
/// same text).
#[test]
fn plot_a_concrete_run() {
    let d = scratch("concrete");
    let out = d.join("run");
    let c = case("concrete_rain.json");
    run_ok(&["run", c.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap(), "--steps", "2900"]);
    let pngs = ["fig5_scene.png", "fig6_depth.png", "abrasion_history.png"];
    let svgs = ["fig6_depth.svg", "abrasion_history.svg"];
    assert_figures(&out, &pngs, &svgs);
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    let said = run_ok(&["plot", out.to_str().unwrap(), "--renderer", "cpu"]);
    assert!(said.contains("renderer: CPU rasteriser"), "{said}");
    assert_figures(&out, &pngs, &svgs);
    assert!(said.contains("skipped fig7 profile"), "no Fig. 7 files in a case without a passage: {said}");
    // depth.csv reads back to the case's grid: map window [0, 0.3] × [0, 0.2] m, 1 cm cells,
    // every cell covered by the bed (area = cell² up to rounding).
    let csv = std::fs::read_to_string(out.join("depth.csv")).unwrap();
    let map = cdema::output::abrasion::DepthMap::from_csv(&csv).expect("depth.csv reads");
    assert_eq!((map.nx, map.ny), (30, 20));
    assert!((map.cell - 0.01).abs() < 1e-12 && map.x0.abs() < 1e-12 && map.y0.abs() < 1e-12, "{map:?}");
    assert!(map.area.iter().all(|a| (a - 1e-4).abs() < 1e-12));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let max = summary["abrasion"]["max_depth_m"].as_f64().expect("summary max depth");
    assert_eq!(map.max, max, "the map's largest depth is the summary's");
    assert!(max > 0.0, "the gravel has worn the bed by step 2900");
    // ∫ depth dA is the abraded volume (src/output/abrasion.rs: exact up to rounding; the CSV's
    // shortest round-trip floats keep every bit).
    let volume = summary["abrasion"]["volume_m3"].as_f64().unwrap();
    assert!((map.integral() - volume).abs() <= 1e-12 * volume, "{} against {volume}", map.integral());
    // The frames say which spheres are concrete (material 0, "concrete", in the case) and carry
    // γ_f, so Fig. 5 colours the bed by γ_f.
    let (spheres, _) = cdema::output::plot::scene_frames(&out, None);
    let spheres = spheres.expect("a complete last frame");
    assert_eq!(spheres.concrete_material, Some(0));
    let gamma = spheres.gamma.as_ref().expect("fracture_ratio");
    assert!(gamma.iter().any(|&g| g > 0.0), "worn spheres by step 2900");
    assert!(RenderScene::build(Some(&spheres), None).has_concrete);
    // Fig. 5 of frame 0 on request.
    run_ok(&["plot", out.to_str().unwrap(), "--renderer", "cpu", "--frame", "0"]);
    assert_figures(&out, &["fig5_scene_00000.png"], &[]);
}

/// A coupled case (gravel_in_water, 3 coupled steps): the picture has spheres and water.
#[test]
fn plot_a_coupled_run() {
    let d = scratch("coupled");
    let out = d.join("run");
    let c = case("gravel_in_water.json");
    run_ok(&["run", c.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap(), "--steps", "3"]);
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    let said = run_ok(&["plot", out.to_str().unwrap(), "--renderer", "cpu"]);
    assert!(said.contains("fig5_scene.png"), "{said}");
    assert_figures(&out, &["fig5_scene.png"], &[]);
    // The picture shows water: pixels of the water colour over the background.
    let (_, _, rgb) = decode(&std::fs::read(out.join("figures/fig5_scene.png")).unwrap());
    let water = cdema::output::canvas::blend(render::WATER, BACKGROUND, render::WATER_ALPHA);
    let near = |p: &[u8]| p.iter().zip(water.iter()).all(|(a, b)| a.abs_diff(*b) <= 40);
    assert!(rgb.chunks(3).filter(|p| near(p)).count() > 1000, "no water in the picture");
}

/// Number of drawn segments ("M…L…" pairs) of the first line of a plot SVG.
fn segments(svg: &str) -> usize {
    let at = svg.find("<path class=\"line\"").expect("a line");
    let d = &svg[at..];
    let d = &d[d.find(" d=\"").unwrap() + 4..];
    d[..d.find('"').unwrap()].matches('M').count()
}

/// A run directory caught mid-write: series.csv's last line cut in the middle, a last frame
/// without its closing tag listed nowhere yet. `cdema plot` plots the whole rows only (one
/// segment fewer than the rows before the cut) and the last complete frame.
#[test]
fn plot_tolerates_a_partial_last_series_line() {
    let d = scratch("partial");
    let out = d.join("run");
    let c = case("concrete_rain.json");
    run_ok(&["run", c.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap(), "--steps", "900"]);
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let rows = series.lines().count() - 1;
    assert!(rows >= 4, "{rows} rows");
    let full_segments = segments(&std::fs::read_to_string(out.join("figures/abrasion_history.svg")).unwrap());
    assert_eq!(full_segments, rows - 1);
    // Cut the last row in half (no newline).
    let last_start = series.trim_end().rfind('\n').unwrap() + 1;
    let cut = &series[..last_start + (series.len() - last_start) / 2];
    std::fs::write(out.join("series.csv"), cut).unwrap();
    // A frame being written: half a file in frames/ (not in frames.pvd yet).
    let frame = std::fs::read_to_string(out.join("frames/frame_00000.vtp")).unwrap();
    std::fs::write(out.join("frames/frame_99999.vtp"), &frame[..frame.len() / 2]).unwrap();
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    run_ok(&["plot", out.to_str().unwrap(), "--renderer", "cpu"]);
    let svg = std::fs::read_to_string(out.join("figures/abrasion_history.svg")).unwrap();
    assert_eq!(segments(&svg), rows - 2, "the cut row is left out");
    assert_figures(&out, &["fig5_scene.png", "abrasion_history.png"], &[]);
    // A frame file cut short reads as missing.
    assert!(cdema::output::vtkread::sphere_frame(&frame[..frame.len() / 2]).is_none());
    assert!(cdema::output::vtkread::sphere_frame(&frame).is_some());
}

/// The channel's Fig. 7 files (header of `src/output/abrasion_rate.rs` on the chan branch):
/// the profile plot draws the last profile's cells, the history plot one point per profile
/// time with a finite rate (the NaN rates before anything passed x₀ are left out).
#[test]
fn plot_fig7_from_the_rate_files() {
    let d = scratch("fig7");
    let header = "t_s,x_m,y_m,depth_m,radius_depth_m,volume_beta_m3,rate_m_per_m3,radius_rate_m_per_m3\n";
    let profile = |t: f64, vb: f64| -> String {
        (0..8)
            .map(|i| {
                let x = 0.105 + 0.01 * i as f64;
                let depth = 1e-4 * (1.0 + i as f64) * t;
                let rate = if vb > 0.0 { depth / vb } else { f64::NAN };
                format!("{t},{x},0.25,{depth},{},{vb},{rate},{}\n", 2.0 * depth, 2.0 * rate)
            })
            .collect()
    };
    let mut hist = header.to_string();
    for (t, vb) in [(0.0, 0.0), (0.5, 2.0), (1.0, 4.0), (1.5, 6.0)] {
        hist.push_str(&profile(t, vb));
    }
    std::fs::write(d.join("abrasion_rate_history.csv"), &hist).unwrap();
    std::fs::write(d.join("abrasion_rate.csv"), format!("{header}{}", profile(1.5, 6.0))).unwrap();
    let said = run_ok(&["plot", d.to_str().unwrap(), "--renderer", "cpu"]);
    assert!(said.contains("fig7_rate_profile.png") && said.contains("fig7_rate_history.png"), "{said}");
    assert_figures(
        &d,
        &["fig7_rate_profile.png", "fig7_rate_history.png"],
        &["fig7_rate_profile.svg", "fig7_rate_history.svg"],
    );
    let prof = std::fs::read_to_string(d.join("figures/fig7_rate_profile.svg")).unwrap();
    assert_eq!(segments(&prof), 7, "8 cells: 7 segments");
    let histsvg = std::fs::read_to_string(d.join("figures/fig7_rate_history.svg")).unwrap();
    assert_eq!(segments(&histsvg), 2, "3 profiles with a rate: 2 segments");
    assert!(said.contains("skipped fig5"), "no frames here: {said}");
    // Before anything has passed x₀ every rate is NaN: both Fig. 7 plots are skipped, said why.
    let early = scratch("fig7_early");
    std::fs::write(early.join("abrasion_rate.csv"), format!("{header}{}", profile(0.0, 0.0))).unwrap();
    std::fs::write(early.join("abrasion_rate_history.csv"), format!("{header}{}", profile(0.0, 0.0))).unwrap();
    let said = run_ok(&["plot", early.to_str().unwrap(), "--renderer", "cpu"]);
    assert!(
        said.contains("skipped fig7 profile: no finite rate") && said.contains("skipped fig7 history: no finite rate"),
        "{said}"
    );
    assert!(!early.join("figures/fig7_rate_profile.png").exists());
}

/// `output.figures`: "frames" writes Fig. 5 of every frame (fig5_scene_NNNNN.png) and the
/// others at the end; "off" writes none; a wrong value is bad input (exit 2, the file named,
/// the allowed values listed).
#[test]
fn output_figures_field() {
    let d = scratch("field");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(case("concrete_rain.json")).unwrap()).unwrap();
    v["output"] = serde_json::json!({ "frame_every": 200, "figures": "frames" });
    let p = d.join("frames.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let out = d.join("run");
    run_ok(&["run", p.to_str().unwrap(), "--backend", "cpu", "--out", out.to_str().unwrap(), "--steps", "600"]);
    // Frames at steps 0, 200, 400, 600.
    let pngs = [
        "fig5_scene_00000.png",
        "fig5_scene_00001.png",
        "fig5_scene_00002.png",
        "fig5_scene_00003.png",
        "fig5_scene.png",
        "fig6_depth.png",
    ];
    assert_figures(&out, &pngs, &[]);
    v["output"]["figures"] = "off".into();
    std::fs::write(&p, v.to_string()).unwrap();
    let off = d.join("off");
    run_ok(&["run", p.to_str().unwrap(), "--backend", "cpu", "--out", off.to_str().unwrap(), "--steps", "10"]);
    assert!(!off.join("figures").exists());
    v["output"]["figures"] = "always".into();
    std::fs::write(&p, v.to_string()).unwrap();
    let o = cdema(&["run", p.to_str().unwrap(), "--backend", "cpu", "--out", d.join("bad").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("frames.json") && err.contains("figures") && err.contains("frames"), "{err}");
}

/// `--window X0 X1`: only the spheres whose centres lie in the slab are drawn, and the camera
/// fits them (a sphere alone in the window fills the same share of the view as it would alone).
#[test]
fn window_keeps_the_slab() {
    let s = SphereFrame {
        centre: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
        radius: vec![0.1; 3],
        material: vec![0; 3],
        active: vec![1; 3],
        ..Default::default()
    };
    let all = RenderScene::build(Some(&s), None);
    assert_eq!(all.sprites.len(), 3);
    let one = RenderScene::build_in(Some(&s), None, Some([0.5, 1.5]));
    assert_eq!(one.sprites.len(), 1);
    let alone = SphereFrame {
        centre: vec![[1.0, 0.0, 0.0]],
        radius: vec![0.1],
        material: vec![0],
        active: vec![1],
        ..Default::default()
    };
    assert_eq!(one.sprites, RenderScene::build(Some(&alone), None).sprites);
}
