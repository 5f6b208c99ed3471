//! The GPU backend against the CPU reference on one scene: 343 spheres of two materials
//! (linear and Hertz, friction, tangential damping) falling in a box of planes with a moving
//! side wall, a box obstacle and a rectangle, for 500 steps. Both start from the same bits
//! (`setup::initial_state`) and do the same f32 operations in the same order; they differ only
//! where the GPU rounds differently (fused multiply-adds, sqrt/sin/cos of the driver), so:
//! * integer results are equal: contact counts per sphere (pair and wall), rebuild count;
//! * positions agree within POS_TOL of the radius (measured values: see the constant);
//! * the energy accounts (spheres + walls) agree within ENERGY_TOL relative.
//!
//! And determinism: two GPU runs give identical bytes of the final snapshot.
//! Skipped out loud without an adapter (see `tests/common/gpu.rs`).

mod common;

use cdema::backend::{Backend, Snapshot};
use cdema::dem::cpu::CpuBackend;
use cdema::dem::energy::totals;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene, WallShape};

/// max |x_gpu − x_cpu| / r over 500 steps. Positions and velocities stay bit-identical for
/// the first steps; then one-ulp differences (drivers fuse multiply-adds; sqrt/sin/cos round
/// differently) grow through the collisions. Measured worst: 1.5e-6 r on lavapipe Vulkan
/// (llvmpipe, LLVM 15.0.6), 5.5e-5 r on the same machine's GL backend (one sphere leaving a
/// sensitive collision between steps 400 and 500). The bound, 1e-3 r, leaves room for other
/// drivers and stays 10× below a typical overlap (~1e-2 r), so a wrong force law would fail.
const POS_TOL: f64 = 1e-3;
/// |E_gpu − E_cpu| / E_cpu of the summed energy accounts (spheres + walls); measured
/// 1.4e-7 at most (lavapipe Vulkan and GL), bound 70× that.
const ENERGY_TOL: f64 = 1e-5;
const STEPS: u64 = 500;

fn rng(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *seed;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn scene() -> Scene {
    let n = 7usize;
    let r = 3e-3;
    let spacing = 2.25 * r;
    let side = n as f64 * spacing + 2.0 * r;
    let mut sc = Scene::empty("gpu_vs_cpu", [0.0; 3], [side, side, 3.0 * side]);
    sc.gravity = [0.0, 0.0, -9.81];
    let e: f64 = 0.5;
    let l = e.ln();
    let zeta = (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt()) as f32;
    let linear = PairParams {
        model: MODEL_LINEAR,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: 5e3,
        kt: 5e3 * 2.0 / 7.0,
        damp: zeta,
        tdamp: 0.5,
        friction: 0.4,
        ..Default::default()
    };
    let hertz = PairParams {
        model: MODEL_HERTZ,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: 5e6,
        kt: 2e6,
        // Tsuji α = √5 ζ: the unclipped Hertz rebound of e = 0.5 (the pre-α damping of this scene).
        damp: 5f32.sqrt() * zeta,
        tdamp: 0.0,
        friction: 0.3,
        ..Default::default()
    };
    let glass = sc.add_material(
        Material { name: "glass".into(), density: 2500.0, youngs_modulus: 0.0, poisson: 0.0 },
        linear,
    );
    let rubber = sc.add_material(
        Material { name: "rubber".into(), density: 1200.0, youngs_modulus: 0.0, poisson: 0.0 },
        hertz,
    );
    let mut s = 11u64;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let rad = r * (0.75 + 0.25 * rng(&mut s));
                let p = [
                    r + spacing * (i as f64 + 0.5) + 0.1 * r * (rng(&mut s) - 0.5),
                    r + spacing * (j as f64 + 0.5) + 0.1 * r * (rng(&mut s) - 0.5),
                    1.5 * r + spacing * k as f64,
                ];
                let v = [rng(&mut s) - 0.5, rng(&mut s) - 0.5, -rng(&mut s)];
                let w = [0, 1, 2].map(|_| 200.0 * (rng(&mut s) - 0.5));
                let m = if (i + j + k) % 3 == 0 { rubber } else { glass };
                sc.add_sphere(p, rad, m, v, w);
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
        sc.add_wall(WallShape::Plane { point: pt, normal: nrm }, glass);
    }
    sc.walls[1].velocity = [0.2, 0.0, 0.0];
    let c = 0.5 * side;
    sc.add_wall(
        WallShape::Box { min: [c - 2.0 * r, c - 2.0 * r, 0.0], max: [c + 2.0 * r, c + 2.0 * r, 0.6 * r] },
        rubber,
    );
    sc.add_wall(
        WallShape::Rectangle { center: [c, c, 2.0 * side], half_u: [3.0 * r, 0.0, 0.0], half_v: [0.0, 3.0 * r, 0.0] },
        glass,
    );
    let mass_min = 1200.0 * 4.0 / 3.0 * std::f64::consts::PI * (0.75 * r).powi(3);
    let tc = std::f64::consts::PI * (0.5 * mass_min / 5e3f64).sqrt();
    sc.time.dt = tc / 25.0;
    sc.neighbor.skin = 0.2 * 0.75 * r;
    sc.neighbor.capacity = 32;
    sc.blowup.check_every = 100;
    sc
}

fn bytes(s: &Snapshot) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend_from_slice(bytemuck::cast_slice(&s.bodies));
    v.extend_from_slice(bytemuck::cast_slice(&s.spheres));
    v.extend_from_slice(bytemuck::cast_slice(&s.energy));
    v.extend_from_slice(bytemuck::cast_slice(&s.wall_hist));
    v
}

fn accounts(s: &Snapshot) -> f64 {
    s.energy.iter().map(|e| kahan_value(e.acc)).sum::<f64>()
        + s.wall_hist.iter().map(|h| kahan_value([h.energy[0], h.energy[1]])).sum::<f64>()
}

#[test]
fn gpu_matches_cpu_and_is_deterministic() {
    let Some(ctx) = common::gpu::context() else { return };
    let sc = scene();
    let mut cpu = CpuBackend::new(&sc, 0).expect("CPU backend");
    let mut gpu = cdema::dem::gpu::GpuBackend::new(&ctx, &sc).expect("GPU backend");
    let mut worst_pos = 0.0f64;
    let mut contacts_seen = 0u64;
    for _ in 0..(STEPS / 100) {
        cpu.advance(100).unwrap();
        gpu.advance(100).unwrap();
        let (c, g) = (cpu.snapshot().unwrap(), gpu.snapshot().unwrap());
        assert_eq!(g.step, c.step);
        let step = c.step;
        let cc: Vec<u32> = c.energy.iter().map(|e| e.contacts).collect();
        let gc: Vec<u32> = g.energy.iter().map(|e| e.contacts).collect();
        let diff = cc.iter().zip(&gc).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "step {step}: contact counts differ for {diff} spheres");
        assert_eq!(g.rebuilds, c.rebuilds, "step {step}: rebuilds");
        assert_eq!(g.max_contacts, c.max_contacts, "step {step}: max_contacts");
        assert_eq!(g.max_neighbors, c.max_neighbors, "step {step}: max_neighbors");
        let mut pos = 0.0f64;
        for (a, b) in c.spheres.iter().zip(&g.spheres) {
            let d = (0..3).map(|k| (a.pos_r[k] as f64 - b.pos_r[k] as f64).powi(2)).sum::<f64>().sqrt();
            pos = pos.max(d / a.pos_r[3] as f64);
        }
        worst_pos = worst_pos.max(pos);
        let (ea, eb) = (accounts(&c), accounts(&g));
        let erel = (ea - eb).abs() / ea.abs().max(1e-30);
        let (tc, tg) = (totals(&sc, &c), totals(&sc, &g));
        contacts_seen += tc.contacts;
        println!(
            "step {step}: contacts {} (gpu {}), max |dx|/r {pos:.2e}, accounts cpu {ea:.6e} gpu {eb:.6e} (rel {erel:.2e}), \
             dissipated cpu {:.6e} gpu {:.6e}, rebuilds {}",
            tc.contacts, tg.contacts, tc.dissipated, tg.dissipated, c.rebuilds
        );
        assert!(pos < POS_TOL, "step {step}: positions differ by {pos:e} radii");
        assert!(erel < ENERGY_TOL, "step {step}: energy accounts differ by {erel:e}");
    }
    assert!(contacts_seen > 100, "the scene must be in contact (saw {contacts_seen})");
    println!("worst |dx|/r over the run: {worst_pos:.2e} (tolerance {POS_TOL:e})");
    for (k, v) in gpu.timings() {
        println!("  {k:<26} {:.4} s", v);
    }

    // Determinism: a second GPU run gives the same bytes.
    let mut gpu2 = cdema::dem::gpu::GpuBackend::new(&ctx, &sc).expect("GPU backend");
    gpu2.advance(STEPS).unwrap();
    let (a, b) = (gpu.snapshot().unwrap(), gpu2.snapshot().unwrap());
    assert!(bytes(&a) == bytes(&b), "two GPU runs differ");
    let (ca, cb) = (gpu.contact_state().unwrap(), gpu2.contact_state().unwrap());
    assert_eq!(ca.partners, cb.partners);
    assert!(
        bytemuck::cast_slice::<ContactHist, u8>(&ca.hist) == bytemuck::cast_slice::<ContactHist, u8>(&cb.hist),
        "two GPU runs differ in the contact histories"
    );
}
