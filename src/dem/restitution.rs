//! Restitution of the Hertz contact with a Tsuji dashpot, in f64 on the host.
//!
//! The normal law of a Hertz pair in restitution mode is the non-linear spring–dashpot of
//! Tsuji, Tanaka & Ishida (1992), Powder Technol. 71:239–250:
//!
//!   m* δ̈ = −k_H δ^{3/2} − α √(m* k_H) δ^{1/4} δ̇,   k_H = (4/3) E* √R*,
//!
//! with the total force clipped at ≥ 0 when `PairParams::clip` is set. Scaling δ = X x,
//! t = T τ with X^{5/2} = m* v₀² / k_H and T = X / v₀ turns every binary impact at speed v₀
//! into the same dimensionless problem
//!
//!   x'' = −x^{3/2} − α x^{1/4} x',   x(0) = 0, x'(0) = 1,
//!
//! so the coefficient of restitution e = −x'(end) depends on α and the clip setting only, not
//! on the impact speed, the masses, the radii or the moduli (Tsuji et al. obtain α(e) the same
//! way, by integrating this equation). [`impact`] integrates it (adaptive Dormand–Prince 5(4),
//! f64) and [`hertz_alpha`] inverts e(α) by bisection; the case stores α in `PairParams::damp`.
//!
//! The contact ends when x returns to 0 (unclipped), or when the total force
//! x^{3/2} + α x^{1/4} x' reaches 0 (clipped: from then on no force acts, x' stays constant and
//! the overlap closes at that speed). With strong damping and no clipping the overlap never
//! closes in finite time (the creep x' ≈ −x^{5/4}/α, from α ≈ 2.1 on); such impacts count as
//! e = 0.
//!
//! Checks (unit tests below): unclipped, the inversion gives α = √5 ζ(e) with the linear
//! spring's ζ(e) = −ln e/√(π² + ln² e) to 1e-9 — the analytic relation of Antypov & Elliott
//! (2011), EPL 94:50004; the often-quoted c_n = 2√(5/6) ζ √(S_n m*), S_n = 2E*√(R*δ), is this
//! dashpot with α = √5 ζ, exact without clipping. Feng (2026, arXiv:2603.27764) maps the
//! phase-space equation v dv/dδ of the impact exactly onto the linear spring–dashpot with
//! ζ = α/√5; the clipping condition (total force = 0) maps with it, and indeed the clipped impact
//! at α = √5 ζ rebounds like the clipped linear dashpot at ζ (closed form, to 1e-11): 0.2527 for
//! e = 0.1, 0.5503 for 0.5, 0.9020 for 0.9 — the rebounds issue 12 §3 measured with the old
//! α = √5 ζ(e) — so with clipping α(e) is larger than √5 ζ(e) (2.78 instead of 1.32 for e = 0.1).

/// Outcome of the dimensionless impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    /// Rebound ratio e = −x'(end) (0 when the contact does not end within [`TAU_MAX`]).
    pub restitution: f64,
    /// Duration τ of the force-carrying phase (multiply by T = X / v₀ for seconds).
    pub duration: f64,
    /// Largest overlap x_max (multiply by X for metres).
    pub max_overlap: f64,
}

/// Smallest restitution the case accepts for a Hertz pair (clipped it needs α ≈ 35).
pub const HERTZ_MIN_RESTITUTION: f64 = 1.0e-3;

/// Longest dimensionless contact that is integrated (the undamped one lasts 3.22).
pub const TAU_MAX: f64 = 1.0e3;

/// Local error tolerance of the integration (absolute, on x and x' of order 1).
const TOL: f64 = 1.0e-12;

/// Right-hand side (x', x'') of the dimensionless impact; `clip` zeroes a pulling force.
fn rhs(alpha: f64, clip: bool, y: [f64; 2]) -> [f64; 2] {
    let x = y[0].max(0.0);
    let q = x.sqrt().sqrt();
    let mut f = x * x.sqrt() + alpha * q * y[1];
    if clip && f < 0.0 {
        f = 0.0;
    }
    [y[1], -f]
}

/// Total repulsive force x^{3/2} + α x^{1/4} x' (unclipped) at state y.
fn force(alpha: f64, y: [f64; 2]) -> f64 {
    let x = y[0].max(0.0);
    x * x.sqrt() + alpha * x.sqrt().sqrt() * y[1]
}

/// One Dormand–Prince 5(4) step of size h: (5th-order state, error estimate).
fn dp_step(alpha: f64, clip: bool, y: [f64; 2], h: f64) -> ([f64; 2], f64) {
    const C: [[f64; 6]; 6] = [
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    const E: [f64; 7] = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
    let mut k = [[0.0f64; 2]; 7];
    k[0] = rhs(alpha, clip, y);
    for s in 0..6 {
        let mut z = y;
        for (j, kj) in k.iter().enumerate().take(s + 1) {
            z[0] += h * C[s][j] * kj[0];
            z[1] += h * C[s][j] * kj[1];
        }
        k[s + 1] = rhs(alpha, clip, z);
    }
    // k[6] is the derivative at the 5th-order solution (first-same-as-last).
    let mut y5 = y;
    for (j, kj) in k.iter().enumerate().take(6) {
        y5[0] += h * C[5][j] * kj[0];
        y5[1] += h * C[5][j] * kj[1];
    }
    let mut err = [0.0f64; 2];
    for (j, kj) in k.iter().enumerate() {
        err[0] += h * E[j] * kj[0];
        err[1] += h * E[j] * kj[1];
    }
    (y5, err[0].abs().max(err[1].abs()))
}

/// Integrate the dimensionless impact with damping coefficient `alpha` ≥ 0 (at most to
/// [`TAU_MAX`]).
pub fn impact(alpha: f64, clip: bool) -> Impact {
    impact_until(alpha, clip, TAU_MAX)
}

/// Integrate the dimensionless impact with damping coefficient `alpha` ≥ 0 until it ends or
/// τ reaches `tau_max` (then `restitution` = 0, `duration` = `tau_max`).
///
/// Steps are adaptive (local error ≤ 1e-12); a step that would cross the end of the contact
/// (x < 0, or with `clip` a negative total force) is rejected and halved until it is shorter
/// than 1e-13, so the end is located to that precision. At most 10⁶ step attempts (a creeping,
/// overdamped unclipped contact near x = 0 would otherwise shrink its steps without end): then
/// it counts as not ended. Deterministic: a fixed sequence of f64 operations.
pub fn impact_until(alpha: f64, clip: bool, tau_max: f64) -> Impact {
    let ended = |y: [f64; 2]| y[0] < 0.0 || (clip && y[1] < 0.0 && force(alpha, y) < 0.0);
    let mut y = [0.0f64, 1.0];
    let mut t = 0.0f64;
    let mut h = 1.0e-6;
    let mut x_max = 0.0f64;
    let mut attempts = 0u32;
    while t < tau_max && attempts < 1_000_000 {
        attempts += 1;
        let (y_new, err) = dp_step(alpha, clip, y, h);
        if err > TOL && h > 1.0e-13 {
            h *= (0.9 * (TOL / err).powf(0.2)).max(0.1);
            continue;
        }
        if ended(y_new) {
            if h < 1.0e-13 {
                return Impact {
                    restitution: -y_new[1],
                    duration: t + h,
                    max_overlap: x_max,
                };
            }
            h *= 0.5;
            continue;
        }
        y = y_new;
        t += h;
        x_max = x_max.max(y[0]);
        let grow = if err > 0.0 { 0.9 * (TOL / err).powf(0.2) } else { 5.0 };
        h *= grow.clamp(0.2, 5.0);
        h = h.min(0.05);
    }
    Impact {
        restitution: 0.0,
        duration: tau_max,
        max_overlap: x_max,
    }
}

/// Dashpot coefficient α ≥ 0 whose dimensionless impact rebounds at ratio `e` ∈ (0, 1].
///
/// Unclipped: the closed form α = √5 ζ(e), ζ(e) = −ln e/√(π² + ln² e) (Antypov & Elliott
/// 2011; [`impact`] reproduces it to 1e-9, see the tests). Clipped: bisection of the monotone
/// e(α) of [`impact`] to |Δα| ≤ 1e-12 α. e = 1 gives α = 0.
pub fn hertz_alpha(e: f64, clip: bool) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    if !clip {
        let l = e.ln();
        return 5f64.sqrt() * (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt());
    }
    let mut lo = 0.0f64;
    let mut hi = 0.5f64;
    while impact(hi, clip).restitution > e {
        lo = hi;
        hi *= 2.0;
        if hi > 1.0e6 {
            return hi;
        }
    }
    while hi - lo > 1.0e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if impact(mid, clip).restitution > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Rebound ratio of the linear spring–dashpot at damping ratio ζ < 1 with the dashpot
/// clipped (F_n ≥ 0): the contact ends when k δ + c δ̇ = 0, at ω_d t* = π − atan2(2ζs, 1 − 2ζ²)
/// (s = √(1−ζ²), taken in (π/2, π]), and e = −δ̇(t*)/v0 = e^{−ζωt*} (−cos ω_d t* + ζ/s sin ω_d t*).
/// Without clipping the rebound is e itself, ζ = [`crate::case::timestep::zeta_from_restitution`].
pub fn linear_clipped_restitution(zeta: f64) -> f64 {
    let s = (1.0 - zeta * zeta).sqrt();
    let th = std::f64::consts::PI - (2.0 * zeta * s).atan2(1.0 - 2.0 * zeta * zeta);
    (-zeta * th / s).exp() * (-(th.cos()) + zeta / s * th.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::case::timestep::zeta_from_restitution as zeta_linear;

    #[test]
    fn undamped_impact_is_elastic_hertz() {
        // Energy ½x'² + (2/5)x^{5/2} = ½: x_max = (5/4)^{2/5}, duration
        // 2 x_max ∫₀¹ du/√(1 − u^{5/2}) = 2 x_max (2/5) B(2/5, 1/2) = 2 x_max (2/5) Γ(2/5)√π/Γ(9/10).
        let i = impact(0.0, true);
        assert!((i.restitution - 1.0).abs() < 1e-9, "{i:?}");
        let xm = 1.25f64.powf(0.4);
        // x_max is sampled at step ends (steps ≤ 0.05 where x' ≈ 0, x'' ≈ −1.14): within 2e-3.
        assert!(i.max_overlap <= xm && xm - i.max_overlap < 2e-3, "{i:?} vs {xm}");
        let integral = 0.4 * 2.218_159_543_757_688 * std::f64::consts::PI.sqrt() / 1.068_628_702_119_319;
        let tau = 2.0 * xm * integral;
        assert!((i.duration - tau).abs() < 1e-9 * tau, "{} vs {tau}", i.duration);
        // In seconds, τ X/v = (3/4)^{2/5} τ (m*²/(R* E*² v))^{1/5}: the 2.868 of Hertz theory.
        assert!((0.75f64.powf(0.4) * tau - 2.868).abs() < 5e-4);
    }

    #[test]
    fn unclipped_impact_equals_the_closed_form() {
        // Without clipping the Tsuji dashpot's e(α) is the linear relation with α = √5 ζ(e)
        // (Antypov & Elliott 2011, EPL 94:50004), which `hertz_alpha` uses: the integration
        // reproduces it to 1e-9.
        for e in [0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
            let a = 5f64.sqrt() * zeta_linear(e);
            assert_eq!(hertz_alpha(e, false), a);
            let got = impact(a, false).restitution;
            assert!((got - e).abs() < 1e-9, "e {e}: α = √5 ζ = {a} rebounds at {got}");
        }
    }

    #[test]
    fn smallest_accepted_restitution_resolves() {
        // The case accepts Hertz e ≥ HERTZ_MIN_RESTITUTION (clipped α ≈ 35 there; e α² → 1.25 as
        // α grows, and past α ≈ 1000 the step control gives up): bounded work, exact inversion.
        let e = HERTZ_MIN_RESTITUTION;
        let a = hertz_alpha(e, true);
        let got = impact(a, true).restitution;
        assert!((got - e).abs() < 1e-9, "e {e}: α {a} rebounds at {got}");
        assert!(impact_until(hertz_alpha(e, false), false, 3.3).duration <= 3.3);
    }

    #[test]
    fn clipped_impact_equals_the_clipped_linear_closed_form() {
        // The phase-space map onto the linear dashpot (Feng 2026, arXiv:2603.27764) carries the
        // clip condition along: the clipped Tsuji impact at α = √5 ζ rebounds like the clipped
        // linear dashpot at ζ (measured to 5e-11). An independent check of the clipped
        // integration and its end condition (e = 0.2 → 0.3249, the linear figure).
        for e in [0.01, 0.1, 0.2, 0.5, 0.9, 0.99] {
            let z = zeta_linear(e);
            let got = impact(5f64.sqrt() * z, true).restitution;
            assert!(
                (got - linear_clipped_restitution(z)).abs() < 1e-9,
                "e {e}: {got} vs {}",
                linear_clipped_restitution(z)
            );
        }
    }

    #[test]
    fn clipped_inversion_round_trips_and_needs_more_damping() {
        for e in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
            let a = hertz_alpha(e, true);
            let got = impact(a, true).restitution;
            assert!((got - e).abs() < 1e-9, "e {e}: α {a} gives {got}");
            // Clipping removes the pulling part of the dashpot: less dissipation at the same α.
            assert!(a > hertz_alpha(e, false), "e {e}");
            assert!(impact(a, true).duration < impact(a, false).duration);
        }
    }

    #[test]
    fn overdamped_unclipped_impact_does_not_end() {
        // Creep x' ≈ −x^{5/4}/α: x never returns to 0.
        let i = impact(4.0, false);
        assert_eq!(i.restitution, 0.0);
        assert_eq!(i.duration, TAU_MAX);
    }
}
