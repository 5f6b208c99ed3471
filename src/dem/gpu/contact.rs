//! Host side of `shaders/dem/contact.wgsl`: pair forces once per pair, wall contacts, and the
//! per-sphere gather.

use super::buffers::SimBuffers;
use crate::error::Result;
use crate::gpu::util::Entry;

/// The passes of `contact.wgsl`, in step order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactPass {
    Pairs,
    Walls,
    Gather,
}

impl ContactPass {
    pub const ALL: [ContactPass; 3] = [ContactPass::Pairs, ContactPass::Walls, ContactPass::Gather];
}

pub struct ContactKernel {
    pub pairs: Entry,
    pub walls: Entry,
    pub gather: Entry,
    sphere_groups: [u32; 3],
}

impl ContactKernel {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<ContactKernel> {
        let m = crate::shaders::compile(device, "dem/contact.wgsl")?;
        let get = |name: &str| b.get(name);
        Ok(ContactKernel {
            pairs: Entry::new(device, &m, "pairs", &get)?,
            walls: Entry::new(device, &m, "walls", &get)?,
            gather: Entry::new(device, &m, "gather", &get)?,
            sphere_groups: b.groups.spheres,
        })
    }

    pub fn entry(&self, which: ContactPass) -> &Entry {
        match which {
            ContactPass::Pairs => &self.pairs,
            ContactPass::Walls => &self.walls,
            ContactPass::Gather => &self.gather,
        }
    }

    /// Record `which` over all spheres.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: ContactPass) {
        self.entry(which).dispatch(pass, self.sphere_groups);
    }
}
