//! Scenes shared by several test files.

use cdema::dem::types::*;
use std::path::Path;

use cdema::scene::{Material, Scene, WallShape};

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
pub fn rng(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// n³ spheres of radius 2–3 mm on a jittered lattice above a box floor, random velocities.
pub fn pour(n: usize, seed: u64, law: PairParams) -> Scene {
    let r = 3e-3;
    let spacing = 2.6 * r;
    let side = n as f64 * spacing + 2.0 * r;
    let mut sc = Scene::empty("pour", [0.0; 3], [side, side, 4.0 * side]);
    sc.gravity = [0.0, 0.0, -9.81];
    let m = sc.add_material(
        Material { name: "glass".into(), density: 2500.0, youngs_modulus: 0.0, poisson: 0.0 },
        law,
    );
    let mut s = seed;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let rad = r * (0.67 + 0.33 * rng(&mut s));
                let p = [
                    r + spacing * (i as f64 + 0.5) + 0.1 * r * (rng(&mut s) - 0.5),
                    r + spacing * (j as f64 + 0.5) + 0.1 * r * (rng(&mut s) - 0.5),
                    2.0 * r + 0.05 * side + spacing * k as f64,
                ];
                let v = [rng(&mut s) - 0.5, rng(&mut s) - 0.5, -rng(&mut s)];
                sc.add_sphere(p, rad, m, v, [0.0; 3]);
            }
        }
    }
    for (pt, nrm) in [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ([side, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, side, 0.0], [0.0, -1.0, 0.0]),
    ] {
        sc.add_wall(WallShape::Plane { point: pt, normal: nrm }, m);
    }
    let mass_min = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * (0.67 * r).powi(3);
    let tc = std::f64::consts::PI * (0.5 * mass_min / law.kn as f64).sqrt();
    sc.time.dt = tc / 20.0;
    sc.neighbor.skin = 0.2 * 0.67 * r;
    sc
}

pub fn glass_law() -> PairParams {
    let e: f64 = 0.5;
    let l = e.ln();
    PairParams {
        model: MODEL_LINEAR,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: 5e3,
        kt: 5e3 * 2.0 / 7.0,
        damp: (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt()) as f32,
        tdamp: 0.0,
        friction: 0.4,
        ..Default::default()
    }
}


/// Add a clump of template `t` (recentred: body frame principal) with its given frame at
/// `origin`, orientation `q` (given → world, [x, y, z, w]); returns the body index.
#[allow(clippy::too_many_arguments)]
pub fn add_clump(
    sc: &mut Scene,
    t: &cdema::dem::clump::Template,
    origin: [f64; 3],
    q: [f64; 4],
    v: [f64; 3],
    w: [f64; 3],
    material: usize,
) -> usize {
    let rho = sc.materials[material].density;
    let (com, orient) = t.body_pose(origin, q);
    sc.add_body(com, orient, v, w, t.mass(rho), t.principal_inertia(rho), t.props.volume, &t.spheres, material)
}

/// A random unit quaternion [x, y, z, w].
pub fn random_quat(seed: &mut u64) -> [f64; 4] {
    loop {
        let q = [0, 1, 2, 3].map(|_| 2.0 * rng(seed) - 1.0);
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.1 && n <= 1.0 {
            return q.map(|x| x / n);
        }
    }
}

/// `cases/channel_short.json` trimmed (tests/channel.rs, tests/checkpoint.rs): reach 0.2 m,
/// width 0.04 m (bed 20 × 4 × 2 spheres), 40 × 8 × 16 water cells, x₀ at 0.1 m, gravel removed
/// at 0.198 m, feed at 4e-4 m³/s from an 8 cm region in the stream; run to `end` s.
pub fn trimmed_channel_json(end: f64) -> serde_json::Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/channel_short.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let (l, w) = (0.2, 0.04);
    v["name"] = "channel_trimmed".into();
    v["domain"]["max"] = serde_json::json!([l, w, 0.08]);
    v["concrete"]["regions"][0]["max"] = serde_json::json!([l, w, 0.02]);
    v["walls"][3]["point"] = serde_json::json!([0.0, w, 0.0]);
    v["feeds"][0]["region"] =
        serde_json::json!({ "min": [0.01, 0.005, 0.021], "max": [0.09, w - 0.005, 0.059] });
    v["feeds"][0]["rate"] = 4e-4.into();
    v["feeds"][0]["end"] = end.into();
    v["passages"][0]["point"] = serde_json::json!([0.1, 0.0, 0.0]);
    v["outflows"][0]["point"] = serde_json::json!([l - 0.002, 0.0, 0.0]);
    v["time"]["end"] = end.into();
    let f = &mut v["fluid"];
    f["cells"] = serde_json::json!([40, 8, 16]);
    f["water_boxes"][0]["max"] = serde_json::json!([l, w, 0.06]);
    f["time"]["end"] = end.into();
    f["output"] = serde_json::json!({ "every": end / 2.0, "vti": false, "surface": false });
    v
}

/// The light sphere of `cases/validation/coupled_light_sphere.json` (d/h = 8) moved up to
/// cross its free surface (z = 0.06 m, a cell face): centre at z = 0.055 m.
pub fn sphere_across_the_surface() -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation/coupled_light_sphere.json");
    let mut sc = cdema::case::load(&path).unwrap();
    sc.bodies[0].position[2] = 0.055;
    sc
}

/// The φ of a coupled run's start (the bodies' water displaced) with its hole lagging the
/// bodies by `shift` (m), as the VOF leaves it after a step: in the cells whose centre is more
/// than a cell below `surface` (m), φ = 1 − α_p of the spheres moved by `shift`; elsewhere φ
/// as it is. Under water this hides water in the bodies on one side and leaves air in their cut
/// cells on the other.
pub fn lagged_phi(c: &mut cdema::coupling::CpuCoupled, shift: [f64; 3], surface: f64) -> Vec<f64> {
    let snap = c.snapshot().unwrap();
    let mut spheres = c.water_spheres(&snap);
    for s in &mut spheres {
        for (x, d) in s.centre.iter_mut().zip(shift) {
            *x += d;
        }
    }
    let g = c.fluid.grid.clone();
    let density: Vec<f64> = c.scene().bodies.iter().map(|b| b.mass / b.volume).collect();
    let lag = cdema::coupling::fraction::fraction(&g, &spheres, &density, 4);
    let mut phi = c.fluid.phi.interior();
    for k in 0..g.n[2] {
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                if g.center(i as isize, j as isize, k as isize)[2] < surface - g.h {
                    let ci = g.cell_index(i, j, k);
                    phi[ci] = 1.0 - lag.alpha[ci];
                }
            }
        }
    }
    phi
}
