//! Host side of `shaders/dem/contact.wgsl`: pair forces once per pair, wall contacts, and the
//! per-sphere gather.

use super::buffers::SimBuffers;
use super::traffic::{Access, LiveCounts};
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

/// The split arrays of `contact.wgsl` in the order of its accessor block.
pub const SPLITS: [&str; 3] = ["hist", "wall_hist", "pair_out"];

pub struct ContactKernel {
    pub pairs: Entry,
    pub walls: Entry,
    pub gather: Entry,
    sphere_groups: [u32; 3],
}

impl ContactKernel {
    pub fn new(device: &wgpu::Device, b: &SimBuffers) -> Result<ContactKernel> {
        let m = b.compile(device, "dem/contact.wgsl", &SPLITS)?;
        Ok(ContactKernel {
            pairs: b.entry(device, &m, "pairs")?,
            walls: b.entry(device, &m, "walls")?,
            gather: b.entry(device, &m, "gather")?,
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

    /// Elements each pass reads and writes (`super::traffic`): `pairs` reads the head (delta)
    /// of every live history, the whole history of the touching pairs and rewrites those, and
    /// writes one PairOut per live slot; `walls` reads the head of every (sphere, wall)
    /// history, the whole of the touching ones and rewrites those; `gather` reads every live
    /// PairOut (own and incoming: each once in the footprint). The bond lookups run only in
    /// scenes with bonds. (Pairs and wall contacts that separate this step are rewritten too:
    /// not counted, a few per step.)
    pub fn traffic(which: ContactPass, c: &LiveCounts) -> Vec<Access> {
        let (n, p) = (c.spheres, c.pairs);
        let t = c.touching.min(p);
        let wc = c.wall_contacts.min(n * c.walls);
        let (bond_inc, bonds) = if c.bonds > 0 { (n + c.bond_slots, c.bonds) } else { (0, 0) };
        match which {
            ContactPass::Pairs => vec![
                Access::new("spheres", n, 0),
                Access::new("nbr", n + p, 0),
                Access::new("hist", t, t),
                Access::head("hist", p - t),
                Access::new("pair_out", 0, p),
                Access::new("sphere_old", n.min(p.saturating_mul(2)), 0),
                Access::new("status", 1, 1),
                Access::new("bond_inc", bond_inc, 0),
                Access::new("bonds", bonds, 0),
            ],
            ContactPass::Walls => vec![
                Access::new("spheres", n, 0),
                Access::new("wall_hist", wc, wc),
                Access::head("wall_hist", n * c.walls - wc),
                Access::new("energy", n, n),
                Access::new("sphere_ft", 0, n),
                Access::new("sphere_old", n.min(c.wall_contacts), 0),
                Access::new("status", 1, 1),
            ],
            ContactPass::Gather => vec![
                Access::new("sphere_ft", n, n),
                Access::new("energy", n, n),
                Access::new("wear", n, n),
                Access::new("nbr", n + p, 0),
                Access::new("inc", n + p, 0),
                Access::new("pair_out", p, 0),
                Access::new("status", 1, 1),
            ],
        }
    }
}
