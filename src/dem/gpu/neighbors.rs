//! Host side of `shaders/dem/neighbors.wgsl`: the rebuild test, the GPU-side rebuild gate
//! (indirect dispatch arguments), own-list building, copy-back and the incoming lists.

use super::buffers::{Launch, SimBuffers, IND_SPHERES};
use super::traffic::{Access, LiveCounts};
use crate::error::Result;
use crate::gpu::util::Entry;

/// Indirect-dispatch size classes of the rebuild passes (WGSL: `N_INDIRECT`): cells, spheres,
/// scan blocks, one workgroup. `args` holds N_INDIRECT live (x, y, z) triples, then the same
/// number of host-written full sizes that `prepare` copies (or zeroes) into the live ones.
pub const N_INDIRECT: u32 = 4;

/// The split arrays of `neighbors.wgsl` in the order of its accessor block.
pub const SPLITS: [&str; 2] = ["hist", "hist_new"];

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
        let m = b.compile(device, "dem/neighbors.wgsl", &SPLITS)?;
        Ok(NeighborsKernel {
            check: b.entry(device, &m, "check")?,
            prepare: b.entry(device, &m, "prepare")?,
            build: b.entry(device, &m, "build")?,
            copy_back: b.entry(device, &m, "copy_back")?,
            incoming: b.entry(device, &m, "incoming")?,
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

    /// Elements each pass reads and writes (`super::traffic`). `build` writes every slot of
    /// the fixed-stride new lists (live partners, then NO_PARTNER and zero histories) and reads
    /// the old live entries; `copy_back` copies every slot; `incoming` scans the owners' live
    /// entries and writes as many incoming keys.
    pub fn traffic(which: NeighborsPass, c: &LiveCounts) -> Vec<Access> {
        let (n, p, slots) = (c.spheres, c.pairs, c.spheres * c.cap);
        match which {
            NeighborsPass::Check => vec![
                Access::new("spheres", n, 0),
                Access::new("pos_at_build", n, 0),
                Access::new("status", 0, 1),
            ],
            NeighborsPass::Prepare => {
                let live = 3 * N_INDIRECT as u64;
                vec![Access::new("status", 1, 1), Access::new("args", live, live)]
            }
            NeighborsPass::Build => vec![
                Access::new("spheres", n, 0),
                Access::new("cell_start", c.cells + 1, 0),
                Access::new("sorted", n, 0),
                Access::new("nbr", n + p, 0),
                Access::new("hist", p, 0),
                Access::new("nbr_new", 0, n + slots),
                Access::new("hist_new", 0, slots),
                Access::new("status", 1, 1),
            ],
            NeighborsPass::CopyBack => vec![
                Access::new("nbr_new", n + slots, 0),
                Access::new("hist_new", slots, 0),
                Access::new("nbr", 0, n + slots),
                Access::new("hist", 0, slots),
                Access::new("spheres", n, 0),
                Access::new("pos_at_build", 0, n),
            ],
            NeighborsPass::Incoming => vec![
                Access::new("spheres", n, 0),
                Access::new("cell_start", c.cells + 1, 0),
                Access::new("sorted", n, 0),
                Access::new("nbr", n + p, 0),
                Access::new("inc", 0, n + p),
                Access::new("status", 1, 1),
            ],
        }
    }
}
