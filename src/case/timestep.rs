//! The time-step rule (documented in `docs/CASE_FORMAT.md`, "Time step").
//!
//! For every material pair that occurs (sphere–sphere pairs of materials present among the
//! spheres, sphere–wall pairs of sphere and wall materials) take m* and R* from the smallest
//! sphere mass and radius of each material (m* = m₁m₂/(m₁+m₂), R* likewise; against a wall
//! m* = m_sphere, R* = r_sphere) and estimate:
//!
//! * linear: ω = √(k_n/m*), ζ the damping ratio (restitution mode: ζ as stored; γ mode:
//!   ζ = γ_n m* / (2√(m* k_n))), t_c = π / (ω √(1 − ζ²)) (π/ω when ζ ≥ 1),
//!   ω_max = max(ω, √(k_t/m*));
//! * Hertz, at impact speed v: δ_max = (15 m* v² / (16 E* √R*))^(2/5) (undamped),
//!   t_c = (τ_c/3.218) · 2.868 (m*² / (R* E*² v))^(1/5), ω_max = √(2 E* √(R* δ_max) / m*).
//!   τ_c is the dimensionless duration of the force-carrying phase of the damped impact
//!   (`dem::restitution::impact`, restitution mode, with the pair's clip setting), at most the
//!   undamped 3.218: damping never lengthens the step, and a clipped, strongly damped contact
//!   (e = 0.1: τ_c = 2.17) gets proportionally shorter steps. γ mode: τ_c = 3.218.
//!
//! * concrete bond (when the case has `concrete`): k_n = E A / (2 r_c), A = 4 r_c² (so
//!   k_n = 2 E r_c), m* = m_sphere / 2, ω = √(k_n/m*); its half period π/ω counts as a contact
//!   duration and ω·√max(1, k_s/k_n) enters ω_max.
//!
//! Stability limit dt_stable = 2 / (ω_max √12) (twelve simultaneous contacts); auto step
//! dt = t_c,min / steps_per_contact.

use std::f64::consts::PI;

/// A pair's contact law in f64, as the estimates need it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawEstimate {
    /// true: Hertz (kn = E*, kt = G*, Pa); false: linear (kn, kt in N/m).
    pub hertz: bool,
    pub kn: f64,
    pub kt: f64,
    /// true: `damp` is γ_n (1/s); false: `damp` is the damping ratio ζ (linear) or the Tsuji
    /// coefficient α (Hertz).
    pub gamma: bool,
    pub damp: f64,
    /// Hertz: dimensionless contact duration τ_c ≤ [`HERTZ_UNDAMPED_TAU`] used for t_c (see the
    /// module docs); linear: unused.
    pub tau_c: f64,
}

/// Dimensionless duration of the undamped Hertz impact, 2 (5/4)^{2/5} (2/5) B(2/5, 1/2);
/// times (3/4)^{2/5} it is the 2.868 of [`hertz_contact_time`].
pub const HERTZ_UNDAMPED_TAU: f64 = 3.218_065_459_719_8;

/// Contact duration (s) and highest natural frequency (rad/s) of one pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairEstimate {
    pub contact_time: f64,
    pub omega_max: f64,
}

/// Hertz binary contact duration, s: 2.868 (m*² / (R* E*² v))^(1/5).
pub fn hertz_contact_time(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2)
}

/// Hertz maximum overlap at impact speed v, m: (15 m* v² / (16 E* √R*))^(2/5).
pub fn hertz_max_overlap(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Linear contact duration, s: π / (ω √(1 − ζ²)), π/ω for ζ ≥ 1.
pub fn linear_contact_time(k_n: f64, m_eff: f64, zeta: f64) -> f64 {
    let w = (k_n / m_eff).sqrt();
    if zeta >= 1.0 {
        PI / w
    } else {
        PI / (w * (1.0 - zeta * zeta).sqrt())
    }
}

/// Estimate one pair at effective mass `m_eff` (kg), radius `r_eff` (m), impact speed `v` (m/s).
pub fn estimate(law: &LawEstimate, m_eff: f64, r_eff: f64, v: f64) -> PairEstimate {
    if law.hertz {
        let d = hertz_max_overlap(law.kn, r_eff, m_eff, v);
        PairEstimate {
            contact_time: hertz_contact_time(law.kn, r_eff, m_eff, v) * (law.tau_c / HERTZ_UNDAMPED_TAU),
            omega_max: (2.0 * law.kn * (r_eff * d).sqrt() / m_eff).sqrt(),
        }
    } else {
        let w = (law.kn / m_eff).sqrt();
        let zeta = if law.gamma {
            law.damp * m_eff / (2.0 * (m_eff * law.kn).sqrt())
        } else {
            law.damp
        };
        PairEstimate {
            contact_time: linear_contact_time(law.kn, m_eff, zeta),
            omega_max: w.max((law.kt / m_eff).sqrt()),
        }
    }
}

/// Concrete bond between two spheres of mass `m_sphere` (kg), radius `r_c` (m), bond modulus
/// `e` (Pa): k_n = E·4r_c²/(2r_c), m* = m_sphere/2, ω = √(k_n/m*); contact_time = π/ω,
/// omega_max = ω √max(1, shear_ratio).
pub fn bond_estimate(e: f64, r_c: f64, m_sphere: f64, shear_ratio: f64) -> PairEstimate {
    let kn = e * 4.0 * r_c * r_c / (2.0 * r_c);
    let w = (kn / (0.5 * m_sphere)).sqrt();
    PairEstimate {
        contact_time: PI / w,
        omega_max: w * shear_ratio.max(1.0).sqrt(),
    }
}

/// Stability limit, s: 2 / (ω_max √12).
pub fn stable_dt(omega_max: f64) -> f64 {
    2.0 / (omega_max * 12f64.sqrt())
}

/// Damping ratio from restitution e in (0, 1]: ζ = −ln e / √(π² + ln² e).
pub fn zeta_from_restitution(e: f64) -> f64 {
    let l = e.ln();
    -l / (PI * PI + l * l).sqrt()
}
