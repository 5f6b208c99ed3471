//! Ishibashi's relation ΔV = β C_w ΔE_nm on a bonded concrete block (MODEL.md §2): gravel
//! spheres hit a block normally and obliquely in gross sliding, and the concrete's abraded
//! volume must equal β C_w × the concrete's half of the energy each impact loses, that loss
//! taken from the closed form, not from the simulation's own accounts:
//!
//! * normal: ½ m* v_n² (1 − e²), m* of the two contacting spheres, e the linear
//!   spring–dashpot's rebound for the pair's ζ (clipped or not);
//! * oblique, sliding throughout: plus the friction work μ J |u₀| − (7/4) μ² J²/m*, J = m*(1+e)v_n
//!   (the slip falls linearly in the normal impulse, by 7/(2m*) per unit tangential impulse
//!   for two solid spheres).
//!
//! Why the closed form holds for a bonded sphere: in `ishibashi_impact.json` the block's
//! spheres (r_c = 10 mm, 2300 kg/m³, E = 30 GPa bonds, k_n = 6e8 N/m) are 870 times heavier
//! than the gravel (r = 1 mm) and their bonds 60 times stiffer than the gravel contact
//! (k_n = 1e7 N/m): the struck sphere moves by F/k ≈ 5e-8 m and takes O(m_g/m_c) ≈ 1e-3 of
//! the energy. The benchmark measures it (kinetic energy of the block + work stored in its
//! bonds, after the impacts) and requires it below 0.2 % of the impact energy (measured
//! 0.17 %, within the O((m_g/m_c)(1+e)²) ≈ 0.3 % bound).
//!
//! The closed form also assumes Coulomb sliding from the first touch. The linear dashpot's
//! force jumps to c v_n at the first touch while the tangential spring starts from zero, so
//! the contact sticks until k_t ξ reaches μ F_n: with the default k_t = 2/7 k_n that is about
//! 9 % of the contact at 60° and the friction impulse falls 4 % short; the case's k_t = 2 k_n
//! shortens it to about 1 % of the contact (measured: the oblique rows within 0.1 %).

use super::{
    body_of, clipped_restitution, cross, dot, f64x3, load, norm, run_to_end, scale, shape_error, sub, Impact, Partner,
};
use crate::dem::types::{kahan_value, DAMP_RESTITUTION, MODEL_LINEAR};
use crate::error::Result;
use crate::scene::Scene;
use crate::validate::{Ctx, Metric, Tolerance};

/// The impact's closed-form energy loss, J, and a label.
fn energy_lost(scene: &Scene, imp: &Impact) -> Result<(f64, String)> {
    let Partner::Sphere(target) = imp.partner else { unreachable!("gravel hits a concrete sphere") };
    let (ga, gc) = (body_of(scene, imp.a), body_of(scene, target));
    let m_star = ga.mass * gc.mass / (ga.mass + gc.mass);
    let pp = scene.pair(scene.spheres[imp.a].material, scene.spheres[target].material);
    if pp.model != MODEL_LINEAR || pp.damping != DAMP_RESTITUTION || pp.damp >= 1.0 {
        return Err(shape_error(scene, "the gravel–concrete contact must be linear with restitution damping"));
    }
    let e_req = super::requested_restitution(scene, scene.spheres[imp.a].material, scene.spheres[target].material)?;
    let e = if pp.clip != 0 && e_req < 1.0 { clipped_restitution(super::zeta_of(e_req)) } else { e_req };
    let mu = pp.friction as f64;
    let (n, v) = (imp.normal(scene), imp.v0(scene));
    let vn = -dot(v, n);
    if vn <= 0.0 {
        return Err(shape_error(scene, format!("gravel sphere {} does not approach the block", imp.a)));
    }
    // Slip at the contact point (the block is at rest).
    let r = scene.spheres[imp.a].radius;
    let u = super::add(sub(v, scale(n, -vn)), cross(ga.angular_velocity, scale(n, -r)));
    let u = norm(sub(u, scale(n, dot(u, n))));
    let j = m_star * (1.0 + e) * vn;
    let normal = 0.5 * m_star * vn * vn * (1.0 - e * e);
    let deg = (u / vn).atan().to_degrees();
    let label = format!("{:.1} m/s at {deg:.0}°", norm(v));
    if u <= 1e-9 * vn {
        return Ok((normal, label));
    }
    if u <= 3.5 * mu * j / m_star {
        return Err(shape_error(
            scene,
            format!("gravel sphere {}: not in gross sliding throughout (|u₀| ≤ 3.5 μ (1+e) v_n)", imp.a),
        ));
    }
    Ok((normal + mu * j * u - 1.75 * mu * mu * j * j / m_star, label))
}

pub fn run(ctx: &Ctx) -> Result<Vec<Metric>> {
    let scene = load(ctx, 1.0)?;
    let Some(c) = scene.concrete.as_ref() else {
        return Err(shape_error(&scene, "the Ishibashi benchmark needs a `concrete` block"));
    };
    super::single_sphere_bodies(&scene)?;
    let pos = |i: usize| body_of(&scene, i).position;
    let concrete: Vec<usize> = (0..scene.spheres.len()).filter(|&i| scene.spheres[i].material == c.material).collect();
    let gravel: Vec<usize> = (0..scene.spheres.len()).filter(|&i| scene.spheres[i].material != c.material).collect();
    if gravel.is_empty() {
        return Err(shape_error(&scene, "no gravel sphere"));
    }
    // Each gravel sphere hits the concrete sphere nearest to it.
    let gap = |g: usize, k: usize| norm(sub(pos(g), pos(k))) - scene.spheres[g].radius - scene.spheres[k].radius;
    let impacts: Vec<Impact> = gravel
        .iter()
        .map(|&g| {
            let t = concrete.iter().copied().min_by(|&a, &b| gap(g, a).total_cmp(&gap(g, b))).unwrap_or(g);
            Impact { a: g, partner: Partner::Sphere(t) }
        })
        .collect();
    let lost: Vec<(f64, String)> = impacts.iter().map(|i| energy_lost(&scene, i)).collect::<Result<_>>()?;
    let s = run_to_end(ctx, &scene, &impacts)?;
    let w = crate::dem::wear::state(&scene, &s).ok_or_else(|| shape_error(&scene, "the case has no concrete section"))?;
    if w.spheres_plucked > 0 || w.gamma.iter().any(|&g| g >= 1.0) {
        return Err(shape_error(&scene, "a concrete sphere saturated (γ_f = 1) or was plucked: lower beta"));
    }
    // Each concrete sphere's abraded volume goes to the impact nearest to it.
    let v_c = 4.0 / 3.0 * std::f64::consts::PI * c.radius.powi(3);
    let mut volume = vec![0.0; impacts.len()];
    for &k in &concrete {
        let near = (0..impacts.len())
            .min_by(|&a, &b| norm(sub(pos(impacts[a].a), pos(k))).total_cmp(&norm(sub(pos(impacts[b].a), pos(k)))));
        if let Some(i) = near {
            volume[i] += w.gamma[k] * v_c;
        }
    }
    let factor = scene.beta * c.cw;
    // Tolerance 1 % (the issue's). The closed form is exact for two free spheres; the bonds
    // and the heavy struck sphere shift it by O(m_g/m_c) ≈ 0.1 %, the normal's turn during an
    // oblique contact (φ ≈ v_t t_c / (r + r_c) ≈ 5e-4, the impact centred on the apex) by less.
    let tol = Tolerance::Relative(0.01);
    let mut out: Vec<Metric> = lost
        .iter()
        .zip(&volume)
        .map(|((de, label), &v)| Metric::new(format!("{label}: abraded volume [m³]"), v, factor * 0.5 * de, tol))
        .collect();
    let total: f64 = lost.iter().map(|(de, _)| de).sum();
    out.push(Metric::new("all impacts: abraded volume [m³]", w.abraded_volume_m3, factor * 0.5 * total, tol));
    // What the block kept: kinetic energy of its spheres + the work stored in its bonds
    // (elastic: bonds have no dashpot), against the gravel's kinetic energy at t = 0.
    let kinetic: f64 = concrete
        .iter()
        .map(|&k| {
            let b = &s.bodies[scene.spheres[k].body];
            let (v, w, l) = (f64x3(b.vel), f64x3(b.omega), f64x3(b.ang_mom));
            0.5 * b.pos_mass[3] as f64 * dot(v, v) + 0.5 * dot(w, l)
        })
        .sum();
    let bonds: f64 = s.wear.iter().map(|x| kahan_value(x.bond)).sum();
    let impact: f64 = gravel
        .iter()
        .map(|&g| {
            let b = body_of(&scene, g);
            0.5 * b.mass * dot(b.velocity, b.velocity)
        })
        .sum();
    out.push(Metric::new(
        "block kinetic + bond energy / impact energy [-]",
        (kinetic + bonds) / impact,
        0.002,
        Tolerance::AtMost,
    ));
    Ok(out)
}
