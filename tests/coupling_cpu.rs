//! The coupled water–DEM step on the CPU reference path (docs/COUPLING.md): external loads on
//! the DEM, solid fractions, and the physical set-ups of issue 9 §3 on small grids.

mod common;

use cdema::backend::{Backend, ExternalForces};
use cdema::dem::cpu::CpuBackend;
use cdema::dem::types::ForceTorque;
use cdema::scene::{Material, Scene};
use common::scenes::glass_law;

/// A free sphere (no gravity, no contacts) under a constant external force F and torque T
/// from rest: after n steps v = F t / m and ω = T t / I exactly in exact arithmetic (the KDK
/// kicks are the closed form for a constant load), and the booked work equals the kinetic
/// energy ½ m v² + ½ I ω² of the state. Tolerances: velocities 2.4e-4 relative, the
/// worst-case f32 rounding of 4000 half-kicks (4000 × 2⁻²⁴ × 1) — measured 1.5e-5; work against
/// the state's kinetic energy 1e-5 (the booking is exact per step for a constant load, so only
/// the rounding of v² and of the compensated sum remains).
#[test]
fn constant_external_force_gives_closed_form_velocity_and_booked_work() {
    let mut sc = Scene::empty("ext", [0.0; 3], [1.0; 3]);
    let m = sc.add_material(
        Material { name: "glass".into(), density: 2500.0, youngs_modulus: 0.0, poisson: 0.0 },
        glass_law(),
    );
    sc.add_sphere([0.5; 3], 0.01, m, [0.0; 3], [0.0; 3]);
    sc.time.dt = 1e-4;
    sc.neighbor.skin = 1e-3;
    let mass = sc.bodies[0].mass;
    let inertia = sc.bodies[0].inertia[0];
    let mut b = CpuBackend::new(&sc, 1).unwrap();
    let (f, t) = ([0.3f32, -0.2, 0.1], [2e-6f32, 0.0, -1e-6]);
    b.set_external(&[ForceTorque { force: [f[0], f[1], f[2], 0.0], torque: [t[0], t[1], t[2], 0.0] }]).unwrap();
    let n = 2000u64;
    b.advance(n).unwrap();
    let s = b.snapshot().unwrap();
    let time = n as f64 * sc.time.dt;
    let bd = &s.bodies[0];
    let mut ke = 0.0;
    for c in 0..3 {
        let v = f[c] as f64 * time / mass;
        let w = t[c] as f64 * time / inertia;
        assert!((bd.vel[c] as f64 - v).abs() <= 2.4e-4 * v.abs().max(1e-9), "v[{c}] {} vs {v}", bd.vel[c]);
        assert!((bd.omega[c] as f64 - w).abs() <= 2.4e-4 * w.abs().max(1e-9), "ω[{c}] {} vs {w}", bd.omega[c]);
        let (vs, ws) = (bd.vel[c] as f64, bd.omega[c] as f64);
        ke += 0.5 * mass * vs * vs + 0.5 * inertia * ws * ws;
    }
    let work = b.external_work().unwrap()[0];
    assert!((work - ke).abs() <= 1e-5 * ke, "work {work:e} vs ½mv² + ½Iω² {ke:e}");
    // The wrong number of loads is refused.
    assert!(b.set_external(&[]).is_err());
}
