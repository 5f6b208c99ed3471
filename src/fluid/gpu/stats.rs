//! Host side of `shaders/fluid/stats.wgsl` ([`StatsKernel`]): water volume Σφ h³ and max
//! |∇·u| over the open cells, two-stage reductions in a fixed order (deterministic, no float
//! atomics): `partial` (r `u0..2`, `phi`, `solid`, uniform `stats` → w `stats_part`), `finish`
//! (→ w `stats_out`, 16 bytes read back with the step's other scalars). Twins:
//! `CpuFluid::water_volume`, `CpuFluid::max_divergence`.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use crate::error::Result;
use crate::fluid::grid::Grid;
use crate::gpu::util::Entry;

/// Twin of WGSL `Stats`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct StatsParams {
    /// Cells per axis, .w = cell count.
    pub n: [u32; 4],
    /// Active-axis flags, .w = workgroups of the `partial` dispatch.
    pub axes: [u32; 4],
    /// h (m), 0, 0, 0.
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<StatsParams>() == 48);

/// The parameter block (uniform `stats`) for `nparts` workgroups of `partial`.
pub fn params(grid: &Grid, nparts: u32) -> StatsParams {
    let n = grid.n.map(|x| x as u32);
    let axes = [0, 1, 2].map(|a| u32::from(!(grid.n[a] == 1 && grid.periodic(a))));
    StatsParams {
        n: [n[0], n[1], n[2], grid.cells() as u32],
        axes: [axes[0], axes[1], axes[2], nparts],
        par: [grid.h as f32, 0.0, 0.0, 0.0],
    }
}

/// `partial` over the cells, then `finish` in one workgroup.
pub struct StatsKernel {
    pub partial: Entry,
    pub finish: Entry,
    groups: [u32; 3],
    h: f64,
}

impl StatsKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<StatsKernel> {
        let m = crate::shaders::compile(device, "fluid/stats.wgsl")?;
        let map = [("sp", "stats".to_string()), ("part", "stats_part".to_string()), ("out", "stats_out".to_string())];
        let look = b.bind(&map);
        Ok(StatsKernel {
            partial: Entry::new(device, &m, "partial", &look)?,
            finish: Entry::new(device, &m, "finish", &look)?,
            groups: b.stats_groups,
            h: b.grid.h,
        })
    }

    /// Record both stages.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.partial.dispatch(pass, self.groups);
        self.finish.dispatch(pass, [1, 1, 1]);
    }

    /// Decode the 16-byte `stats_out`: (water volume m³, max |∇·u| 1/s).
    pub fn decode(&self, bytes: &[u8]) -> (f64, f64) {
        let v: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[..8]);
        (v[0] as f64 * self.h.powi(3), v[1] as f64)
    }
}
