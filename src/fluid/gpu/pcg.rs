//! Host side of `shaders/fluid/pcg.wgsl` ([`PcgKernel`]): conjugate gradients preconditioned by
//! the V-cycle of [`super::MgKernel`], everything on the device: the CG scalars live in
//! `pcg_scal` and a converged solve turns the remaining updates into no-ops, so the host
//! records `check_every` iterations per submit and reads 64 bytes of scalars back between
//! batches ([`PcgKernel::solve_recorded`]). Twin of [`crate::fluid::mg::Multigrid::solve`].
//!
//! Buffers ([`SolverBuffers`]): r `mg_b` (right-hand side), rw `pcg_sol` (initial guess in,
//! solution out), `pcg_base` / `pcg_delta` (the guess p₀ and the increment δ, p = p₀ + δ),
//! CG vectors `pcg_d`, `pcg_q`, the multigrid's `mg_x` (z), `mg_r`, partial sums
//! `pcg_partial`, scalars `pcg_scal`, uniforms `level0`, `pcg`.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::SolverBuffers;
use super::groups;
use super::mg::MgKernel;
use crate::error::Result;
use crate::fluid::mg::SolveStats;
use crate::gpu::util::{self, Entry};
use crate::gpu::GpuContext;

/// One multigrid level for the shaders (twin of WGSL `Level`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct LevelParams {
    pub n: [u32; 4],
    pub nc: [u32; 4],
    pub off: [u32; 4],
    pub woff: [u32; 4],
    pub cwoff: [u32; 4],
    pub flags: [u32; 4],
}
const _: () = assert!(size_of::<LevelParams>() == 96);

/// PCG constants (twin of WGSL `Pcg`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct PcgParams {
    pub cells: u32,
    pub nwg: u32,
    pub nparts: u32,
    pub max_it: u32,
    pub tol2: f32,
    pub _p0: u32,
    pub _p1: u32,
    pub _p2: u32,
}
const _: () = assert!(size_of::<PcgParams>() == 32);

/// Entry points of `pcg.wgsl`.
const PCG_ENTRIES: &[&str] = &[
    "apply_d",
    "apply_sol",
    "init_r",
    "dot_dq",
    "dot_rr",
    "dot_rz",
    "sum_r",
    "sum_z",
    "finish_rz",
    "finish_dq",
    "finish_rr",
    "finish_bb",
    "finish_mean",
    "mean_sub_r",
    "mean_sub_z",
    "check0",
    "set_d",
    "alpha",
    "update_xr",
    "check",
    "beta",
    "update_d",
    "start",
    "rebase",
    "total",
];

/// The pipelines of `pcg.wgsl`, by entry-point name.
pub struct PcgKernel {
    entries: Vec<(&'static str, Entry)>,
    singular: bool,
    cells: u64,
    max_dim: u32,
}

impl PcgKernel {
    pub fn new(device: &wgpu::Device, s: &SolverBuffers) -> Result<PcgKernel> {
        let m = crate::shaders::compile(device, "fluid/pcg.wgsl")?;
        let look = |name: &str| s.get(&SolverBuffers::global(name, 0));
        let mut entries = Vec::new();
        for name in PCG_ENTRIES {
            entries.push((*name, Entry::new(device, &m, name, &look)?));
        }
        Ok(PcgKernel { entries, singular: s.singular, cells: s.cells as u64, max_dim: s.max_dim })
    }

    /// The pipeline of entry point `name` (one of `PCG_ENTRIES`).
    pub fn entry(&self, name: &str) -> &Entry {
        &self.entries.iter().find(|(n, _)| *n == name).expect("pcg entry").1
    }

    fn mean_z(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.mean_free(pass, "sum_z", "mean_sub_z");
    }

    /// Keep r mean-free when the operator is singular: f32 row sums of A are not exactly 0 at
    /// 1000:1.
    fn mean_r(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.mean_free(pass, "sum_r", "mean_sub_r");
    }

    /// Subtract a vector's mean (singular operator only): `sum` → `finish_mean` → `sub`.
    fn mean_free(&self, pass: &mut wgpu::ComputePass<'_>, sum: &str, sub: &str) {
        if self.singular {
            let g = groups(self.cells, self.max_dim);
            self.entry(sum).dispatch(pass, g);
            self.entry("finish_mean").dispatch(pass, [1, 1, 1]);
            self.entry(sub).dispatch(pass, g);
        }
    }

    /// Record one CG iteration (with its V-cycle).
    pub fn iteration(&self, pass: &mut wgpu::ComputePass<'_>, mg: &MgKernel) {
        let g = groups(self.cells, self.max_dim);
        let one = [1, 1, 1];
        let p = |n: &str| self.entry(n);
        p("apply_d").dispatch(pass, g);
        p("dot_dq").dispatch(pass, g);
        p("finish_dq").dispatch(pass, one);
        p("alpha").dispatch(pass, one);
        p("update_xr").dispatch(pass, g);
        self.mean_r(pass);
        p("dot_rr").dispatch(pass, g);
        p("finish_rr").dispatch(pass, one);
        p("check").dispatch(pass, one);
        mg.vcycle(pass, 0);
        self.mean_z(pass);
        p("dot_rz").dispatch(pass, g);
        p("finish_rz").dispatch(pass, one);
        p("beta").dispatch(pass, one);
        p("update_d").dispatch(pass, g);
    }

    /// Record the CG start: r = b − A p₀ (mean-free when singular), the first V-cycle, d = z.
    fn start(&self, pass: &mut wgpu::ComputePass<'_>, mg: &MgKernel) {
        let g = groups(self.cells, self.max_dim);
        let one = [1, 1, 1];
        let p = |k: &str| self.entry(k);
        self.mean_r(pass);
        p("dot_rr").dispatch(pass, g);
        p("finish_bb").dispatch(pass, one);
        p("apply_sol").dispatch(pass, g);
        p("init_r").dispatch(pass, g);
        p("rebase").dispatch(pass, g);
        p("dot_rr").dispatch(pass, g);
        p("finish_rr").dispatch(pass, one);
        p("check0").dispatch(pass, one);
        mg.vcycle(pass, 0);
        self.mean_z(pass);
        p("set_d").dispatch(pass, g);
        p("dot_rz").dispatch(pass, g);
        p("finish_rz").dispatch(pass, one);
        p("start").dispatch(pass, one);
    }

    fn read_scal(&self, ctx: &GpuContext, s: &SolverBuffers, enc: wgpu::CommandEncoder) -> Result<[f32; 16]> {
        let mut enc = enc;
        enc.copy_buffer_to_buffer(&s.scal, 0, &s.staging, 0, 64);
        ctx.queue.submit([enc.finish()]);
        let bytes = util::map_read(&ctx.device, &s.staging, 64)?;
        let v: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
        let mut out = [0.0; 16];
        out.copy_from_slice(&v[..16]);
        Ok(out)
    }

    /// Solve A p = b with b in `mg_b` and the initial guess in `pcg_sol` (weights and
    /// diagonals in place): appends the CG start to `enc` (which may hold earlier work of the
    /// step), submits, then records `check_every` iterations per submit and reads the 64-byte
    /// scalars back between batches until converged or at `max_iterations`. The solution
    /// stays on the device (`pcg_sol`, and split in `pcg_base` + `pcg_delta`).
    ///
    /// `first`: iterations recorded with the start, before the first readback (e.g. the last
    /// solve's count: a converged solve turns the surplus into no-ops, so the result and the
    /// iteration count do not depend on it; only the number of host round trips does).
    pub fn solve_recorded(
        &self,
        mg: &MgKernel,
        ctx: &GpuContext,
        s: &SolverBuffers,
        mut enc: wgpu::CommandEncoder,
        check_every: u32,
        first: u32,
    ) -> Result<SolveStats> {
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("fluid.pcg.start"),
                timestamp_writes: None,
            });
            self.start(&mut pass, mg);
            for _ in 0..first {
                self.iteration(&mut pass, mg);
            }
        }
        let mut sc = self.read_scal(ctx, s, enc)?;
        let k = check_every.max(1);
        while sc[6] == 0.0 {
            let mut enc =
                ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.pcg.batch") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("fluid.pcg.batch"),
                    timestamp_writes: None,
                });
                for _ in 0..k {
                    self.iteration(&mut pass, mg);
                }
            }
            sc = self.read_scal(ctx, s, enc)?;
        }
        let mut enc =
            ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("fluid.pcg.total") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("fluid.pcg.total"),
                timestamp_writes: None,
            });
            self.entry("total").dispatch(&mut pass, groups(self.cells, self.max_dim));
        }
        ctx.queue.submit([enc.finish()]);
        Ok(SolveStats { iterations: sc[7] as u32, residual: sc[10] as f64, converged: sc[11] != 0.0 })
    }
}
