//! Host side of `shaders/coupling/refill.wgsl`: the refill of the bodies' φ hole
//! (`coupling::refill`, docs/COUPLING.md) — `reach_cells` and `shut_cells` (per cell),
//! `body_sums` (one workgroup per body, fixed-order tree), `apply` (per cell).

use crate::dem::types::WG;
use crate::error::Result;
use crate::gpu::util::{self, Entry};

use super::{CouplingBuffers, FluidRefs};

/// The passes of `refill.wgsl`, in the order a refill runs them ([`RefillPass::ALL`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RefillPass {
    /// Per cell: the body whose reach it is in.
    Reach,
    /// Per cell in a reach: whether real air is within `refill::AIR_REACH`.
    Shut,
    /// Per body: the hidden water and the open air of its reach.
    Sums,
    /// Per cell: φ moved by the body's sums.
    Apply,
}

impl RefillPass {
    pub const ALL: [RefillPass; 4] = [RefillPass::Reach, RefillPass::Shut, RefillPass::Sums, RefillPass::Apply];
}

pub struct RefillKernel {
    pub reach: Entry,
    pub shut: Entry,
    pub sums: Entry,
    pub apply: Entry,
    cell_groups: [u32; 3],
    body_groups: [u32; 3],
}

impl RefillKernel {
    /// Binds the coupling's `coupling`, `body_c`, `alpha_p`, `owner`, `reach`, `shut`,
    /// `body_fill` and the fluid's `phi` and `solid`.
    pub fn new(device: &wgpu::Device, cb: &CouplingBuffers, fluid: FluidRefs<'_>) -> Result<RefillKernel> {
        let m = crate::shaders::compile(device, "coupling/refill.wgsl")?;
        let get = |name: &str| cb.get(name).or_else(|| fluid.get(name));
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let p = &cb.params;
        Ok(RefillKernel {
            reach: Entry::new(device, &m, "reach_cells", &get)?,
            shut: Entry::new(device, &m, "shut_cells", &get)?,
            sums: Entry::new(device, &m, "body_sums", &get)?,
            apply: Entry::new(device, &m, "apply", &get)?,
            cell_groups: util::groups_2d(p.cells[3] as u64, WG, max_dim),
            body_groups: util::groups_2d(p.n_bodies as u64, 1, max_dim),
        })
    }

    pub fn entry(&self, which: RefillPass) -> &Entry {
        match which {
            RefillPass::Reach => &self.reach,
            RefillPass::Shut => &self.shut,
            RefillPass::Sums => &self.sums,
            RefillPass::Apply => &self.apply,
        }
    }

    /// Record `which`: over cells, or one workgroup per body (`Sums`).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: RefillPass) {
        let groups = if which == RefillPass::Sums { self.body_groups } else { self.cell_groups };
        self.entry(which).dispatch(pass, groups);
    }
}
