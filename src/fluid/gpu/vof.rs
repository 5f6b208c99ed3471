//! Host side of `shaders/fluid/vof.wgsl` ([`VofKernel`]): THINC VOF advection, the twin of
//! [`crate::fluid::vof::advect`] with the same split sweeps in the same order
//! (`tests/fluid_gpu.rs` compares them).
//!
//! Passes and buffers (names of [`FluidBuffers`]): `indicator` (r `phi` → w `phic`, the
//! divergence-correction indicator); per sweep axis a: `flux_faces` (r `phi`, `u{a}`,
//! `solid`, uniforms `vof{a}`, `step` → w `flux`), for a non-periodic axis `boundary` (one
//! workgroup; r `flux`, `solid` → w `bflux[2a..2a + 2]`: the water in and out through the
//! axis' sides, in cell volumes), `update` (r `flux`, `phic` → rw `phi`), then φ's ghost
//! fill ([`super::FillKernel`]). Δt comes from the `step` uniform
//! ([`FluidBuffers::set_dt`]).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::fill::FillKernel;
use super::{faces, groups};
use crate::error::Result;
use crate::fluid::grid::{Field, Grid};
use crate::gpu::util::{self, Entry};

/// One VOF sweep axis (twin of WGSL `Vof`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct VofParams {
    pub n: [u32; 4],
    pub np: [u32; 4],
    pub fnp: [u32; 4],
    pub fd: [u32; 4],
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<VofParams>() == 80);

/// Per-step values (twin of WGSL `Step`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct StepParams {
    pub dt: f32,
    pub _p: [f32; 3],
}
const _: () = assert!(size_of::<StepParams>() == 16);

/// The parameter block of each sweep axis (uniforms `vof0..2`); `beta`: THINC sharpness.
pub fn params(grid: &Grid, beta: f64) -> [VofParams; 3] {
    let cf = Field::new(grid.n);
    let np = [cf.np[0] as u32, cf.np[1] as u32, cf.np[2] as u32];
    let n = [grid.n[0] as u32, grid.n[1] as u32, grid.n[2] as u32];
    [0, 1, 2].map(|a| {
        let ff = Field::new(grid.face_dims(a));
        let fd = grid.face_dims(a);
        VofParams {
            n: [n[0], n[1], n[2], a as u32],
            np: [np[0], np[1], np[2], 0],
            fnp: [ff.np[0] as u32, ff.np[1] as u32, ff.np[2] as u32, 0],
            fd: [fd[0] as u32, fd[1] as u32, fd[2] as u32, (fd[0] * fd[1] * fd[2]) as u32],
            par: [grid.h as f32, beta as f32, 0.0, 0.0],
        }
    })
}

/// The pipelines of `vof.wgsl`: the indicator, and the flux and update of each axis.
pub struct VofKernel {
    pub indicator: Entry,
    pub flux: [Entry; 3],
    pub update: [Entry; 3],
    pub boundary: [Entry; 3],
    grid: Grid,
    padded: u64,
    max_dim: u32,
}

impl VofKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<VofKernel> {
        let m = crate::shaders::compile(device, "fluid/vof.wgsl")?;
        let mut fluxes = Vec::new();
        let mut updates = Vec::new();
        let mut boundaries = Vec::new();
        let mut indicator = None;
        for a in 0..3 {
            let map = [("vp", format!("vof{a}")), ("st", "step".to_string()), ("uf", format!("u{a}"))];
            let look = b.bind(&map);
            fluxes.push(Entry::new(device, &m, "flux_faces", &look)?);
            updates.push(Entry::new(device, &m, "update", &look)?);
            boundaries.push(Entry::new(device, &m, "boundary", &look)?);
            if a == 0 {
                indicator = Some(Entry::new(device, &m, "indicator", &look)?);
            }
        }
        Ok(VofKernel {
            indicator: util::entry_once(indicator, "fluid vof.indicator")?,
            flux: util::entry_array(fluxes, "fluid vof.flux_faces")?,
            update: util::entry_array(updates, "fluid vof.update")?,
            boundary: util::entry_array(boundaries, "fluid vof.boundary")?,
            grid: b.grid.clone(),
            padded: b.padded_cells,
            max_dim: b.max_dim,
        })
    }

    /// Record the ghost fill of φ, the indicator and the three split sweeps (each followed by
    /// the ghost fill) in the order of step number `step`; `bflux` then holds the step's
    /// water in and out through each non-periodic axis' sides ([`Self::decode_boundary`]).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, fill: &FillKernel, step: u64) {
        let g = &self.grid;
        let gr = |n: u64| groups(n, self.max_dim);
        fill.dispatch_phi(pass);
        self.indicator.dispatch(pass, gr(self.padded));
        for &d in &crate::fluid::vof::sweep_order(step) {
            if g.n[d] == 1 && g.periodic(d) {
                continue;
            }
            self.flux[d].dispatch(pass, gr(faces(g.n, d) as u64));
            if !g.periodic(d) {
                self.boundary[d].dispatch(pass, [1, 1, 1]);
            }
            self.update[d].dispatch(pass, gr(g.cells() as u64));
            fill.dispatch_phi(pass);
        }
    }

    /// The step's water in and out through the grid's sides, m³, from the 32 bytes of
    /// `bflux` (per axis in, out, in cell volumes; periodic axes stay 0), summed in f64.
    pub fn decode_boundary(&self, bytes: &[u8]) -> crate::fluid::vof::BoundaryFlux {
        let v: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[..32]);
        let h3 = self.grid.h.powi(3);
        let mut bf = crate::fluid::vof::BoundaryFlux::default();
        for a in 0..3 {
            bf.inward += v[2 * a] as f64 * h3;
            bf.outward += v[2 * a + 1] as f64 * h3;
        }
        bf
    }
}
