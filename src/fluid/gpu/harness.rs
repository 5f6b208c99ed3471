//! Test harness around single fluid kernels: upload host fields (f64 → f32, the layouts the
//! CPU holds), record one kernel's passes, read the result back. The kernels themselves know
//! nothing of this; the tests (`tests/fluid_gpu*.rs`) compare the results with the CPU twins.
//! Every method submits and waits; none is on the step's path.

use super::buffers::{FluidBuffers, SolverBuffers};
use super::{FluidPipelines, MgKernel, PcgKernel, SpeedKernel};
use crate::error::{Error, Result};
use crate::fluid::cpu::CpuFluid;
use crate::fluid::grid::Field;
use crate::fluid::mg::{Multigrid, SolveStats};
use crate::gpu::util;
use crate::gpu::GpuContext;

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// Record `body` into one compute pass labelled `label` and submit it.
fn submit(ctx: &GpuContext, label: &str, body: impl FnOnce(&mut wgpu::ComputePass<'_>)) {
    let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
    {
        let mut pass =
            enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
        body(&mut pass);
    }
    ctx.queue.submit([enc.finish()]);
}

/// The fluid buffer set and every kernel (VOF included) for the grid and case of a CPU fluid.
pub struct Kernels {
    pub buffers: FluidBuffers,
    pub pipelines: FluidPipelines,
}

impl Kernels {
    pub fn new(ctx: &GpuContext, f: &CpuFluid) -> Result<Kernels> {
        let buffers = FluidBuffers::new(&ctx.device, &f.grid, &f.spec, f.multigrid());
        let pipelines = FluidPipelines::new(&ctx.device, &buffers, true)?;
        Ok(Kernels { buffers, pipelines })
    }

    /// Upload padded φ and the padded face velocities (ghosts as given).
    pub fn upload(&self, ctx: &GpuContext, phi: &Field, u: &[Field; 3]) {
        ctx.queue.write_buffer(&self.buffers.phi, 0, bytemuck::cast_slice(&f32s(&phi.data)));
        self.upload_u(ctx, u);
    }

    /// Upload the padded face velocities into `u0..2`.
    pub fn upload_u(&self, ctx: &GpuContext, u: &[Field; 3]) {
        for c in 0..3 {
            ctx.queue.write_buffer(&self.buffers.u[c], 0, bytemuck::cast_slice(&f32s(&u[c].data)));
        }
    }

    fn read_faces(&self, ctx: &GpuContext, bufs: &[wgpu::Buffer; 3]) -> Result<[Vec<f32>; 3]> {
        let mut out: [Vec<f32>; 3] = Default::default();
        for c in 0..3 {
            out[c] = util::read_pod::<f32>(&ctx.device, &ctx.queue, &bufs[c], self.buffers.face_len[c])?;
        }
        Ok(out)
    }

    /// The padded face velocities `u0..2`.
    pub fn read_u(&self, ctx: &GpuContext) -> Result<[Vec<f32>; 3]> {
        self.read_faces(ctx, &self.buffers.u)
    }

    /// Upload φ and u, compute ρ, μ and F; F per component (padded; 0 on faces not updated).
    pub fn rhs(&self, ctx: &GpuContext, phi: &Field, u: &[Field; 3]) -> Result<[Vec<f32>; 3]> {
        self.upload(ctx, phi, u);
        let m = &self.pipelines.momentum;
        submit(ctx, "fluid.momentum.rhs", |p| {
            m.dispatch_properties(p);
            m.dispatch_rhs(p);
        });
        self.read_faces(ctx, &self.buffers.f)
    }

    /// Upload φ, u and (stage 2) the base uⁿ; the prediction `sa·base + sb·(u + Δt F)` with
    /// (sa, sb) = (0, 1) without a base, (½, ½) with one (padded; ghosts not written).
    pub fn predict(
        &self,
        ctx: &GpuContext,
        phi: &Field,
        u: &[Field; 3],
        base: Option<&[Field; 3]>,
        dt: f64,
    ) -> Result<[Vec<f32>; 3]> {
        self.upload(ctx, phi, u);
        let b = &self.buffers;
        if let Some(base) = base {
            for c in 0..3 {
                ctx.queue.write_buffer(&b.ubase[c], 0, bytemuck::cast_slice(&f32s(&base[c].data)));
            }
            b.set_stage(ctx, dt, 0.5, 0.5);
        } else {
            b.set_stage(ctx, dt, 0.0, 1.0);
        }
        let m = &self.pipelines.momentum;
        submit(ctx, "fluid.momentum.predict", |p| {
            m.dispatch_properties(p);
            m.dispatch_rhs(p);
            m.dispatch_stage(p);
        });
        self.read_faces(ctx, &b.pred)
    }

    /// Max |u_c| over the updated faces of the velocities in `u0..2`, m/s.
    pub fn max_speed(&self, ctx: &GpuContext) -> Result<[f64; 3]> {
        submit(ctx, "fluid.speed.max", |p| self.pipelines.speed.dispatch(p));
        let bytes = util::read_buffer(&ctx.device, &ctx.queue, &self.buffers.smax, 0, 16)?;
        Ok(SpeedKernel::decode(&bytes))
    }

    /// The projection's right-hand side of RK stage `stage` with step `dt` from `u0..2`
    /// (compact cells).
    pub fn divergence(&self, ctx: &GpuContext, dt: f64, stage: usize) -> Result<Vec<f32>> {
        self.buffers.set_dt(ctx, dt);
        submit(ctx, "fluid.divergence", |p| self.pipelines.divergence.dispatch(p, stage));
        util::read_pod::<f32>(&ctx.device, &ctx.queue, &self.buffers.div, self.buffers.cells as usize)
    }

    /// Upload the fine face weights (compact per component, as `Multigrid::set_weights` takes
    /// them) into `w0..2`.
    pub fn set_weights(&self, ctx: &GpuContext, w: &[Vec<f64>; 3]) -> Result<()> {
        for c in 0..3 {
            if w[c].len() as u64 != self.buffers.faces[c] {
                return Err(Error::Other(format!("fluid GPU harness: weights of component {c} have the wrong size")));
            }
            ctx.queue.write_buffer(&self.buffers.w[c], 0, bytemuck::cast_slice(&f32s(&w[c])));
        }
        Ok(())
    }

    /// Set the pressure the correction reads (compact cells): p₀ = 0, δ = `p`.
    pub fn set_pressure(&self, ctx: &GpuContext, p: &[f32]) {
        let s = &self.buffers.solver;
        ctx.queue.write_buffer(&s.base, 0, bytemuck::cast_slice(&vec![0.0f32; p.len()]));
        ctx.queue.write_buffer(&s.delta, 0, bytemuck::cast_slice(p));
    }

    /// Correct `u0..2` now with step `dt` in RK stage `stage`.
    pub fn correct(&self, ctx: &GpuContext, dt: f64, stage: usize) -> Result<()> {
        self.buffers.set_dt(ctx, dt);
        submit(ctx, "fluid.correct", |p| self.pipelines.correct.dispatch(p, stage));
        util::wait(&ctx.device)
    }

    /// Fill the ghosts and boundary faces of `u0..2` now.
    pub fn fill_velocity(&self, ctx: &GpuContext) -> Result<()> {
        submit(ctx, "fluid.fill_velocity", |p| self.pipelines.fillu.dispatch(p));
        util::wait(&ctx.device)
    }

    /// Zero `mask0..2`, rerun the mask passes on `solid` and read the masks back (compact faces).
    pub fn masks(&self, ctx: &GpuContext) -> Result<[Vec<u32>; 3]> {
        let b = &self.buffers;
        for c in 0..3 {
            ctx.queue.write_buffer(&b.mask[c], 0, bytemuck::cast_slice(&vec![0u32; b.faces[c] as usize]));
        }
        submit(ctx, "fluid.weights.masks", |p| self.pipelines.weights.dispatch_masks(p));
        let mut out: [Vec<u32>; 3] = Default::default();
        for c in 0..3 {
            out[c] = util::read_pod::<u32>(&ctx.device, &ctx.queue, &b.mask[c], b.faces[c] as usize)?;
        }
        Ok(out)
    }

    /// Advect φ (padded, as the CPU holds it) by face velocities `u` (ghosts filled) over `dt`
    /// in the sweep order of `step`; the padded φ after the step.
    pub fn advect(&self, ctx: &GpuContext, phi: &Field, u: &[Field; 3], dt: f64, step: u64) -> Result<Vec<f32>> {
        self.upload(ctx, phi, u);
        self.buffers.set_dt(ctx, dt);
        let k = &self.pipelines;
        let vof = k.vof.as_ref().ok_or_else(|| Error::Gpu("fluid GPU harness: no VOF kernel".into()))?;
        submit(ctx, "fluid.vof.advect", |p| vof.dispatch(p, &k.fill, step));
        util::read_pod::<f32>(&ctx.device, &ctx.queue, &self.buffers.phi, self.buffers.padded_cells as usize)
    }
}

/// The MG-PCG pressure solver alone, for one multigrid hierarchy.
pub struct Projection {
    pub buffers: SolverBuffers,
    pub mg: MgKernel,
    pub pcg: PcgKernel,
}

impl Projection {
    /// Buffers and kernels for the hierarchy of `mg`, tolerance `tol`, at most `max_it`.
    pub fn new(ctx: &GpuContext, mg: &Multigrid, tol: f64, max_it: u32) -> Result<Projection> {
        let buffers = SolverBuffers::new(&ctx.device, mg, tol, max_it);
        let mg = MgKernel::new(&ctx.device, &buffers)?;
        let pcg = PcgKernel::new(&ctx.device, &buffers)?;
        Ok(Projection { buffers, mg, pcg })
    }

    /// Upload the fine face weights (level-0 layout of [`Multigrid::set_weights`]) and build
    /// every coarse level's weights and all diagonals on the device.
    pub fn set_weights(&self, ctx: &GpuContext, w: &[Vec<f64>; 3]) -> Result<()> {
        let s = &self.buffers;
        for a in 0..3 {
            if w[a].len() != super::faces(s.n0, a) {
                return Err(Error::Other(format!("fluid GPU: weights of axis {a} have the wrong size")));
            }
            ctx.queue.write_buffer(&s.w, (s.woff0[a] * 4) as u64, bytemuck::cast_slice(&f32s(&w[a])));
        }
        submit(ctx, "fluid.mg.weights", |p| self.mg.dispatch_levels(p));
        Ok(())
    }

    /// Solve A p = b from the initial guess `x0`, checking convergence every `check_every`
    /// iterations: p and the statistics (relative residual from the device's f32 reductions).
    pub fn solve(&self, ctx: &GpuContext, b: &[f64], x0: &[f64], check_every: u32) -> Result<(Vec<f32>, SolveStats)> {
        let s = &self.buffers;
        if b.len() != s.cells || x0.len() != s.cells {
            return Err(Error::Other("fluid GPU: right-hand side of the wrong size".into()));
        }
        ctx.queue.write_buffer(&s.b, 0, bytemuck::cast_slice(&f32s(b)));
        ctx.queue.write_buffer(&s.sol, 0, bytemuck::cast_slice(&f32s(x0)));
        ctx.queue.write_buffer(
            s.get("pcg").ok_or_else(|| Error::Gpu("fluid GPU: no pcg block".into()))?,
            0,
            bytemuck::bytes_of(&s.params),
        );
        let enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.pcg.start") });
        let stats = self.pcg.solve_recorded(&self.mg, ctx, s, enc, check_every, 0)?;
        let sol = util::read_pod::<f32>(&ctx.device, &ctx.queue, &s.sol, s.cells)?;
        Ok((sol, stats))
    }
}
