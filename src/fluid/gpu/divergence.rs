//! Host side of `shaders/fluid/divergence.wgsl` ([`DivergenceKernel`]): the projection's
//! right-hand side b = −(h/τ) Σ_out u per open cell (r `u0..2`, `solid`, uniform
//! `divergence{s}` → w `div`, compact cells, x fastest); twin of the `b` assembly in
//! `CpuFluid::project`. One parameter block per RK stage s (τ = Δt, Δt/2), so both stages
//! can be recorded before one submit.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::grid::Grid;
use crate::gpu::util::{self, Entry};

/// Twin of WGSL `Div`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct DivParams {
    /// Cells per axis, .w = cell count.
    pub n: [u32; 4],
    /// Active-axis flags.
    pub axes: [u32; 4],
    /// h, τ, 0, 0.
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<DivParams>() == 48);

/// The parameter block with τ = 1 s (the step writes τ per stage, [`FluidBuffers::set_dt`]).
pub fn params(grid: &Grid) -> DivParams {
    let n = grid.n.map(|x| x as u32);
    let axes = [0, 1, 2].map(|a| u32::from(!(grid.n[a] == 1 && grid.periodic(a))));
    DivParams {
        n: [n[0], n[1], n[2], grid.cells() as u32],
        axes: [axes[0], axes[1], axes[2], 0],
        par: [grid.h as f32, 1.0, 0.0, 0.0],
    }
}

/// `divergence` per RK stage.
pub struct DivergenceKernel {
    pub entry: [Entry; 2],
    cells: u64,
    max_dim: u32,
}

impl DivergenceKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<DivergenceKernel> {
        let m = crate::shaders::compile(device, "fluid/divergence.wgsl")?;
        let mut entries = Vec::new();
        for s in 0..2 {
            let map = [("dp", format!("divergence{s}")), ("b", "div".to_string())];
            entries.push(Entry::new(device, &m, "divergence", &b.bind(&map))?);
        }
        Ok(DivergenceKernel {
            entry: util::entry_array(entries, "fluid divergence")?,
            cells: b.cells,
            max_dim: b.max_dim,
        })
    }

    /// Record the divergence of RK stage `stage` (0 or 1).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, stage: usize) {
        self.entry[stage].dispatch(pass, groups(self.cells, self.max_dim));
    }
}
