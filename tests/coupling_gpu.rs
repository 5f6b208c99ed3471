//! The GPU twin of the coupled step (docs/COUPLING.md), kernel by kernel, against closed forms
//! and the CPU reference. Skipped out loud without an adapter (`CDEMA_REQUIRE_GPU=1` fails
//! instead; see `tests/common/gpu.rs`). Scenes are tiny: lavapipe is ~20× slower than native.

mod common;

use cdema::backend::{Backend, ExternalForces};
use cdema::dem::clump::{recentre, Template};
use cdema::dem::cpu::CpuBackend;
use cdema::dem::gpu::GpuBackend;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene};

/// A free sphere (r = 5 mm) and a 3-sphere clump far apart, no gravity, no walls: only the
/// external loads move them.
fn free_bodies() -> Scene {
    let mut sc = Scene::empty("ext", [0.0; 3], [0.2, 0.2, 0.2]);
    let m = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        common::scenes::glass_law(),
    );
    sc.add_sphere([0.05, 0.05, 0.05], 5e-3, m, [0.0; 3], [0.0; 3]);
    let t = recentre(&Template::new(
        vec![([0.0, 0.0, 0.0], 5e-3), ([6e-3, 0.0, 0.0], 4e-3), ([0.0, 5e-3, 2e-3], 3.5e-3)],
        1e-4,
    ));
    common::scenes::add_clump(&mut sc, &t, [0.14, 0.14, 0.14], unit_quat([0.1, 0.2, 0.3, 0.9]), [0.0; 3], [0.0; 3], m);
    sc.time.dt = 1e-5;
    sc.neighbor.skin = 1e-3;
    sc
}

fn unit_quat(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Loads per body: a force and a torque of a few times the weight scale, not along an axis.
fn loads() -> Vec<ForceTorque> {
    vec![
        ForceTorque { force: [0.03, -0.02, 0.05, 0.0], torque: [2e-5, 1e-5, -3e-5, 0.0] },
        ForceTorque { force: [-0.04, 0.01, 0.02, 0.0], torque: [-1e-5, 4e-5, 2e-5, 0.0] },
    ]
}

fn gpu_dem(scene: &Scene) -> Option<GpuBackend> {
    let ctx = common::gpu::context()?;
    Some(GpuBackend::new(&ctx, scene).expect("GPU backend"))
}

/// Constant external force and torque from t = 0 on a free sphere and a clump: KDK leapfrog
/// gives v = F t / m and L = T t exactly in exact arithmetic (two half kicks of F dt/2 per
/// step), x − x0 = F t² / (2m); the booked external work equals the kinetic energy gained
/// (Σ F·v_{n+½} Δt = F² t² / 2m translationally; rotation: the free-body splitting keeps
/// ½ ω·L to its own accuracy, so the energy check is looser).
#[test]
fn gpu_external_force_and_torque_closed_form() {
    let sc = free_bodies();
    let Some(mut gpu) = gpu_dem(&sc) else { return };
    let ext = loads();
    gpu.set_external(&ext).unwrap();
    let n = 400u64;
    let x0: Vec<[f64; 3]> = sc.bodies.iter().map(|b| b.position).collect();
    gpu.advance(n).unwrap();
    let snap = gpu.snapshot().unwrap();
    let work = gpu.external_work().unwrap();
    let t = n as f64 * sc.time.dt;
    for (k, (b, e)) in snap.bodies.iter().zip(&ext).enumerate() {
        let m = b.pos_mass[3] as f64;
        let x = b.position();
        let mut ke = 0.0;
        for c in 0..3 {
            let f = e.force[c] as f64;
            // f32 state: 400 additions of F dt / 2m each round by ≤ ½ ulp of v: 400 · 6e-8
            // relative at most, 2.4e-5; bound 1e-4 relative to |F| t / m.
            let v_ref = f * t / m;
            let scale = 0.06 * t / m;
            assert!((b.vel[c] as f64 - v_ref).abs() < 1e-4 * scale, "body {k} v[{c}] {} vs {v_ref}", b.vel[c]);
            // Positions in split f32 (hi + lo two-sum): the same 1e-4 of the displacement scale.
            let dx_ref = f * t * t / (2.0 * m);
            assert!(
                ((x[c] - x0[k][c]) - dx_ref).abs() < 1e-4 * 0.06 * t * t / (2.0 * m),
                "body {k} x[{c}] moved {} vs {dx_ref}",
                x[c] - x0[k][c]
            );
            let l_ref = e.torque[c] as f64 * t;
            assert!((b.ang_mom[c] as f64 - l_ref).abs() < 1e-4 * 5e-5 * t, "body {k} L[{c}] {} vs {l_ref}", b.ang_mom[c]);
            ke += 0.5 * m * (b.vel[c] as f64).powi(2) + 0.5 * b.omega[c] as f64 * b.ang_mom[c] as f64;
        }
        // Work–energy: booked work vs kinetic energy gained from rest. Translation is exact in
        // exact arithmetic; the splitting's energy error for the clump's rotation is O(ω² dt²)
        // (ω dt ≤ 1e-3 here). Bound 1e-3 relative.
        assert!((work[k] - ke).abs() < 1e-3 * ke, "body {k}: external work {} vs kinetic energy {ke}", work[k]);
        println!("body {k}: v = {:?}, L = {:?}, W = {:.6e}, KE = {ke:.6e}", &b.vel[..3], &b.ang_mom[..3], work[k]);
    }
}

/// The same loads on both backends, changed once mid-run (held until the next call): the
/// bodies' state and the booked work agree. Both do the same f32 operations in the same order;
/// the GPU may fuse multiply-adds and rounds sin/cos/sqrt of the clump's rotation its own way.
/// Measured on lavapipe (llvmpipe, LLVM 15.0.6): identical bits (all four differences 0). Bounds 1e-6 relative for velocities and
/// angular momenta and 1e-5 for the work (a few ulps grown over 300 steps, 100× margin), 1e-9 m
/// for positions (the split position carries ~1e-10 m at 0.14 m).
#[test]
fn gpu_external_loads_match_cpu() {
    let sc = free_bodies();
    let Some(mut gpu) = gpu_dem(&sc) else { return };
    let mut cpu = CpuBackend::new(&sc, 1).unwrap();
    let mut ext = loads();
    for (phase, steps) in [(0, 200u64), (1, 100)] {
        if phase == 1 {
            ext.reverse();
            ext[0].torque[2] *= -3.0;
        }
        gpu.set_external(&ext).unwrap();
        cpu.set_external(&ext).unwrap();
        gpu.advance(steps).unwrap();
        cpu.advance(steps).unwrap();
    }
    let (g, c) = (gpu.snapshot().unwrap(), cpu.snapshot().unwrap());
    let (wg, wc) = (gpu.external_work().unwrap(), cpu.external_work().unwrap());
    let rel = |a: f32, b: f32, scale: f32| ((a - b).abs() / scale.max(1e-30)) as f64;
    let (mut dv, mut dl, mut dx, mut dw) = (0f64, 0f64, 0f64, 0f64);
    for (k, (bg, bc)) in g.bodies.iter().zip(&c.bodies).enumerate() {
        let vs = bc.vel[..3].iter().fold(0f32, |m, x| m.max(x.abs()));
        let ls = bc.ang_mom[..3].iter().fold(0f32, |m, x| m.max(x.abs()));
        for i in 0..3 {
            dv = dv.max(rel(bg.vel[i], bc.vel[i], vs));
            dl = dl.max(rel(bg.ang_mom[i], bc.ang_mom[i], ls));
            dx = dx.max((bg.position()[i] - bc.position()[i]).abs());
        }
        dw = dw.max((wg[k] - wc[k]).abs() / wc[k].abs());
    }
    println!("GPU vs CPU after 300 steps: v {dv:.2e}, L {dl:.2e} (relative), x {dx:.2e} m, work {dw:.2e} (relative)");
    assert!(dv < 1e-6 && dl < 1e-6, "velocities {dv:.2e} / angular momenta {dl:.2e} differ");
    assert!(dx < 1e-9, "positions differ by {dx:.2e} m");
    assert!(dw < 1e-5, "external work differs by {dw:.2e}");
}
