//! The refill of the bodies' φ hole (docs/COUPLING.md, "The refill of the bodies' φ hole"):
//! after `fraction`, in a case with a free surface, per body the water hidden in its cells
//! moves into the air its hole left in its cut cells and next to them.
//!
//! Why: φ is the water fraction of the whole cell and the water lives in the non-solid part,
//! φ ≤ 1 − α_p. The bodies carry φ ≈ 0 with them (the VOF moves it with the imposed field),
//! but THINC's profile of that hole does not keep to the sub-cell α_p of the sphere: ahead
//! of a moving body water hides in it (φ > 1 − α_p: the mixture density does not count it),
//! behind it its cut cells hold air (φ < 1 − α_p) under water. That air shell makes a body
//! light (measured: the ten Cate sphere with a real air in a box full of water settled at a
//! third of its single-phase speed). The refill puts the hidden water back where the shell is,
//! which is what the exchange's booking of the relabelled cells already assumes (a body leaving
//! a cell is followed by water, `rigid::switch_momentum`).
//!
//! The pass, on φ after the last fluid step and the fractions of this step:
//! * **reach** per cell: its owner, else the owner of the first owned cell among its 26
//!   neighbours (z, then y, then x from −1 to 1; periodic axes wrap), else none;
//! * **real air**: a cell in no body's reach, not a static solid, with φ < ½; cells within
//!   [`AIR_REACH`] of one (a (2r + 1)³ box) are **shut**: they get no water, so a body
//!   crossing the free surface pulls no water into the air above it;
//! * per body b over the open cells of its reach, with free = 1 − α_p: the hidden water
//!   H_b = Σ max(0, φ − free) and the air of the open cells that are not shut,
//!   D_b = Σ max(0, free − φ); T_b = min(H_b, D_b);
//! * each such cell with φ > free loses (φ − free) T_b/H_b, each one not shut with φ < free
//!   gains (free − φ) T_b/D_b. Σ φ is kept (to rounding), φ stays in [0, free] where it moves.
//!
//! A case without a free surface (`FluidSpec::free_surface` false) runs no refill: there φ
//! changes no property and is not advected. The reach runs in z-slabs on the step's threads
//! (each cell on its own), the sums and moves serially over cells in scan order (f64): the same
//! bits for any thread count, no atomics. The GPU twin is `shaders/coupling/refill.wgsl`.

use super::fraction::{Fraction, NO_OWNER};
use crate::fluid::grid::Grid;
use crate::fluid::CpuFluid;

/// φ below which a cell in no body's reach is real air (the free-surface test's threshold,
/// `rigid::SurfaceMask`).
pub const AIR_PHI: f64 = 0.5;
/// Cells within this many cells (each axis) of real air get no water from the refill.
pub const AIR_REACH: usize = 2;

/// What one refill moved (m³; zero where it did not run).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefillStats {
    /// Water moved from the bodies' cells into their air, Σ T_b h³.
    pub moved: f64,
    /// Air left in the open, not shut cells of the bodies' reach, Σ (D_b − T_b) h³.
    pub air_left: f64,
    /// Water left hidden in the bodies, Σ (H_b − T_b) h³.
    pub hidden_left: f64,
}

/// Per cell the body whose reach it is in (module doc), [`NO_OWNER`] where none; z-slabs of
/// cells on `threads` threads of the CPU pool (each cell on its own: the same for any count).
pub fn reach(g: &Grid, owner: &[u32], threads: usize) -> Vec<u32> {
    let mut out = vec![NO_OWNER; g.cells()];
    let plane = g.n[0] * g.n[1];
    crate::fluid::par::for_units(&mut out, plane, threads, |k0, piece| {
        for (q, v) in piece.iter_mut().enumerate() {
            let c = k0 * plane + q;
            let t = [c % g.n[0], (c / g.n[0]) % g.n[1], c / plane].map(|x| x as isize);
            *v = if owner[c] != NO_OWNER { owner[c] } else { first_owner(g, owner, t) };
        }
    });
    out
}

fn first_owner(g: &Grid, owner: &[u32], t: [isize; 3]) -> u32 {
    for dk in -1..=1 {
        for dj in -1..=1 {
            for di in -1..=1 {
                if let Some(q) = super::rigid::cell(g, [t[0] + di, t[1] + dj, t[2] + dk]) {
                    if owner[q] != NO_OWNER {
                        return owner[q];
                    }
                }
            }
        }
    }
    NO_OWNER
}

/// The cells within [`AIR_REACH`] of real air (module doc).
pub fn shut(g: &Grid, reach: &[u32], phi: &[f64]) -> Vec<bool> {
    let air: Vec<bool> =
        (0..g.cells()).map(|c| reach[c] == NO_OWNER && g.solid[c] < 0.5 && phi[c] < AIR_PHI).collect();
    if !air.iter().any(|&a| a) {
        return air;
    }
    super::rigid::dilate(g, air, AIR_REACH)
}

/// The refill (module doc) of `fl`'s φ with this step's fractions `frac` of `bodies` bodies.
pub fn refill(fl: &mut CpuFluid, frac: &Fraction, bodies: usize) -> RefillStats {
    if !fl.spec.free_surface() || bodies == 0 {
        return RefillStats::default();
    }
    let g = &fl.grid;
    let mut phi = fl.phi.interior();
    let reach = reach(g, &frac.owner, fl.threads());
    let shut = shut(g, &reach, &phi);
    let open = |c: usize| reach[c] != NO_OWNER && g.solid[c] < 0.5;
    let (mut hidden, mut air) = (vec![0.0; bodies], vec![0.0; bodies]);
    for c in (0..phi.len()).filter(|&c| open(c)) {
        let (b, free) = (reach[c] as usize, 1.0 - frac.alpha[c]);
        hidden[b] += (phi[c] - free).max(0.0);
        if !shut[c] {
            air[b] += (free - phi[c]).max(0.0);
        }
    }
    let moved: Vec<f64> = hidden.iter().zip(&air).map(|(&h, &a)| h.min(a)).collect();
    if moved.iter().all(|&t| t <= 0.0) {
        return stats(g, &hidden, &air, &moved);
    }
    for c in (0..phi.len()).filter(|&c| open(c)) {
        let (b, free) = (reach[c] as usize, 1.0 - frac.alpha[c]);
        if moved[b] <= 0.0 {
            continue;
        }
        if phi[c] > free {
            phi[c] -= (phi[c] - free) * (moved[b] / hidden[b]);
        } else if phi[c] < free && !shut[c] {
            phi[c] += (free - phi[c]) * (moved[b] / air[b]);
        }
    }
    let s = stats(g, &hidden, &air, &moved);
    fl.set_phi_cells(&phi);
    s
}

fn stats(g: &Grid, hidden: &[f64], air: &[f64], moved: &[f64]) -> RefillStats {
    let h3 = g.h * g.h * g.h;
    RefillStats {
        moved: moved.iter().sum::<f64>() * h3,
        air_left: air.iter().zip(moved).map(|(a, t)| a - t).sum::<f64>() * h3,
        hidden_left: hidden.iter().zip(moved).map(|(h, t)| h - t).sum::<f64>() * h3,
    }
}
