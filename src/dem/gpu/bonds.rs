//! Host side of `shaders/dem/bonds.wgsl`: bond forces once per bond, then the per-sphere
//! gather of incident bonds.

use super::buffers::SimBuffers;
use crate::error::Result;
use crate::gpu::util::Entry;

/// The passes of `bonds.wgsl`, in step order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BondsPass {
    Forces,
    Gather,
}

pub struct BondsKernel {
    pub forces: Entry,
    pub gather: Entry,
    bond_groups: [u32; 3],
    sphere_groups: [u32; 3],
}

impl BondsKernel {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<BondsKernel> {
        let m = crate::shaders::compile(device, "dem/bonds.wgsl")?;
        let get = |name: &str| b.get(name);
        Ok(BondsKernel {
            forces: Entry::new(device, &m, "forces", &get)?,
            gather: Entry::new(device, &m, "gather", &get)?,
            bond_groups: b.groups.bonds,
            sphere_groups: b.groups.spheres,
        })
    }

    pub fn entry(&self, which: BondsPass) -> &Entry {
        match which {
            BondsPass::Forces => &self.forces,
            BondsPass::Gather => &self.gather,
        }
    }

    /// Record `which`: `forces` over the bonds, `gather` over the spheres.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: BondsPass) {
        let groups = if which == BondsPass::Forces { self.bond_groups } else { self.sphere_groups };
        self.entry(which).dispatch(pass, groups);
    }
}
