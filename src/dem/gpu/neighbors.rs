//! Host side of `shaders/dem/neighbors.wgsl`: the rebuild test, the GPU-side rebuild gate
//! (indirect dispatch arguments), own-list building, copy-back and the incoming lists.

use super::buffers::{Launch, SimBuffers, IND_SPHERES};
use crate::error::Result;
use crate::gpu::util::Entry;

/// Indirect-dispatch size classes of the rebuild passes (WGSL: `N_INDIRECT`): cells, spheres,
/// scan blocks, one workgroup. `args` holds N_INDIRECT live (x, y, z) triples, then the same
/// number of host-written full sizes that `prepare` copies (or zeroes) into the live ones.
pub const N_INDIRECT: u32 = 4;

/// The passes of `neighbors.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NeighborsPass {
    Check,
    Prepare,
    Build,
    CopyBack,
    Incoming,
}

pub struct NeighborsKernel {
    pub check: Entry,
    pub prepare: Entry,
    pub build: Entry,
    pub copy_back: Entry,
    pub incoming: Entry,
    sphere_groups: [u32; 3],
}

impl NeighborsKernel {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<NeighborsKernel> {
        let m = crate::shaders::compile(device, "dem/neighbors.wgsl")?;
        let get = |name: &str| b.get(name);
        Ok(NeighborsKernel {
            check: Entry::new(device, &m, "check", &get)?,
            prepare: Entry::new(device, &m, "prepare", &get)?,
            build: Entry::new(device, &m, "build", &get)?,
            copy_back: Entry::new(device, &m, "copy_back", &get)?,
            incoming: Entry::new(device, &m, "incoming", &get)?,
            sphere_groups: b.groups.spheres,
        })
    }

    pub fn entry(&self, which: NeighborsPass) -> &Entry {
        match which {
            NeighborsPass::Check => &self.check,
            NeighborsPass::Prepare => &self.prepare,
            NeighborsPass::Build => &self.build,
            NeighborsPass::CopyBack => &self.copy_back,
            NeighborsPass::Incoming => &self.incoming,
        }
    }

    /// Record `which`: `prepare` is one thread; the others run over spheres (`build` and
    /// `copy_back` through `launch`, `check` always directly).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: NeighborsPass, launch: Launch<'_>) {
        match which {
            NeighborsPass::Prepare => self.prepare.dispatch(pass, [1, 1, 1]),
            NeighborsPass::Check => self.check.dispatch(pass, self.sphere_groups),
            _ => launch.run(self.entry(which), pass, self.sphere_groups, IND_SPHERES),
        }
    }
}
