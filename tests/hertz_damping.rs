//! Hertz restitution (`model: "hertz"`, `restitution: e`) through the case pipeline: a JSON
//! case as users write it, resolved by `cdema::case`, run on every backend.
//!
//! Reference: the definition of the coefficient of restitution. A binary impact must rebound at
//! the requested e — normal relative speed after / before — at every impact speed, with and
//! without `clip_tensile` (the Tsuji dashpot of `dem::restitution`, whose α(e) the case
//! resolves). Set-up as issue 12 §3: an R = 0.1 m aluminium sphere (E = 70 GPa, ν = 0.33,
//! ρ = 2700) on a plane of the same material, and a sphere–sphere impact (R = 0.1 and 0.05 m).
//!
//! Tolerance: 1 % of e (the issue's requirement). The integration error at the
//! `steps_per_contact` used here is far below it: measured (CPU, this file's `convergence`
//! test) |e_got − e|/e ≤ 2e-4 at 200 steps per contact over the whole table below.

mod common;

use cdema::backend::Backend;
use cdema::scene::Scene;
use common::{backends, cpu};

const RHO: f64 = 2700.0;

/// A case: aluminium spheres `(x, radius, velocity)` and an optional floor plane z = 0.
fn case(e: f64, v: f64, clip: bool, spc: f64, spheres: &[([f64; 3], f64, [f64; 3])], floor: bool) -> Scene {
    let sph: Vec<String> = spheres
        .iter()
        .map(|(x, r, u)| {
            format!(
                r#"{{"position": [{}, {}, {}], "radius": {r}, "material": "al", "velocity": [{}, {}, {}]}}"#,
                x[0], x[1], x[2], u[0], u[1], u[2]
            )
        })
        .collect();
    let walls = if floor {
        r#"[{"kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "al"}]"#
    } else {
        "[]"
    };
    let json = format!(
        r#"{{ "name": "hertz_e", "domain": {{"min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5]}},
      "gravity": [0, 0, 0],
      "time": {{"dt": "auto", "steps_per_contact": {spc}, "impact_speed": {v}, "steps": 1}},
      "materials": [{{"name": "al", "density": {RHO}, "youngs_modulus": 7e10, "poisson": 0.33}}],
      "default_contact": {{"model": "hertz", "restitution": {e}, "clip_tensile": {clip}, "friction": 0}},
      "walls": {walls},
      "spheres": [{}] }}"#,
        sph.join(", ")
    );
    cdema::case::parse_str(&json, std::path::Path::new("hertz_e.json")).unwrap_or_else(|err| panic!("{err}"))
}

/// Advance until the bodies separate (gap > 0 and opening), at most `max_steps`; returns the
/// final snapshot. `gap` and `opening` read a snapshot.
fn run_to_separation(
    b: &mut dyn Backend,
    chunk: u64,
    max_steps: u64,
    gap: impl Fn(&cdema::backend::Snapshot) -> (f64, f64),
) -> cdema::backend::Snapshot {
    let mut done = 0;
    let mut touched = false;
    loop {
        b.advance(chunk).unwrap_or_else(|e| panic!("{}: {e}", b.kind()));
        done += chunk;
        let s = b.snapshot().unwrap();
        let (g, opening) = gap(&s);
        touched |= g <= 0.0;
        if touched && g > 0.0 && opening > 0.0 {
            return s;
        }
        assert!(
            done < max_steps,
            "{}: no separation after {done} steps (gap {g:e} m)",
            b.kind()
        );
    }
}

/// Rebound ratio of the R = 0.1 m sphere dropped on the plane at `v`, per backend (CPU first).
fn plane_rebound(e: f64, v: f64, clip: bool, spc: f64, gpu: bool) -> Vec<(String, f64)> {
    let r = 0.1;
    // Starts 2 µs of flight above the plane.
    let sc = case(e, v, clip, spc, &[([0.0, 0.0, r + 2e-6 * v], r, [0.0, 0.0, -v])], true);
    let bs = if gpu { backends(&sc) } else { vec![cpu(&sc)] };
    let max_steps = (4.0 * spc) as u64 + 100;
    bs.into_iter()
        .map(|mut b| {
            let s = run_to_separation(b.as_mut(), (spc / 8.0) as u64, max_steps, |s| {
                (
                    s.spheres[0].pos_r[2] as f64 + s.spheres[0].pos_lo[2] as f64 - r,
                    s.bodies[0].vel[2] as f64,
                )
            });
            (b.kind().to_string(), s.bodies[0].vel[2] as f64 / v)
        })
        .collect()
}

/// Rebound ratio of a head-on impact of R = 0.1 and 0.05 m spheres at relative speed `v`.
fn pair_rebound(e: f64, v: f64, clip: bool, spc: f64, gpu: bool) -> Vec<(String, f64)> {
    let (r1, r2) = (0.1, 0.05);
    let g0 = 2e-6 * v;
    let sc = case(
        e,
        v,
        clip,
        spc,
        &[
            ([-r1 - 0.5 * g0, 0.0, 0.0], r1, [0.5 * v, 0.0, 0.0]),
            ([r2 + 0.5 * g0, 0.0, 0.0], r2, [-0.5 * v, 0.0, 0.0]),
        ],
        false,
    );
    let bs = if gpu { backends(&sc) } else { vec![cpu(&sc)] };
    let max_steps = (4.0 * spc) as u64 + 100;
    bs.into_iter()
        .map(|mut b| {
            let s = run_to_separation(b.as_mut(), (spc / 8.0) as u64, max_steps, |s| {
                let x = |k: usize| s.spheres[k].pos_r[0] as f64 + s.spheres[k].pos_lo[0] as f64;
                (
                    x(1) - x(0) - r1 - r2,
                    s.bodies[1].vel[0] as f64 - s.bodies[0].vel[0] as f64,
                )
            });
            (
                b.kind().to_string(),
                (s.bodies[1].vel[0] as f64 - s.bodies[0].vel[0] as f64) / v,
            )
        })
        .collect()
}

const ES: [f64; 6] = [0.1, 0.3, 0.5, 0.7, 0.9, 0.99];
const SPEEDS: [f64; 3] = [0.1, 1.0, 10.0];
/// Steps per contact (auto Δt): integration error ≈ −1.4e-3 at e = 0.1, less at higher e.
const SPC: f64 = 1000.0;

fn check(what: &str, e: f64, v: f64, clip: bool, got: &[(String, f64)]) {
    for (kind, g) in got {
        eprintln!(
            "{what} {kind} e {e} v {v} clip {clip}: rebound {g:.5} ({:+.2e})",
            g / e - 1.0
        );
        // The issue's requirement: within 1 % of the requested e.
        assert!(
            (g / e - 1.0).abs() < 0.01,
            "{what} {kind} e {e} v {v} clip {clip}: rebound {g} (expected {e})"
        );
    }
    if let [(_, c), (_, g)] = got {
        // Same f32 arithmetic on both: they differ by rounding (fused multiply-adds) only.
        assert!(
            (g - c).abs() < 1e-4,
            "{what} e {e} v {v} clip {clip}: GPU {g} vs CPU {c}"
        );
    }
}

/// The full table on the CPU: 6 restitutions × 3 impact speeds × clip on/off.
#[test]
fn sphere_on_plane_rebounds_at_e_at_every_speed_cpu() {
    for clip in [true, false] {
        for e in ES {
            for v in SPEEDS {
                check("plane", e, v, clip, &plane_rebound(e, v, clip, SPC, false));
            }
        }
    }
}

/// Sphere–sphere (m* and R* of unequal spheres), CPU.
#[test]
fn sphere_on_sphere_rebounds_at_e_cpu() {
    for clip in [true, false] {
        for e in [0.1, 0.5, 0.9] {
            for v in [0.1, 10.0] {
                check("pair", e, v, clip, &pair_rebound(e, v, clip, SPC, false));
            }
        }
    }
}

/// Both backends (lavapipe is slow: each e once, at a speed cycling through the three, clip on
/// and off), and the GPU equal to the CPU to 1e-4.
#[test]
fn rebound_on_both_backends() {
    for clip in [true, false] {
        for (e, v) in ES.into_iter().zip(SPEEDS.into_iter().cycle()) {
            check("plane", e, v, clip, &plane_rebound(e, v, clip, SPC, true));
        }
        check("pair", 0.3, 1.0, clip, &pair_rebound(0.3, 1.0, clip, SPC, true));
    }
}

/// The remaining difference is the integrator's: first order in Δt (the dashpot sees the
/// half-step velocity; measured at e = 0.1, 1 m/s: −1.35e-2 at 100 steps per contact, −6.7e-3
/// at 200, −3.5e-3 at 400, −8.9e-4 at 1600 clipped), so the error falls 4× from 400 to 1600
/// steps, and the Richardson extrapolation 2 e(2N) − e(N) of the hardest case (e = 0.1) is e
/// within 3e-4 (measured 1e-5 clipped, 2e-4 unclipped, whose exit through δ → 0, where
/// c_n ∝ δ^{1/4} has an unbounded slope, is not quite first order): the resolved α(e) itself is
/// exact, what is left is Δt.
#[test]
fn convergence() {
    for clip in [true, false] {
        let at = |spc: f64| plane_rebound(0.1, 1.0, clip, spc, false)[0].1;
        let (e400, e800, e1600) = (at(400.0), at(800.0), at(1600.0));
        eprintln!("clip {clip}: e(400) {e400:.6} e(800) {e800:.6} e(1600) {e1600:.6}");
        let ratio = (e400 - 0.1) / (e1600 - 0.1);
        assert!(
            (ratio - 4.0).abs() < 0.5,
            "clip {clip}: error ratio 400/1600 steps {ratio}"
        );
        let rich = 2.0 * e1600 - e800;
        assert!((rich / 0.1 - 1.0).abs() < 3e-4, "clip {clip}: extrapolated {rich}");
    }
}

/// The auto time step follows the damped contact: the Hertz t_c estimate is the force-carrying
/// duration τ_c(α) of the dimensionless impact (`dem::restitution::impact`) times X/v, at most
/// the undamped 2.868 (m*²/(R* E*² v))^{1/5} (clipped e = 0.1: 0.676 of it; unclipped damping
/// lengthens the contact and the undamped value stays the bound).
/// Reference: the duration measured in the run (steps in which the sphere's velocity changes),
/// within 1 % (the step count is exact to ±1 of the 1000-odd steps; the onset, where
/// F ∝ δ^{3/2} changes the f32 velocity by less than its grain, costs a few more).
/// The case's `contact_time_min` is that estimate for its shortest pair, the sphere–sphere one
/// (m* = m/2, R* = r/2: a material present among the spheres counts with itself).
#[test]
fn auto_step_follows_the_damped_contact_time() {
    use cdema::case::timestep::{hertz_contact_time, HERTZ_UNDAMPED_TAU};
    use cdema::dem::restitution::{hertz_alpha, impact};
    let (r, v) = (0.1, 1.0);
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    // Sphere and plane of the same elastic material: E* = E / (2 (1 − ν²)).
    let e_star = 7e10 / (2.0 * (1.0 - 0.33f64 * 0.33));
    for (clip, e) in [(true, 0.1), (true, 0.9), (false, 0.1)] {
        let scale = impact(hertz_alpha(e, clip), clip).duration.min(HERTZ_UNDAMPED_TAU) / HERTZ_UNDAMPED_TAU;
        let wall_tc = scale * hertz_contact_time(e_star, r, m, v);
        let pair_tc = scale * hertz_contact_time(e_star, 0.5 * r, 0.5 * m, v);
        let sc = case(e, v, clip, SPC, &[([0.0, 0.0, r], r, [0.0, 0.0, -v])], true);
        let tc = sc.time.contact_time_min;
        assert!(
            (tc / pair_tc - 1.0).abs() < 1e-9,
            "clip {clip} e {e}: t_c,min {tc:e} vs {pair_tc:e}"
        );
        let mut b = cpu(&sc);
        let mut prev = b.snapshot().unwrap().bodies[0].vel[2];
        let mut steps = 0u32;
        for _ in 0..(4.0 * SPC) as u64 {
            b.advance(1).unwrap();
            let now = b.snapshot().unwrap().bodies[0].vel[2];
            steps += u32::from(now != prev);
            prev = now;
        }
        let measured = steps as f64 * sc.time.dt;
        eprintln!("clip {clip} e {e}: wall t_c estimate {wall_tc:e} s (scale {scale:.4}), measured {measured:e} s");
        // The damped duration itself (unclipped e = 0.1: 4.86/3.218 = 1.51 undamped durations,
        // where the estimate keeps the undamped one).
        let full =
            impact(hertz_alpha(e, clip), clip).duration / HERTZ_UNDAMPED_TAU * hertz_contact_time(e_star, r, m, v);
        assert!(full >= wall_tc);
        assert!(
            (measured / full - 1.0).abs() < 0.01,
            "clip {clip} e {e}: measured {measured:e} vs {full:e}"
        );
    }
}

/// Below the resolved range the case names the field and the bound.
#[test]
fn tiny_hertz_restitution_is_a_clear_error() {
    let json = r#"{ "name": "x", "domain": {"min": [-1, -1, -1], "max": [1, 1, 1]},
      "materials": [{"name": "al", "density": 2700, "youngs_modulus": 7e10, "poisson": 0.33}],
      "default_contact": {"model": "hertz", "restitution": 1e-4},
      "spheres": [{"position": [0, 0, 0], "radius": 0.1, "material": "al"}] }"#;
    let err = cdema::case::parse_str(json, std::path::Path::new("x.json")).unwrap_err().to_string();
    assert!(err.contains("x.json") && err.contains("default_contact.restitution") && err.contains("0.001"), "{err}");
    // The linear law takes any 0 < e ≤ 1.
    let lin = json.replace(r#""model": "hertz","#, r#""k_n": 1e5,"#);
    cdema::case::parse_str(&lin, std::path::Path::new("x.json")).unwrap_or_else(|e| panic!("{e}"));
}
