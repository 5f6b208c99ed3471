//! The implicit viscous step of the CPU fluid (`solver.viscous = "implicit"`).
//!
//! Within each RK stage the explicit part (advection, gravity) gives u*, then the viscous term
//! is taken backward Euler over the stage's weight τ (Δt in stage 1, Δt/2 in stage 2):
//!
//! ```text
//!   ρ_f δ − (τ/h²) K₀(δ) = (τ/h²) K(u*),     u ← u* + δ,
//! ```
//!
//! with K(u)_f = Σ_d [μ₊(u_{+d} − u_f) − μ₋(u_f − u_{−d})] the same viscous flux sum as the
//! explicit step (so an explicit and an implicit step of a smooth field agree to O(Δt²)), and
//! K₀ the same sum with the boundary values set to zero (walls, lids and inflows at rest:
//! the correction δ satisfies the homogeneous boundary conditions, the inhomogeneous ones are
//! in K(u*)). Multiplied by ρ_f the operator is symmetric positive definite (μ₊ of a face is
//! μ₋ of its neighbour, mirrored ghosts add to the diagonal), so each velocity component is
//! solved by conjugate gradients with the diagonal as preconditioner, to a relative residual
//! of `solver.viscous_tolerance`. The system's condition number is ≈ 1 + 4dντ/h², a few
//! tens of iterations at 20× the explicit limit. Steady states of the RK2 step are those of
//! the explicit step (A + K/ρh² + g − ∇p/ρ = 0); the viscous term is first order in time,
//! L-stable (no viscous Δt limit).
//!
//! Deterministic for any thread count: the operator writes disjoint entries, the dot products
//! are the fixed-chunk sums of [`super::par`].

use super::grid::{fill_velocity_component_on, Field, Grid, Side, G};
use super::par;

/// What the implicit viscous solve of one stage did (the worst of the three components).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViscousStats {
    /// Largest CG iteration count of the components.
    pub iterations: u32,
    /// Largest final relative residual ‖b − Aδ‖/‖b‖ (0 when b = 0).
    pub residual: f64,
    /// Every component reached the tolerance.
    pub converged: bool,
}

/// The viscous flux sum K(u) at face `p` (padded index) of component `c`, without the 1/h²:
/// Σ over the active axes d of μ₊(u_{p+d} − u_p) − μ₋(u_p − u_{p−d}), μ at the face's cells
/// `ca` (above) and `cb` (below, along c) for d = c, the four-cell mean at the edges otherwise.
/// The explicit step's term, in the same order (the same bits).
#[inline]
pub fn flux_sum(fc: &Field, mu: &Field, c: usize, p: usize, ca: usize, cb: usize, active: &[usize]) -> f64 {
    let uc = fc.data[p];
    let mut visc = 0.0;
    for &d in active {
        let sd = fc.stride(d);
        let (um1, up1) = (fc.data[p - sd], fc.data[p + sd]);
        let (mum, mup) = if d == c {
            (mu.data[cb], mu.data[ca])
        } else {
            let s = mu.stride(d);
            (
                0.25 * (mu.data[ca] + mu.data[cb] + mu.data[ca - s] + mu.data[cb - s]),
                0.25 * (mu.data[ca] + mu.data[cb] + mu.data[ca + s] + mu.data[cb + s]),
            )
        };
        visc += mup * (up1 - uc) - mum * (uc - um1);
    }
    visc
}

/// The same grid with every boundary value at rest (the homogeneous conditions of δ).
fn homogeneous(grid: &Grid) -> Grid {
    let sides = grid.sides.map(|pair| {
        pair.map(|s| match s {
            Side::Moving { .. } => Side::Moving { velocity: [0.0; 3] },
            Side::Inflow { depth, .. } => Side::Inflow { velocity: [0.0; 3], depth },
            other => other,
        })
    });
    Grid { n: grid.n, h: grid.h, origin: grid.origin, sides, solid: Vec::new() }
}

/// Ghosts and outflow faces of one component (`extrapolate_outflow` + fill for component c).
fn fill_component(grid: &Grid, f: &mut Field, c: usize, threads: usize) {
    super::cpu::extrapolate_outflow_component(grid, f, c);
    fill_velocity_component_on(grid, f, c, threads);
}

/// The per-face constants of one component's system.
struct Rows {
    /// Padded face index, the cells above and below it along c.
    face: Vec<(usize, usize, usize)>,
    /// ρ_f (the arithmetic mean of the two cells, as the explicit step's 1/ρ_f).
    rho_f: Vec<f64>,
    /// Jacobi preconditioner: 1 / (ρ_f + τ/h² Σ(μ₊ + μ₋)).
    inv_diag: Vec<f64>,
}

fn rows(fc: &Field, rho: &Field, mu: &Field, c: usize, upd: &[usize], coef: f64, active: &[usize]) -> Rows {
    let np = fc.np;
    let plane = np[0] * np[1];
    let gi = G as isize;
    let mut r = Rows {
        face: Vec::with_capacity(upd.len()),
        rho_f: Vec::with_capacity(upd.len()),
        inv_diag: Vec::with_capacity(upd.len()),
    };
    for &p in upd {
        let i = (p % np[0]) as isize - gi;
        let j = ((p / np[0]) % np[1]) as isize - gi;
        let k = (p / plane) as isize - gi;
        let ca = rho.id(i, j, k);
        let cb = ca - rho.stride(c);
        let rf = 0.5 * (rho.data[ca] + rho.data[cb]);
        let mut s = 0.0;
        for &d in active {
            if d == c {
                s += mu.data[cb] + mu.data[ca];
            } else {
                let m = mu.stride(d);
                s += 0.25 * (2.0 * (mu.data[ca] + mu.data[cb]) + mu.data[ca - m] + mu.data[cb - m] + mu.data[ca + m] + mu.data[cb + m]);
            }
        }
        r.face.push((p, ca, cb));
        r.rho_f.push(rf);
        r.inv_diag.push(1.0 / (rf + coef * s));
    }
    r
}

/// Inputs of one stage's solve.
pub struct Stage<'a> {
    pub grid: &'a Grid,
    pub rho: &'a Field,
    pub mu: &'a Field,
    /// Updated faces per component (sorted padded indices).
    pub upd: &'a [Vec<usize>; 3],
    /// The stage's weight of the viscous term, s.
    pub tau: f64,
    pub tolerance: f64,
    pub max_iterations: u32,
    pub threads: usize,
}

/// Replace u* (ghosts filled with the actual boundary values) by u* + δ (ghosts refilled).
pub fn implicit_step(st: &Stage, u: &mut [Field; 3]) -> ViscousStats {
    let g = st.grid;
    let hom = homogeneous(g);
    let active: Vec<usize> = (0..3).filter(|&a| !(g.n[a] == 1 && g.periodic(a))).collect();
    let coef = st.tau / (g.h * g.h);
    let mut out = ViscousStats { converged: true, ..Default::default() };
    for c in 0..3 {
        if st.upd[c].is_empty() {
            continue;
        }
        let rows = rows(&u[c], st.rho, st.mu, c, &st.upd[c], coef, &active);
        let b: Vec<f64> = rows.face.iter().map(|&(p, ca, cb)| coef * flux_sum(&u[c], st.mu, c, p, ca, cb, &active)).collect();
        let (delta, s) = solve(st, &hom, &u[c], c, &rows, &b, coef, &active);
        for (&(p, _, _), d) in rows.face.iter().zip(&delta) {
            u[c].data[p] += d;
        }
        fill_component(g, &mut u[c], c, st.threads);
        out.iterations = out.iterations.max(s.iterations);
        out.residual = out.residual.max(s.residual);
        out.converged &= s.converged;
    }
    out
}

/// Jacobi-PCG for A δ = b, A δ = ρ_f δ − coef K₀(δ).
#[allow(clippy::too_many_arguments)]
fn solve(
    st: &Stage,
    hom: &Grid,
    shape: &Field,
    c: usize,
    rows: &Rows,
    b: &[f64],
    coef: f64,
    active: &[usize],
) -> (Vec<f64>, ViscousStats) {
    let n = b.len();
    let t = st.threads;
    let dot = |a: &[f64], b: &[f64]| par::sum_chunked(a.len(), t, |lo, hi| super::mg::dot(&a[lo..hi], &b[lo..hi]));
    let mut x = vec![0.0; n];
    let bn = dot(b, b).sqrt();
    if bn == 0.0 {
        return (x, ViscousStats { converged: true, ..Default::default() });
    }
    let mut scratch = Field { n: shape.n, np: shape.np, data: vec![0.0; shape.data.len()] };
    let mut r = b.to_vec();
    let mut z: Vec<f64> = r.iter().zip(&rows.inv_diag).map(|(r, d)| r * d).collect();
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    let mut stats = ViscousStats::default();
    for it in 1..=st.max_iterations {
        for (&(f, _, _), v) in rows.face.iter().zip(&p) {
            scratch.data[f] = *v;
        }
        fill_component(hom, &mut scratch, c, t);
        let sc = &scratch;
        par::for_units(&mut q, 1, t, |a, piece| {
            for (o, i) in piece.iter_mut().zip(a..) {
                let (f, ca, cb) = rows.face[i];
                *o = rows.rho_f[i] * sc.data[f] - coef * flux_sum(sc, st.mu, c, f, ca, cb, active);
            }
        });
        let alpha = rz / dot(&p, &q);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
        }
        let res = dot(&r, &r).sqrt() / bn;
        stats.iterations = it;
        stats.residual = res;
        if res <= st.tolerance {
            stats.converged = true;
            break;
        }
        for i in 0..n {
            z[i] = r[i] * rows.inv_diag[i];
        }
        let rz1 = dot(&r, &z);
        let beta = rz1 / rz;
        rz = rz1;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    (x, stats)
}
