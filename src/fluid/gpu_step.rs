//! The full fluid step on the GPU ([`GpuFluid`]): the kernels of [`super::gpu`],
//! [`super::gpu_momentum`], [`super::gpu_weights`], [`super::gpu_divergence`],
//! [`super::gpu_correct`], [`super::gpu_fill_velocity`], [`super::gpu_speed`] and
//! [`super::gpu_stats`] chained on device-resident buffers, in the order of
//! `CpuFluid::step` (the reference; `tests/fluid_gpu_step.rs` compares them).
//!
//! Buffers (all f32, padded layouts of `grid::Field` unless compact): `u` (velocity; uⁿ at
//! the step start, u⁽¹⁾ after stage 1, uⁿ⁺¹ at the end), `base` (uⁿ), `pred` (the RK
//! combination), `f` (F(u)), `phi`, `rho`, `mu` — all owned by [`GpuMomentum`]; `w` (compact
//! fine weights, owned by [`GpuCorrect`]) copied into the multigrid level 0; `b` (divergence,
//! copied into the solver's right-hand side); the solver's `sol` (p of the stage being
//! solved, read by the correction); `p1`, `p` (compact, the initial guesses of the two
//! stages, kept between steps like the CPU's).
//!
//! One step, as recorded (three submits plus the PCG batches; the host reads back only the
//! 64-byte CG scalars between batches and 32 bytes of statistics at the end; each solve's
//! first batch is recorded with its start, one batch shorter than the stage's last solve, so
//! a typical solve costs two or three round trips):
//! 1. host: Δt from the max speeds read back at the end of the previous step
//!    (`CpuFluid::stable_dt_for`, the CPU's rule), written into the parameter buffers.
//! 2. copy `u` → `base`; pass: VOF (r `u`, rw `phi`; skipped for one phase), `properties`
//!    (r `phi` → w `rho`, `mu`), `rhs` (r `u`, `rho`, `mu` → w `f`), `weights` (r `rho` →
//!    w `w`), optional Smagorinsky (r `u`, `phi` → w `mu`, its ghosts), `stage` 1 (→ w `pred`); copy `w` → MG level 0, `pred` → `u`; pass: MG
//!    diagonals and coarse weights, outflow extrapolation and ghost fill of `u`,
//!    `divergence` (τ = Δt) → `b`; copy `b` → solver rhs, `p1` → `sol`; MG-PCG.
//! 3. pass: `correct` (τ = Δt; r `sol`, rw `u`), ghost fill, optional Smagorinsky, `rhs`
//!    (r `u` = u⁽¹⁾), `stage` 2
//!    (½ `base` + ½(`u` + Δt `f`) → `pred`); copy `sol` → `p1`, `pred` → `u`; pass:
//!    extrapolation, ghost fill, `divergence` (τ = Δt/2); copy `b` → rhs, `p` → `sol`; MG-PCG.
//! 4. pass: `correct` (τ = Δt/2), ghost fill, max speed (r `u` → `speed`), statistics (r `u`,
//!    `phi` → `stats`); copy `sol` → `p`, `speed` and `stats` → staging; read 32 bytes.

use super::case::FluidSpec;
use super::cpu::{CpuFluid, StepStats};
use super::gpu::{GpuProjection, GpuVof};
use super::gpu_correct::GpuCorrect;
use super::gpu_divergence::GpuDivergence;
use super::gpu_fill_velocity::GpuFillVelocity;
use super::gpu_momentum::GpuMomentum;
use super::gpu_smagorinsky::GpuSmagorinsky;
use super::gpu_speed::GpuMaxSpeed;
use super::gpu_stats::GpuStats;
use super::gpu_weights::GpuWeights;
use super::grid::{Field, Side};
use crate::error::{Error, Result};
use crate::gpu::util::{self, buffer, STORAGE};
use crate::gpu::GpuContext;

/// Storage buffers of the GPU fluid for `spec`, bytes, by name (the largest of each kind),
/// computed without allocating: for the adapter-limit check.
pub fn buffer_sizes(spec: &FluidSpec) -> Vec<(&'static str, u64)> {
    let n = spec.cells;
    let sides = spec.boundaries.sides();
    let periodic = [0, 1, 2].map(|a| sides[a][0] == Side::Periodic);
    let padded = |d: [usize; 3]| -> u64 { d.iter().map(|&x| (x + 2 * super::grid::G) as u64).product() };
    let face = |d: [usize; 3], a: usize| {
        let mut e = d;
        e[a] += 1;
        e
    };
    let compact = |d: [usize; 3]| -> u64 { d.iter().map(|&x| x as u64).product() };
    let levels = super::mg::level_extents(n, periodic);
    let mg_faces: u64 = levels.iter().map(|&l| (0..3).map(|a| compact(face(l, a))).sum::<u64>()).sum();
    let mg_cells: u64 = levels.iter().map(|&l| compact(l)).sum();
    vec![
        ("padded face velocity", 4 * (0..3).map(|a| padded(face(n, a))).max().unwrap_or(0)),
        ("padded cell field (phi, rho, mu)", 4 * padded(n)),
        ("multigrid face weights (all levels)", 4 * mg_faces),
        ("multigrid cell vectors (all levels)", 4 * mg_cells),
    ]
}

/// Every fluid buffer against the device's limits; the error names the field and the fix.
pub fn check_limits(spec: &FluidSpec, limits: &wgpu::Limits) -> Result<()> {
    let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    for (name, need) in buffer_sizes(spec) {
        if need > limit {
            let n = spec.cells;
            return Err(Error::Limits {
                what: format!("fluid GPU buffer `{name}` for fluid.cells = [{}, {}, {}]", n[0], n[1], n[2]),
                need,
                limit,
                fix: "use fewer cells (fluid.cells, with a larger fluid.cell_size for the same box) \
                      or run on the CPU (--backend cpu)"
                    .into(),
            });
        }
    }
    Ok(())
}

/// The GPU fluid state: kernels bound once to device-resident buffers, plus a host mirror
/// (a [`CpuFluid`] holding the grid, the case and the fields last downloaded).
pub struct GpuFluid {
    /// Host mirror: grid, spec and the fields of the last [`GpuFluid::download`].
    pub host: CpuFluid,
    mom: GpuMomentum,
    vof: Option<GpuVof>,
    weights: GpuWeights,
    smag: Option<GpuSmagorinsky>,
    div: GpuDivergence,
    proj: GpuProjection,
    correct: GpuCorrect,
    fill: GpuFillVelocity,
    speed: GpuMaxSpeed,
    stats: GpuStats,
    p1: wgpu::Buffer,
    p: wgpu::Buffer,
    staging: wgpu::Buffer,
    face_bytes: [u64; 3],
    cell_bytes: u64,
    /// Simulated time, s, and steps taken.
    pub t: f64,
    pub step: u64,
    /// Max |u_c| (m/s), water volume (m³) and max |∇·u| (1/s) read back after the last step
    /// (at construction: the initial state's, from the host).
    pub max_speed: [f64; 3],
    pub volume: f64,
    pub max_divergence: f64,
    check_every: u32,
    /// PCG iterations of each stage's last solve (sizes the next solve's first batch).
    last_iterations: [u32; 2],
}

impl GpuFluid {
    /// Build the initial state on the host (water boxes, initial velocity) and upload it.
    /// Refused with a clear error: buffers over the device limits.
    pub fn new(ctx: &GpuContext, spec: &FluidSpec) -> Result<GpuFluid> {
        check_limits(spec, &ctx.device.limits())?;
        let host = CpuFluid::new(spec)?;
        let grid = host.grid.clone();
        let device = &ctx.device;
        let mom = GpuMomentum::new(ctx, &grid, spec)?;
        let vof = if host.spec.water == host.spec.air {
            None
        } else {
            Some(GpuVof::with_buffers(ctx, &grid, spec.advection.thinc_beta, mom.phi.clone(), mom.u.clone())?)
        };
        let proj = GpuProjection::new(ctx, host.multigrid(), spec.solver.tolerance, spec.solver.max_iterations)?;
        let (p0, dp) = proj.split_solution();
        let correct = GpuCorrect::new_split(ctx, &grid, &mom.u, p0, dp)?;
        let weights = GpuWeights::new(ctx, &grid, &mom.rho, &correct.w)?;
        let smag = match spec.smagorinsky {
            Some(cs) => Some(GpuSmagorinsky::new(ctx, &grid, spec, cs, &mom.u, &mom.phi, &mom.mu)?),
            None => None,
        };
        let div = GpuDivergence::new(ctx, &grid, &mom.u)?;
        let fill = GpuFillVelocity::new(ctx, &grid, &mom.u)?;
        let speed = GpuMaxSpeed::new(ctx, &grid, &mom.u)?;
        let stats = GpuStats::new(ctx, &grid, &mom.u, &mom.phi)?;
        let cells = grid.cells() as u64;
        let p1 = buffer(device, "fluid.step.p1", cells * 4, STORAGE);
        let p = buffer(device, "fluid.step.p", cells * 4, STORAGE);
        let staging = buffer(
            device,
            "fluid.step.stats readback",
            32,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let face_bytes = [0, 1, 2].map(|c| Field::new(grid.face_dims(c)).data.len() as u64 * 4);
        let mut f = GpuFluid {
            max_speed: host.max_speed(),
            volume: host.water_volume(),
            max_divergence: host.max_divergence(),
            host,
            mom,
            vof,
            weights,
            smag,
            div,
            proj,
            correct,
            fill,
            speed,
            stats,
            p1,
            p,
            staging,
            face_bytes,
            cell_bytes: cells * 4,
            t: 0.0,
            step: 0,
            check_every: spec.solver.check_every,
            last_iterations: [0; 2],
        };
        f.upload(ctx);
        Ok(f)
    }

    /// Upload the host mirror's u, φ and p (p1 = p) to the device, with its time, step count
    /// and statistics (the next Δt follows the uploaded speeds).
    pub fn upload(&mut self, ctx: &GpuContext) {
        self.max_speed = self.host.max_speed();
        self.volume = self.host.water_volume();
        self.max_divergence = self.host.max_divergence();
        let q = &ctx.queue;
        let f32s = |v: &[f64]| -> Vec<f32> { v.iter().map(|&x| x as f32).collect() };
        for c in 0..3 {
            q.write_buffer(&self.mom.u[c], 0, bytemuck::cast_slice(&f32s(&self.host.u[c].data)));
        }
        q.write_buffer(&self.mom.phi, 0, bytemuck::cast_slice(&f32s(&self.host.phi.data)));
        let p = f32s(&self.host.p);
        q.write_buffer(&self.p, 0, bytemuck::cast_slice(&p));
        q.write_buffer(&self.p1, 0, bytemuck::cast_slice(&p));
        self.t = self.host.t;
        self.step = self.host.step;
    }

    /// Read u, φ and p back into the host mirror (with t and the step count) for frames,
    /// probes and comparisons.
    pub fn download(&mut self, ctx: &GpuContext) -> Result<()> {
        let (d, q) = (&ctx.device, &ctx.queue);
        for c in 0..3 {
            let v = util::read_pod::<f32>(d, q, &self.mom.u[c], self.host.u[c].data.len())?;
            for (o, x) in self.host.u[c].data.iter_mut().zip(v) {
                *o = x as f64;
            }
        }
        let v = util::read_pod::<f32>(d, q, &self.mom.phi, self.host.phi.data.len())?;
        for (o, x) in self.host.phi.data.iter_mut().zip(v) {
            *o = x as f64;
        }
        let v = util::read_pod::<f32>(d, q, &self.p, self.host.p.len())?;
        for (o, x) in self.host.p.iter_mut().zip(v) {
            *o = x as f64;
        }
        self.host.t = self.t;
        self.host.step = self.step;
        Ok(())
    }

    fn pass<'e>(enc: &'e mut wgpu::CommandEncoder, label: &'static str) -> wgpu::ComputePass<'e> {
        enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None })
    }

    fn copy_faces(&self, enc: &mut wgpu::CommandEncoder, from: &[wgpu::Buffer; 3], to: &[wgpu::Buffer; 3]) {
        for c in 0..3 {
            enc.copy_buffer_to_buffer(&from[c], 0, &to[c], 0, self.face_bytes[c]);
        }
    }

    /// Iterations recorded with stage `k`'s solve start: the stage's last count less one batch,
    /// so the first readback usually comes just before convergence and the batches after it
    /// overshoot by less than `check_every` (iterations past convergence are no-ops, but not
    /// free on every adapter: lavapipe spends ~75 % of an iteration's time on one).
    fn first_batch(&self, k: usize) -> u32 {
        self.last_iterations[k].saturating_sub(self.check_every)
    }

    /// Advance one step on the device (the order of `CpuFluid::step`; see the module doc),
    /// Δt from the CPU's rule on the max speeds read back after the previous step.
    pub fn step(&mut self, ctx: &GpuContext) -> Result<StepStats> {
        let dt = super::cpu::cap_to_end(self.host.stable_dt_for(self.max_speed), self.host.spec.time.end - self.t);
        self.host.check_fixed_dt(dt, self.max_speed, self.step, self.t)?;
        self.step_dt(ctx, dt)
    }

    /// Advance one step of a given Δt (s): for replaying another run's step sequence (the
    /// GPU-vs-CPU comparisons use the CPU's Δt, so both reach the same times).
    pub fn step_dt(&mut self, ctx: &GpuContext, dt: f64) -> Result<StepStats> {
        let before = self.max_speed;
        let mut st = StepStats { dt, ..Default::default() };
        if let Some(v) = &self.vof {
            v.set_dt(ctx, dt);
        }
        self.mom.set_stage(ctx, dt, 0.0, 1.0);
        self.div.set_dt(ctx, dt);
        self.correct.set_dt(ctx, dt);
        let dev = &ctx.device;
        let cb = self.cell_bytes;
        // stage 1
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.step.stage1") });
        self.copy_faces(&mut enc, &self.mom.u, &self.mom.base);
        {
            let mut pass = Self::pass(&mut enc, "fluid.step.predict1");
            if let Some(v) = &self.vof {
                v.dispatch(&mut pass, self.step);
            }
            self.mom.dispatch_properties(&mut pass);
            self.weights.dispatch(&mut pass);
            if let Some(sm) = &self.smag {
                sm.dispatch(&mut pass);
            }
            self.mom.dispatch(&mut pass, false);
            self.mom.dispatch_stage(&mut pass);
        }
        self.proj.copy_fine_weights(&mut enc, &self.correct.w);
        self.copy_faces(&mut enc, &self.mom.pred, &self.mom.u);
        {
            let mut pass = Self::pass(&mut enc, "fluid.step.rhs1");
            self.proj.dispatch_levels(&mut pass);
            self.fill.dispatch_extrapolate(&mut pass);
            self.fill.dispatch(&mut pass);
            self.div.dispatch(&mut pass, 0);
        }
        enc.copy_buffer_to_buffer(&self.div.b, 0, self.proj.rhs_buffer(), 0, cb);
        enc.copy_buffer_to_buffer(&self.p1, 0, self.proj.solution(), 0, cb);
        st.solves[0] = self.proj.solve_recorded(ctx, enc, self.check_every, self.first_batch(0))?;
        // stage 2 (the stage-1 commands are submitted: the new stage constants apply after them)
        self.mom.set_stage(ctx, dt, 0.5, 0.5);
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.step.stage2") });
        {
            let mut pass = Self::pass(&mut enc, "fluid.step.predict2");
            self.correct.dispatch(&mut pass, 0);
            self.fill.dispatch(&mut pass);
            if let Some(sm) = &self.smag {
                sm.dispatch(&mut pass);
            }
            self.mom.dispatch(&mut pass, false);
            self.mom.dispatch_stage(&mut pass);
        }
        enc.copy_buffer_to_buffer(self.proj.solution(), 0, &self.p1, 0, cb);
        self.copy_faces(&mut enc, &self.mom.pred, &self.mom.u);
        {
            let mut pass = Self::pass(&mut enc, "fluid.step.rhs2");
            self.fill.dispatch_extrapolate(&mut pass);
            self.fill.dispatch(&mut pass);
            self.div.dispatch(&mut pass, 1);
        }
        enc.copy_buffer_to_buffer(&self.div.b, 0, self.proj.rhs_buffer(), 0, cb);
        enc.copy_buffer_to_buffer(&self.p, 0, self.proj.solution(), 0, cb);
        st.solves[1] = self.proj.solve_recorded(ctx, enc, self.check_every, self.first_batch(1))?;
        self.last_iterations = [0, 1].map(|k| st.solves[k].iterations);
        // final correction and statistics
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.step.finish") });
        {
            let mut pass = Self::pass(&mut enc, "fluid.step.correct2");
            self.correct.dispatch(&mut pass, 1);
            self.fill.dispatch(&mut pass);
            self.speed.dispatch(&mut pass);
            self.stats.dispatch(&mut pass);
        }
        enc.copy_buffer_to_buffer(self.proj.solution(), 0, &self.p, 0, cb);
        enc.copy_buffer_to_buffer(&self.speed.result, 0, &self.staging, 0, 16);
        enc.copy_buffer_to_buffer(&self.stats.result, 0, &self.staging, 16, 16);
        ctx.queue.submit([enc.finish()]);
        let bytes = util::map_read(dev, &self.staging, 32)?;
        self.max_speed = GpuMaxSpeed::decode(&bytes[..16]);
        let (vol, div) = self.stats.decode(&bytes[16..32]);
        self.volume = vol;
        self.max_divergence = div;
        self.t += dt;
        self.step += 1;
        if let Some(c) = (0..3).find(|&c| !self.max_speed[c].is_finite()) {
            return Err(Error::BlowUp {
                step: self.step,
                sphere: None,
                what: format!("fluid (GPU): non-finite velocity component {c} at t = {:.6e} s", self.t),
            });
        }
        self.host.check_speed(before, self.max_speed, self.step, self.t)?;
        Ok(st)
    }
}
