//! Impacts beyond Chung & Ooi: a spinning sphere on a wall (gross-sliding impulse relations
//! with initial spin) and the Hertz contact's restitution damping (rebound ratio vs the
//! requested e).

use super::{cross, dot, f64x3, load, norm, run_to_end, scale, shape_error, sub, wall_impacts, Impact, V};
use crate::backend::Snapshot;
use crate::dem::types::{DAMP_RESTITUTION, MODEL_HERTZ};
use crate::error::Result;
use crate::scene::Scene;
use crate::validate::{Ctx, Metric, Tolerance};

/// Rebound of a sphere (radius r, initial v₀, ω₀) sliding on a plane (normal n, friction μ)
/// throughout the impact, with restitution e: normal impulse J = m(1+e)v_n, v_n = −v₀·n; the
/// friction impulse −μJ û opposes the initial slip u₀ = v₀,t + ω₀ × (−r n) and keeps its
/// direction û while the slip, which falls by (7/2) μ(1+e)v_n, stays positive. So
/// v' = v₀,t − μ(1+e)v_n û (tangential) and ω' = ω₀ + (5/2) μ(1+e)v_n/r (n × û) (solid
/// sphere, I = 2/5 m r²). `None` when the slip would stop: |u₀| ≤ (7/2) μ(1+e)v_n (for ω₀ = 0:
/// tan θ ≤ 3.5 μ(1+e), MODEL.md §5).
pub(crate) struct Sliding {
    /// Slip direction û.
    pub u_hat: V,
    /// Tangential rebound velocity, m/s.
    pub v_t: V,
    /// Rebound angular velocity, rad/s.
    pub omega: V,
}

pub(crate) fn gross_sliding(v0: V, w0: V, r: f64, n: V, mu: f64, e: f64) -> Option<Sliding> {
    let vn = -dot(v0, n);
    let vt = sub(v0, scale(n, dot(v0, n)));
    let u = super::add(vt, cross(w0, scale(n, -r)));
    let u = sub(u, scale(n, dot(u, n)));
    let dv = mu * (1.0 + e) * vn;
    if norm(u) <= 3.5 * dv {
        return None;
    }
    let u_hat = scale(u, 1.0 / norm(u));
    Some(Sliding { u_hat, v_t: sub(vt, scale(u_hat, dv)), omega: super::add(w0, scale(cross(n, u_hat), 2.5 * dv / r)) })
}

/// Tangential rebound velocity along û and spin about n × û against [`gross_sliding`], with
/// the rebound ratio e measured in the same impact (the normal restitution is another
/// benchmark's subject; this one checks the friction impulse).
/// One measured impact on the floor in gross sliding: the sphere's velocity and spin before
/// (`v0`, `w0`) and after (`v1`, `w1`), the floor normal and the gross-sliding prediction with
/// the rebound ratio e measured in the same impact (the normal restitution is another
/// benchmark's subject; these check the friction impulse). An impact that is not in gross
/// sliding throughout is an error of the case.
pub(crate) struct SlidingImpact {
    pub v0: V,
    pub w0: V,
    pub v1: V,
    pub w1: V,
    pub n: V,
    pub predicted: Sliding,
}

pub(crate) fn sliding_impact(scene: &Scene, s: &Snapshot, imp: &Impact) -> Result<SlidingImpact> {
    let n = imp.normal(scene);
    let body = &scene.bodies[scene.spheres[imp.a].body];
    let (v0, w0, r) = (body.velocity, body.angular_velocity, scene.spheres[imp.a].radius);
    let b = &s.bodies[scene.spheres[imp.a].body];
    let (v1, w1) = (f64x3(b.vel), f64x3(b.omega));
    let e = dot(v1, n) / -dot(v0, n);
    let mu = scene.pair(scene.spheres[imp.a].material, scene.walls[0].material).friction as f64;
    let predicted = gross_sliding(v0, w0, r, n, mu, e).ok_or_else(|| {
        shape_error(
            scene,
            format!("sphere {}: the impact is not in gross sliding throughout (|u₀| ≤ 3.5 μ (1+e) v_n)", imp.a),
        )
    })?;
    Ok(SlidingImpact { v0, w0, v1, w1, n, predicted })
}

/// Tangential rebound velocity along û and spin about n × û against [`gross_sliding`]
/// ([`sliding_impact`]).
pub(crate) fn sliding_metrics(scene: &Scene, s: &Snapshot, imp: &Impact, label: &str, tol: f64) -> Result<Vec<Metric>> {
    let SlidingImpact { v1, w1, n, predicted: g, .. } = sliding_impact(scene, s, imp)?;
    let axis = cross(n, g.u_hat);
    Ok(vec![
        Metric::new(format!("{label} v_t'·û [m/s]"), dot(v1, g.u_hat), dot(g.v_t, g.u_hat), Tolerance::Relative(tol)),
        Metric::new(format!("{label} ω'·(n×û) [rad/s]"), dot(w1, axis), dot(g.omega, axis), Tolerance::Relative(tol)),
    ])
}

/// Spinning spheres on the floor (walls[0]): the changes of tangential velocity and spin
/// (better conditioned than the rebound values when spin and impulse nearly cancel), along the
/// slip and across it, against [`gross_sliding`] with the measured e. Tolerance 1 % of the
/// change: the tangential spring needs part of a step to reach the Coulomb limit at the
/// first touch (the case's k_t = k_n keeps that short); measured ≤ 0.3 %.
pub fn spin(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    let impacts = wall_impacts(&scene)?;
    let s = run_to_end(ctx, &scene, &impacts)?;
    let mut out = Vec::new();
    for imp in &impacts {
        let SlidingImpact { v0, w0, v1, w1, n, predicted: g } = sliding_impact(&scene, &s, imp)?;
        let label =
            format!("v₀ ({:.1}, {:.1}, {:.1}) ω₀ ({:.0}, {:.0}, {:.0})", v0[0], v0[1], v0[2], w0[0], w0[1], w0[2]);
        let (dv, dw) = (sub(v1, v0), sub(w1, w0));
        let axis = cross(n, g.u_hat);
        let dv_ref = dot(sub(g.v_t, v0), g.u_hat);
        let dw_ref = dot(sub(g.omega, w0), axis);
        out.push(Metric::new(format!("{label} Δv·û [m/s]"), dot(dv, g.u_hat), dv_ref, Tolerance::Relative(0.01)));
        out.push(Metric::new(
            format!("{label} Δv·(n×û) [m/s]"),
            dot(dv, axis),
            0.0,
            Tolerance::Absolute(0.01 * dv_ref.abs()),
        ));
        out.push(Metric::new(format!("{label} Δω·(n×û) [rad/s]"), dot(dw, axis), dw_ref, Tolerance::Relative(0.01)));
    }
    Ok(out)
}

/// Hertz contacts with restitution damping, normal impacts on the floor at several speeds:
/// the rebound ratio against the e the case requests (read from the case file).
/// Tolerance 1 % (the issue's): the Hertz dashpot is meant to give the requested e at any
/// speed; the time discretisation at ≥ 100 steps per contact is ≤ 0.1 %.
pub fn hertz_damping(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 2.0)?;
    let impacts = wall_impacts(&scene)?;
    let s = run_to_end(ctx, &scene, &impacts)?;
    let mut out = Vec::new();
    for imp in &impacts {
        let mat = scene.spheres[imp.a].material;
        let pp = scene.pair(mat, scene.walls[0].material);
        if pp.model != MODEL_HERTZ || pp.damping != DAMP_RESTITUTION {
            return Err(shape_error(&scene, "hertz_damping needs Hertz contacts with restitution damping"));
        }
        let n = imp.normal(&scene);
        let v0 = -dot(imp.v0(&scene), n);
        let v1 = dot(f64x3(s.bodies[scene.spheres[imp.a].body].vel), n);
        out.push(Metric::new(
            format!("{} at {v0} m/s rebound e [-]", scene.materials[mat].name),
            v1 / v0,
            super::requested_restitution(&scene, mat, scene.walls[0].material)?,
            Tolerance::Relative(0.01),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gross_sliding_without_spin_is_the_chung_ooi_relation() {
        // θ = 60° from the normal: v_t' = v_t − μ(1+e)v_n, ω' = 2.5 μ(1+e)v_n/r about y.
        let (v, th, mu, e, r) = (3.9f64, 60f64.to_radians(), 0.092, 0.98, 2.5e-3);
        let g = gross_sliding([v * th.sin(), 0.0, -v * th.cos()], [0.0; 3], r, [0.0, 0.0, 1.0], mu, e).unwrap();
        assert!((g.v_t[0] - (v * th.sin() - mu * (1.0 + e) * v * th.cos())).abs() < 1e-12);
        assert!((g.omega[1] - 2.5 * mu * (1.0 + e) * v * th.cos() / r).abs() < 1e-9);
        // Below tan θ = 3.5 μ (1+e) the slip stops during the impact.
        let th = 0.9 * (3.5 * mu * (1.0 + e)).atan();
        assert!(gross_sliding([v * th.sin(), 0.0, -v * th.cos()], [0.0; 3], r, [0.0, 0.0, 1.0], mu, e).is_none());
        // Backspin on a normal impact: the slip is −rω x̂, friction pushes +x and slows the spin.
        let g = gross_sliding([0.0, 0.0, -1.0], [0.0, 600.0, 0.0], 0.005, [0.0, 0.0, 1.0], 0.3, 0.7).unwrap();
        assert!(g.u_hat[0] < -0.999 && g.v_t[0] > 0.0 && g.omega[1] < 600.0);
    }
}
