//! The CPU reference fluid step (f64). One step, in order:
//!
//! 1. Δt: fixed, or min(cfl·h/Σ_c max|u_c| (inflow velocities included), 0.9 h²/(2 d ν_max)
//!    (0.75 with an outflow side), √(cfl·h/|g|), max_dt), then fitted to the end time without
//!    a tiny last step ([`cap_to_end`]).
//! 2. VOF: φ advected by u^n with THINC fluxes ([`super::vof`]); ρ, μ per cell from φ
//!    (mixture), + Smagorinsky μ_t = ρ (C_s h)² |S| when enabled.
//! 3. Face weights 1/ρ_f (arithmetic mean of the two cells) → multigrid hierarchy.
//! 4. SSP-RK2 (Heun), each stage projected:
//!    u⁽¹⁾ = P_Δt[uⁿ + Δt F(uⁿ)],  uⁿ⁺¹ = P_{Δt/2}[½uⁿ + ½(u⁽¹⁾ + Δt F(u⁽¹⁾))],
//!    F = −(u·∇)u (MUSCL, advective form of the flux-form divergence) + (1/ρ)∇·(μ∇u) + g.
//!    P_τ solves Σ_f w_f (p_c − p_nb) = −(h/τ) Σ_out u*_f by MG-PCG ([`super::mg`]) and sets
//!    u_f ← u*_f − (τ/h) w_f (p_R − p_L); the second stage's p is the reported pressure.
//!    With `solver.viscous = "implicit"` the viscous term leaves F and each stage takes it
//!    backward Euler over its weight (Δt, Δt/2) before its projection ([`super::viscous`]); the
//!    viscous Δt bound of step 1 goes.

use super::case::{FluidSpec, Limiter, ViscousScheme};
use super::grid::{fill_scalar_on, fill_velocity, fill_velocity_on, Field, Grid, Side, G};
use super::mg::{Multigrid, SolveStats};
use super::par;
use super::viscous::{self, ViscousStats};
use super::vof;
use crate::error::{Error, Result};

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    pub dt: f64,
    /// Pressure solve of each RK stage.
    pub solves: [SolveStats; 2],
    /// Largest clamp of φ into [0, 1] in the VOF sweeps.
    pub vof_clamp: f64,
    /// Implicit viscous solve of each RK stage (default/zero with the explicit scheme).
    pub viscous: [ViscousStats; 2],
}

/// The CPU fluid state and its work arrays.
pub struct CpuFluid {
    pub spec: FluidSpec,
    pub grid: Grid,
    /// Face velocities (ghosts filled), m/s.
    pub u: [Field; 3],
    /// Water fraction per cell (ghosts filled).
    pub phi: Field,
    /// Water volume the VOF moved in and out through the grid's sides since t = 0, m³
    /// ([`vof::BoundaryFlux`]; the GPU step adds its own count, read back after each step, to
    /// its host mirror's).
    pub boundary_flux: vof::BoundaryFlux,
    /// Pressure per cell (compact, x fastest), Pa; gauge as the solver leaves it (mean-free in a
    /// closed box, 0 on outflow faces otherwise).
    pub p: Vec<f64>,
    /// Mixture density and viscosity per cell (padded).
    pub rho: Field,
    pub mu: Field,
    pub t: f64,
    pub step: u64,
    mg: Multigrid,
    /// Faces the momentum step updates, per component (padded indexing of `u[c]`).
    upd: [Vec<usize>; 3],
    p1: Vec<f64>,
    u0: [Field; 3],
    u1: [Field; 3],
    f: [Field; 3],
    single_phase: bool,
    /// Threads of the step's loops (1 after [`CpuFluid::new`]; [`CpuFluid::set_threads`]).
    threads: usize,
    /// Speed bound of [`CpuFluid::check_speed`], m/s, fixed at the first check.
    speed_bound: Option<f64>,
    /// Particle cells of a coupled step ([`CpuFluid::set_particles`]); `None` in a water-only
    /// run, whose properties are then the water–air mixture alone (the same bits as without
    /// coupling).
    particles: Option<ParticleCells>,
}

/// Particle solid fraction and density per cell for the mixture properties of a coupled step
/// (docs/COUPLING.md §3), in the padded layout of [`Field`] (ghosts: periodic axes wrap, other
/// axes repeat the nearest interior cell).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleCells {
    /// α_p per padded cell.
    pub alpha: Vec<f64>,
    /// ρ_p per padded cell, kg/m³.
    pub rho_p: Vec<f64>,
}

impl ParticleCells {
    /// Padded fields from compact (x fastest) `alpha`, `rho_p` on `grid`.
    pub fn from_compact(grid: &Grid, alpha: &[f64], rho_p: &[f64]) -> ParticleCells {
        let shape = Field::new(grid.n);
        let np = shape.np;
        let g = G as isize;
        let mut out = ParticleCells { alpha: vec![0.0; shape.data.len()], rho_p: vec![0.0; shape.data.len()] };
        for pk in 0..np[2] as isize {
            for pj in 0..np[1] as isize {
                for pi in 0..np[0] as isize {
                    let t = [pi - g, pj - g, pk - g];
                    let c = [0, 1, 2].map(|a| {
                        let n = grid.n[a] as isize;
                        if grid.periodic(a) {
                            t[a].rem_euclid(n)
                        } else {
                            t[a].clamp(0, n - 1)
                        }
                    });
                    let ci = grid.cell_index(c[0] as usize, c[1] as usize, c[2] as usize);
                    let id = shape.id(t[0], t[1], t[2]);
                    out.alpha[id] = alpha[ci];
                    out.rho_p[id] = rho_p[ci];
                }
            }
        }
        out
    }
}

/// Fraction of cell `[lo, lo+h]³` covered by box `b`.
fn overlap(lo: [f64; 3], h: f64, bmin: [f64; 3], bmax: [f64; 3]) -> f64 {
    let mut f = 1.0;
    for a in 0..3 {
        let l = (lo[a] + h).min(bmax[a]) - lo[a].max(bmin[a]);
        if l <= 0.0 {
            return 0.0;
        }
        f *= l / h;
    }
    f
}

#[inline(always)]
fn limit(lim: Limiter, a: f64, b: f64) -> f64 {
    match lim {
        Limiter::VanLeer => {
            if a * b > 0.0 {
                2.0 * a * b / (a + b)
            } else {
                0.0
            }
        }
        Limiter::Minmod => {
            if a * b > 0.0 {
                if a.abs() < b.abs() {
                    a
                } else {
                    b
                }
            } else {
                0.0
            }
        }
        Limiter::None => 0.5 * (a + b),
    }
}

/// MUSCL face value from the upwind cell `a` with its upwind neighbour `up` and downwind `dn`.
#[inline(always)]
fn recon(lim: Limiter, up: f64, a: f64, dn: f64) -> f64 {
    a + 0.5 * limit(lim, a - up, dn - a)
}

/// Bytes a [`CpuFluid`] of `spec` allocates (computed from the extents, nothing allocated):
/// 12 padded face fields (`u`, `u0`, `u1`, `f`), 3 padded cell fields (`phi`, `rho`, `mu`),
/// `p`, `p1`, the f32 solid fractions, the updated-face index lists (bounded by the face
/// counts), every multigrid level (face weights, diagonal, x, b, r) and the 4 PCG vectors.
/// The GPU path holds one as its host mirror. About 260 B per cell on a 3-D grid.
pub fn host_bytes(spec: &FluidSpec) -> u64 {
    let n = spec.cells;
    let cells = |d: [usize; 3]| (d[0] * d[1] * d[2]) as u64;
    let padded = |d: [usize; 3]| cells([d[0] + 2 * G, d[1] + 2 * G, d[2] + 2 * G]);
    let faces = |d: [usize; 3], c: usize| {
        let mut f = d;
        f[c] += 1;
        f
    };
    let f64s = |k: u64| k * 8;
    let nc = cells(n);
    let face_fields: u64 = (0..3).map(|c| padded(faces(n, c))).sum::<u64>() * 4;
    let upd: u64 = (0..3).map(|c| cells(faces(n, c))).sum::<u64>() * std::mem::size_of::<usize>() as u64;
    let sides = spec.boundaries.sides();
    let periodic = [0, 1, 2].map(|a| sides[a][0] == Side::Periodic);
    let levels: u64 = super::mg::level_extents(n, periodic)
        .into_iter()
        .map(|d| f64s((0..3).map(|c| cells(faces(d, c))).sum::<u64>() + 4 * cells(d)))
        .sum();
    f64s(face_fields + 3 * padded(n) + 2 * nc + 4 * nc) + 4 * nc + upd + levels
}

/// Bytes writing one frame adds for its duration: the cell velocities and φ copied out
/// (4 f64 per cell), the `.vti` text (base64 of 6 f32 per cell, grown by doubling, so up to
/// twice its length) and the raw bytes of its largest array (velocity, 3 f32 per cell).
pub fn frame_bytes(spec: &FluidSpec) -> u64 {
    let nc = (spec.cells[0] * spec.cells[1] * spec.cells[2]) as u64;
    if spec.output.vti {
        nc * (4 * 8 + 2 * (6 * 4 * 4 / 3) + 3 * 4)
    } else {
        0
    }
}

impl CpuFluid {
    pub fn new(spec: &FluidSpec) -> Result<CpuFluid> {
        spec.validate(std::path::Path::new("<fluid spec>"))?;
        let n = spec.cells;
        let h = spec.cell_size;
        let mut grid =
            Grid { n, h, origin: spec.origin, sides: spec.boundaries.sides(), solid: vec![0.0; n[0] * n[1] * n[2]] };
        let mut phi = Field::new(n);
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let lo =
                        [spec.origin[0] + i as f64 * h, spec.origin[1] + j as f64 * h, spec.origin[2] + k as f64 * h];
                    let s: f64 = spec.solids.iter().map(|b| overlap(lo, h, b.min, b.max)).sum();
                    let ci = grid.cell_index(i, j, k);
                    grid.solid[ci] = s.min(1.0) as f32;
                    let w: f64 = spec.water_boxes.iter().map(|b| overlap(lo, h, b.min, b.max)).sum();
                    let id = phi.id(i as isize, j as isize, k as isize);
                    phi.data[id] = w.min(1.0);
                }
            }
        }
        let u = [0, 1, 2].map(|c| Field::new(grid.face_dims(c)));
        let mut upd: [Vec<usize>; 3] = Default::default();
        for c in 0..3 {
            let d = grid.face_dims(c);
            for k in 0..d[2] as isize {
                for j in 0..d[1] as isize {
                    for i in 0..d[0] as isize {
                        if grid.face_updated(c, [i, j, k]) {
                            upd[c].push(u[c].id(i, j, k));
                        }
                    }
                }
            }
        }
        let periodic = [0, 1, 2].map(|a| grid.periodic(a));
        let dirichlet = [0, 1, 2].map(|a| [0, 1].map(|s| grid.sides[a][s] == Side::Outflow));
        let mg = Multigrid::new(n, periodic, dirichlet, spec.solver.smoothing);
        let single_phase = !spec.free_surface();
        let mut f = CpuFluid {
            spec: spec.clone(),
            grid,
            u0: u.clone(),
            u1: u.clone(),
            f: u.clone(),
            u,
            phi,
            boundary_flux: vof::BoundaryFlux::default(),
            p: vec![0.0; n[0] * n[1] * n[2]],
            p1: vec![0.0; n[0] * n[1] * n[2]],
            rho: Field::new(n),
            mu: Field::new(n),
            t: 0.0,
            step: 0,
            mg,
            upd,
            single_phase,
            threads: 1,
            speed_bound: None,
            particles: None,
        };
        let v0 = spec.initial_velocity;
        f.set_velocity(|c, _| v0[c]);
        f.fill_phi();
        Ok(f)
    }

    /// Run the step's loops on `threads` threads of the CPU path's pool (0 counts as 1). The
    /// results are the same bits for any count: loops split their output into disjoint pieces
    /// computed as the serial loop does, and sums are taken over fixed chunks ([`super::par`]). A new
    /// `CpuFluid` uses 1 thread; `cdema run --threads N` (default: all cores) passes N.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
        self.mg.set_threads(self.threads);
    }

    /// Threads the step uses.
    pub fn threads(&self) -> usize {
        self.threads
    }

    fn fill_phi(&mut self) {
        fill_scalar_on(&self.grid, &mut self.phi, self.threads, |wet| if wet { 1.0 } else { 0.0 });
    }

    /// Position of face `t` of component `c`, m.
    pub fn face_position(&self, c: usize, t: [isize; 3]) -> [f64; 3] {
        let mut x = self.grid.center(t[0], t[1], t[2]);
        x[c] -= 0.5 * self.grid.h;
        x
    }

    /// Set every updated face from `f(component, position)`, then the boundary faces and ghosts.
    pub fn set_velocity(&mut self, f: impl Fn(usize, [f64; 3]) -> f64) {
        for c in 0..3 {
            let d = self.grid.face_dims(c);
            for k in 0..d[2] as isize {
                for j in 0..d[1] as isize {
                    for i in 0..d[0] as isize {
                        let t = [i, j, k];
                        let id = self.u[c].id(i, j, k);
                        self.u[c].data[id] =
                            if self.grid.face_updated(c, t) { f(c, self.face_position(c, t)) } else { 0.0 };
                    }
                }
            }
        }
        extrapolate_outflow(&self.grid, &mut self.u);
        fill_velocity(&self.grid, &mut self.u);
    }

    /// Velocity component `c` at `x` (m), trilinear in the face lattice of `c` (ghosts
    /// included, clamped at the outermost ghost): for grid-sequencing and probes.
    pub fn sample(&self, c: usize, x: [f64; 3]) -> f64 {
        let f = &self.u[c];
        let mut i0 = [0isize; 3];
        let mut fr = [0.0f64; 3];
        for a in 0..3 {
            let mut s = (x[a] - self.grid.origin[a]) / self.grid.h;
            if a != c {
                s -= 0.5;
            }
            let lo = -(G as isize);
            let hi = f.n[a] as isize + G as isize - 2;
            let fl = (s.floor() as isize).clamp(lo, hi);
            i0[a] = fl;
            fr[a] = (s - fl as f64).clamp(0.0, 1.0);
            if f.n[a] == 1 {
                i0[a] = 0;
                fr[a] = 0.0;
            }
        }
        let mut v = 0.0;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let w = (if dx == 1 { fr[0] } else { 1.0 - fr[0] })
                        * (if dy == 1 { fr[1] } else { 1.0 - fr[1] })
                        * (if dz == 1 { fr[2] } else { 1.0 - fr[2] });
                    if w != 0.0 {
                        v += w * f.at(i0[0] + dx, i0[1] + dy, i0[2] + dz);
                    }
                }
            }
        }
        v
    }

    /// Set φ per cell from `f(centre)` (ghosts refilled).
    pub fn set_phi(&mut self, f: impl Fn([f64; 3]) -> f64) {
        let n = self.grid.n;
        for k in 0..n[2] as isize {
            for j in 0..n[1] as isize {
                for i in 0..n[0] as isize {
                    let id = self.phi.id(i, j, k);
                    self.phi.data[id] = f(self.grid.center(i, j, k));
                }
            }
        }
        self.fill_phi();
    }

    /// Set φ per cell from `phi` (compact, x fastest, as `phi.interior()` gives it; ghosts
    /// refilled).
    pub fn set_phi_cells(&mut self, phi: &[f64]) {
        self.phi.set_interior(phi);
        self.fill_phi();
    }

    /// Water volume, m³ (Σ φ h³ over open cells).
    pub fn water_volume(&self) -> f64 {
        let n = self.grid.n;
        let mut s = 0.0;
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    if self.grid.solid[self.grid.cell_index(i, j, k)] < 0.5 {
                        s += self.phi.at(i as isize, j as isize, k as isize);
                    }
                }
            }
        }
        s * self.grid.h.powi(3)
    }

    /// Largest |∇·u| over the open cells, 1/s (after a step: the projection's residual
    /// divergence).
    pub fn max_divergence(&self) -> f64 {
        let g = &self.grid;
        let n = g.n;
        // z-planes on the pool (a max is exact: the serial value for any thread count)
        par::max_over(n[2], self.threads_for_planes(), |k0, k1| {
            let mut m: f64 = 0.0;
            for k in k0..k1 {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        if g.solid[g.cell_index(i, j, k)] >= 0.5 {
                            continue;
                        }
                        let mut d = 0.0;
                        for (a, f) in self.u.iter().enumerate() {
                            if n[a] == 1 && g.periodic(a) {
                                continue;
                            }
                            let id = f.id(i as isize, j as isize, k as isize);
                            d += f.data[id + f.stride(a)] - f.data[id];
                        }
                        m = m.max(d.abs() / g.h);
                    }
                }
            }
            m
        })
    }

    /// Threads for a loop over the grid's z-planes: [`par::threads_for`] of its cells, at
    /// most one per plane.
    fn threads_for_planes(&self) -> usize {
        let n = self.grid.n;
        par::threads_for(n[0] * n[1] * n[2], self.threads).min(n[2])
    }

    /// Largest face speed per component, m/s.
    pub fn max_speed(&self) -> [f64; 3] {
        [0, 1, 2].map(|c| {
            let (upd, u) = (&self.upd[c], &self.u[c].data);
            let t = par::threads_for(upd.len(), self.threads);
            par::max_over(upd.len(), t, |a, b| upd[a..b].iter().map(|&i| u[i].abs()).fold(0.0, f64::max))
        })
    }

    /// The step Δt would take now (before the end-time cap).
    pub fn stable_dt(&self) -> f64 {
        self.stable_dt_for(self.max_speed())
    }

    /// Δt for face speeds `speed` = max |u_c| per component (m/s): the rule of
    /// [`CpuFluid::stable_dt`], shared with the GPU step (which reads its maxima back).
    pub fn stable_dt_for(&self, speed: [f64; 3]) -> f64 {
        match self.spec.time.dt {
            Some(dt) => dt,
            None => self.spec.adaptive_dt(speed),
        }
    }

    /// Energy-explosion guard: stop when a face speed passes
    /// V = 10 (√(2|g|D) + U_b + U_0) + 1 m/s, with D the domain diagonal (the fastest a
    /// gravity-driven flow in the box can get from its potential energy), U_b the largest
    /// lid/inflow speed and U_0 the largest speed `before` the first checked step (`before`:
    /// the speeds the step started from, `after`: the speeds it produced). A flow gaining
    /// kinetic energy far beyond what gravity and the boundaries can give is a numerical
    /// instability, not physics; without this an unstable adaptive run would crawl on with ever
    /// smaller Δt.
    pub fn check_speed(&mut self, before: [f64; 3], after: [f64; 3], step: u64, t: f64) -> Result<()> {
        let bound = *self.speed_bound.get_or_insert_with(|| {
            let g = self.spec.gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
            let d = self.grid.n.iter().map(|&n| (n as f64 * self.grid.h).powi(2)).sum::<f64>().sqrt();
            let mut ub: f64 = 0.0;
            for side in self.grid.sides.iter().flatten() {
                if let Side::Moving { velocity } | Side::Inflow { velocity, .. } = *side {
                    ub = ub.max(velocity.iter().map(|x| x * x).sum::<f64>().sqrt());
                }
            }
            let u0 = before.iter().fold(0.0f64, |m, &x| m.max(x));
            10.0 * ((2.0 * g * d).sqrt() + ub + u0) + 1.0
        });
        let v = after.iter().fold(0.0f64, |m, &x| m.max(x));
        if v > bound {
            return Err(Error::BlowUp {
                step,
                sphere: None,
                what: format!(
                    "fluid: max face speed {v:.3e} m/s at t = {t:.6e} s is above the energy bound {bound:.3e} m/s \
                     (10× the free-fall speed over the domain plus boundary and initial speeds): the run is \
                     unstable; check time.cfl, solver.tolerance and the boundaries"
                ),
            });
        }
        Ok(())
    }

    /// With a fixed `time.dt`, stop when the step's Courant number Δt Σ_c max|u_c| / h passes
    /// [`MAX_FIXED_COURANT`] (the VOF is bounded only to 0.5, the explicit advection to about
    /// 1): a clear error instead of a run that goes on producing garbage.
    pub fn check_fixed_dt(&self, dt: f64, speed: [f64; 3], step: u64, t: f64) -> Result<()> {
        if self.spec.time.dt.is_none() {
            return Ok(());
        }
        let c = dt * speed.iter().sum::<f64>() / self.grid.h;
        if c > MAX_FIXED_COURANT {
            return Err(Error::BlowUp {
                step,
                sphere: None,
                what: format!(
                    "fluid: the fixed time step time.dt = {dt:.4e} s reached Courant number {c:.3} \
                     (> {MAX_FIXED_COURANT}) at t = {t:.6e} s (max speeds {:.3e}, {:.3e}, {:.3e} m/s); \
                     use a smaller time.dt or remove it for the adaptive CFL rule",
                    speed[0], speed[1], speed[2]
                ),
            });
        }
        Ok(())
    }

    /// Particle cells for the properties of the next steps (`None`: water only).
    pub fn set_particles(&mut self, p: Option<ParticleCells>) {
        self.particles = p;
    }

    /// The particle cells in use.
    pub fn particles(&self) -> Option<&ParticleCells> {
        self.particles.as_ref()
    }

    /// ρ and μ of every padded cell from the current φ and particle cells: the properties
    /// pass the step runs first ([`CpuFluid::project_velocity`], [`CpuFluid::step_flow`]). The
    /// coupled step calls it before `impose` to weigh the faces with the new fractions
    /// (docs/COUPLING.md, momentum); the step's own pass then gives the same bits again.
    pub fn refresh_properties(&mut self) {
        self.update_properties();
    }

    /// φ ← min(φ, 1 − α_p) in every cell (ghosts refilled): water only in the non-solid part
    /// (the start of a coupled run: the bodies displace the water boxes' water).
    pub fn displace_water(&mut self, p: &ParticleCells) {
        for (f, &a) in self.phi.data.iter_mut().zip(&p.alpha) {
            *f = f.min(1.0 - a);
        }
        self.fill_phi();
    }

    /// Mixture density and viscosity of a cell with water fraction `phi` (of the whole cell),
    /// particle fraction `alpha` of density `rho_p` (docs/COUPLING.md §3): water in the
    /// non-solid part, ρ = α ρ_p + min(φ, 1 − α) ρ_w + max(0, 1 − α − φ) ρ_a; μ of the
    /// non-solid part's water fraction φ' = φ/(1 − α) (1 inside a body: μ_w).
    #[inline]
    pub fn mixture(&self, phi: f64, alpha: f64, rho_p: f64) -> (f64, f64) {
        let (w, a) = (self.spec.water, self.spec.air);
        let alpha = alpha.clamp(0.0, 1.0);
        let free = 1.0 - alpha;
        let water = phi.clamp(0.0, free);
        let rho = alpha * rho_p + water * w.density + (free - water) * a.density;
        let fw = if free > 1e-9 { (water / free).clamp(0.0, 1.0) } else { 1.0 };
        (rho, fw * w.viscosity + (1.0 - fw) * a.viscosity)
    }

    fn update_properties(&mut self) {
        if self.particles.is_some() {
            return self.update_mixture_properties();
        }
        let (w, a) = (self.spec.water, self.spec.air);
        let phi = &self.phi.data;
        par::for_units(&mut self.rho.data, 1, self.threads, |s, piece| {
            for (r, &f) in piece.iter_mut().zip(&phi[s..]) {
                *r = f.clamp(0.0, 1.0) * w.density + (1.0 - f.clamp(0.0, 1.0)) * a.density;
            }
        });
        par::for_units(&mut self.mu.data, 1, self.threads, |s, piece| {
            for (m, &f) in piece.iter_mut().zip(&phi[s..]) {
                *m = f.clamp(0.0, 1.0) * w.viscosity + (1.0 - f.clamp(0.0, 1.0)) * a.viscosity;
            }
        });
    }

    /// [`CpuFluid::update_properties`] with particles: [`CpuFluid::mixture`] per padded cell.
    fn update_mixture_properties(&mut self) {
        let Some(p) = self.particles.take() else { return };
        for i in 0..self.rho.data.len() {
            let (r, m) = self.mixture(self.phi.data[i], p.alpha[i], p.rho_p[i]);
            self.rho.data[i] = r;
            self.mu.data[i] = m;
        }
        self.particles = Some(p);
    }

    /// μ + ρ(C_s h)²|S| at cell centres from velocities `u` (ghosts filled).
    fn smagorinsky(&self, u: &[Field; 3], cs: f64, mu: &mut Field) {
        let n = self.grid.n;
        let h = self.grid.h;
        let (w, a) = (self.spec.water, self.spec.air);
        let shape = Field { n: mu.n, np: mu.np, data: Vec::new() };
        let plane = mu.np[0] * mu.np[1];
        // z-slabs of padded planes
        par::for_units(&mut mu.data, plane, self.threads, |pk0, piece| {
            let base = pk0 * plane;
            let pk1 = pk0 + piece.len() / plane;
            for k in pk0.saturating_sub(G).min(n[2]) as isize..pk1.saturating_sub(G).min(n[2]) as isize {
                for j in 0..n[1] as isize {
                    for i in 0..n[0] as isize {
                        let t = [i, j, k];
                        let mut g = [[0.0f64; 3]; 3]; // g[a][b] = ∂u_a/∂x_b at the centre
                        for ca in 0..3 {
                            let f = &u[ca];
                            let id = f.id(i, j, k);
                            let sa = f.stride(ca);
                            for b in 0..3 {
                                if b == ca {
                                    g[ca][b] = (f.data[id + sa] - f.data[id]) / h;
                                } else {
                                    let sb = f.stride(b);
                                    let d0 = f.data[id + sb] - f.data[id - sb];
                                    let d1 = f.data[id + sa + sb] - f.data[id + sa - sb];
                                    g[ca][b] = 0.25 * (d0 + d1) / h;
                                }
                            }
                        }
                        let mut s2 = 0.0;
                        for x in 0..3 {
                            for y in 0..3 {
                                let s = 0.5 * (g[x][y] + g[y][x]);
                                s2 += s * s;
                            }
                        }
                        let id = shape.id(t[0], t[1], t[2]);
                        let ph = self.phi.data[id].clamp(0.0, 1.0);
                        let rho = ph * w.density + (1.0 - ph) * a.density;
                        let mu0 = ph * w.viscosity + (1.0 - ph) * a.viscosity;
                        piece[id - base] = mu0 + rho * (cs * h).powi(2) * (2.0 * s2).sqrt();
                    }
                }
            }
        });
        fill_scalar_on(&self.grid, mu, self.threads, |_| a.viscosity);
    }

    /// Fine-level face weights 1/ρ_f (0 on walls, blocked faces and 1-cell periodic axes;
    /// 1/ρ_c on outflow faces).
    fn set_weights(&mut self) {
        let g = &self.grid;
        let n = g.n;
        let rho = &self.rho;
        let w = [0, 1, 2].map(|a| {
            let d = g.face_dims(a);
            let mut w = vec![0.0; d[0] * d[1] * d[2]];
            let s = rho.stride(a);
            // z-planes of faces on the step's threads (each face on its own)
            par::for_units(&mut w, d[0] * d[1], self.threads, |k0, ws| {
                for (kk, plane) in ws.chunks_mut(d[0] * d[1]).enumerate() {
                    let k = k0 + kk;
                    for j in 0..d[1] {
                        for i in 0..d[0] {
                            let t = [i as isize, j as isize, k as isize];
                            let f = t[a];
                            let na = n[a] as isize;
                            let mut tm = t;
                            tm[a] -= 1;
                            let v = if g.periodic(a) {
                                if n[a] == 1 || g.blocked(t) || g.blocked(tm) {
                                    0.0
                                } else {
                                    let ff = if f == na { 0 } else { f };
                                    let mut t0 = t;
                                    t0[a] = ff;
                                    let id = rho.id(t0[0], t0[1], t0[2]);
                                    2.0 / (rho.data[id] + rho.data[id - s])
                                }
                            } else if f == 0 || f == na {
                                let side = g.sides[a][if f == 0 { 0 } else { 1 }];
                                let mut tc = t;
                                if f == na {
                                    tc[a] = na - 1;
                                }
                                if side == Side::Outflow && !g.blocked(tc) {
                                    1.0 / rho.at(tc[0], tc[1], tc[2])
                                } else {
                                    0.0
                                }
                            } else if g.blocked(t) || g.blocked(tm) {
                                0.0
                            } else {
                                let id = rho.id(t[0], t[1], t[2]);
                                2.0 / (rho.data[id] + rho.data[id - s])
                            };
                            plane[j * d[0] + i] = v;
                        }
                    }
                }
            });
            w
        });
        self.mg.set_weights(w);
    }

    /// F(u) on the updated faces into `out` (without the viscous term when it is implicit).
    fn rhs(&self, u: &[Field; 3], mu: &Field, out: &mut [Field; 3]) {
        let explicit_visc = self.spec.solver.viscous == ViscousScheme::Explicit;
        let g = &self.grid;
        let h = g.h;
        let lim = self.spec.advection.limiter;
        let rho = &self.rho;
        let active: Vec<usize> = (0..3).filter(|&a| !(g.n[a] == 1 && g.periodic(a))).collect();
        let active = &active;
        // With particles (a coupled step) the advective term is weighted by the fluid's share
        // ρ_fl,f / ρ_f of the face density, ρ_fl = s ρ_w + (1 − s) ρ_a with s = min(φ + α_p, 1):
        // the density with the bodies' volume counted as water (docs/COUPLING.md, momentum).
        // The fluid's momentum is advected as in the water step, and the bodies' excess density
        // over water moves with the bodies (the next fraction), the split the exchange books.
        // A factor within SHARE_SKIP of 1 is skipped (as on the GPU, where it keeps a face
        // without particles the water step's bits).
        let (phi, wd, ad) = (&self.phi.data, self.spec.water.density, self.spec.air.density);
        let alpha = self.particles.as_ref().map(|p| &p.alpha);
        let cell_fluid = move |i: usize| {
            let a = alpha.map_or(0.0, |a| a[i].clamp(0.0, 1.0));
            let f = (phi[i] + a).clamp(0.0, 1.0);
            f * wd + (1.0 - f) * ad
        };
        let face_fluid = move |ca: usize, cb: usize| 0.5 * (cell_fluid(ca) + cell_fluid(cb));
        let fluid_rho = self.particles.as_ref().map(|_| &face_fluid);
        for (c, out_c) in out.iter_mut().enumerate() {
            let fc = &u[c];
            let grav = self.spec.gravity[c];
            let upd = &self.upd[c];
            let np = fc.np;
            let plane = np[0] * np[1];
            // z-slabs of padded planes; `upd` is sorted, so each slab takes a contiguous run
            par::for_units(&mut out_c.data, plane, self.threads, |pk0, piece| {
                let base = pk0 * plane;
                let lo = upd.partition_point(|&p| p < base);
                let hi = upd.partition_point(|&p| p < base + piece.len());
                for &p in &upd[lo..hi] {
                    let gi = G as isize;
                    let i = (p % np[0]) as isize - gi;
                    let j = ((p / np[0]) % np[1]) as isize - gi;
                    let k = (p / plane) as isize - gi;
                    {
                        let uc = fc.data[p];
                        let ca = rho.id(i, j, k);
                        let cb = ca - rho.stride(c);
                        let (mut adv, mut div) = (0.0, 0.0);
                        for &d in active {
                            let sd = fc.stride(d);
                            let (am, ap) = if d == c {
                                (0.5 * (fc.data[p - sd] + uc), 0.5 * (uc + fc.data[p + sd]))
                            } else {
                                let fd = &u[d];
                                let q = fd.id(i, j, k);
                                let sc = fd.stride(c);
                                let sdd = fd.stride(d);
                                (0.5 * (fd.data[q] + fd.data[q - sc]), 0.5 * (fd.data[q + sdd] + fd.data[q + sdd - sc]))
                            };
                            let (um2, um1, up1, up2) =
                                (fc.data[p - 2 * sd], fc.data[p - sd], fc.data[p + sd], fc.data[p + 2 * sd]);
                            let qp = if ap >= 0.0 { recon(lim, um1, uc, up1) } else { recon(lim, up2, up1, uc) };
                            let qm = if am >= 0.0 { recon(lim, um2, um1, uc) } else { recon(lim, up1, uc, um1) };
                            adv += ap * qp - am * qm;
                            div += ap - am;
                        }
                        let rf = 0.5 * (rho.data[ca] + rho.data[cb]);
                        let visc = if explicit_visc { viscous::flux_sum(fc, mu, c, p, ca, cb, active) } else { 0.0 };
                        piece[p - base] = match fluid_rho {
                            None if explicit_visc => -(adv - uc * div) / h + visc / (rf * h * h) + grav,
                            None => -(adv - uc * div) / h + grav,
                            Some(rfl) => {
                                let fl = rfl(ca, cb);
                                let a = adv - uc * div;
                                let a = if (rf - fl).abs() > SHARE_SKIP * rf { a * (fl / rf) } else { a };
                                if explicit_visc {
                                    -a / h + visc / (rf * h * h) + grav
                                } else {
                                    -a / h + grav
                                }
                            }
                        };
                    }
                }
            });
        }
    }

    /// F(u) of the current velocity (ρ, μ refreshed from φ; no Smagorinsky term): the
    /// reference the GPU momentum kernel is compared with. Faces not updated stay 0.
    pub fn momentum_rhs(&mut self) -> [Field; 3] {
        self.update_properties();
        let mut out = [0, 1, 2].map(|c| Field::new(self.grid.face_dims(c)));
        self.rhs(&self.u, &self.mu, &mut out);
        out
    }

    /// With `solver.viscous = "implicit"`: the backward-Euler viscous correction of weight
    /// `tau` (s) on `u` (`which` = 0) or `u1` (1), ghosts filled before and after
    /// ([`super::viscous`]). `None` with the explicit scheme.
    fn implicit_viscous(&mut self, which: usize, mu: &Field, tau: f64) -> Option<ViscousStats> {
        if self.spec.solver.viscous != ViscousScheme::Implicit {
            return None;
        }
        let stage = viscous::Stage {
            grid: &self.grid,
            rho: &self.rho,
            mu,
            upd: &self.upd,
            tau,
            tolerance: self.spec.solver.viscous_tolerance,
            max_iterations: self.spec.solver.max_iterations,
            threads: self.threads,
        };
        let u = if which == 1 { &mut self.u1 } else { &mut self.u };
        Some(viscous::implicit_step(&stage, u))
    }

    /// Project `u` (ghosts filled) with coefficient τ; `p` is the initial guess and result.
    fn project(&mut self, which: usize, tau: f64) -> SolveStats {
        let g = &self.grid;
        let n = g.n;
        let h = g.h;
        let u = if which == 1 { &mut self.u1 } else { &mut self.u };
        let mut b = vec![0.0; n[0] * n[1] * n[2]];
        let uu = &*u;
        par::for_units(&mut b, n[0] * n[1], self.threads, |k0, bs| {
            for (kk, plane) in bs.chunks_mut(n[0] * n[1]).enumerate() {
                let k = k0 + kk;
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let c = (k * n[1] + j) * n[0] + i;
                        if g.solid[c] >= 0.5 {
                            continue;
                        }
                        let mut out = 0.0;
                        for (a, f) in uu.iter().enumerate() {
                            if n[a] == 1 && g.periodic(a) {
                                continue;
                            }
                            let id = f.id(i as isize, j as isize, k as isize);
                            out += f.data[id + f.stride(a)] - f.data[id];
                        }
                        plane[j * n[0] + i] = -(h / tau) * out;
                    }
                }
            }
        });
        let tol = self.spec.solver.tolerance;
        let maxit = self.spec.solver.max_iterations;
        let p = if which == 1 { &mut self.p1 } else { &mut self.p };
        let stats = self.mg.solve(p, &mut b, tol, maxit);
        // correct the faces
        let lv = &self.mg.levels[0];
        let p = &*p;
        for (a, f) in u.iter_mut().enumerate() {
            let d = g.face_dims(a);
            let na = n[a];
            let plane = f.np[0] * f.np[1];
            let fshape = Field { n: f.n, np: f.np, data: Vec::new() };
            // z-slabs of padded planes (the ghost planes hold no corrected face)
            par::for_units(&mut f.data, plane, self.threads, |pk0, piece| {
                let pk1 = pk0 + piece.len() / plane;
                let base = pk0 * plane;
                let k_lo = pk0.saturating_sub(G).min(d[2]);
                let k_hi = pk1.saturating_sub(G).min(d[2]);
                for k in k_lo..k_hi {
                    for j in 0..d[1] {
                        for i in 0..d[0] {
                            let w = lv.w[a][(k * d[1] + j) * d[0] + i];
                            if w == 0.0 {
                                continue;
                            }
                            let t = [i, j, k];
                            let f_ = t[a];
                            let cell = |x: usize| {
                                let mut q = t;
                                q[a] = x;
                                (q[2] * n[1] + q[1]) * n[0] + q[0]
                            };
                            let dp = if g.periodic(a) {
                                let r = if f_ == na { 0 } else { f_ };
                                let l = if r == 0 { na - 1 } else { r - 1 };
                                p[cell(r)] - p[cell(l)]
                            } else if f_ == 0 {
                                2.0 * p[cell(0)]
                            } else if f_ == na {
                                -2.0 * p[cell(na - 1)]
                            } else {
                                p[cell(f_)] - p[cell(f_ - 1)]
                            };
                            let id = fshape.id(i as isize, j as isize, k as isize);
                            piece[id - base] -= tau / h * w * dp;
                        }
                    }
                }
            });
        }
        fill_velocity_on(g, u, self.threads);
        stats
    }

    /// Advance one step.
    pub fn step(&mut self) -> Result<StepStats> {
        let speed = self.max_speed();
        let dt = cap_to_end(self.stable_dt_for(speed), self.spec.time.end - self.t);
        self.check_fixed_dt(dt, speed, self.step, self.t)?;
        self.step_dt(dt, speed)
    }

    /// Advance one step of `dt` (s) chosen by the caller (the coupled step fits it to the DEM
    /// sub-steps); `speed` = the max face speeds it was chosen from (for the speed guard).
    pub fn step_dt(&mut self, dt: f64, speed: [f64; 3]) -> Result<StepStats> {
        let clamp = self.advect_vof(dt);
        self.step_flow(dt, speed, clamp)
    }

    /// Project the current `u` (P_τ with τ = `dt`, s) with the properties of the current φ and
    /// particle cells: the coupled step makes the imposed field solenoidal with it before the
    /// VOF moves φ (the VOF's divergence correction keeps the water volume only for ∇·u = 0).
    /// Uses the stage-1 buffers (`u1` as scratch, `p1` as warm start and result).
    pub fn project_velocity(&mut self, dt: f64) -> SolveStats {
        self.update_properties();
        self.set_weights();
        std::mem::swap(&mut self.u, &mut self.u1);
        let st = self.project(1, dt);
        std::mem::swap(&mut self.u, &mut self.u1);
        st
    }

    /// The VOF part of a step of `dt` (s): φ advected by the current `u` (nothing with a single
    /// phase). Returns the largest clamp of φ into [0, 1].
    pub fn advect_vof(&mut self, dt: f64) -> f64 {
        if self.single_phase {
            return 0.0;
        }
        vof::advect_counted(
            &self.grid,
            &mut self.phi,
            &self.u,
            dt,
            self.step,
            self.spec.advection.thinc_beta,
            self.threads,
            &mut self.boundary_flux,
        )
    }

    /// The rest of a step of `dt` after [`CpuFluid::advect_vof`]: properties, weights, the two
    /// projected RK stages, time and checks (`vof_clamp` goes into the statistics). The coupled
    /// step imposes the bodies between the two, so that φ moves with the solenoidal velocity of
    /// the last projection.
    pub fn step_flow(&mut self, dt: f64, speed: [f64; 3], vof_clamp: f64) -> Result<StepStats> {
        let mut st = StepStats { dt, vof_clamp, ..Default::default() };
        self.update_properties();
        self.set_weights();
        // stage 1
        for c in 0..3 {
            let src = &self.u[c].data;
            par::for_units(&mut self.u0[c].data, 1, self.threads, |a, d| d.copy_from_slice(&src[a..a + d.len()]));
        }
        let mut mu = std::mem::replace(&mut self.mu, Field::new([0; 3]));
        let mut out = std::mem::take(&mut self.f);
        if let Some(cs) = self.spec.smagorinsky {
            self.smagorinsky(&self.u, cs, &mut mu);
        }
        self.rhs(&self.u, &mu, &mut out);
        for c in 0..3 {
            let (upd, o, src) = (&self.upd[c], &out[c].data, &self.u[c].data);
            // u1 = u, + Δt F on the updated faces (one pass)
            par::for_units(&mut self.u1[c].data, 1, self.threads, |a, piece| {
                piece.copy_from_slice(&src[a..a + piece.len()]);
                let lo = upd.partition_point(|&i| i < a);
                let hi = upd.partition_point(|&i| i < a + piece.len());
                for &i in &upd[lo..hi] {
                    piece[i - a] += dt * o[i];
                }
            });
        }
        extrapolate_outflow(&self.grid, &mut self.u1);
        fill_velocity_on(&self.grid, &mut self.u1, self.threads);
        if let Some(v) = self.implicit_viscous(1, &mu, dt) {
            st.viscous[0] = v;
        }
        st.solves[0] = self.project(1, dt);
        // stage 2
        if let Some(cs) = self.spec.smagorinsky {
            self.smagorinsky(&self.u1, cs, &mut mu);
        }
        self.rhs(&self.u1, &mu, &mut out);
        for c in 0..3 {
            let (upd, o, u0, u1) = (&self.upd[c], &out[c].data, &self.u0[c].data, &self.u1[c].data);
            par::for_units(&mut self.u[c].data, 1, self.threads, |a, piece| {
                let lo = upd.partition_point(|&i| i < a);
                let hi = upd.partition_point(|&i| i < a + piece.len());
                for &i in &upd[lo..hi] {
                    piece[i - a] = 0.5 * u0[i] + 0.5 * (u1[i] + dt * o[i]);
                }
            });
        }
        self.f = out;
        extrapolate_outflow(&self.grid, &mut self.u);
        fill_velocity_on(&self.grid, &mut self.u, self.threads);
        if let Some(v) = self.implicit_viscous(0, &mu, 0.5 * dt) {
            st.viscous[1] = v;
        }
        self.mu = mu;
        st.solves[1] = self.project(0, 0.5 * dt);
        self.t += dt;
        self.step += 1;
        for c in 0..3 {
            if self.upd[c].iter().any(|&i| !self.u[c].data[i].is_finite()) {
                return Err(Error::BlowUp {
                    step: self.step,
                    sphere: None,
                    what: format!("fluid: non-finite velocity component {c} at t = {:.6e} s", self.t),
                });
            }
        }
        self.check_speed(speed, self.max_speed(), self.step, self.t)?;
        Ok(st)
    }

    /// Pressure at cell (i, j, k), Pa.
    pub fn pressure(&self, i: usize, j: usize, k: usize) -> f64 {
        self.p[self.grid.cell_index(i, j, k)]
    }

    /// Solver hierarchy (for statistics and tests).
    pub fn multigrid(&self) -> &Multigrid {
        &self.mg
    }

    /// Cell-centred velocity (mean of the two faces per component).
    pub fn cell_velocity(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        let (i, j, k) = (i as isize, j as isize, k as isize);
        [0, 1, 2].map(|c| {
            let f = &self.u[c];
            let id = f.id(i, j, k);
            0.5 * (f.data[id] + f.data[id + f.stride(c)])
        })
    }
}

impl Default for Field {
    fn default() -> Self {
        Field::new([0; 3])
    }
}

/// Largest Courant number a fixed `time.dt` may reach before the run stops.
pub const MAX_FIXED_COURANT: f64 = 1.0;

/// Δt of a step with `left` seconds to the end time: `dt` while more than two steps remain,
/// the rest in two equal steps when between one and two remain, the rest itself within one.
/// No step becomes tiny at the end (a tiny τ would make the projection's p = O(roundoff/τ)).
pub fn cap_to_end(dt: f64, left: f64) -> f64 {
    if left <= 0.0 || left >= 2.0 * dt {
        dt
    } else if left > dt {
        0.5 * left
    } else {
        left
    }
}

/// The coupled step's advective share ρ_fl,f/ρ_f (docs/COUPLING.md, momentum) is applied only
/// where it differs from 1 by more than this (relative): a face without particles keeps the water
/// step's arithmetic (on the GPU its bits), a face with less particle than that is treated as
/// without. Dimensionless, 1e-6 (the f32 step's own rounding is coarser).
pub const SHARE_SKIP: f64 = 1e-6;

/// Outflow boundary faces take the value of the face inside (zero gradient).
pub fn extrapolate_outflow(grid: &Grid, u: &mut [Field; 3]) {
    for (c, f) in u.iter_mut().enumerate() {
        extrapolate_outflow_component(grid, f, c);
    }
}

/// [`extrapolate_outflow`] of component `c` (its outflow sides' boundary faces).
pub fn extrapolate_outflow_component(grid: &Grid, f: &mut Field, c: usize) {
    for s in 0..2 {
        if grid.sides[c][s] != Side::Outflow {
            continue;
        }
        let na = grid.n[c] as isize;
        let (bnd, inner) = if s == 0 { (0, 1) } else { (na, na - 1) };
        let d = grid.face_dims(c);
        let (a1, a2) = match c {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        for y in 0..d[a2] as isize {
            for x in 0..d[a1] as isize {
                let mut t = [0isize; 3];
                t[a1] = x;
                t[a2] = y;
                t[c] = inner;
                let v = f.at(t[0], t[1], t[2]);
                t[c] = bnd;
                let id = f.id(t[0], t[1], t[2]);
                f.data[id] = v;
            }
        }
    }
}

/// Checkpoints ([`crate::checkpoint`]): the fields the next step reads (u, φ, p and the stage-1
/// warm start p1, ρ, μ, the RK stage fields), time and step, the speed bound fixed at the first
/// check, the particle cells of a coupled step. The grid, multigrid hierarchy (its weights are
/// set from ρ at every solve) and face lists are the case's.
impl CpuFluid {
    pub fn save_state(&self, e: &mut crate::checkpoint::Enc) {
        e.tag("fluid.cpu");
        e.f64(self.t);
        e.u64(self.step);
        for f in self.u.iter().chain(self.u0.iter()).chain(self.u1.iter()).chain(self.f.iter()) {
            e.f64s(&f.data);
        }
        for f in [&self.phi, &self.rho, &self.mu] {
            e.f64s(&f.data);
        }
        e.f64s(&self.p);
        e.f64s(&self.p1);
        e.opt_f64(self.speed_bound);
        e.f64(self.boundary_flux.inward);
        e.f64(self.boundary_flux.outward);
        e.bool(self.particles.is_some());
        if let Some(pc) = &self.particles {
            e.f64s(&pc.alpha);
            e.f64s(&pc.rho_p);
        }
    }

    /// Restore what [`Self::save_state`] wrote (into a fluid built from the same case).
    pub fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("fluid.cpu")?;
        self.t = d.f64()?;
        self.step = d.u64()?;
        let Self { u, u0, u1, f, phi, rho, mu, .. } = self;
        for fl in u.iter_mut().chain(u0.iter_mut()).chain(u1.iter_mut()).chain(f.iter_mut()) {
            d.pods_into(&mut fl.data, "face field")?;
        }
        for fl in [phi, rho, mu] {
            d.pods_into(&mut fl.data, "cell field")?;
        }
        d.pods_into(&mut self.p, "p")?;
        d.pods_into(&mut self.p1, "p1")?;
        self.speed_bound = d.opt_f64()?;
        self.boundary_flux = vof::BoundaryFlux { inward: d.f64()?, outward: d.f64()? };
        self.particles = if d.bool()? { Some(ParticleCells { alpha: d.f64s()?, rho_p: d.f64s()? }) } else { None };
        Ok(())
    }
}
