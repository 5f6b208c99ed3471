//! Host side of `shaders/fluid/smagorinsky.wgsl` ([`SmagorinskyKernel`]): μ = μ_mix +
//! ρ_mix (C_s h)² |S| on the cells (r `u0..2`, `phi`, uniform `smagorinsky` → w `mu`); twin of
//! `CpuFluid::smagorinsky`. μ's ghosts follow with [`super::FillKernel::dispatch_mu`]. The step
//! records both after `properties` and before each stage's `rhs`.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::case::FluidSpec;
use crate::fluid::grid::Grid;
use crate::gpu::util::Entry;

/// Twin of WGSL `Smag`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct SmagParams {
    /// Cells per axis, .w = cell count.
    pub n: [u32; 4],
    /// h (m), C_s, 0, 0.
    pub par: [f32; 4],
    /// ρ_w, ρ_a (kg/m³), μ_w, μ_a (Pa s).
    pub phase: [f32; 4],
}
const _: () = assert!(size_of::<SmagParams>() == 48);

/// The parameter block (uniform `smagorinsky`) for Smagorinsky constant `cs`.
pub fn params(grid: &Grid, spec: &FluidSpec, cs: f64) -> SmagParams {
    let (w, a) = (spec.water, spec.air);
    let n = grid.n.map(|x| x as u32);
    SmagParams {
        n: [n[0], n[1], n[2], grid.cells() as u32],
        par: [grid.h as f32, cs as f32, 0.0, 0.0],
        phase: [w.density as f32, a.density as f32, w.viscosity as f32, a.viscosity as f32],
    }
}

/// `smagorinsky` over the cells.
pub struct SmagorinskyKernel {
    pub smagorinsky: Entry,
    cells: u64,
    max_dim: u32,
}

impl SmagorinskyKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<SmagorinskyKernel> {
        let m = crate::shaders::compile(device, "fluid/smagorinsky.wgsl")?;
        let map = [("sm", "smagorinsky".to_string())];
        let smagorinsky = Entry::new(device, &m, "smagorinsky", &b.bind(&map))?;
        Ok(SmagorinskyKernel { smagorinsky, cells: b.cells, max_dim: b.max_dim })
    }

    /// Record the eddy viscosity (μ's ghosts are not filled).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.smagorinsky.dispatch(pass, groups(self.cells, self.max_dim));
    }
}
