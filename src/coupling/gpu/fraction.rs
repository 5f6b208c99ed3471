//! Host side of `shaders/coupling/fraction.wgsl`: α_p, owner and ρ_p per fluid cell from the
//! DEM state (docs/COUPLING.md §1).

use crate::dem::gpu::SimBuffers;
use crate::error::Result;
use crate::gpu::util::{self, Entry};

use super::CouplingBuffers;

/// The passes of `fraction.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FractionPass {
    /// α_p, owner, ρ_p per cell.
    Fraction,
    /// Their padded copies for the fluid.
    Pad,
}

pub struct FractionKernel {
    pub fraction: Entry,
    pub pad: Entry,
    groups: [u32; 3],
    pad_groups: [u32; 3],
}

impl FractionKernel {
    /// Binds the DEM's `spheres`, `bodies`, `wear`, `cell_start`, `sorted`, `params`,
    /// `concrete` and the coupling's `coupling`, `alpha_p`, `owner`, `rho_p`, `alpha_pad`, `rho_pad`.
    pub fn new(device: &wgpu::Device, dem: &SimBuffers, cb: &CouplingBuffers) -> Result<FractionKernel> {
        let m = crate::shaders::compile(device, "coupling/fraction.wgsl")?;
        let get = |name: &str| cb.get(name).or_else(|| dem.get(name));
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        Ok(FractionKernel {
            fraction: Entry::new(device, &m, "fraction", &get)?,
            pad: Entry::new(device, &m, "pad", &get)?,
            groups: util::groups_2d(cb.params.cells[3] as u64, crate::dem::types::WG, max_dim),
            pad_groups: util::groups_2d(cb.params.padded_cells(), crate::dem::types::WG, max_dim),
        })
    }

    pub fn entry(&self, which: FractionPass) -> &Entry {
        match which {
            FractionPass::Fraction => &self.fraction,
            FractionPass::Pad => &self.pad,
        }
    }

    /// Record `which` over every fluid cell (fraction) or padded cell (pad).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: FractionPass) {
        let groups = if which == FractionPass::Pad { self.pad_groups } else { self.groups };
        self.entry(which).dispatch(pass, groups);
    }
}
