//! The full fluid step on the GPU ([`GpuFluid`]): the kernels of [`super::FluidPipelines`]
//! recorded on the buffer set [`super::FluidBuffers`] in the order of `CpuFluid::step` (the
//! reference; `tests/fluid_gpu_step.rs` compares them). Buffer names are those of
//! [`super::buffers`].
//!
//! One step, as recorded (three submits plus the PCG batches; the host reads back only the
//! 64-byte CG scalars between batches and 64 bytes of statistics at the end; each solve's
//! first batch is recorded with its start, one batch shorter than the stage's last solve, so
//! a typical solve costs two or three round trips):
//! 1. host: Δt from the max speeds read back at the end of the previous step
//!    (`CpuFluid::stable_dt_for`, the CPU's rule), written into the parameter blocks.
//! 2. copy `u` → `ubase`; pass `predict1`: VOF (r `u`, rw `phi`; skipped for one phase),
//!    `properties` (r `phi` → w `rho`, `mu`), `weights` (r `rho`, `solid` → w `w`), optional
//!    Smagorinsky (r `u`, `phi` → w `mu`, its ghosts), `rhs` (r `u`, `rho`, `mu` → w `f`),
//!    `stage` 1 (→ w `pred`); copy `w` → `mg_w` level 0, `pred` → `u`; pass `rhs1`: MG
//!    diagonals and coarse weights, outflow extrapolation and ghost fill of `u`, `divergence`
//!    (τ = Δt) → `div`; copy `div` → `mg_b`, `guess1` → `pcg_sol`; MG-PCG.
//! 3. pass `predict2`: `correct` (τ = Δt; r `pcg_base` + `pcg_delta`, rw `u`), ghost fill,
//!    optional Smagorinsky, `rhs` (r `u` = u⁽¹⁾), `stage` 2 (½ `ubase` + ½(`u` + Δt `f`) →
//!    `pred`); copy `pcg_sol` → `guess1`, `pred` → `u`; pass `rhs2`: extrapolation, ghost
//!    fill, `divergence` (τ = Δt/2); copy `div` → `mg_b`, `guess2` → `pcg_sol`; MG-PCG.
//! 4. pass `correct2`: `correct` (τ = Δt/2), ghost fill, max speed (r `u` → `smax`),
//!    statistics (r `u`, `phi`, `solid` → `stats_out`); copy `pcg_sol` → `guess2`, `smax`,
//!    `stats_out` and `bflux` (the VOF's water in and out through the sides) → staging; read
//!    64 bytes; the host adds `bflux` to `host.boundary_flux` in f64.
//!
//! A coupled step ([`GpuFluid::step_coupled`], set built by [`GpuFluid::new_coupled`], called
//! by `coupling::gpu::GpuCoupled` after the impose): first [`GpuFluid::project_velocity`]
//! (ghost fill, properties, weights, MG levels, divergence τ = Δt, MG-PCG from `guess1` into
//! `guess1`, correction, ghost fill: `CpuFluid::project_velocity`), then 2–4 above with the
//! mixture entry `properties_mixture` (r `phi`, `alpha_p`, `rho_p`) in place of `properties`.

use super::{FluidBuffers, FluidPipelines, SpeedKernel};
use crate::error::{Error, Result};
use crate::fluid::case::FluidSpec;
use crate::fluid::cpu::{self, CpuFluid, StepStats};
use crate::fluid::grid::Side;
use crate::gpu::util;
use crate::gpu::GpuContext;

/// Storage buffers of the GPU fluid for `spec`, bytes, by name (the largest of each kind),
/// computed without allocating: for the adapter-limit check.
pub fn buffer_sizes(spec: &FluidSpec) -> Vec<(&'static str, u64)> {
    let n = spec.cells;
    let sides = spec.boundaries.sides();
    let periodic = [0, 1, 2].map(|a| sides[a][0] == Side::Periodic);
    let padded = |d: [usize; 3]| -> u64 { d.iter().map(|&x| (x + 2 * crate::fluid::grid::G) as u64).product() };
    let face = |d: [usize; 3], a: usize| {
        let mut e = d;
        e[a] += 1;
        e
    };
    let compact = |d: [usize; 3]| -> u64 { d.iter().map(|&x| x as u64).product() };
    let levels = crate::fluid::mg::level_extents(n, periodic);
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

/// Refuse what the GPU fluid step does not implement (exit 2, naming `file`'s field and the
/// fix): the implicit viscous scheme runs on the CPU path only so far.
pub fn check_supported(spec: &FluidSpec, file: &std::path::Path) -> Result<()> {
    if spec.solver.viscous == crate::fluid::case::ViscousScheme::Implicit {
        return Err(Error::case(
            file,
            "fluid.solver.viscous",
            "\"implicit\" runs on the CPU path only (the GPU fluid step steps viscosity explicitly): \
             use --backend cpu, or \"explicit\" (the default) for the GPU",
        ));
    }
    Ok(())
}

/// The GPU fluid state: the buffer set and the kernels bound to it once, plus a host mirror
/// (a [`CpuFluid`] holding the grid, the case and the fields last downloaded).
pub struct GpuFluid {
    /// Host mirror: grid, spec and the fields of the last [`GpuFluid::download`].
    pub host: CpuFluid,
    pub buffers: FluidBuffers,
    pub pipelines: FluidPipelines,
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
    /// Coupled step: the properties use the particle cells `alpha_p`, `rho_p` (the mixture of
    /// `CpuFluid::mixture`); false in a water-only run (the `properties` pass, unchanged bits).
    particles: bool,
    /// PCG iterations of the last [`GpuFluid::project_velocity`] solve.
    last_project_iterations: u32,
}

impl GpuFluid {
    /// Build the initial state on the host (water boxes, initial velocity) and upload it.
    /// Refused with a clear error: buffers over the device limits.
    pub fn new(ctx: &GpuContext, spec: &FluidSpec) -> Result<GpuFluid> {
        GpuFluid::build(ctx, spec, false)
    }

    /// [`GpuFluid::new`] for a coupled step: the particle cells `alpha_p`, `rho_p` allocated
    /// and used by the properties ([`GpuFluid::set_particles`] on).
    pub fn new_coupled(ctx: &GpuContext, spec: &FluidSpec) -> Result<GpuFluid> {
        GpuFluid::build(ctx, spec, true)
    }

    fn build(ctx: &GpuContext, spec: &FluidSpec, particles: bool) -> Result<GpuFluid> {
        check_supported(spec, std::path::Path::new("<fluid spec>"))?;
        check_limits(spec, &ctx.device.limits())?;
        let host = CpuFluid::new(spec)?;
        let buffers = FluidBuffers::with_particles(&ctx.device, &host.grid, spec, host.multigrid(), particles);
        let two_phase = host.spec.free_surface();
        let pipelines = FluidPipelines::new(&ctx.device, &buffers, two_phase)?;
        let mut f = GpuFluid {
            max_speed: host.max_speed(),
            volume: host.water_volume(),
            max_divergence: host.max_divergence(),
            host,
            buffers,
            pipelines,
            t: 0.0,
            step: 0,
            check_every: spec.solver.check_every,
            last_iterations: [0; 2],
            particles,
            last_project_iterations: 0,
        };
        f.upload(ctx);
        Ok(f)
    }

    /// Upload the host mirror's u, φ and p (both guesses = p) to the device, with its time,
    /// step count and statistics (the next Δt follows the uploaded speeds).
    pub fn upload(&mut self, ctx: &GpuContext) {
        self.max_speed = self.host.max_speed();
        self.volume = self.host.water_volume();
        self.max_divergence = self.host.max_divergence();
        let q = &ctx.queue;
        let b = &self.buffers;
        let f32s = |v: &[f64]| -> Vec<f32> { v.iter().map(|&x| x as f32).collect() };
        for c in 0..3 {
            q.write_buffer(&b.u[c], 0, bytemuck::cast_slice(&f32s(&self.host.u[c].data)));
        }
        q.write_buffer(&b.phi, 0, bytemuck::cast_slice(&f32s(&self.host.phi.data)));
        let p = f32s(&self.host.p);
        q.write_buffer(&b.guess2, 0, bytemuck::cast_slice(&p));
        q.write_buffer(&b.guess1, 0, bytemuck::cast_slice(&p));
        self.t = self.host.t;
        self.step = self.host.step;
    }

    /// Read u, φ and p back into the host mirror (with t and the step count) for frames,
    /// probes and comparisons.
    pub fn download(&mut self, ctx: &GpuContext) -> Result<()> {
        let (d, q) = (&ctx.device, &ctx.queue);
        let b = &self.buffers;
        let back = |buf: &wgpu::Buffer, out: &mut [f64]| -> Result<()> {
            let v = util::read_pod::<f32>(d, q, buf, out.len())?;
            for (o, x) in out.iter_mut().zip(v) {
                *o = x as f64;
            }
            Ok(())
        };
        for c in 0..3 {
            back(&b.u[c], &mut self.host.u[c].data)?;
        }
        back(&b.phi, &mut self.host.phi.data)?;
        back(&b.guess2, &mut self.host.p)?;
        self.host.t = self.t;
        self.host.step = self.step;
        Ok(())
    }

    fn pass<'e>(enc: &'e mut wgpu::CommandEncoder, label: &'static str) -> wgpu::ComputePass<'e> {
        enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None })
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
        let dt = cpu::cap_to_end(self.host.stable_dt_for(self.max_speed), self.host.spec.time.end - self.t);
        self.host.check_fixed_dt(dt, self.max_speed, self.step, self.t)?;
        self.step_dt(ctx, dt)
    }

    /// Stage 1 up to its solve: VOF, properties, weights, eddy viscosity, F(uⁿ), the
    /// prediction, the multigrid levels, boundary fill and the divergence.
    fn record_stage1(&self, enc: &mut wgpu::CommandEncoder, after_vof: Option<&dyn Fn(&mut wgpu::ComputePass<'_>)>) {
        let (b, k) = (&self.buffers, &self.pipelines);
        b.copy_faces(enc, &b.u, &b.ubase);
        {
            let mut pass = Self::pass(enc, "fluid.step.predict1");
            if let Some(v) = &k.vof {
                v.dispatch(&mut pass, &k.fill, self.step);
                if let Some(f) = after_vof {
                    f(&mut pass);
                    k.fill.dispatch_phi(&mut pass);
                }
            }
            self.record_properties(&mut pass);
            k.weights.dispatch(&mut pass);
            self.record_eddy_viscosity(&mut pass);
            self.record_rhs(&mut pass);
            k.momentum.dispatch_stage(&mut pass);
        }
        b.solver.copy_fine_weights(enc, &b.w);
        b.copy_faces(enc, &b.pred, &b.u);
        {
            let mut pass = Self::pass(enc, "fluid.step.rhs1");
            k.mg.dispatch_levels(&mut pass);
            k.fillu.dispatch_extrapolate(&mut pass);
            k.fillu.dispatch(&mut pass);
            k.divergence.dispatch(&mut pass, 0);
        }
        self.record_solve_inputs(enc, &b.guess1);
    }

    /// Stage 2 up to its solve: correction of stage 1, F(u⁽¹⁾), the RK combination, boundary
    /// fill and the divergence.
    fn record_stage2(&self, enc: &mut wgpu::CommandEncoder) {
        let (b, k) = (&self.buffers, &self.pipelines);
        {
            let mut pass = Self::pass(enc, "fluid.step.predict2");
            k.correct.dispatch(&mut pass, 0);
            k.fillu.dispatch(&mut pass);
            self.record_eddy_viscosity(&mut pass);
            self.record_rhs(&mut pass);
            k.momentum.dispatch_stage(&mut pass);
        }
        enc.copy_buffer_to_buffer(&b.solver.sol, 0, &b.guess1, 0, b.cells * 4);
        b.copy_faces(enc, &b.pred, &b.u);
        {
            let mut pass = Self::pass(enc, "fluid.step.rhs2");
            k.fillu.dispatch_extrapolate(&mut pass);
            k.fillu.dispatch(&mut pass);
            k.divergence.dispatch(&mut pass, 1);
        }
        self.record_solve_inputs(enc, &b.guess2);
    }

    /// The final correction, ghost fill and the statistics, copied to the staging buffer.
    fn record_finish(&self, enc: &mut wgpu::CommandEncoder) {
        let (b, k) = (&self.buffers, &self.pipelines);
        {
            let mut pass = Self::pass(enc, "fluid.step.correct2");
            k.correct.dispatch(&mut pass, 1);
            k.fillu.dispatch(&mut pass);
            k.speed.dispatch(&mut pass);
            k.stats.dispatch(&mut pass);
        }
        enc.copy_buffer_to_buffer(&b.solver.sol, 0, &b.guess2, 0, b.cells * 4);
        enc.copy_buffer_to_buffer(&b.smax, 0, &b.staging, 0, 16);
        enc.copy_buffer_to_buffer(&b.stats_out, 0, &b.staging, 16, 16);
        enc.copy_buffer_to_buffer(&b.bflux, 0, &b.staging, 32, 32);
    }

    /// ρ, μ from φ and the particle cells (`properties_mixture`; a coupled set): the coupled
    /// step records it before `impose` to weigh the faces with the new fractions (the step's
    /// own properties pass then gives the same bits again). Twin of
    /// [`cpu::CpuFluid::refresh_properties`].
    pub fn record_refresh_properties(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.record_properties(pass);
    }

    /// F(u): with the particle cells the coupled step's `rhs_mixture` (the advective term
    /// weighted by the fluid's share of the face density, as `CpuFluid::rhs`), else `rhs`.
    fn record_rhs(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.particles {
            self.pipelines.momentum.dispatch_rhs_mixture(pass);
        } else {
            self.pipelines.momentum.dispatch_rhs(pass);
        }
    }

    /// ρ, μ: the water–air mixture of φ, or with the particle cells in a coupled step.
    fn record_properties(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.particles {
            self.pipelines.momentum.dispatch_properties_mixture(pass);
        } else {
            self.pipelines.momentum.dispatch_properties(pass);
        }
    }

    /// Use the particle cells `alpha_p`, `rho_p` of [`FluidBuffers`] in the properties of the
    /// next passes (a coupled run; the caller keeps them current), or not. Only a set built by
    /// [`GpuFluid::new_coupled`] has them: on a water-only set `on` is ignored.
    pub fn set_particles(&mut self, on: bool) {
        self.particles = on && self.buffers.alpha_p.size() >= self.buffers.padded_cells * 4;
    }

    /// Whether the properties use the particle cells.
    pub fn particles(&self) -> bool {
        self.particles
    }

    /// φ ← min(φ, 1 − α_p) in every padded cell, ghosts refilled (`alpha_pad`: the padded
    /// particle fraction read back from the device): the start of a coupled run, through the
    /// host mirror's `CpuFluid::displace_water` (download, the CPU's rule, upload; f32 → f64 →
    /// f32 is exact).
    pub fn displace_water(&mut self, ctx: &GpuContext, alpha_pad: &[f64]) -> Result<()> {
        self.download(ctx)?;
        let p = cpu::ParticleCells { alpha: alpha_pad.to_vec(), rho_p: vec![0.0; alpha_pad.len()] };
        self.host.displace_water(&p);
        let (t, step) = (self.t, self.step);
        self.upload(ctx);
        (self.t, self.step) = (t, step);
        Ok(())
    }

    /// Project the current `u` (its ghosts refilled first) with τ = `dt` (s) and the properties
    /// of the current φ and particle cells, into the stage-1 guess `guess1` (warm start and
    /// result): twin of `CpuFluid::project_velocity`, the coupled step's projection of the
    /// imposed field before the VOF moves φ.
    pub fn project_velocity(&mut self, ctx: &GpuContext, dt: f64) -> Result<crate::fluid::mg::SolveStats> {
        let (b, k) = (&self.buffers, &self.pipelines);
        b.set_dt(ctx, dt);
        let dev = &ctx.device;
        let encoder = |label| dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        let mut enc = encoder("fluid.project");
        {
            let mut pass = Self::pass(&mut enc, "fluid.project.rhs");
            k.fillu.dispatch(&mut pass);
            self.record_properties(&mut pass);
            k.weights.dispatch(&mut pass);
        }
        b.solver.copy_fine_weights(&mut enc, &b.w);
        {
            let mut pass = Self::pass(&mut enc, "fluid.project.levels");
            k.mg.dispatch_levels(&mut pass);
            k.divergence.dispatch(&mut pass, 0);
        }
        self.record_solve_inputs(&mut enc, &b.guess1);
        let first = self.last_project_iterations.saturating_sub(self.check_every);
        let st = k.pcg.solve_recorded(&k.mg, ctx, &b.solver, enc, self.check_every, first)?;
        let mut enc = encoder("fluid.project.correct");
        {
            let mut pass = Self::pass(&mut enc, "fluid.project.correct");
            k.correct.dispatch(&mut pass, 0);
            k.fillu.dispatch(&mut pass);
        }
        enc.copy_buffer_to_buffer(&b.solver.sol, 0, &b.guess1, 0, b.cells * 4);
        ctx.queue.submit([enc.finish()]);
        self.last_project_iterations = st.iterations;
        Ok(st)
    }

    /// The fluid part of a coupled step of `dt` (s) after the impose, in the CPU's order
    /// (`CpuCoupled::fluid_step`): [`GpuFluid::project_velocity`], then the VOF with that field
    /// and the flow (mixture properties when [`GpuFluid::set_particles`] is on, weights, RK2
    /// predictor, two projections). `speed`: the face speeds (with the bodies') Δt was chosen
    /// from, for the speed guard.
    /// `after_vof`: passes the coupling records between the VOF and the properties (the
    /// refill of the bodies' φ hole); φ's ghost fill runs after them.
    pub fn step_coupled(
        &mut self,
        ctx: &GpuContext,
        dt: f64,
        speed: [f64; 3],
        after_vof: Option<&dyn Fn(&mut wgpu::ComputePass<'_>)>,
    ) -> Result<StepStats> {
        self.project_velocity(ctx, dt)?;
        self.step_checked(ctx, dt, speed, after_vof)
    }

    /// Record φ's ghost fill (after a coupling pass rewrote φ's cells).
    pub fn record_fill_phi(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.pipelines.fill.dispatch_phi(pass);
    }

    /// Smagorinsky μ and its ghosts (when the case has a constant).
    fn record_eddy_viscosity(&self, pass: &mut wgpu::ComputePass<'_>) {
        if let Some(sm) = &self.pipelines.smagorinsky {
            sm.dispatch(pass);
            self.pipelines.fill.dispatch_mu(pass);
        }
    }

    /// Copy `div` → the solver's right-hand side and `guess` → its initial guess.
    fn record_solve_inputs(&self, enc: &mut wgpu::CommandEncoder, guess: &wgpu::Buffer) {
        let b = &self.buffers;
        enc.copy_buffer_to_buffer(&b.div, 0, &b.solver.b, 0, b.cells * 4);
        enc.copy_buffer_to_buffer(guess, 0, &b.solver.sol, 0, b.cells * 4);
    }

    /// Advance one step of a given Δt (s): for replaying another run's step sequence (the
    /// GPU-vs-CPU comparisons use the CPU's Δt, so both reach the same times).
    pub fn step_dt(&mut self, ctx: &GpuContext, dt: f64) -> Result<StepStats> {
        self.step_checked(ctx, dt, self.max_speed, None)
    }

    /// [`GpuFluid::step_dt`] with the speeds `before` (m/s) the speed guard compares with.
    /// `after_vof` as in [`GpuFluid::step_coupled`].
    fn step_checked(
        &mut self,
        ctx: &GpuContext,
        dt: f64,
        before: [f64; 3],
        after_vof: Option<&dyn Fn(&mut wgpu::ComputePass<'_>)>,
    ) -> Result<StepStats> {
        let mut st = StepStats { dt, ..Default::default() };
        let (b, k) = (&self.buffers, &self.pipelines);
        b.set_dt(ctx, dt);
        b.set_stage(ctx, dt, 0.0, 1.0);
        let dev = &ctx.device;
        let encoder = |label| dev.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        let mut enc = encoder("fluid.step.stage1");
        self.record_stage1(&mut enc, after_vof);
        st.solves[0] = k.pcg.solve_recorded(&k.mg, ctx, &b.solver, enc, self.check_every, self.first_batch(0))?;
        // stage 2 (the stage-1 commands are submitted: the new stage constants apply after them)
        b.set_stage(ctx, dt, 0.5, 0.5);
        let mut enc = encoder("fluid.step.stage2");
        self.record_stage2(&mut enc);
        st.solves[1] = k.pcg.solve_recorded(&k.mg, ctx, &b.solver, enc, self.check_every, self.first_batch(1))?;
        let mut enc = encoder("fluid.step.finish");
        self.record_finish(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let bytes = util::map_read(dev, &b.staging, super::buffers::STAGING_BYTES)?;
        self.max_speed = SpeedKernel::decode(&bytes[..16]);
        let (vol, div) = k.stats.decode(&bytes[16..32]);
        if let Some(v) = &k.vof {
            let bf = v.decode_boundary(&bytes[32..64]);
            self.host.boundary_flux.inward += bf.inward;
            self.host.boundary_flux.outward += bf.outward;
        }
        self.last_iterations = [0, 1].map(|k| st.solves[k].iterations);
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

/// Checkpoints ([`crate::checkpoint`]): every storage buffer whole, the host mirror (its
/// fields as of the last download and its speed bound: the next Δt and its check read it),
/// time, step, the statistics read back after the last step and the solver's batch sizes.
impl GpuFluid {
    pub fn save_state(&self, ctx: &GpuContext, e: &mut crate::checkpoint::Enc) -> Result<()> {
        e.tag("fluid.gpu");
        let list = self.buffers.state_buffers();
        let named: Vec<(&str, &wgpu::Buffer)> = list.iter().map(|(n, b)| (n.as_str(), *b)).collect();
        crate::checkpoint::save_buffers(e, &ctx.device, &ctx.queue, &named)?;
        self.host.save_state(e);
        e.f64(self.t);
        e.u64(self.step);
        e.f64s(&self.max_speed);
        e.f64(self.volume);
        e.f64(self.max_divergence);
        e.pods(&self.last_iterations);
        e.u32(self.last_project_iterations);
        Ok(())
    }

    /// Restore what [`Self::save_state`] wrote (into a fluid built from the same case).
    pub fn load_state(&mut self, ctx: &GpuContext, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("fluid.gpu")?;
        let list = self.buffers.state_buffers();
        let named: Vec<(&str, &wgpu::Buffer)> = list.iter().map(|(n, b)| (n.as_str(), *b)).collect();
        crate::checkpoint::load_buffers(d, &ctx.queue, &named)?;
        self.host.load_state(d)?;
        self.t = d.f64()?;
        self.step = d.u64()?;
        let s = d.f64s()?;
        self.max_speed = s.as_slice().try_into().map_err(|_| d.corrupt("max speeds: 3 expected"))?;
        self.volume = d.f64()?;
        self.max_divergence = d.f64()?;
        let it: Vec<u32> = d.pods()?;
        self.last_iterations = it.as_slice().try_into().map_err(|_| d.corrupt("solver batches: 2 expected"))?;
        self.last_project_iterations = d.u32()?;
        util::wait(&ctx.device)
    }
}
