//! Conservative volume-of-fluid advection of the water fraction φ with THINC fluxes
//! (Xiao, Honma & Kono, Int. J. Numer. Meth. Fluids 48:1023, 2005), dimensionally split with
//! the divergence correction of Weymouth & Yue (J. Comput. Phys. 229:2853, 2010).
//!
//! One split sweep along axis d: φ ← φ − (F₊ − F₋) + φ_c (C₊ − C₋), where F are the THINC
//! volume fluxes through the cell's two d-faces (as fractions of the cell volume), C = u Δt / h
//! the face Courant numbers and φ_c = 1 where φ > ½ at the start of the step (fixed for all
//! sweeps). The fluxes are shared by both neighbours, so Σφ changes only by Σ φ_c ∇·u Δt, which
//! the projection holds at the solver tolerance. The sweep order alternates x-y-z / z-y-x.
//!
//! THINC in the upwind cell (local coordinate s ∈ [0, 1]): φ(s) = ½(1 + γ tanh(β(s − d))),
//! γ = sign(φ₊₁ − φ₋₁), d from the cell mean α; the flux through the downwind face over Δt is
//! ∫ φ ds over the departing strip of width |C|. Near-empty, near-full and extremum cells use
//! the donor flux α|C|. A flux never exceeds what the strip can hold (≤ min(α, |C|)).

use super::grid::{fill_scalar_on, Field, Grid, G};
use super::par;

/// Cells with α outside [ε, 1 − ε] take the donor flux.
pub const THINC_EPS: f64 = 1e-8;

/// Cells whose neighbours differ by less than this (|φ_down − φ_up| < δ_γ) take the donor flux
/// too: THINC reconstructs a sharp interface whose side is sign(φ_down − φ_up), which is
/// rounding noise when the neighbours are equal up to it (f32: ~1e-7). Found on the channel's
/// bed, where every pore cell is partly filled and lattice cells repeat the same φ: the CPU's
/// f64 took sharp interfaces of noise-picked sides where the GPU's f32 saw equal neighbours
/// (water fraction 6.6e-2 apart after one step).
pub const THINC_GAMMA_EPS: f64 = 1e-4;

#[inline]
fn lncosh(x: f64) -> f64 {
    let a = x.abs();
    a + (-2.0 * a).exp().ln_1p() - std::f64::consts::LN_2
}

/// Volume fraction (of the cell) leaving upwind cell with mean `a` through its downwind face
/// in `c` ∈ [0, 1] of a step; `up` = φ of the neighbour behind, `down` = φ of the neighbour in
/// front (in the flow direction), `beta` the THINC steepness.
pub fn thinc_flux(up: f64, a: f64, down: f64, c: f64, beta: f64) -> f64 {
    if c <= 0.0 {
        return 0.0;
    }
    let gamma = down - up;
    if !(THINC_EPS..=1.0 - THINC_EPS).contains(&a) || gamma.abs() < THINC_GAMMA_EPS {
        return a * c;
    }
    let g = gamma.signum();
    // Flow direction = +s: the departing strip is s ∈ [1 − c, 1].
    // mean: ½ + (g/2β)[lncosh(β − t) − lncosh(t)] = a, t = β d
    // ⇒ tanh t = (cosh β − exp(2β(a − ½)/g)) / sinh β
    let e = (2.0 * beta * (a - 0.5) / g).exp();
    let th = ((beta.cosh() - e) / beta.sinh()).clamp(-1.0 + 1e-15, 1.0 - 1e-15);
    let t = th.atanh();
    let f = 0.5 * c + g / (2.0 * beta) * (lncosh(beta - t) - lncosh(beta * (1.0 - c) - t));
    f.clamp((a - (1.0 - c)).max(0.0), a.min(c))
}

/// Sweep order of step `step` (alternating).
pub fn sweep_order(step: u64) -> [usize; 3] {
    if step.is_multiple_of(2) {
        [0, 1, 2]
    } else {
        [2, 1, 0]
    }
}

/// Advect φ over `dt` with face velocities `u` (ghosts filled); `phi` ghosts are refilled
/// between sweeps. Returns the largest clamp applied (φ outside [0, 1] by rounding/CFL).
pub fn advect(grid: &Grid, phi: &mut Field, u: &[Field; 3], dt: f64, step: u64, beta: f64) -> f64 {
    advect_threads(grid, phi, u, dt, step, beta, 1)
}

/// [`advect`] on `threads` threads of the CPU path's pool: the flux and update loops run in
/// z-slabs (each face flux and cell update is the serial one; the clamp is a max): the same
/// bits for any count.
pub fn advect_threads(
    grid: &Grid,
    phi: &mut Field,
    u: &[Field; 3],
    dt: f64,
    step: u64,
    beta: f64,
    threads: usize,
) -> f64 {
    advect_counted(grid, phi, u, dt, step, beta, threads, &mut BoundaryFlux::default())
}

/// Water volume the VOF sweeps moved through the grid's non-periodic sides, m³: `inward`
/// through any side into the grid, `outward` out of it (each boundary face's THINC flux, the
/// fluxes the cell updates use, × h³; faces of solid cells excluded). With the divergence
/// correction Σ φ_c ∇·u Δt (≈ 0 for a projected field) and the clamps, the change of Σ φ h³
/// over a step is inward − outward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BoundaryFlux {
    pub inward: f64,
    pub outward: f64,
}

/// [`advect_threads`] that also adds the sweeps' boundary fluxes to `bf` (summed serially over
/// the faces in a fixed order: the same bits for any thread count).
#[allow(clippy::too_many_arguments)]
pub fn advect_counted(
    grid: &Grid,
    phi: &mut Field,
    u: &[Field; 3],
    dt: f64,
    step: u64,
    beta: f64,
    threads: usize,
    bf: &mut BoundaryFlux,
) -> f64 {
    let n = grid.n;
    let h = grid.h;
    let fill = |g: &Grid, f: &mut Field| fill_scalar_on(g, f, threads, |wet| if wet { 1.0 } else { 0.0 });
    fill(grid, phi);
    let mut phic = vec![0.0; phi.data.len()];
    let src = &phi.data;
    par::for_units(&mut phic, 1, threads, |a, piece| {
        for (o, &v) in piece.iter_mut().zip(&src[a..]) {
            *o = if v > 0.5 { 1.0 } else { 0.0 };
        }
    });
    let mut clamp: f64 = 0.0;
    let mut flux = Vec::new();
    for &d in &sweep_order(step) {
        if n[d] == 1 && grid.periodic(d) {
            continue;
        }
        let uf = &u[d];
        let sd = phi.stride(d) as isize;
        // flux through each face of axis d, indexed like the face field (faces 0..=n[d])
        let fd = grid.face_dims(d);
        flux.clear();
        flux.resize(fd[0] * fd[1] * fd[2], 0.0);
        let ph = &*phi;
        par::for_units(&mut flux, fd[0] * fd[1], threads, |k0, fl| {
            for (kk, fplane) in fl.chunks_mut(fd[0] * fd[1]).enumerate() {
                let k = (k0 + kk) as isize;
                for j in 0..fd[1] as isize {
                    for i in 0..fd[0] as isize {
                        let cfl = uf.at(i, j, k) * dt / h;
                        // cell just above the face along d has the face's triple
                        let pc = ph.id(i, j, k) as isize;
                        let f = if cfl > 0.0 {
                            let l = pc - sd;
                            let (a, up, down) = (ph.data[l as usize], ph.data[(l - sd) as usize], ph.data[pc as usize]);
                            thinc_flux(up, a, down, cfl, beta)
                        } else if cfl < 0.0 {
                            let (a, up, down) =
                                (ph.data[pc as usize], ph.data[(pc + sd) as usize], ph.data[(pc - sd) as usize]);
                            -thinc_flux(up, a, down, -cfl, beta)
                        } else {
                            0.0
                        };
                        fplane[j as usize * fd[0] + i as usize] = f;
                    }
                }
            }
        });
        let fid = |t: [usize; 3]| (t[2] * fd[1] + t[1]) * fd[0] + t[0];
        if !grid.periodic(d) {
            count_boundary(grid, d, &flux, fd, bf);
        }
        let flux = &flux;
        let phic = &phic;
        let shape = Field { n: phi.n, np: phi.np, data: Vec::new() };
        let plane = phi.np[0] * phi.np[1];
        // z-slabs of padded planes; a cell's update reads only its own φ
        let clamps = par::map_units(&mut phi.data, plane, threads, |pk0, piece| {
            let base = pk0 * plane;
            let pk1 = pk0 + piece.len() / plane;
            let mut clamp: f64 = 0.0;
            for k in pk0.saturating_sub(G).min(n[2])..pk1.saturating_sub(G).min(n[2]) {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        if grid.solid[grid.cell_index(i, j, k)] >= 0.5 {
                            continue;
                        }
                        let t = [i, j, k];
                        let mut tp = t;
                        tp[d] += 1;
                        let (fm, fp) = (flux[fid(t)], flux[fid(tp)]);
                        let cm = uf.at(i as isize, j as isize, k as isize) * dt / h;
                        let cp = uf.at(tp[0] as isize, tp[1] as isize, tp[2] as isize) * dt / h;
                        let id = shape.id(i as isize, j as isize, k as isize);
                        let v = piece[id - base] - (fp - fm) + phic[id] * (cp - cm);
                        let cv = v.clamp(0.0, 1.0);
                        clamp = clamp.max((cv - v).abs());
                        piece[id - base] = cv;
                    }
                }
            }
            clamp
        });
        for c in clamps {
            clamp = clamp.max(c);
        }
        fill(grid, phi);
    }
    clamp
}

/// Add the boundary faces of axis `d` of `flux` (fractions of a cell, face dims `fd`) to `bf`:
/// the face at index 0 lets in what is positive, the face at n[d] lets out what is positive.
fn count_boundary(grid: &Grid, d: usize, flux: &[f64], fd: [usize; 3], bf: &mut BoundaryFlux) {
    let h3 = grid.h.powi(3);
    let (a, b) = ((d + 1) % 3, (d + 2) % 3);
    for side in [0, grid.n[d]] {
        for jb in 0..grid.n[b] {
            for ja in 0..grid.n[a] {
                let mut t = [0usize; 3];
                t[d] = side;
                t[a] = ja;
                t[b] = jb;
                let mut cell = t;
                if side > 0 {
                    cell[d] -= 1;
                }
                if grid.solid[grid.cell_index(cell[0], cell[1], cell[2])] >= 0.5 {
                    continue;
                }
                let f = flux[(t[2] * fd[1] + t[1]) * fd[0] + t[0]] * h3;
                let into = if side == 0 { f } else { -f };
                if into > 0.0 {
                    bf.inward += into;
                } else {
                    bf.outward -= into;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinc_flux_bounds_and_limits() {
        // a full cell gives the whole strip, an empty one nothing
        assert!((thinc_flux(1.0, 1.0, 1.0, 0.3, 3.5) - 0.3).abs() < 1e-12);
        assert_eq!(thinc_flux(0.0, 0.0, 0.0, 0.3, 3.5), 0.0);
        // water behind the front (up = 1, down = 0): the downwind strip is emptier than average
        let f = thinc_flux(1.0, 0.5, 0.0, 0.2, 3.5);
        assert!((0.0..0.5 * 0.2).contains(&f), "{f}");
        // water ahead: fuller than average
        let f = thinc_flux(0.0, 0.5, 1.0, 0.2, 3.5);
        assert!(f > 0.5 * 0.2 && f <= 0.2, "{f}");
        // c = 1 moves the whole cell content
        let f = thinc_flux(0.0, 0.37, 1.0, 1.0, 3.5);
        assert!((f - 0.37).abs() < 1e-9, "{f}");
    }
}
