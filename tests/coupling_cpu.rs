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

use cdema::coupling::rigid::{self, RigidMotion};
use cdema::coupling::CpuCoupled;
use std::path::PathBuf;

fn case_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)
}

fn load(name: &str) -> Scene {
    cdema::case::load(&case_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Body 0's centre and velocity.
fn body0(c: &mut CpuCoupled) -> ([f64; 3], [f64; 3]) {
    let s = c.snapshot().unwrap();
    (s.bodies[0].position(), [0, 1, 2].map(|k| s.bodies[0].vel[k] as f64))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Archimedes (cases/validation/coupled_archimedes.json): a sphere held at rest (the DEM is
/// not stepped: `impose` writes U = 0 every step) in a closed box of water, d/h = 8. The
/// coupled step measures the load of a FREE body over the step, F_h = ρ_w g V − m_a a, with
/// a = (ρ_w − ρ_s) V g / (ρ_s V + m_a) the acceleration it would take (m_a = C_m ρ_w V,
/// C_m = ½ for a sphere in unbounded potential flow: the flow's response over one step from
/// rest is inviscid). At ρ_s/ρ_w = 1.02 that reaction is 0.66 % of ρ_w g V; the reference is
/// ρ_w g V (1 + C_m (ρ_s − ρ_w)/(ρ_s + C_m ρ_w)) and the tolerance the 1 % (the
/// confinement of the box, 4 d wide, raises C_m by a few per cent of itself: < 0.05 % here).
#[test]
fn archimedes_held_sphere_feels_rho_w_g_v() {
    let sc = load("validation/coupled_archimedes.json");
    let mut c = CpuCoupled::new(&sc, 0).unwrap();
    let rho_w = c.fluid.spec.water.density;
    let r = sc.spheres[0].radius;
    let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let rho_s = sc.bodies[0].mass / v;
    let g = 9.81;
    let cm = 0.5;
    let expect = rho_w * g * v * (1.0 + cm * (rho_s - rho_w) / (rho_s + cm * rho_w));
    let snap = c.snapshot().unwrap();
    let mut fz = Vec::new();
    for _ in 0..3 {
        let (dt, _, speed) = c.time_step(&snap);
        c.fraction(&snap);
        let held: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
        c.impose(&held);
        c.fluid.step_dt(dt, speed).unwrap();
        let m = c.reduce(&held);
        let f = rigid::hydro_force(&snap.bodies, &m, dt, sc.gravity);
        fz.push(f[0].force[2] as f64);
        eprintln!("held sphere: F_z = {:.6e} N, reference {expect:.6e} N (ρ_w g V = {:.6e} N), error {:+.3e}", fz.last().unwrap(), rho_w * g * v, fz.last().unwrap() / expect - 1.0);
    }
    for f in fz {
        assert!((f / expect - 1.0).abs() < 0.01, "F_z {f:e} vs {expect:e}");
    }
}
