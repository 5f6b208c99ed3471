//! The scene picture (the paper's Fig. 5): water surface, gravel and concrete spheres coloured
//! by γ_f, rendered headless from a run's frames.
//!
//! **What is drawn.** [`RenderScene::build`] turns a `.vtp` sphere frame and a `.vti` water frame
//! ([`super::vtkread`]) into screen-space primitives for one [`Camera`]: one *sphere sprite* per
//! active sphere (centre and radius in pixels, depth of the centre, flat colour: concrete by
//! [`gamma_colour`] of γ_f, gravel [`GRAVEL`]) and the *water surface* as a translucent
//! height-field: per water column (i, j) the height of the φ = 0.5 level (linear between the
//! cell centres either side of the highest crossing; a column full to the top reads its top),
//! each wet column a quad over its footprint whose corners take the mean height of the wet
//! columns around them, two triangles each with a flat colour (shaded by the face normal) and
//! opacity [`WATER_ALPHA`].
//!
//! **How it is drawn.** Orthographic projection; pixel (i, j) samples its centre. Spheres are
//! impostors: a pixel whose centre lies inside the sprite's circle (distance² < R²) gets depth
//! d_c − √(R² − ρ²)·k (k: depth units per pixel) and Lambert shading of the sphere's normal under
//! the fixed view-space light [`LIGHT`] (ambient 0.3); depth test "less", written. Then the
//! water triangles in order: a pixel centre inside the triangle (edge functions, either
//! winding) with an interpolated depth less than the buffer's is blended over (no depth write).
//! [`rasterise`] does this on the CPU; [`super::render_gpu`] runs the same primitives through a
//! wgpu render pipeline. The water domain's box edges, the colour bar, title and legend are
//! drawn afterwards on the CPU ([`annotate`]), so both renderers share them.

use super::canvas::{blend, Align, Canvas, Rgb, BLACK};
use super::figures::{colour_bar, gamma_colour};
use super::vtkread::{SphereFrame, WaterFrame};

/// Gravel colour (sandstone grey-brown).
pub const GRAVEL: Rgb = [150, 132, 112];
/// Water colour and opacity.
pub const WATER: Rgb = [40, 110, 200];
pub const WATER_ALPHA: f32 = 0.45;
/// Background of the picture.
pub const BACKGROUND: Rgb = [236, 240, 244];
/// Light direction in view space (x right, y up, z towards the viewer), unit.
pub const LIGHT: [f32; 3] = [-0.4082483, 0.4082483, 0.8164966];
/// Ambient share of the shading: colour × (AMBIENT + (1 − AMBIENT) max(0, n·L)).
pub const AMBIENT: f32 = 0.3;

/// Picture size, px: the 3-D view on the left, the colour bar panel on the right.
pub const VIEW_W: usize = 680;
pub const VIEW_H: usize = 480;
pub const PANEL_W: usize = 130;

/// An orthographic camera looking at the scene's box from azimuth `azimuth` (from +x towards +y)
/// and elevation `elevation` above the x–y plane, fitting the box into the view with a margin.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Screen right, screen up and the view direction (away from the viewer), unit, world.
    pub right: [f64; 3],
    pub up: [f64; 3],
    pub forward: [f64; 3],
    /// World point at the view's centre.
    pub centre: [f64; 3],
    /// px per m.
    pub scale: f64,
    pub width: usize,
    pub height: usize,
    /// Depth along `forward` (m, from `centre`) that maps to 0 and to 1.
    pub near: f64,
    pub far: f64,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    if l > 0.0 {
        a.map(|x| x / l)
    } else {
        a
    }
}
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl Camera {
    /// Fit the box [lo, hi] (world, m) into a `width` × `height` view, 5 % margin each side.
    pub fn fit(
        lo: [f64; 3],
        hi: [f64; 3],
        azimuth_deg: f64,
        elevation_deg: f64,
        width: usize,
        height: usize,
    ) -> Camera {
        let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        let eye = [e.cos() * a.cos(), e.cos() * a.sin(), e.sin()];
        let forward = eye.map(|x| -x);
        let right = unit(cross(forward, [0.0, 0.0, 1.0]));
        let up = cross(right, forward);
        let centre = [0, 1, 2].map(|i| 0.5 * (lo[i] + hi[i]));
        let mut ext = [0.0f64; 3];
        for k in 0..8 {
            let p = [0, 1, 2].map(|i| if k >> i & 1 == 1 { hi[i] } else { lo[i] });
            let d = sub(p, centre);
            ext[0] = ext[0].max(dot(d, right).abs());
            ext[1] = ext[1].max(dot(d, up).abs());
            ext[2] = ext[2].max(dot(d, forward).abs());
        }
        let sx = if ext[0] > 0.0 { 0.45 * width as f64 / ext[0] } else { f64::INFINITY };
        let sy = if ext[1] > 0.0 { 0.45 * height as f64 / ext[1] } else { f64::INFINITY };
        let scale = sx.min(sy);
        let scale = if scale.is_finite() { scale } else { 1.0 };
        let depth = ext[2].max(1e-9) * 1.05;
        Camera { right, up, forward, centre, scale, width, height, near: -depth, far: depth }
    }

    /// Screen position (px, y down) and depth in [0, 1] of world point `p`.
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.centre);
        [
            0.5 * self.width as f64 + self.scale * dot(d, self.right),
            0.5 * self.height as f64 - self.scale * dot(d, self.up),
            (dot(d, self.forward) - self.near) / (self.far - self.near),
        ]
    }

    /// Depth units per pixel of distance along the view direction.
    pub fn depth_per_px(&self) -> f64 {
        1.0 / (self.scale * (self.far - self.near))
    }

    /// World direction `n` in view space (x right, y up, z towards the viewer).
    pub fn to_view(&self, n: [f64; 3]) -> [f64; 3] {
        [dot(n, self.right), dot(n, self.up), -dot(n, self.forward)]
    }
}

/// One sphere on the screen. The layout is the GPU's instance data
/// (`shaders/output/render.wgsl`, `Sprite`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Sprite {
    /// Centre x, y (px, y down), depth of the centre in [0, 1], radius (px).
    pub centre_depth_radius: [f32; 4],
    /// Colour (linear 0–1 of the byte value), alpha unused (1).
    pub colour: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<Sprite>() == 32);

/// One vertex of a water triangle (`shaders/output/render.wgsl`, `WaterVertex`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct WaterVertex {
    /// x, y (px, y down), depth in [0, 1], unused (1).
    pub position: [f32; 4],
    /// Colour (0–1) and opacity.
    pub colour: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<WaterVertex>() == 32);

/// The primitives of one picture.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderScene {
    pub width: usize,
    pub height: usize,
    /// Depth units per pixel (the sprites' surface depth).
    pub depth_per_px: f32,
    pub sprites: Vec<Sprite>,
    /// Three vertices per triangle, drawn in order.
    pub water: Vec<WaterVertex>,
    /// Simulated time of the frame, s (the title).
    pub time: f64,
    pub has_concrete: bool,
    /// The water domain's 12 box edges on the screen (px), drawn thin over the picture by
    /// [`annotate`] (empty without water).
    pub box_edges: Vec<[[f64; 2]; 2]>,
}

fn rgb_f32(c: Rgb) -> [f32; 4] {
    [c[0] as f32 / 255.0, c[1] as f32 / 255.0, c[2] as f32 / 255.0, 1.0]
}

/// Height of the φ = 0.5 level in each water column (NaN: dry), m; x fastest.
pub fn surface_heights(w: &WaterFrame) -> Vec<f64> {
    let [nx, ny, nz] = w.n;
    let mut out = vec![f64::NAN; nx * ny];
    for j in 0..ny {
        for i in 0..nx {
            let phi = |k: usize| w.phi[(k * ny + j) * nx + i];
            let zc = |k: usize| w.origin[2] + (k as f64 + 0.5) * w.h;
            if let Some(k) = (0..nz).rev().find(|&k| phi(k) >= 0.5) {
                out[j * nx + i] = if k + 1 == nz {
                    w.origin[2] + nz as f64 * w.h
                } else {
                    let (a, b) = (phi(k), phi(k + 1));
                    zc(k) + w.h * (a - 0.5) / (a - b)
                };
            }
        }
    }
    out
}

/// Corner heights of the surface quads: corner (i, j) of (nx + 1) × (ny + 1) is the mean of the
/// wet columns among the (up to) four that share it (NaN: none).
fn corner_heights(w: &WaterFrame, z: &[f64]) -> Vec<f64> {
    let [nx, ny, _] = w.n;
    let mut out = vec![f64::NAN; (nx + 1) * (ny + 1)];
    for j in 0..=ny {
        for i in 0..=nx {
            let (mut s, mut n) = (0.0, 0);
            for (ci, cj) in
                [(i.wrapping_sub(1), j.wrapping_sub(1)), (i, j.wrapping_sub(1)), (i.wrapping_sub(1), j), (i, j)]
            {
                if ci < nx && cj < ny && z[cj * nx + ci].is_finite() {
                    s += z[cj * nx + ci];
                    n += 1;
                }
            }
            if n > 0 {
                out[j * (nx + 1) + i] = s / n as f64;
            }
        }
    }
    out
}

/// The world-space triangles of the water surface (three corners each), in drawing order.
pub fn surface_triangles(w: &WaterFrame) -> Vec<[[f64; 3]; 3]> {
    let [nx, ny, _] = w.n;
    let z = surface_heights(w);
    let zc = corner_heights(w, &z);
    let mut out = Vec::new();
    let corner =
        |i: usize, j: usize| [w.origin[0] + i as f64 * w.h, w.origin[1] + j as f64 * w.h, zc[j * (nx + 1) + i]];
    for j in 0..ny {
        for i in 0..nx {
            if !z[j * nx + i].is_finite() {
                continue;
            }
            let (a, b, c, d) = (corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1));
            out.push([a, b, c]);
            out.push([a, c, d]);
        }
    }
    out
}

impl RenderScene {
    /// The primitives of `spheres` and `water` (either may be absent), the camera fitted to the
    /// active spheres and the water's box, seen from azimuth −60°, elevation 30° (from the −y
    /// side, downstream to the right for a channel along +x); a scene thin in y (a 2-D water
    /// case: y extent under 5 % of the larger of x and z) from the −y side, azimuth −90°,
    /// elevation 20°.
    pub fn build(spheres: Option<&SphereFrame>, water: Option<&WaterFrame>) -> RenderScene {
        Self::build_in(spheres, water, None)
    }

    /// [`Self::build`] of the part of the scene in the slab x0 ≤ x ≤ x1 (`window`, m): the
    /// spheres whose centres lie in it, the surface triangles with a corner in it, the water's
    /// box cut to it.
    pub fn build_in(spheres: Option<&SphereFrame>, water: Option<&WaterFrame>, window: Option<[f64; 2]>) -> RenderScene {
        let inside = |x: f64| window.is_none_or(|[a, b]| a <= x && x <= b);
        let mut tris = water.map(surface_triangles).unwrap_or_default();
        tris.retain(|t| t.iter().any(|p| inside(p[0])));
        let kept = spheres.map(|s| {
            let mut s = s.clone();
            for k in 0..s.active.len() {
                if !inside(s.centre[k][0]) {
                    s.active[k] = 0;
                }
            }
            s
        });
        let spheres = kept.as_ref();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let mut grow = |p: [f64; 3], r: f64| {
            for i in 0..3 {
                lo[i] = lo[i].min(p[i] - r);
                hi[i] = hi[i].max(p[i] + r);
            }
        };
        if let Some(s) = spheres {
            for k in 0..s.radius.len() {
                if s.active[k] != 0 {
                    grow(s.centre[k], s.radius[k]);
                }
            }
        }
        let water_box = water.map(|w| {
            let (mut a, mut b) = (w.origin, [0, 1, 2].map(|i| w.origin[i] + w.n[i] as f64 * w.h));
            if let Some([x0, x1]) = window {
                (a[0], b[0]) = (a[0].max(x0), b[0].min(x1).max(a[0].max(x0)));
            }
            (a, b)
        });
        if let Some((a, b)) = water_box {
            grow(a, 0.0);
            grow(b, 0.0);
        }
        if lo[0] > hi[0] {
            (lo, hi) = ([-1.0; 3], [1.0; 3]);
        }
        let ext = [0, 1, 2].map(|i| hi[i] - lo[i]);
        let (azimuth, elevation) = if ext[1] < 0.05 * ext[0].max(ext[2]) { (-90.0, 20.0) } else { (-60.0, 30.0) };
        let cam = Camera::fit(lo, hi, azimuth, elevation, VIEW_W, VIEW_H);
        let mut scene = Self::with_camera(&cam, spheres, &tris, water.map_or(0.0, |w| w.time));
        if let Some((a, b)) = water_box {
            scene.box_edges = box_edges(&cam, a, b);
        }
        scene
    }

    /// The primitives for camera `cam` of `spheres` and the surface triangles `tris` (world).
    pub fn with_camera(
        cam: &Camera,
        spheres: Option<&SphereFrame>,
        tris: &[[[f64; 3]; 3]],
        water_time: f64,
    ) -> RenderScene {
        let mut sprites = Vec::new();
        let mut has_concrete = false;
        if let Some(s) = spheres {
            for k in 0..s.radius.len() {
                if s.active[k] == 0 {
                    continue;
                }
                let concrete = s.concrete_material.is_some_and(|m| m == s.material[k]);
                has_concrete |= concrete;
                let colour = match (&s.gamma, concrete) {
                    (Some(g), true) => gamma_colour(g[k]),
                    _ => GRAVEL,
                };
                let p = cam.project(s.centre[k]);
                sprites.push(Sprite {
                    centre_depth_radius: [p[0] as f32, p[1] as f32, p[2] as f32, (s.radius[k] * cam.scale) as f32],
                    colour: rgb_f32(colour),
                });
            }
        }
        let mut water = Vec::with_capacity(3 * tris.len());
        for t in tris {
            let n = unit(cross(sub(t[1], t[0]), sub(t[2], t[0])));
            let n = cam.to_view(n);
            // A height field's normal points up; seen from either side, shade its visible face.
            let n = if n[2] < 0.0 { n.map(|x| -x) } else { n };
            let l = LIGHT.map(|x| x as f64);
            let shade = (0.55 + 0.45 * dot(n, l).max(0.0)) as f32;
            let c = rgb_f32(WATER);
            let colour = [c[0] * shade, c[1] * shade, c[2] * shade, WATER_ALPHA];
            for p in t {
                let q = cam.project(*p);
                water.push(WaterVertex { position: [q[0] as f32, q[1] as f32, q[2] as f32, 1.0], colour });
            }
        }
        RenderScene {
            width: cam.width,
            height: cam.height,
            depth_per_px: cam.depth_per_px() as f32,
            sprites,
            water,
            time: spheres.map_or(water_time, |s| s.time),
            has_concrete,
            box_edges: Vec::new(),
        }
    }
}

/// The 12 edges of the box [a, b] on the screen of `cam`, px.
fn box_edges(cam: &Camera, a: [f64; 3], b: [f64; 3]) -> Vec<[[f64; 2]; 2]> {
    let corner = |k: usize| {
        let p = cam.project([0, 1, 2].map(|i| if k >> i & 1 == 1 { b[i] } else { a[i] }));
        [p[0], p[1]]
    };
    let mut out = Vec::new();
    for k in 0..8usize {
        for bit in [1, 2, 4] {
            if k & bit == 0 {
                out.push([corner(k), corner(k | bit)]);
            }
        }
    }
    out
}

/// Shade of a sphere pixel at offset (dx, dy) px from the centre (y down), radius r px:
/// `None` outside the circle, else (depth offset in px towards the viewer, shade factor).
/// The same arithmetic as the shader's `sphere_fragment`, in f32.
pub fn sphere_pixel(dx: f32, dy: f32, r: f32) -> Option<(f32, f32)> {
    let rho2 = dx * dx + dy * dy;
    if rho2 >= r * r {
        return None;
    }
    let dz = (r * r - rho2).sqrt();
    let n = [dx / r, -dy / r, dz / r];
    let ndl = n[0] * LIGHT[0] + n[1] * LIGHT[1] + n[2] * LIGHT[2];
    Some((dz, AMBIENT + (1.0 - AMBIENT) * ndl.max(0.0)))
}

/// Byte of a colour channel in [0, 1] (round to nearest, as a unorm8 render target stores it).
fn byte(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The picture of `scene` on the CPU: `width × height` RGB pixels, top row first.
pub fn rasterise(scene: &RenderScene) -> Canvas {
    let (w, h) = (scene.width, scene.height);
    let mut c = Canvas::new(w, h, BACKGROUND);
    let mut depth = vec![1.0f32; w * h];
    for s in &scene.sprites {
        let [cx, cy, cd, r] = s.centre_depth_radius;
        let x0 = ((cx - r - 0.5).floor().max(0.0)) as usize;
        let y0 = ((cy - r - 0.5).floor().max(0.0)) as usize;
        let x1 = ((cx + r + 0.5).ceil().max(0.0) as usize).min(w);
        let y1 = ((cy + r + 0.5).ceil().max(0.0) as usize).min(h);
        for y in y0..y1 {
            for x in x0..x1 {
                let Some((dz, shade)) = sphere_pixel(x as f32 + 0.5 - cx, y as f32 + 0.5 - cy, r) else { continue };
                let d = cd - dz * scene.depth_per_px;
                let q = y * w + x;
                if d < depth[q] && d >= 0.0 {
                    depth[q] = d;
                    c.put(x as i64, y as i64, [0, 1, 2].map(|i| byte(s.colour[i] * shade)));
                }
            }
        }
    }
    for t in scene.water.chunks_exact(3) {
        let p = [t[0].position, t[1].position, t[2].position];
        let edge = |a: [f32; 4], b: [f32; 4], x: f32, y: f32| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
        let area = edge(p[0], p[1], p[2][0], p[2][1]);
        if area == 0.0 {
            continue;
        }
        let xs = p.map(|v| v[0]);
        let ys = p.map(|v| v[1]);
        let fmin = |v: [f32; 3]| v[0].min(v[1]).min(v[2]);
        let fmax = |v: [f32; 3]| v[0].max(v[1]).max(v[2]);
        let x0 = (fmin(xs) - 0.5).floor().max(0.0) as usize;
        let y0 = (fmin(ys) - 0.5).floor().max(0.0) as usize;
        let x1 = ((fmax(xs) + 0.5).ceil().max(0.0) as usize).min(w);
        let y1 = ((fmax(ys) + 0.5).ceil().max(0.0) as usize).min(h);
        let col = t[0].colour;
        let rgb = [byte(col[0]), byte(col[1]), byte(col[2])];
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let b =
                    [edge(p[1], p[2], px, py) / area, edge(p[2], p[0], px, py) / area, edge(p[0], p[1], px, py) / area];
                if b.iter().any(|&v| v < 0.0) {
                    continue;
                }
                let d = b[0] * p[0][2] + b[1] * p[1][2] + b[2] * p[2][2];
                let q = y * w + x;
                if d < depth[q] && d >= 0.0 {
                    let dst = c.get(x, y);
                    c.put(x as i64, y as i64, blend(rgb, dst, col[3]));
                }
            }
        }
    }
    c
}

/// The whole figure: the 3-D view `view` (a [`rasterise`] or GPU picture of `scene`) with the
/// title (time), a legend and, when the scene has concrete, the γ_f colour bar on the right.
pub fn annotate(scene: &RenderScene, view: &Canvas) -> Canvas {
    let mut c = Canvas::new(view.width + PANEL_W, view.height, BACKGROUND);
    for y in 0..view.height {
        let (a, b) = (3 * y * view.width, 3 * (y + 1) * view.width);
        let q = 3 * y * c.width;
        c.rgb[q..q + 3 * view.width].copy_from_slice(&view.rgb[a..b]);
    }
    for [p, q] in &scene.box_edges {
        c.line(p[0], p[1], q[0], q[1], 1.0, [150, 160, 175]);
    }
    c.text(12.0, 14.0, &format!("t = {:.4} s", scene.time), 1, Align::Start, BLACK);
    let x = view.width as f64 + 16.0;
    let mut y = 40.0;
    if scene.has_concrete {
        let bar_h = (view.height as f64 * 0.55) as usize;
        colour_bar(&mut c, x, y, 18.0, bar_h, 0.0, 1.0, "concrete γ_f", gamma_colour);
        y += bar_h as f64 + 40.0;
    }
    for (name, col) in [("gravel", GRAVEL), ("water", blend(WATER, BACKGROUND, WATER_ALPHA))] {
        c.fill_rect(x, y, x + 18.0, y + 12.0, col);
        c.text(x + 24.0, y + 6.0, name, 1, Align::Start, BLACK);
        y += 20.0;
    }
    c
}
