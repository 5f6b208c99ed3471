//! Host side of `shaders/coupling/fraction.wgsl`: α_p, owner and ρ_p per fluid cell from the
//! DEM state (docs/COUPLING.md §1).

use crate::dem::gpu::SimBuffers;
use crate::error::Result;
use crate::gpu::util::{self, Entry};

use super::CouplingBuffers;

pub struct FractionKernel {
    pub fraction: Entry,
    groups: [u32; 3],
}

impl FractionKernel {
    /// Binds the DEM's `spheres`, `bodies`, `wear`, `cell_start`, `sorted`, `params`,
    /// `concrete` and the coupling's `coupling`, `alpha_p`, `owner`, `rho_p`.
    pub fn new(device: &wgpu::Device, dem: &SimBuffers, cb: &CouplingBuffers) -> Result<FractionKernel> {
        let m = crate::shaders::compile(device, "coupling/fraction.wgsl")?;
        let get = |name: &str| cb.get(name).or_else(|| dem.get(name));
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        Ok(FractionKernel {
            fraction: Entry::new(device, &m, "fraction", &get)?,
            groups: util::groups_2d(cb.params.cells[3] as u64, crate::dem::types::WG, max_dim),
        })
    }

    /// Record the fraction over every fluid cell.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.fraction.dispatch(pass, self.groups);
    }
}
