//! Chung & Ooi (2011), Granular Matter 13:643–656, DEM benchmark tests 1–4
//! (`cases/validation/reference/chung_ooi2011_dem_benchmarks.md`), on every available backend.
//!
//! Tolerances: 2% for Hertz δ_max, F_max, t_c (the published values are Hertz theory; our error
//! at 200 steps per contact is < 0.2%, the rest is the table's 3-digit rounding); 1% for the
//! rebound ratio against the model's own analytic value; 2% for gross-sliding oblique impacts.

mod common;

use cdema::backend::Backend;
use cdema::dem::restitution::hertz_alpha;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene, WallShape};
use common::backends;

fn mat(name: &str, rho: f64, e: f64, nu: f64) -> Material {
    Material { name: name.into(), density: rho, youngs_modulus: e, poisson: nu }
}

/// Hertz law, clipped, Tsuji dashpot coefficient `alpha` (`dem::restitution`).
fn hertz(e_star: f64, g_star: f64, alpha: f64, mu: f64) -> PairParams {
    PairParams {
        model: MODEL_HERTZ,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: e_star as f32,
        kt: g_star as f32,
        damp: alpha as f32,
        friction: mu as f32,
        ..Default::default()
    }
}

fn linear(kn: f64, kt: f64, zeta: f64, mu: f64, clip: bool) -> PairParams {
    PairParams {
        model: MODEL_LINEAR,
        damping: DAMP_RESTITUTION,
        clip: clip as u32,
        kn: kn as f32,
        kt: kt as f32,
        damp: zeta as f32,
        friction: mu as f32,
        ..Default::default()
    }
}

use cdema::case::timestep::zeta_from_restitution as zeta_of;
use cdema::dem::restitution::linear_clipped_restitution as clipped_restitution;

/// Run step by step, record (δ_max, F_max from momentum change, contact time).
fn impact_history(
    b: &mut dyn Backend,
    dt: f64,
    steps: u64,
    overlap: impl Fn(&cdema::backend::Snapshot) -> f64,
) -> (f64, f64, f64) {
    let mut dmax: f64 = 0.0;
    let mut fmax: f64 = 0.0;
    let mut tc_steps = 0u64;
    let mut prev = b.snapshot().unwrap();
    for _ in 0..steps {
        b.advance(1).unwrap();
        let s = b.snapshot().unwrap();
        let d = overlap(&s);
        if d > 0.0 {
            tc_steps += 1;
        }
        dmax = dmax.max(d);
        let m = s.bodies[0].pos_mass[3] as f64;
        let dv: f64 = (0..3)
            .map(|k| (s.bodies[0].vel[k] as f64 - prev.bodies[0].vel[k] as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        fmax = fmax.max(m * dv / dt);
        prev = s;
    }
    (dmax, fmax, tc_steps as f64 * dt)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn test1_head_on_hertz_glass_and_limestone() {
    // (E, ν, ρ, δ_max µm, F_max kN, t_c µs)
    for (name, e, nu, rho, d_ref, f_ref, t_ref) in [
        ("glass", 48e9, 0.20, 2800.0, 274e-6, 10.70e3, 40.4e-6),
        ("limestone", 20e9, 0.25, 2500.0, 368e-6, 7.11e3, 54.2e-6),
    ] {
        let r = 0.010;
        let e_star = e / (2.0 * (1.0 - nu * nu));
        let mut sc = Scene::empty(name, [-0.1; 3], [0.1; 3]);
        let m = sc.add_material(mat(name, rho, e, nu), hertz(e_star, 1e9, 0.0, 0.0));
        sc.add_sphere([-r - 1e-5, 0.0, 0.0], r, m, [10.0, 0.0, 0.0], [0.0; 3]);
        sc.add_sphere([r + 1e-5, 0.0, 0.0], r, m, [-10.0, 0.0, 0.0], [0.0; 3]);
        sc.time.dt = t_ref / 200.0;
        sc.neighbor.skin = 0.1 * r;
        for mut b in backends(&sc) {
            let steps = (1.5 * t_ref / sc.time.dt) as u64;
            let (d, f, t) = impact_history(b.as_mut(), sc.time.dt, steps, |s| {
                let a = s.spheres[0].pos_r;
                let c = s.spheres[1].pos_r;
                2.0 * r - ((c[0] - a[0]) as f64).abs()
            });
            let kind = b.kind();
            eprintln!("{kind} {name}: δ {d:e}/{d_ref:e} F {f:e}/{f_ref:e} t {t:e}/{t_ref:e}");
            assert!(rel(d, d_ref) < 0.02, "{kind} {name}: δ_max {d:e} vs {d_ref:e}");
            assert!(rel(f, f_ref) < 0.02, "{kind} {name}: F_max {f:e} vs {f_ref:e}");
            assert!(rel(t, t_ref) < 0.02, "{kind} {name}: t_c {t:e} vs {t_ref:e}");
        }
    }
}

#[test]
fn test2_sphere_on_rigid_wall_hertz() {
    for (name, e, nu, rho, d_ref, f_ref, t_ref) in [
        ("al_alloy", 70e9, 0.30, 2699.0, 49.7e-6, 11.37e3, 0.73e-3),
        ("mg_alloy", 40e9, 0.35, 1800.0, 52.1e-6, 7.23e3, 0.77e-3),
    ] {
        let r = 0.10;
        let e_star = e / (1.0 - nu * nu);
        let mut sc = Scene::empty(name, [-0.5; 3], [0.5; 3]);
        let m = sc.add_material(mat(name, rho, e, nu), hertz(e_star, 1e9, 0.0, 0.0));
        sc.add_sphere([0.0, 0.0, r + 1e-6], r, m, [0.0, 0.0, -0.2], [0.0; 3]);
        sc.add_wall(WallShape::Plane { point: [0.0; 3], normal: [0.0, 0.0, 1.0] }, m);
        sc.time.dt = t_ref / 200.0;
        sc.neighbor.skin = 0.01 * r;
        for mut b in backends(&sc) {
            let steps = (1.5 * t_ref / sc.time.dt) as u64;
            let (d, f, t) = impact_history(b.as_mut(), sc.time.dt, steps, |s| {
                r - s.spheres[0].pos_r[2] as f64
            });
            let kind = b.kind();
            eprintln!("{kind} {name}: δ {d:e}/{d_ref:e} F {f:e}/{f_ref:e} t {t:e}/{t_ref:e}");
            assert!(rel(d, d_ref) < 0.02, "{kind} {name}: δ_max {d:e} vs {d_ref:e}");
            assert!(rel(f, f_ref) < 0.02, "{kind} {name}: F_max {f:e} vs {f_ref:e}");
            assert!(rel(t, t_ref) < 0.02, "{kind} {name}: t_c {t:e} vs {t_ref:e}");
        }
    }
}

#[test]
fn test3_restitution_linear_dashpot() {
    let r = 2.5e-3;
    for (name, rho) in [("al_oxide", 4000.0), ("cast_iron", 7000.0)] {
        let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let kn = 1e6;
        let tc0 = std::f64::consts::PI * (mass / kn).sqrt();
        for e in [0.2, 0.4, 0.6, 0.8, 1.0] {
            for clip in [false, true] {
                let z = zeta_of(e);
                let expected = if clip && z > 0.0 { clipped_restitution(z) } else { e };
                let mut sc = Scene::empty(name, [-0.05; 3], [0.05; 3]);
                let m = sc.add_material(
                    mat(name, rho, 0.0, 0.0),
                    linear(kn, 0.0, z, 0.0, clip),
                );
                sc.add_sphere([0.0, 0.0, r + 1e-7], r, m, [0.0, 0.0, -3.9], [0.0; 3]);
                sc.add_wall(WallShape::Plane { point: [0.0; 3], normal: [0.0, 0.0, 1.0] }, m);
                sc.time.dt = tc0 / 200.0;
                sc.neighbor.skin = 0.1 * r;
                for mut b in backends(&sc) {
                    b.advance((3.0 * tc0 / sc.time.dt) as u64).unwrap();
                    let s = b.snapshot().unwrap();
                    let got = s.bodies[0].vel[2] as f64 / 3.9;
                    eprintln!("{name} e={e} clip={clip} got {got} expected {expected}");
                    assert!(
                        rel(got, expected) < 0.01,
                        "{} {name} e={e} clip={clip}: rebound {got} vs analytic {expected}",
                        b.kind()
                    );
                    if clip && e < 1.0 {
                        assert!(got > e, "clipping must raise the rebound ratio above e");
                    }
                }
            }
        }
    }
}

#[test]
fn test4_oblique_impact_gross_sliding() {
    let r = 2.5e-3;
    let (mu, e) = (0.092, 0.98);
    for (name, rho, emod, nu) in [("al_oxide", 4000.0, 380e9, 0.23), ("al_alloy", 2700.0, 70e9, 0.33)] {
        let e_star = emod / (1.0 - nu * nu);
        let g_star = emod / (2.0 * (1.0 + nu)) / (2.0 - nu);
        // Gross sliding throughout when tan θ > 3.5 μ (1 + e) (θ from the normal).
        for deg in [40.0f64, 50.0, 60.0, 70.0, 80.0, 85.0] {
            let th = deg.to_radians();
            assert!(th.tan() > 3.5 * mu * (1.0 + e));
            let v = 3.9;
            let (vt, vn) = (v * th.sin(), v * th.cos());
            let mut sc = Scene::empty(name, [-0.05; 3], [0.05; 3]);
            let m = sc.add_material(mat(name, rho, emod, nu), hertz(e_star, g_star, hertz_alpha(e, true), mu));
            sc.add_sphere([0.0, 0.0, r + 1e-7], r, m, [vt, 0.0, -vn], [0.0; 3]);
            sc.add_wall(WallShape::Plane { point: [0.0; 3], normal: [0.0, 0.0, 1.0] }, m);
            let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            let tc = 2.868 * (mass * mass / (r * e_star * e_star * vn)).powf(0.2);
            sc.time.dt = tc / 200.0;
            sc.neighbor.skin = 0.1 * r;
            for mut b in backends(&sc) {
                b.advance((2.0 * tc / sc.time.dt) as u64).unwrap();
                let s = b.snapshot().unwrap();
                let vn_out = s.bodies[0].vel[2] as f64;
                let e_got = vn_out / vn;
                let vt_ref = vt - mu * (1.0 + e_got) * vn;
                let w_ref = 2.5 * mu * (1.0 + e_got) * vn / r;
                let vt_got = s.bodies[0].vel[0] as f64;
                let w_got = s.bodies[0].omega[1] as f64;
                let kind = b.kind();
                eprintln!("{kind} {name} {deg}: vt {vt_got}/{vt_ref} w {w_got}/{w_ref} e {e_got}");
                assert!(rel(vt_got, vt_ref) < 0.02, "{kind} {name} {deg}°: v_t' {vt_got} vs {vt_ref}");
                assert!(rel(w_got, w_ref) < 0.02, "{kind} {name} {deg}°: ω' {w_got} vs {w_ref}");
            }
        }
    }
}
