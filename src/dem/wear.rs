//! Concrete wear on the host, from a [`Snapshot`]: fracture ratios γ_f = min(1, β C_w Σ ΔE_nm / V)
//! (MODEL.md §2), plucked spheres (all of their bonds broken), broken bonds and the abraded
//! volume Σ γ_f V + plucked volume.

use crate::backend::Snapshot;
use crate::dem::types::{kahan_value, BOND_INTACT, BREAK_ABRADED, BREAK_SHEAR, NO_PARTNER};
use crate::scene::Scene;

/// Wear of the concrete at one snapshot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WearState {
    /// γ_f per sphere (0 for spheres that are not concrete).
    pub gamma: Vec<f64>,
    /// Concrete spheres whose bonds are all broken (by load, or all at once when the sphere's
    /// γ_f reached 1: MODEL.md §2); they count their whole volume.
    pub plucked: Vec<bool>,
    pub bonds_broken: u64,
    pub spheres_plucked: u64,
    /// Σ γ_f V over bonded spheres + the volume of the plucked ones, m³.
    pub abraded_volume_m3: f64,
    /// Σ ΔE_nm over the concrete, J.
    pub energy_j: f64,
}

/// One broken bond, for `breaks.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct BreakEvent {
    pub time_s: f64,
    pub position: [f64; 3],
    /// "tension", "shear" or "abraded" (an end reached γ_f = 1).
    pub mode: &'static str,
    /// true for a foundation bond.
    pub foundation: bool,
}

pub fn state(scene: &Scene, snap: &Snapshot) -> Option<WearState> {
    let c = scene.concrete.as_ref()?;
    let n = snap.spheres.len();
    let v = 4.0 / 3.0 * std::f64::consts::PI * c.radius.powi(3);
    let factor = scene.beta * c.cw / v;
    let mut w = WearState { gamma: vec![0.0; n], plucked: vec![false; n], ..Default::default() };
    let mut bonds_of = vec![0u32; n];
    let mut intact_of = vec![0u32; n];
    for b in &snap.bonds {
        let ends = [b.ids[0], b.ids[1]];
        for &e in ends.iter().filter(|&&e| e != NO_PARTNER) {
            bonds_of[e as usize] += 1;
            intact_of[e as usize] += (b.ids[2] == BOND_INTACT) as u32;
        }
        w.bonds_broken += (b.ids[2] != BOND_INTACT) as u64;
    }
    for (i, s) in snap.spheres.iter().enumerate() {
        if s.ids[1] as usize != c.material {
            continue;
        }
        let e = snap.wear.get(i).map_or(0.0, |x| kahan_value(x.abrasion));
        w.energy_j += e;
        w.gamma[i] = (factor * e).clamp(0.0, 1.0);
        if bonds_of[i] > 0 && intact_of[i] == 0 {
            w.plucked[i] = true;
            w.spheres_plucked += 1;
            w.abraded_volume_m3 += v;
        } else {
            w.abraded_volume_m3 += w.gamma[i] * v;
        }
    }
    Some(w)
}

/// Broken bonds, in bond order.
pub fn breaks(scene: &Scene, snap: &Snapshot) -> Vec<BreakEvent> {
    snap.bonds
        .iter()
        .filter(|b| b.ids[2] != BOND_INTACT)
        .map(|b| BreakEvent {
            time_s: b.broken[3] as f64 * scene.time.dt,
            position: [b.broken[0] as f64, b.broken[1] as f64, b.broken[2] as f64],
            mode: match b.ids[3] {
                BREAK_SHEAR => "shear",
                BREAK_ABRADED => "abraded",
                _ => "tension",
            },
            foundation: b.ids[1] == NO_PARTNER,
        })
        .collect()
}
