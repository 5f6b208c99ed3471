//! GPU kernels against exact references (skipped out loud without an adapter; see
//! `tests/common/gpu.rs`):
//! * binning + scan + per-cell sort = the CPU path's stable counting sort, integers exactly,
//!   on 5000 random spheres (some outside the grid, so clamping is exercised), and the
//!   neighbour lists built from it = the CPU path's lists;
//! * the prefix scan alone = a sequential exclusive sum for lengths around the block size and
//!   beyond one `scan_top` chunk (> 2^20 entries);
//! * `kahan.wgsl`: 10^7 increments of 1e-9 J (10^4 dispatches x 10^3 iterations) reach
//!   1e-2 J within 1e-4 relative (a plain f32 sum stalls far from it).

mod common;

use cdema::backend::Backend;
use cdema::dem::cpu::CpuBackend;
use cdema::dem::gpu::GpuBackend;
use cdema::dem::setup::initial_state;
use cdema::dem::types::*;
use cdema::gpu::scan::ScanKernel;
use cdema::gpu::util;
use cdema::scene::{Material, Scene};

fn rng(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn random_scene(n: usize, seed: u64) -> Scene {
    let side = 3.0;
    let mut sc = Scene::empty("random", [0.0; 3], [side, side, side]);
    let law = PairParams { model: MODEL_LINEAR, kn: 1e4, kt: 0.0, damp: 0.1, friction: 0.0, ..Default::default() };
    let m = sc.add_material(
        Material { name: "m".into(), density: 1000.0, youngs_modulus: 0.0, poisson: 0.0 },
        law,
    );
    sc.neighbor.skin = 0.02;
    sc.neighbor.capacity = 64;
    sc.blowup.max_overlap_ratio = 1e30; // random placement overlaps; only the lists matter here
    let mut s = seed;
    for k in 0..n {
        // 2 % of the spheres lie outside the domain box: their cells are clamped.
        let (lo, hi) = if k % 50 == 0 { (-1.0, side + 1.0) } else { (0.0, side) };
        let p = [0, 1, 2].map(|_| lo + (hi - lo) * rng(&mut s));
        sc.add_sphere(p, 0.05 + 0.05 * rng(&mut s), m, [0.0; 3], [0.0; 3]);
    }
    sc
}

#[test]
fn binning_scan_sort_equal_cpu_counting_sort() {
    let Some(ctx) = common::gpu::context() else { return };
    let scene = random_scene(5000, 7);
    let init = initial_state(&scene);
    let grid = init.grid;
    let nc = grid.n_cells() as usize;
    // CPU reference: stable counting sort.
    let cell_of: Vec<u32> = init
        .spheres
        .iter()
        .map(|s| grid.index(grid.coords([s.pos_r[0], s.pos_r[1], s.pos_r[2]])))
        .collect();
    let mut start = vec![0u32; nc + 1];
    for &c in &cell_of {
        start[c as usize + 1] += 1;
    }
    for c in 0..nc {
        start[c + 1] += start[c];
    }
    let mut cursor = start.clone();
    let mut sorted = vec![0u32; cell_of.len()];
    for (i, &c) in cell_of.iter().enumerate() {
        sorted[cursor[c as usize] as usize] = i as u32;
        cursor[c as usize] += 1;
    }
    assert!(start.windows(2).any(|w| w[1] - w[0] >= 3), "test needs crowded cells");

    // The GPU backend bins at priming.
    let mut gpu = GpuBackend::with_device(&ctx.device, &ctx.queue, &scene).expect("GPU backend");
    let b = &gpu.buffers;
    let g_start: Vec<u32> = util::read_pod(&ctx.device, &ctx.queue, &b.cell_start, nc + 1).unwrap();
    let g_cell: Vec<u32> = util::read_pod(&ctx.device, &ctx.queue, &b.cell_sphere, cell_of.len()).unwrap();
    let g_sorted: Vec<u32> = util::read_pod(&ctx.device, &ctx.queue, &b.sorted, cell_of.len()).unwrap();
    assert_eq!(g_cell, cell_of, "cell of each sphere");
    assert_eq!(g_start, start, "cell_start (exclusive scan of the counts)");
    assert_eq!(g_sorted, sorted, "spheres sorted by cell, ascending within a cell");

    // Lists built from the bins: partners exactly the CPU path's, initial overlaps to rounding.
    let mut cpu = CpuBackend::new(&scene, 1).expect("CPU backend");
    let (gc, cc) = (gpu.contact_state().unwrap(), cpu.contact_state().unwrap());
    assert_eq!(gc.counts, cc.counts, "neighbour counts");
    assert_eq!(gc.partners, cc.partners, "neighbour ids");
    assert!(cc.counts.iter().sum::<u32>() > 5_000, "test needs many neighbours (own lists: each pair once)");
    for (k, (a, b)) in gc.hist.iter().zip(&cc.hist).enumerate() {
        assert!((a.xi_d[3] - b.xi_d[3]).abs() <= 1e-6, "slot {k}: delta {} vs {}", a.xi_d[3], b.xi_d[3]);
    }
    let (gs, cs) = (gpu.snapshot().unwrap(), cpu.snapshot().unwrap());
    assert_eq!(gs.max_neighbors, cs.max_neighbors);
    assert_eq!(gs.rebuilds, cs.rebuilds);
}

#[test]
fn scan_is_exact_for_any_length() {
    let Some(ctx) = common::gpu::context() else { return };
    let (device, queue) = (&ctx.device, &ctx.queue);
    let module = cdema::shaders::compile(device, "common/scan.wgsl").unwrap();
    let mut seed = 3u64;
    for n in [1usize, 5, 1023, 1024, 1025, 4096 * 3 + 17, (1 << 20) + 4097] {
        let input: Vec<u32> = (0..n).map(|_| (rng(&mut seed) * 8.0) as u32).collect();
        let buf_in = util::buffer_init(device, "in", bytemuck::cast_slice(&input), util::STORAGE);
        let buf_out = util::buffer(device, "out", (n as u64 + 1) * 4, util::STORAGE);
        let k = ScanKernel::new(device, &module, &buf_in, &buf_out, n as u32).unwrap();
        let mut enc = device.create_command_encoder(&Default::default());
        k.record(&mut enc);
        queue.submit([enc.finish()]);
        let got: Vec<u32> = util::read_pod(device, queue, &buf_out, n + 1).unwrap();
        let mut want = vec![0u32; n + 1];
        for i in 0..n {
            want[i + 1] = want[i] + input[i];
        }
        assert_eq!(got, want, "scan of {n} entries");
    }
}

const KAHAN_TEST: &str = r#"
@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> acc: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> inc: array<f32>;

@compute @workgroup_size(1)
fn add_many() {
    var a = acc[0];
    var plain = acc[1].x;
    let x = inc[0];
    for (var k = 0u; k < 1000u; k = k + 1u) {
        a = kahan_add(a, x);
        plain = plain + x;
    }
    acc[0] = a;
    acc[1] = vec2<f32>(plain, 0.0);
}
"#;

#[test]
fn kahan_accumulates_1e7_increments_of_1e9_joule() {
    let Some(ctx) = common::gpu::context() else { return };
    let (device, queue) = (&ctx.device, &ctx.queue);
    let src = cdema::shaders::assemble_with(cdema::shaders::DEM, &["common/types.wgsl", "common/kahan.wgsl"], KAHAN_TEST).unwrap();
    let m = util::compile_source(device, "kahan test", &src).unwrap();
    let params = Params { one: 1.0, ..Default::default() };
    let pbuf = util::buffer_init(device, "params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
    let acc = util::buffer(device, "acc", 16, util::STORAGE);
    let inc = util::buffer_init(device, "inc", bytemuck::bytes_of(&1e-9f32), util::STORAGE);
    let lookup = |name: &str| match name {
        "params" => Some(&pbuf),
        "acc" => Some(&acc),
        "inc" => Some(&inc),
        _ => None,
    };
    let e = util::Entry::new(device, &m, "add_many", &lookup).unwrap();
    for _ in 0..10 {
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            for _ in 0..1000 {
                e.dispatch(&mut pass, [1, 1, 1]);
            }
        }
        queue.submit([enc.finish()]);
    }
    let v: Vec<[f32; 2]> = util::read_pod(device, queue, &acc, 2).unwrap();
    let total = kahan_value(v[0]);
    let rel = (total - 1e-2).abs() / 1e-2;
    println!("compensated: {total:.9e} J (rel. error {rel:.2e}); plain f32: {:.9e} J", v[1][0]);
    assert!(rel < 1e-4, "compensated sum {total} J, expected 1e-2 J");
}
