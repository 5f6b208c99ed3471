//! Host side of `shaders/fluid/weights.wgsl` ([`WeightsKernel`]): the projection's fine face
//! weights 1/ρ_f (0 on closed and solid faces) from the padded cell densities `rho` written by
//! `momentum.properties` and the solid fraction `solid`, into the compact face arrays `w0..2`
//! (the layout the correction and the multigrid level 0 use); twin of `CpuFluid::set_weights`.
//! Run every step, so the weights follow a `solid` field that a coupling pass rewrites. The
//! `masks` entry re-derives the updated-face masks `mask0..2` from `solid` (twin of
//! `Grid::updated_mask`); the step does not record it (static solids: the host's masks are
//! the same bits), a pass that moves solids records it after writing `solid`.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::grid::{Grid, Side};
use crate::gpu::util::{self, Entry};

/// Twin of WGSL `Weights` (one per face component).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct WeightParams {
    /// Cells per axis, .w = face component a.
    pub n: [u32; 4],
    /// Face extents of component a, .w = face count.
    pub fd: [u32; 4],
    /// .x: bit b set when axis b is periodic; bit 3 / 4: low / high side of a is outflow.
    pub flags: [u32; 4],
}
const _: () = assert!(size_of::<WeightParams>() == 48);

/// The parameter block of each face component (uniforms `weights0..2`).
pub fn params(grid: &Grid) -> [WeightParams; 3] {
    let n = grid.n.map(|x| x as u32);
    let mut periodic = 0u32;
    for a in 0..3 {
        if grid.periodic(a) {
            periodic |= 1 << a;
        }
    }
    [0, 1, 2].map(|c| {
        let d = grid.face_dims(c);
        let mut flags = periodic;
        if grid.sides[c][0] == Side::Outflow {
            flags |= 8;
        }
        if grid.sides[c][1] == Side::Outflow {
            flags |= 16;
        }
        WeightParams {
            n: [n[0], n[1], n[2], c as u32],
            fd: [d[0] as u32, d[1] as u32, d[2] as u32, (d[0] * d[1] * d[2]) as u32],
            flags: [flags, 0, 0, 0],
        }
    })
}

/// `weights` and `masks` per face component.
pub struct WeightsKernel {
    pub entry: [Entry; 3],
    pub masks: [Entry; 3],
    faces: [u64; 3],
    max_dim: u32,
}

impl WeightsKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<WeightsKernel> {
        let m = crate::shaders::compile(device, "fluid/weights.wgsl")?;
        let mut entries = Vec::new();
        let mut masks = Vec::new();
        for c in 0..3 {
            let map = [("wp", format!("weights{c}")), ("wf", format!("w{c}")), ("mask", format!("mask{c}"))];
            entries.push(Entry::new(device, &m, "weights", &b.bind(&map))?);
            masks.push(Entry::new(device, &m, "masks", &b.bind(&map))?);
        }
        Ok(WeightsKernel {
            entry: util::entry_array(entries, "fluid weights")?,
            masks: util::entry_array(masks, "fluid weights.masks")?,
            faces: b.faces,
            max_dim: b.max_dim,
        })
    }

    /// Record the three weight passes.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        for c in 0..3 {
            self.entry[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }

    /// Record the three mask passes (`mask0..2` from `solid`).
    pub fn dispatch_masks(&self, pass: &mut wgpu::ComputePass<'_>) {
        for c in 0..3 {
            self.masks[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }
}
