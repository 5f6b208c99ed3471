//! Host side of `shaders/dem/integrate.wgsl`: KDK leapfrog of the rigid bodies.

use super::buffers::SimBuffers;
use super::traffic::{Access, LiveCounts};
use crate::error::Result;
use crate::gpu::util::Entry;

/// The passes of `integrate.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratePass {
    /// Feed entry (scenes with feed bodies only, before `KickDrift`).
    Admit,
    KickDrift,
    UpdateMembers,
    GatherKick,
}

pub struct IntegrateKernel {
    pub admit: Entry,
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
            admit: Entry::new(device, &m, "admit", &get)?,
            kick_drift: Entry::new(device, &m, "kick_drift", &get)?,
            update_members: Entry::new(device, &m, "update_members", &get)?,
            gather_kick: Entry::new(device, &m, "gather_kick", &get)?,
            body_groups: b.groups.bodies,
            sphere_groups: b.groups.spheres,
        })
    }

    pub fn entry(&self, which: IntegratePass) -> &Entry {
        match which {
            IntegratePass::Admit => &self.admit,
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

    /// Elements each pass reads and writes (`super::traffic`): per body its state, forces
    /// and (kick_drift) its members' old motion; per sphere its state, body and offset.
    pub fn traffic(which: IntegratePass, c: &LiveCounts) -> Vec<Access> {
        let (n, nb) = (c.spheres, c.bodies);
        match which {
            IntegratePass::Admit => vec![
                // Every body's `members` word is read; a due body's test reads its members and
                // the grid's candidates, and its entry writes one word: events, not streams.
                Access { part: 16, ..Access::new("bodies", nb, 0) },
                Access::new("spheres", 0, 0),
                Access::new("offsets", 0, 0),
                Access::new("cell_start", 0, 0),
                Access::new("sorted", 0, 0),
                Access::new("status", 0, 0),
            ],
            IntegratePass::KickDrift => vec![
                Access::new("bodies", nb, nb),
                Access::new("body_ft", nb, 0),
                Access::new("body_ext", nb, 0),
                Access::new("offsets", n, 0),
                Access::new("sphere_old", 0, n),
                // Counted only when a body crosses a plane: an event, not a stream.
                Access::new("passage", 0, 0),
            ],
            IntegratePass::UpdateMembers => vec![
                Access::new("spheres", n, n),
                Access::new("bodies", nb, 0),
                Access::new("offsets", n, 0),
            ],
            IntegratePass::GatherKick => vec![
                Access::new("bodies", nb, nb),
                Access::new("sphere_ft", n, 0),
                Access::new("spheres", n, 0),
                Access::new("body_ft", 0, nb),
                Access::new("body_ext", nb, 0),
                Access::new("ext_work", nb, nb),
                Access::new("status", 1, 1),
            ],
        }
    }
}
