//! # Water: free-surface incompressible flow on a staggered (MAC) grid
//!
//! One-fluid water/air model (MODEL.md §4): a single velocity field on a uniform MAC grid,
//! mixture density ρ = φρ_w + (1−φ)ρ_a from a conservatively advected water fraction φ, and a
//! variable-density projection solved by multigrid-preconditioned CG.
//!
//! | module | role |
//! |---|---|
//! | [`grid`] | MAC layout, ghost layers, boundary kinds ([`grid::Side`]), solid fraction |
//! | [`case`] | [`FluidSpec`]: the `"fluid"` block of a case, defaults and validation |
//! | [`cpu`] | the CPU reference step ([`cpu::CpuFluid`]) |
//! | [`mg`] | geometric multigrid V-cycle + PCG for ∇·(Δt/ρ ∇p) = ∇·u* |
//! | [`vof`] | THINC volume-of-fluid advection (conservative, split, Weymouth–Yue correction) |
//! | [`vti`] | VTK `.vti` frames |
//! | [`gpu`] | the same step on the GPU ([`gpu::GpuFluid`], `gpu/step.rs`), in the DEM's shape: the buffer set bound by name ([`gpu::FluidBuffers`], `gpu/buffers.rs`), one pipeline-only kernel struct per `shaders/fluid/*.wgsl` file (momentum, VOF, ghost fills, weights, Smagorinsky, divergence, MG, PCG, correction, max speed, statistics), the test harness (`gpu/harness.rs`) |
//!
//! ## One fluid step (passes in order; buffers read → written)
//! Fields: `u`, `v`, `w` face velocities; `phi` cell water fraction; `solid` α_s (static);
//! `rho`, `mu` cell mixture properties; `p` (stage-2) and `p1` (stage-1) pressures;
//! `u0` (uⁿ), `u1` (stage-1 velocity), `f` (momentum right-hand side); MG levels
//! (`w` face weights, `diag`, `x`, `b`, `r` per level) and PCG vectors `r`, `z`, `d`, `q`.
//! 1. `dt` (r `u`): fixed or from CFL ≤ cfl, viscosity, gravity, `max_dt`.
//! 2. `vof.advect` ×3 sweeps (r `u`, rw `phi`): THINC fluxes, divergence correction, ghosts.
//! 3. `properties` (r `phi` → w `rho`, `mu`); optional Smagorinsky (r `u` → w `mu`).
//! 4. `weights` (r `rho`, `solid` → w MG level 0 `w`, then every coarse level's `w`, `diag`).
//! 5. stage 1: `momentum` (r `u`, `rho`, `mu` → w `f`); `u1 = u + Δt f`; outflow
//!    extrapolation and ghosts (rw `u1`);
//!    `divergence` (r `u1` → w `b`); `mg-pcg` (r `b`, rw `p1`); `correct` (r `p1` → rw `u1`).
//! 6. stage 2: `momentum` (r `u1` → w `f`); `u = ½u0 + ½(u1 + Δt f)`; ghosts; `divergence`;
//!    `mg-pcg` with τ = Δt/2 (rw `p`); `correct` (rw `u`).
//! 7. statistics: max |u_c| (next Δt), water volume, max |∇·u|.
//!
//! The GPU step ([`gpu::GpuFluid`]) records the same passes in the same order: [`gpu::step`]
//! lists the submits and copies, [`gpu::buffers`] the device buffers by name (fields `u0..2`,
//! `phi`, `rho`, `mu`, `solid`, weights `w0..2`, the solver's `mg_*` / `pcg_*`);
//! `docs/FLUID.md` has the measurements.

// Stencil loops index several arrays with one triple, as the WGSL twins do.
#![allow(clippy::needless_range_loop)]

pub mod case;
pub mod cpu;
pub mod gpu;
pub mod grid;
pub mod mg;
pub mod par;
pub mod vof;
pub mod vti;

use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

pub use case::FluidSpec;
pub use cpu::CpuFluid;

use crate::error::{Error, Result};

/// Which implementation advances the fluid.
pub enum FluidBackend<'a> {
    /// The CPU reference on `threads` scoped threads (the same bits for any count; 0 counts
    /// as 1).
    Cpu { threads: usize },
    /// The GPU path on an existing context (device injected).
    Gpu(&'a crate::gpu::GpuContext),
}

/// Summary of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FluidReport {
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    pub wall_s: f64,
    /// Cells × steps per wall-clock second.
    pub cell_steps_per_s: f64,
    /// Water volume at start and end, m³, and |end − start| / start.
    pub volume_start: f64,
    pub volume_end: f64,
    pub volume_rel_error: f64,
    /// Pressure solves: mean and largest PCG iteration count, largest final relative residual,
    /// solves that stopped at `max_iterations`.
    pub mean_iterations: f64,
    pub max_iterations: u32,
    pub max_residual: f64,
    pub unconverged_solves: u64,
    /// Frames written.
    pub frames: usize,
    /// Largest max |∇·u| after a step (1/s) and largest CFL number Δt Σ_c max|u_c| / h.
    pub max_divergence: f64,
    pub max_cfl: f64,
}

/// Water-surface elevation per (x, y) column: z_min + h Σ_k φ (gravity along −z), m.
pub fn surface_elevation(f: &CpuFluid) -> Vec<([f64; 2], f64)> {
    let g = &f.grid;
    let mut out = Vec::with_capacity(g.n[0] * g.n[1]);
    for j in 0..g.n[1] {
        for i in 0..g.n[0] {
            let mut s = 0.0;
            for k in 0..g.n[2] {
                s += f.phi.at(i as isize, j as isize, k as isize);
            }
            let c = g.center(i as isize, j as isize, 0);
            out.push(([c[0], c[1]], g.origin[2] + s * g.h));
        }
    }
    out
}

/// Surge front of a dam break along +x, m from the domain's low x side: where φ first crosses ½
/// going away from the x_min wall along the bottom cell row (j = 0, k = 0), interpolated
/// linearly between cell centres; the domain length when no crossing exists
/// ([`front_of_row`] on that row).
pub fn surge_front(f: &CpuFluid) -> f64 {
    let row: Vec<f64> = (0..f.grid.n[0]).map(|i| f.phi.at(i as isize, 0, 0)).collect();
    front_of_row(&row, f.grid.h)
}

/// The front of [`surge_front`] from a row of water fractions at cell centres `(i + ½) h`
/// (x fastest, from the wall): the first ½ crossing, linear between centres; `len × h` when
/// none. Also used on other solvers' bottom rows (the interFoam rows of the fluid bench).
pub fn front_of_row(row: &[f64], h: f64) -> f64 {
    for (i, w) in row.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        if a >= 0.5 && b < 0.5 {
            return (i as f64 + 0.5 + (a - 0.5) / (a - b)) * h;
        }
    }
    row.len() as f64 * h
}

/// Write frame `index` of `f`; with `.vti` output also rewrite `fluid.pvd`, the time-series
/// collection ParaView opens (entries `pvd`, extended here).
fn write_frame(
    f: &CpuFluid,
    out_dir: &Path,
    index: usize,
    spec: &FluidSpec,
    pvd: &mut Vec<(f64, String)>,
) -> Result<()> {
    let g = &f.grid;
    let n = g.n;
    if spec.output.vti {
        let mut vel = Vec::with_capacity(g.cells());
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    vel.push(f.cell_velocity(i, j, k));
                }
            }
        }
        let phi = f.phi.interior();
        let frame = vti::VtiFrame {
            n,
            h: g.h,
            origin: g.origin,
            time: f.t,
            velocity: &vel,
            pressure: &f.p,
            phi: &phi,
            solid: &g.solid,
        };
        let name = format!("fluid_{index:05}.vti");
        vti::write_vti(&out_dir.join(&name), &frame)?;
        pvd.push((f.t, name));
        crate::output::vtk::write_pvd(&out_dir.join("fluid.pvd"), pvd)?;
    }
    if spec.output.surface {
        let path = out_dir.join(format!("surface_{index:05}.csv"));
        let mut s = String::from("x_m,y_m,elevation_m\n");
        for (xy, e) in surface_elevation(f) {
            s.push_str(&format!("{:.6e},{:.6e},{:.6e}\n", xy[0], xy[1], e));
        }
        std::fs::write(&path, s).map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// Differences between two fluid states on the same grid (`b` the reference), in norms that
/// stay meaningful for a free surface: pointwise maxima of a 1000:1 flow are set by single air
/// cells next to the interface, where f32 and f64 rounding (THINC's cancellation for nearly
/// empty cells) seed differences that the air amplifies; the water-weighted norms measure the
/// flow of the water itself.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluidDiff {
    /// |V_a − V_b| / V_b (water volumes).
    pub volume: f64,
    /// Σ|φ_a − φ_b| / Σφ_b: the fraction of the water found in other cells.
    pub phi_l1: f64,
    /// √(Σ w |u_a − u_b|²) / √(Σ w |u_b|²), cell-centred velocities, w = ½(φ_a + φ_b).
    pub u_water_l2: f64,
    /// √(Σ (p_a − p_b)²) / √(Σ p_b²) over the cells.
    pub p_l2: f64,
    /// max |u_a − u_b| over the faces / max |u_b|, and max |φ_a − φ_b| (informative).
    pub u_max: f64,
    pub phi_max: f64,
}

/// [`FluidDiff`] of `a` against the reference `b`.
pub fn fluid_diff(a: &CpuFluid, b: &CpuFluid) -> FluidDiff {
    let g = &b.grid;
    let n = g.n;
    let rel = |d: f64, m: f64| if m > 0.0 { d / m } else { d };
    let (mut dphi, mut sphi, mut du2, mut u2, mut dp2, mut p2) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut phi_max: f64 = 0.0;
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let (pa, pb) = (a.phi.at(i as isize, j as isize, k as isize), b.phi.at(i as isize, j as isize, k as isize));
                dphi += (pa - pb).abs();
                phi_max = phi_max.max((pa - pb).abs());
                sphi += pb;
                let w = 0.5 * (pa + pb);
                let (va, vb) = (a.cell_velocity(i, j, k), b.cell_velocity(i, j, k));
                for c in 0..3 {
                    du2 += w * (va[c] - vb[c]).powi(2);
                    u2 += w * vb[c] * vb[c];
                }
                let ci = g.cell_index(i, j, k);
                dp2 += (a.p[ci] - b.p[ci]).powi(2);
                p2 += b.p[ci].powi(2);
            }
        }
    }
    let (mut du, mut um): (f64, f64) = (0.0, 0.0);
    for c in 0..3 {
        for (x, y) in a.u[c].data.iter().zip(&b.u[c].data) {
            du = du.max((x - y).abs());
            um = um.max(y.abs());
        }
    }
    let (va, vb) = (a.water_volume(), b.water_volume());
    FluidDiff {
        volume: rel((va - vb).abs(), vb),
        phi_l1: rel(dphi, sphi),
        u_water_l2: rel(du2.sqrt(), u2.sqrt()),
        p_l2: rel(dp2.sqrt(), p2.sqrt()),
        u_max: rel(du, um),
        phi_max,
    }
}

/// The solver a run advances: the CPU reference, or the GPU step with its host mirror (the
/// driver [`run_fluid`] and `cdema validate` step water through it).
pub enum Solver<'a> {
    Cpu(Box<CpuFluid>),
    Gpu(&'a crate::gpu::GpuContext, Box<gpu::GpuFluid>),
}

impl<'a> Solver<'a> {
    /// The initial state of `spec` on `backend`, after `init` has set it up on the host (e.g.
    /// an initial velocity field; uploaded on the GPU).
    pub fn new(spec: &FluidSpec, backend: FluidBackend<'a>, init: impl FnOnce(&mut CpuFluid)) -> Result<Solver<'a>> {
        Ok(match backend {
            FluidBackend::Cpu { threads } => {
                let mut f = CpuFluid::new(spec)?;
                f.set_threads(threads);
                init(&mut f);
                Solver::Cpu(Box::new(f))
            }
            FluidBackend::Gpu(ctx) => {
                let mut g = gpu::GpuFluid::new(ctx, spec)?;
                init(&mut g.host);
                g.upload(ctx);
                Solver::Gpu(ctx, Box::new(g))
            }
        })
    }
    pub fn step(&mut self) -> Result<cpu::StepStats> {
        match self {
            Solver::Cpu(f) => f.step(),
            Solver::Gpu(ctx, g) => g.step(ctx),
        }
    }
    /// (simulated time s, steps).
    pub fn time(&self) -> (f64, u64) {
        match self {
            Solver::Cpu(f) => (f.t, f.step),
            Solver::Gpu(_, g) => (g.t, g.step),
        }
    }
    /// (water volume m³, max |u_c| m/s, max |∇·u| 1/s) of the current state.
    pub fn stats(&self) -> (f64, [f64; 3], f64) {
        match self {
            Solver::Cpu(f) => (f.water_volume(), f.max_speed(), f.max_divergence()),
            Solver::Gpu(_, g) => (g.volume, g.max_speed, g.max_divergence),
        }
    }
    /// The host fields of the current state (a download on the GPU).
    pub fn fields(&mut self) -> Result<&CpuFluid> {
        match self {
            Solver::Cpu(f) => Ok(f),
            Solver::Gpu(ctx, g) => {
                g.download(ctx)?;
                Ok(&g.host)
            }
        }
    }
    /// The current fields, owned (a download on the GPU).
    pub fn into_fields(self) -> Result<CpuFluid> {
        match self {
            Solver::Cpu(f) => Ok(*f),
            Solver::Gpu(ctx, mut g) => {
                g.download(ctx)?;
                Ok(g.host)
            }
        }
    }
    pub fn cells(&self) -> usize {
        match self {
            Solver::Cpu(f) => f.grid.cells(),
            Solver::Gpu(_, g) => g.host.grid.cells(),
        }
    }
    /// Has the run reached `end` (s)?
    fn done(&self, end: f64) -> bool {
        self.time().0 >= end * (1.0 - 1e-12)
    }
    /// Step to `end` without looking at the fields; the fields at the end.
    pub fn run_to(&mut self, end: f64) -> Result<&CpuFluid> {
        while !self.done(end) {
            self.step()?;
        }
        self.fields()
    }
    /// Step to `end`, calling `each` with the fields and the step's statistics after every
    /// step; `each` returning false stops early.
    pub fn run_watching(&mut self, end: f64, mut each: impl FnMut(&CpuFluid, &cpu::StepStats) -> bool) -> Result<()> {
        while !self.done(end) {
            let s = self.step()?;
            if !each(self.fields()?, &s) {
                break;
            }
        }
        Ok(())
    }
}

/// Run `spec` to `spec.time.end` on `backend`, writing into `out_dir`: `fluid_series.csv`
/// (per step: t, Δt, PCG iterations and final relative residuals of both stages, water volume,
/// max face speed, max |∇·u| after the step, the step's CFL number Δt Σ_c max|u_c| / h),
/// frames `fluid_NNNNN.vti` (listed with their times in `fluid.pvd`) and `surface_NNNNN.csv` at t = 0, every `output.every` s and at
/// the end. `progress` is called after each step with (step, t). On the GPU, fields are read
/// back only for frames; the series comes from 32 bytes of statistics per step.
pub fn run_fluid(
    spec: &FluidSpec,
    backend: FluidBackend,
    out_dir: &Path,
    mut progress: impl FnMut(u64, f64),
) -> Result<FluidReport> {
    spec.validate(Path::new("<fluid spec>"))?;
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let mut f = Solver::new(spec, backend, |_| {})?;
    let h = spec.cell_size;
    let series_path = out_dir.join("fluid_series.csv");
    let mut series = std::io::BufWriter::new(
        std::fs::File::create(&series_path).map_err(|e| Error::io(&series_path, e))?,
    );
    let io = |e| Error::io(&series_path, e);
    writeln!(series, "t_s,dt_s,iter1,res1,iter2,res2,volume_m3,max_speed_m_s,max_div_1_s,cfl").map_err(io)?;
    let (v0, mut speed, _) = f.stats();
    let mut rep = FluidReport { volume_start: v0, ..Default::default() };
    let mut frames = 0usize;
    let mut pvd = Vec::new();
    write_frame(f.fields()?, out_dir, frames, spec, &mut pvd)?;
    frames += 1;
    let mut next_out = spec.output.every.unwrap_or(f64::INFINITY);
    let start = Instant::now();
    let mut it_sum = 0u64;
    let end = spec.time.end;
    while !f.done(end) {
        let st = f.step()?;
        for s in &st.solves {
            it_sum += s.iterations as u64;
            rep.max_iterations = rep.max_iterations.max(s.iterations);
            rep.max_residual = rep.max_residual.max(s.residual);
            if !s.converged {
                rep.unconverged_solves += 1;
            }
        }
        let cfl = st.dt * speed.iter().sum::<f64>() / h;
        let (vol, sp, div) = f.stats();
        speed = sp;
        rep.max_cfl = rep.max_cfl.max(cfl);
        rep.max_divergence = rep.max_divergence.max(div);
        let vmax = sp.iter().fold(0.0f64, |a, &b| a.max(b));
        let (t, step) = f.time();
        writeln!(
            series,
            "{:.9e},{:.6e},{},{:.3e},{},{:.3e},{:.9e},{:.6e},{:.3e},{:.4}",
            t,
            st.dt,
            st.solves[0].iterations,
            st.solves[0].residual,
            st.solves[1].iterations,
            st.solves[1].residual,
            vol,
            vmax,
            div,
            cfl
        )
        .map_err(io)?;
        progress(step, t);
        if t >= next_out * (1.0 - 1e-12) && t < end * (1.0 - 1e-12) {
            write_frame(f.fields()?, out_dir, frames, spec, &mut pvd)?;
            frames += 1;
            next_out += spec.output.every.unwrap_or(f64::INFINITY);
        }
    }
    rep.wall_s = start.elapsed().as_secs_f64();
    write_frame(f.fields()?, out_dir, frames, spec, &mut pvd)?;
    frames += 1;
    series.flush().map_err(io)?;
    (rep.time, rep.steps) = f.time();
    rep.frames = frames;
    rep.volume_end = f.stats().0;
    rep.volume_rel_error = if rep.volume_start > 0.0 {
        (rep.volume_end - rep.volume_start).abs() / rep.volume_start
    } else {
        0.0
    };
    rep.mean_iterations = if rep.steps > 0 { it_sum as f64 / (2 * rep.steps) as f64 } else { 0.0 };
    rep.cell_steps_per_s =
        if rep.wall_s > 0.0 { (f.cells() as u64 * rep.steps) as f64 / rep.wall_s } else { 0.0 };
    Ok(rep)
}
