//! Host side of `shaders/dem/integrate.wgsl`: KDK leapfrog of the rigid bodies.

use super::buffers::SimBuffers;
use crate::error::Result;
use crate::gpu::util::Entry;

/// The passes of `integrate.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratePass {
    KickDrift,
    UpdateMembers,
    GatherKick,
}

pub struct IntegrateKernel {
    pub kick_drift: Entry,
    pub update_members: Entry,
    pub gather_kick: Entry,
    body_groups: [u32; 3],
    sphere_groups: [u32; 3],
}

impl IntegrateKernel {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<IntegrateKernel> {
        let m = crate::shaders::compile(device, "dem/integrate.wgsl")?;
        let get = |name: &str| b.get(name);
        Ok(IntegrateKernel {
            kick_drift: Entry::new(device, &m, "kick_drift", &get)?,
            update_members: Entry::new(device, &m, "update_members", &get)?,
            gather_kick: Entry::new(device, &m, "gather_kick", &get)?,
            body_groups: b.groups.bodies,
            sphere_groups: b.groups.spheres,
        })
    }

    pub fn entry(&self, which: IntegratePass) -> &Entry {
        match which {
            IntegratePass::KickDrift => &self.kick_drift,
            IntegratePass::UpdateMembers => &self.update_members,
            IntegratePass::GatherKick => &self.gather_kick,
        }
    }

    /// Record `which` over all bodies (kick_drift, gather_kick) or spheres (update_members).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: IntegratePass) {
        let groups = match which {
            IntegratePass::UpdateMembers => self.sphere_groups,
            _ => self.body_groups,
        };
        self.entry(which).dispatch(pass, groups);
    }
}
