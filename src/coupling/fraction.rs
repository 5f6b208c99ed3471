//! Solid fraction of the DEM spheres on the water grid (docs/COUPLING.md §1): per cell the
//! particle volume fraction α_p, the body owning the cell and that body's density.
//!
//! Method: s³ sub-points at the centres of an s × s × s sub-lattice of each cell (δ = h/s). A
//! sub-point y takes from sphere (x_s, r_s) the value ψ = clamp((r_s − |y − x_s|)/δ + ½, 0, 1)
//! (a linear ramp one sub-spacing wide across the surface: the sub-cell volume it counts is
//! second-order accurate, where a 0/1 test is first-order). The union of spheres is the
//! maximum of ψ over spheres (ties: the lowest sphere index), and that sphere's body owns the
//! sub-point. α_p = Σ values / s³; the cell's owner is the body with the largest summed value
//! (ties: the lowest body index); ρ_p its density.
//!
//! Candidates: every sphere is binned into the cells its bounding box (radius + δ) touches, in
//! sphere index order, so each cell's candidate list is sorted by sphere index and the result
//! does not depend on how the bins were filled. Periodic axes wrap (the sub-point is compared
//! with the nearest image of the sphere); on other axes cells outside the grid are dropped.
//! Reads: sphere centres and radii (the water radius: (1 − γ_f) r for concrete), the bodies'
//! densities. Writes: [`Fraction`]. No float atomics; each cell from its own candidates
//! (serial, or in z-slabs on the CPU pool: [`fraction_threads`], the same values).

use crate::fluid::grid::Grid;

/// Owner of a cell with no particle in it.
pub const NO_OWNER: u32 = u32::MAX;

/// Default sub-points per cell edge (`coupling.subsamples`).
pub const DEFAULT_SUBSAMPLES: u32 = 4;

/// A sphere as the water sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidSphere {
    /// Centre, m.
    pub centre: [f64; 3],
    /// Radius seen by the water, m (concrete: (1 − γ_f) r_c).
    pub radius: f64,
    /// Body index.
    pub body: u32,
}

/// Per-cell particle fields (compact, x fastest, no ghosts).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fraction {
    /// Particle solid fraction α_p in [0, 1].
    pub alpha: Vec<f64>,
    /// Body owning the cell, [`NO_OWNER`] where α_p = 0.
    pub owner: Vec<u32>,
    /// Density of the owner body, kg/m³ (0 where there is none).
    pub rho_p: Vec<f64>,
}

impl Fraction {
    /// Particle volume Σ α_p h³ over the grid, m³.
    pub fn volume(&self, h: f64) -> f64 {
        self.alpha.iter().sum::<f64>() * h * h * h
    }
    /// Whether any cell holds a particle.
    pub fn any(&self) -> bool {
        self.alpha.iter().any(|&a| a > 0.0)
    }
}

/// The value ψ a sub-point at squared distance `d2` from a sphere of radius `r` takes, with
/// ramp width `delta`.
#[inline]
pub fn ramp(d2: f64, r: f64, delta: f64) -> f64 {
    ((r - d2.sqrt()) / delta + 0.5).clamp(0.0, 1.0)
}

/// Offset y − x along `axis`, the nearest image on a periodic axis of length `len`.
#[inline]
pub fn image(d: f64, periodic: bool, len: f64) -> f64 {
    if periodic {
        d - len * (d / len).round()
    } else {
        d
    }
}

/// Candidate spheres per cell: for each cell (compact index) the sphere indices whose
/// bounding box (radius + δ/2) touches it, ascending.
pub fn bins(grid: &Grid, spheres: &[SolidSphere], delta: f64) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); grid.cells()];
    for (si, s) in spheres.iter().enumerate() {
        let reach = s.radius + 0.5 * delta;
        if s.radius <= 0.0 {
            continue;
        }
        let mut lo = [0isize; 3];
        let mut hi = [0isize; 3];
        for a in 0..3 {
            lo[a] = ((s.centre[a] - reach - grid.origin[a]) / grid.h).floor() as isize;
            hi[a] = ((s.centre[a] + reach - grid.origin[a]) / grid.h).floor() as isize;
            let n = grid.n[a] as isize;
            if grid.periodic(a) {
                if hi[a] - lo[a] + 1 > n {
                    lo[a] = 0;
                    hi[a] = n - 1;
                }
            } else {
                lo[a] = lo[a].max(0);
                hi[a] = hi[a].min(n - 1);
            }
        }
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let w = [i, j, k];
                    let c = [0, 1, 2].map(|a| w[a].rem_euclid(grid.n[a] as isize) as usize);
                    out[grid.cell_index(c[0], c[1], c[2])].push(si as u32);
                }
            }
        }
    }
    for b in &mut out {
        // A sphere wider than a periodic axis may land twice in a cell.
        b.dedup();
    }
    out
}

/// α_p, owner and ρ_p per cell of `grid` from `spheres` (bodies' densities `body_density`,
/// kg/m³), `subsamples` sub-points per cell edge (≥ 1).
pub fn fraction(grid: &Grid, spheres: &[SolidSphere], body_density: &[f64], subsamples: u32) -> Fraction {
    fraction_threads(grid, spheres, body_density, subsamples, 1)
}

/// [`fraction`] with the cells in z-slabs on `threads` threads of the CPU pool: each cell's
/// values come from its own candidates alone, so the result is the serial one.
pub fn fraction_threads(
    grid: &Grid,
    spheres: &[SolidSphere],
    body_density: &[f64],
    subsamples: u32,
    threads: usize,
) -> Fraction {
    let s = subsamples.max(1) as usize;
    let nc = grid.cells();
    let mut f = Fraction { alpha: vec![0.0; nc], owner: vec![NO_OWNER; nc], rho_p: vec![0.0; nc] };
    if spheres.is_empty() {
        return f;
    }
    let delta = grid.h / s as f64;
    let cand = bins(grid, spheres, delta);
    let nxy = grid.n[0] * grid.n[1];
    let mut cells: Vec<Option<(f64, u32)>> = vec![None; nc];
    crate::fluid::par::for_units(&mut cells, nxy, threads, |c0, out| {
        // (body, summed value) of the current cell, bodies in first-seen order.
        let mut sums: Vec<(u32, f64)> = Vec::new();
        for (q, o) in out.iter_mut().enumerate() {
            let ci = c0 * nxy + q;
            if !cand[ci].is_empty() {
                let (i, j, k) = (ci % grid.n[0], (ci / grid.n[0]) % grid.n[1], ci / nxy);
                *o = cell_fraction(grid, spheres, &cand[ci], [i, j, k], s, &mut sums);
            }
        }
    });
    for (ci, c) in cells.into_iter().enumerate() {
        if let Some((alpha, own)) = c {
            f.alpha[ci] = alpha;
            f.owner[ci] = own;
            f.rho_p[ci] = body_density.get(own as usize).copied().unwrap_or(0.0);
        }
    }
    f
}

/// (α_p, owner) of cell `c` from its candidate spheres `list` (ascending), `s` sub-points per
/// edge; `None` where no sub-point is covered. `sums` is scratch.
fn cell_fraction(
    grid: &Grid,
    spheres: &[SolidSphere],
    list: &[u32],
    c: [usize; 3],
    s: usize,
    sums: &mut Vec<(u32, f64)>,
) -> Option<(f64, u32)> {
    let h = grid.h;
    let delta = h / s as f64;
    let len = [0, 1, 2].map(|a| grid.n[a] as f64 * h);
    let per = [0, 1, 2].map(|a| grid.periodic(a));
    sums.clear();
    let lo = [0, 1, 2].map(|a| grid.origin[a] + c[a] as f64 * h);
    let mut total = 0.0;
    for sz in 0..s {
        for sy in 0..s {
            for sx in 0..s {
                let y = [
                    lo[0] + (sx as f64 + 0.5) * delta,
                    lo[1] + (sy as f64 + 0.5) * delta,
                    lo[2] + (sz as f64 + 0.5) * delta,
                ];
                let mut best = 0.0;
                let mut body = NO_OWNER;
                for &si in list {
                    let sp = &spheres[si as usize];
                    let d2: f64 = (0..3).map(|a| image(y[a] - sp.centre[a], per[a], len[a]).powi(2)).sum();
                    let v = ramp(d2, sp.radius, delta);
                    if v > best {
                        best = v;
                        body = sp.body;
                    }
                }
                if body != NO_OWNER {
                    total += best;
                    match sums.iter_mut().find(|e| e.0 == body) {
                        Some(e) => e.1 += best,
                        None => sums.push((body, best)),
                    }
                }
            }
        }
    }
    if total <= 0.0 {
        return None;
    }
    let mut own = sums[0];
    for &e in &sums[1..] {
        if e.1 > own.1 || (e.1 == own.1 && e.0 < own.0) {
            own = e;
        }
    }
    Some(((total / (s * s * s) as f64).min(1.0), own.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::grid::Side;
    use std::f64::consts::PI;

    fn grid(n: usize, h: f64) -> Grid {
        Grid { n: [n; 3], h, origin: [0.0; 3], sides: [[Side::NoSlip; 2]; 3], solid: vec![0.0; n * n * n] }
    }

    /// Volume error of one sphere at a generic offset against 4/3 π r³, for d/h = 4, 8, 16
    /// and the default s = 4. The ramp makes the error second order in δ = h/s; the bound per
    /// resolution is the measured value × 2 (measured +3.48e-3, +9.87e-4, +2.40e-4: second
    /// order, ratio 3.5–4 per halving of h), and the errors
    /// must fall with resolution.
    #[test]
    fn one_sphere_volume_converges() {
        let mut errs = Vec::new();
        for (dh, bound) in [(4.0, 7e-3), (8.0, 2e-3), (16.0, 5e-4)] {
            let h = 1.0 / 32.0;
            let r = 0.5 * dh * h;
            let n = (dh as usize) + 6;
            let c = [3.0 * h + r + 0.123 * h, 3.0 * h + r + 0.377 * h, 3.0 * h + r + 0.71 * h];
            let g = grid(n, h);
            let f = fraction(&g, &[SolidSphere { centre: c, radius: r, body: 0 }], &[1000.0], DEFAULT_SUBSAMPLES);
            let exact = 4.0 / 3.0 * PI * r.powi(3);
            let err = (f.volume(h) - exact) / exact;
            eprintln!("d/h = {dh}: volume error {err:+.3e}");
            assert!(err.abs() < bound, "d/h = {dh}: volume error {err:e} over {bound:e}");
            errs.push(err.abs());
        }
        assert!(errs[2] < errs[0], "no convergence: {errs:?}");
    }

    /// Two overlapping spheres: the union volume against V1 + V2 − lens, with the exact lens
    /// volume π (r1 + r2 − d)² (d² + 2d(r1 + r2) − 3(r1 − r2)²) / (12 d). Both spheres are
    /// one body; d/h = 8 and 6, so the tolerance is the single-sphere bound at d/h = 6 (5e-3).
    #[test]
    fn union_of_two_spheres_matches_the_lens_formula() {
        let h = 1.0 / 32.0;
        let (r1, r2, d) = (4.0 * h, 3.0 * h, 5.0 * h);
        let c1 = [6.3 * h, 6.1 * h, 6.45 * h];
        let c2 = [c1[0] + d * 0.6, c1[1] + d * 0.8, c1[2]];
        let g = grid(20, h);
        let sp = [SolidSphere { centre: c1, radius: r1, body: 0 }, SolidSphere { centre: c2, radius: r2, body: 0 }];
        let f = fraction(&g, &sp, &[1000.0], DEFAULT_SUBSAMPLES);
        let lens = PI * (r1 + r2 - d).powi(2) * (d * d + 2.0 * d * (r1 + r2) - 3.0 * (r1 - r2).powi(2)) / (12.0 * d);
        let exact = 4.0 / 3.0 * PI * (r1.powi(3) + r2.powi(3)) - lens;
        let err = (f.volume(h) - exact) / exact;
        eprintln!("union of two spheres: volume error {err:+.3e}");
        assert!(err.abs() < 5e-3, "union volume error {err:e}");
        assert!(f.alpha.iter().all(|&a| (0.0..=1.0).contains(&a)));
    }

    /// The cells in z-slabs on 2 and 3 threads give the serial fields, bit for bit (a grid
    /// above the pool's split size, spheres of two bodies across the slab boundaries).
    #[test]
    fn fraction_threads_give_the_serial_bits() {
        let h = 0.06;
        let g = grid(20, h);
        assert!(g.cells() >= crate::fluid::par::PAR_MIN, "large enough to split");
        let sp: Vec<SolidSphere> = (0..9)
            .map(|k| SolidSphere {
                centre: [0.2 + 0.09 * k as f64, 0.3 + 0.07 * k as f64, 0.15 + 0.11 * k as f64],
                radius: 0.08 + 0.01 * (k % 3) as f64,
                body: (k % 2) as u32,
            })
            .collect();
        let serial = fraction(&g, &sp, &[1000.0, 2650.0], 4);
        assert!(serial.any());
        let bits = |f: &Fraction| f.alpha.iter().chain(&f.rho_p).map(|x| x.to_bits()).collect::<Vec<_>>();
        for threads in [2, 3] {
            let f = fraction_threads(&g, &sp, &[1000.0, 2650.0], 4, threads);
            assert_eq!(bits(&f), bits(&serial), "{threads} threads");
            assert_eq!(f.owner, serial.owner, "{threads} threads");
        }
    }

    /// The candidate lists come out sorted and the result is the same bits whatever order the
    /// spheres are listed in when no two are tied (bodies renumbered accordingly), and twice.
    #[test]
    fn fraction_is_deterministic_and_independent_of_the_sphere_order() {
        let h = 0.1;
        let g = grid(12, h);
        let sp: Vec<SolidSphere> = (0..5)
            .map(|k| SolidSphere {
                centre: [0.3 + 0.17 * k as f64, 0.4 + 0.11 * k as f64, 0.5 + 0.05 * (k * k) as f64 % 0.5],
                radius: 0.12 + 0.01 * k as f64,
                body: k,
            })
            .collect();
        let dens: Vec<f64> = (0..5).map(|k| 1000.0 + k as f64).collect();
        let a = fraction(&g, &sp, &dens, 4);
        let b = fraction(&g, &sp, &dens, 4);
        assert_eq!(a, b);
        let rev: Vec<SolidSphere> = sp.iter().rev().copied().collect();
        let c = fraction(&g, &rev, &dens, 4);
        let bits = |f: &Fraction| f.alpha.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&c), "α_p depends on the sphere order");
        assert_eq!(a.owner, c.owner);
        assert!(a.any());
    }

    /// A periodic axis: a sphere across the boundary has the same volume as inside.
    #[test]
    fn periodic_axis_wraps_the_sphere() {
        let h = 1.0 / 16.0;
        let mut g = grid(16, h);
        g.sides[0] = [Side::Periodic; 2];
        let r = 4.0 * h;
        let inside = fraction(&g, &[SolidSphere { centre: [0.5, 0.5, 0.5], radius: r, body: 0 }], &[1.0], 4);
        let across = fraction(&g, &[SolidSphere { centre: [0.01, 0.5, 0.5], radius: r, body: 0 }], &[1.0], 4);
        let (vi, va) = (inside.volume(h), across.volume(h));
        assert!((vi - va).abs() < 2e-3 * vi, "{vi} vs {va}");
    }
}
