//! Chung & Ooi (2011), Granular Matter 13:643–656, DEM benchmark tests 1–4
//! (`cases/validation/reference/chung_ooi2011_dem_benchmarks.md`). The references are computed
//! from the case's materials and initial velocities: Hertz theory (tests 1, 2), the
//! spring–dashpot restitution (test 3), the gross-sliding impulse relations (test 4).

use super::{
    backend, body_of, clipped_restitution, dot, f64x3, load, norm, requested_restitution, run_to_end, scale,
    shape_error, single_sphere_bodies, sub, wall_impacts, zeta_of, Impact, Partner,
};
use crate::dem::types::{DAMP_RESTITUTION, MODEL_HERTZ, MODEL_LINEAR};
use crate::error::Result;
use crate::scene::{Material, Scene};
use crate::validate::{Ctx, Metric, Tolerance};

/// Tests 1 and 2: the model is Hertz theory itself, so what is left is the time
/// discretisation (δ_max and F_max sampled at whole steps: an error ≈ (π/N)²/8 ≈ 3e-5 at N = 100
/// steps per contact; t_c interpolated between steps) and f32 positions (δ/x ≈ 3e-3 → 1e-4 of
/// δ): measured ≤ 0.1 %. 0.5 % keeps a margin and is below the table's own 3-digit rounding
/// of the published values this theory reproduces.
const HERTZ_TOL: f64 = 0.005;

/// ∫₀¹ (1 − x^{5/2})^{−1/2} dx = Γ(7/5) Γ(1/2) / Γ(9/10): Hertz contact time t_c = 2·I·δ_max/v.
const HERTZ_TIME_INTEGRAL: f64 = 1.471_637_592_162_353;

/// Hertz theory of an elastic normal impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Hertz {
    /// Largest overlap, m.
    pub delta_max: f64,
    /// Largest normal force, N.
    pub f_max: f64,
    /// Contact duration, s.
    pub t_c: f64,
}

/// Hertz theory for effective modulus E* (Pa), radius R* (m), mass m* (kg) and approach speed v
/// (m/s): δ_max = (15 m* v² / (16 E* √R*))^(2/5), F_max = 4/3 E* √R* δ_max^(3/2),
/// t_c = 2 I δ_max / v.
pub(crate) fn hertz(e_star: f64, r_star: f64, m_star: f64, v: f64) -> Hertz {
    let delta_max = (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4);
    Hertz {
        delta_max,
        f_max: 4.0 / 3.0 * e_star * r_star.sqrt() * delta_max.powf(1.5),
        t_c: 2.0 * HERTZ_TIME_INTEGRAL * delta_max / v,
    }
}

/// E* = 1/((1−ν₁²)/E₁ + (1−ν₂²)/E₂) of two materials; a material without E (in a Hertz pair
/// the case only allows that for a rigid one) adds nothing.
fn e_star(scene: &Scene, a: &Material, b: &Material) -> Result<f64> {
    let s: f64 = [a, b]
        .iter()
        .filter(|m| m.youngs_modulus > 0.0)
        .map(|m| (1.0 - m.poisson * m.poisson) / m.youngs_modulus)
        .sum();
    if s <= 0.0 {
        return Err(shape_error(scene, format!("materials `{}` and `{}` have no Young's modulus", a.name, b.name)));
    }
    Ok(1.0 / s)
}

/// What one impact did over the run, sampled every step.
#[derive(Clone, Copy, Debug, Default)]
struct Peaks {
    delta_max: f64,
    /// m |Δv| / Δt of sphere `a`, largest over the steps, N.
    f_max: f64,
    /// First touch and separation, interpolated between steps, s.
    t_in: Option<f64>,
    t_out: Option<f64>,
}

/// Step the case one step at a time (a snapshot each step) and record each impact's peaks.
fn record(ctx: &Ctx, scene: &Scene, impacts: &[Impact]) -> Result<Vec<Peaks>> {
    let mut b = backend(ctx, scene)?;
    let dt = scene.time.dt;
    let mut prev = b.snapshot()?;
    let mut peaks = vec![Peaks::default(); impacts.len()];
    let mut d_prev: Vec<f64> = impacts.iter().map(|i| i.overlap(scene, &prev)).collect();
    for step in 1..=scene.steps {
        b.advance(1)?;
        let s = b.snapshot()?;
        for ((imp, p), dp) in impacts.iter().zip(&mut peaks).zip(&mut d_prev) {
            let d = imp.overlap(scene, &s);
            let t0 = (step - 1) as f64;
            if *dp <= 0.0 && d > 0.0 && p.t_in.is_none() {
                p.t_in = Some((t0 - *dp / (d - *dp)) * dt);
            }
            if *dp > 0.0 && d <= 0.0 && p.t_out.is_none() {
                p.t_out = Some((t0 + *dp / (*dp - d)) * dt);
            }
            p.delta_max = p.delta_max.max(d);
            let body = scene.spheres[imp.a].body;
            let dv = norm(sub(f64x3(s.bodies[body].vel), f64x3(prev.bodies[body].vel)));
            p.f_max = p.f_max.max(scene.bodies[body].mass * dv / dt);
            *dp = d;
        }
        prev = s;
    }
    Ok(peaks)
}

/// Hertz metrics of each impact: measured peaks against Hertz theory with E* of the two
/// materials, R* and m* of the pair (a wall: the sphere's) and the initial approach speed.
fn hertz_metrics(ctx: &Ctx, scene: &Scene, impacts: &[Impact]) -> Result<Vec<Metric>> {
    let peaks = record(ctx, scene, impacts)?;
    let mut out = Vec::new();
    for (imp, p) in impacts.iter().zip(&peaks) {
        let ia = scene.spheres[imp.a].material;
        let (ra, m_a) = (scene.spheres[imp.a].radius, body_of(scene, imp.a).mass);
        let (ib, r_star, m_star) = match imp.partner {
            Partner::Sphere(b) => {
                let (rb, m_b) = (scene.spheres[b].radius, body_of(scene, b).mass);
                (scene.spheres[b].material, ra * rb / (ra + rb), m_a * m_b / (m_a + m_b))
            }
            Partner::Plane(..) => (scene.walls[0].material, ra, m_a),
        };
        let (ma, mb, pp) = (&scene.materials[ia], &scene.materials[ib], scene.pair(ia, ib));
        if pp.model != MODEL_HERTZ || pp.damp != 0.0 {
            return Err(shape_error(scene, format!("`{}`: the benchmark needs an elastic Hertz contact", ma.name)));
        }
        let v = -dot(imp.v0(scene), imp.normal(scene));
        let h = hertz(e_star(scene, ma, mb)?, r_star, m_star, v);
        let (Some(t_in), Some(t_out)) = (p.t_in, p.t_out) else {
            return Err(shape_error(scene, format!("sphere {}: no complete contact within time.end", imp.a)));
        };
        let tol = Tolerance::Relative(HERTZ_TOL);
        out.push(Metric::new(format!("{} δ_max [m]", ma.name), p.delta_max, h.delta_max, tol));
        out.push(Metric::new(format!("{} F_max [N]", ma.name), p.f_max, h.f_max, tol));
        out.push(Metric::new(format!("{} t_c [s]", ma.name), t_out - t_in, h.t_c, tol));
    }
    Ok(out)
}

/// Test 1: spheres 2k and 2k+1 collide head-on.
pub fn test1(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    single_sphere_bodies(&scene)?;
    let n = scene.spheres.len();
    if n == 0 || n % 2 != 0 {
        return Err(shape_error(&scene, "test 1 needs pairs of spheres (2k, 2k+1) colliding head-on"));
    }
    let impacts: Vec<Impact> = (0..n / 2).map(|k| Impact { a: 2 * k, partner: Partner::Sphere(2 * k + 1) }).collect();
    for imp in &impacts {
        let (v, nrm) = (imp.v0(&scene), imp.normal(&scene));
        let vn = dot(v, nrm);
        if vn >= 0.0 || norm(sub(v, scale(nrm, vn))) > 1e-9 * norm(v) {
            return Err(shape_error(&scene, format!("spheres {} and {} must approach head-on", imp.a, imp.a + 1)));
        }
    }
    hertz_metrics(ctx, &scene, &impacts)
}

/// Test 2: every sphere falls normally on the floor (walls[0]).
pub fn test2(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    let impacts = wall_impacts(&scene)?;
    hertz_metrics(ctx, &scene, &impacts)
}

/// Rebound ratio e' = v'·n / (−v₀·n) of a wall impact.
fn rebound(scene: &Scene, s: &crate::backend::Snapshot, imp: &Impact) -> f64 {
    let n = imp.normal(scene);
    let v = f64x3(s.bodies[scene.spheres[imp.a].body].vel);
    dot(v, n) / -dot(imp.v0(scene), n)
}

/// Test 3: linear spring–dashpot on the floor. Reference: the requested e without clipping,
/// the closed form of [`clipped_restitution`] for ζ(e) with it.
/// Tolerance 1 %: the dashpot sees half-step velocities, an error first order in Δt: measured
/// ≤ 0.25 % at 200 steps per contact (the case), ≤ 0.4 % at 100 (`--quick`).
pub fn test3(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    let impacts = wall_impacts(&scene)?;
    let s = run_to_end(ctx, &scene, &impacts)?;
    let mut out = Vec::new();
    for imp in &impacts {
        let mat = scene.spheres[imp.a].material;
        let pp = scene.pair(mat, scene.walls[0].material);
        if pp.model != MODEL_LINEAR || pp.damping != DAMP_RESTITUTION || pp.damp >= 1.0 {
            return Err(shape_error(&scene, "test 3 needs linear contacts with restitution damping (ζ < 1)"));
        }
        let e = requested_restitution(&scene, mat, scene.walls[0].material)?;
        let want = if pp.clip != 0 && e < 1.0 { clipped_restitution(zeta_of(e)) } else { e };
        let rho =
            body_of(&scene, imp.a).mass / (4.0 / 3.0 * std::f64::consts::PI * scene.spheres[imp.a].radius.powi(3));
        out.push(Metric::new(
            format!("{} ρ {:.0} rebound e [-]", scene.materials[mat].name, rho),
            rebound(&scene, &s, imp),
            want,
            Tolerance::Relative(0.01),
        ));
    }
    Ok(out)
}

/// Test 4: oblique Hertz impacts on the floor without initial spin, gross sliding throughout.
/// Tolerance 1 %: measured ≤ 0.2 % (ω', at 40°: the tangential spring takes a few steps to
/// reach the Coulomb limit after the first touch).
pub fn test4(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    let impacts = wall_impacts(&scene)?;
    let s = run_to_end(ctx, &scene, &impacts)?;
    let mut out = Vec::new();
    for imp in &impacts {
        let (v0, n) = (imp.v0(&scene), imp.normal(&scene));
        let deg = (norm(sub(v0, scale(n, dot(v0, n)))) / -dot(v0, n)).atan().to_degrees();
        let label = format!("{} {:.0}°", scene.materials[scene.spheres[imp.a].material].name, deg);
        out.extend(super::impacts::sliding_metrics(&scene, &s, imp, &label, 0.01)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hertz theory above reproduces the published table (3 significant digits, the
    /// times 2–3: 0.5 % and 1.5 % for the 2-digit 0.73/0.77 ms).
    #[test]
    fn hertz_theory_matches_the_published_table() {
        let sphere = |rho: f64, r: f64| rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        // Test 1: two spheres, R* = R/2, m* = m/2, E* = E/(2(1−ν²)), v = 20 m/s relative.
        for (e, nu, rho, d, f, t) in
            [(48e9, 0.20, 2800.0, 274e-6, 10.70e3, 40.4e-6), (20e9, 0.25, 2500.0, 368e-6, 7.11e3, 54.2e-6)]
        {
            let h = hertz(e / (2.0 * (1.0 - nu * nu)), 0.005, sphere(rho, 0.01) / 2.0, 20.0);
            assert!((h.delta_max / d - 1.0).abs() < 0.005, "{h:?}");
            assert!((h.f_max / f - 1.0).abs() < 0.005, "{h:?}");
            assert!((h.t_c / t - 1.0).abs() < 0.005, "{h:?}");
        }
        // Test 2: rigid wall, R* = R, m* = m, E* = E/(1−ν²), 0.2 m/s.
        for (e, nu, rho, d, f, t) in
            [(70e9, 0.30, 2699.0, 49.7e-6, 11.37e3, 0.73e-3), (40e9, 0.35, 1800.0, 52.1e-6, 7.23e3, 0.77e-3)]
        {
            let h = hertz(e / (1.0 - nu * nu), 0.1, sphere(rho, 0.1), 0.2);
            assert!((h.delta_max / d - 1.0).abs() < 0.005, "{h:?}");
            assert!((h.f_max / f - 1.0).abs() < 0.005, "{h:?}");
            assert!((h.t_c / t - 1.0).abs() < 0.015, "{h:?}");
        }
    }
}
