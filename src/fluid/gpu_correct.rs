//! GPU face correction of the projection ([`GpuCorrect`], kernel `shaders/fluid/correct.wgsl`):
//! u_f −= (τ/h) w_f Δp on three padded face-velocity buffers and a compact pressure buffer
//! bound at construction; twin of the correction loop in `CpuFluid::project`. The fine face
//! weights are uploaded with [`GpuCorrect::set_weights`] (the same values the multigrid's fine
//! level gets); one parameter buffer per component and RK stage (τ = Δt, Δt/2).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::grid::Grid;
use super::gpu::{assemble, WG_FLUID};
use crate::error::{Error, Result};
use crate::gpu::util::{self, buffer, buffer_init, groups_2d, Entry, STORAGE};
use crate::gpu::GpuContext;

/// Twin of WGSL `Correct`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct CorrectParams {
    /// Cells per axis, .w = face component.
    pub n: [u32; 4],
    /// Face extents of the component, .w = face count.
    pub fd: [u32; 4],
    /// h, τ, periodic flag, 0.
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<CorrectParams>() == 48);

const UNIFORM: wgpu::BufferUsages = wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);

/// The correction kernel: entries per (RK stage, component).
pub struct GpuCorrect {
    entry: [[Entry; 3]; 2],
    params: [[wgpu::Buffer; 3]; 2],
    base: [CorrectParams; 3],
    /// Fine face weights per component (compact face arrays).
    pub w: [wgpu::Buffer; 3],
    faces: [u64; 3],
    max_dim: u32,
}

impl GpuCorrect {
    /// `u`: padded face velocities; `p`: compact pressure (one f32 per cell).
    pub fn new(ctx: &GpuContext, grid: &Grid, u: &[wgpu::Buffer; 3], p: &wgpu::Buffer) -> Result<GpuCorrect> {
        let zero = buffer(&ctx.device, "fluid.correct.p0 (zero)", grid.cells().max(1) as u64 * 4, STORAGE);
        Self::new_split(ctx, grid, u, &zero, p)
    }

    /// As [`GpuCorrect::new`] with p = `p0` + `dp` (compact, f32 each; the solver's initial
    /// guess and increment, [`super::gpu::GpuProjection::split_solution`]): Δp is taken as
    /// Δp0 + Δdp, the gradient of the unrounded sum.
    pub fn new_split(
        ctx: &GpuContext,
        grid: &Grid,
        u: &[wgpu::Buffer; 3],
        p0: &wgpu::Buffer,
        p: &wgpu::Buffer,
    ) -> Result<GpuCorrect> {
        let device = &ctx.device;
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let src = assemble("correct.wgsl")?;
        let m = util::compile_source(device, "shaders/fluid/correct.wgsl", &src)?;
        let n = grid.n.map(|x| x as u32);
        let mut faces = [0u64; 3];
        let base = [0, 1, 2].map(|c| {
            let d = grid.face_dims(c);
            let count = d[0] * d[1] * d[2];
            faces[c] = count as u64;
            CorrectParams {
                n: [n[0], n[1], n[2], c as u32],
                fd: [d[0] as u32, d[1] as u32, d[2] as u32, count as u32],
                par: [grid.h as f32, 1.0, if grid.periodic(c) { 1.0 } else { 0.0 }, 0.0],
            }
        });
        let w = [0, 1, 2].map(|c| buffer(device, &format!("fluid.correct.w{c}"), faces[c].max(1) * 4, STORAGE));
        let params = [0, 1].map(|s| {
            [0, 1, 2].map(|c| {
                buffer_init(device, &format!("fluid.correct.params{s}.{c}"), bytemuck::bytes_of(&base[c]), UNIFORM)
            })
        });
        let mut entries = Vec::new();
        for s in 0..2 {
            for c in 0..3 {
                let (pb, wc, uc) = (&params[s][c], &w[c], &u[c]);
                let look = |name: &str| -> Option<&wgpu::Buffer> {
                    Some(match name {
                        "cp" => pb,
                        "wf" => wc,
                        "p" => p,
                        "p0" => p0,
                        "uf" => uc,
                        _ => return None,
                    })
                };
                entries.push(Entry::new(device, &m, "correct", &look)?);
            }
        }
        let mut it = entries.into_iter();
        let stage0 = util::entry_array(it.by_ref().take(3).collect(), "fluid correct (stage 0)")?;
        let stage1 = util::entry_array(it.collect(), "fluid correct (stage 1)")?;
        let entry = [stage0, stage1];
        Ok(GpuCorrect { entry, params, base, w, faces, max_dim })
    }

    /// Upload the fine face weights (compact per component, as `Multigrid::set_weights` takes them).
    pub fn set_weights(&self, ctx: &GpuContext, w: &[Vec<f64>; 3]) -> Result<()> {
        for c in 0..3 {
            if w[c].len() as u64 != self.faces[c] {
                return Err(Error::Other(format!("fluid GPU correct: weights of component {c} have the wrong size")));
            }
            let f: Vec<f32> = w[c].iter().map(|&v| v as f32).collect();
            ctx.queue.write_buffer(&self.w[c], 0, bytemuck::cast_slice(&f));
        }
        Ok(())
    }

    /// τ of both stages for the coming submit: Δt (stage 0) and Δt/2 (stage 1).
    pub fn set_dt(&self, ctx: &GpuContext, dt: f64) {
        for (s, tau) in [dt, 0.5 * dt].into_iter().enumerate() {
            for c in 0..3 {
                let mut p = self.base[c];
                p.par[1] = tau as f32;
                ctx.queue.write_buffer(&self.params[s][c], 0, bytemuck::bytes_of(&p));
            }
        }
    }

    /// Record the correction of RK stage `stage` (0 or 1), three components.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, stage: usize) {
        for c in 0..3 {
            self.entry[stage][c].dispatch(pass, groups_2d(self.faces[c], WG_FLUID, self.max_dim));
        }
    }

    /// Correct now with step `dt` in stage `stage` (tests).
    pub fn run(&self, ctx: &GpuContext, dt: f64, stage: usize) -> Result<()> {
        self.set_dt(ctx, dt);
        let mut enc =
            ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.correct") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("fluid.correct"),
                timestamp_writes: None,
            });
            self.dispatch(&mut pass, stage);
        }
        ctx.queue.submit([enc.finish()]);
        util::wait(&ctx.device)
    }
}
