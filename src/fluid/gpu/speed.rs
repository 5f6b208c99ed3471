//! Host side of `shaders/fluid/speed.wgsl` ([`SpeedKernel`]): the largest |u_c| over the
//! updated faces of each component (r `u{c}`, `mask{c}`, uniform `speed{c}` → w `smax`), the
//! input of the CFL rule of Δt (twin of `CpuFluid::max_speed`). Deterministic: non-negative
//! f32 maxima compared as u32 bit patterns (workgroup tree, then one `atomicMax` per
//! workgroup); the 16-byte `smax` is read back with the step's statistics, so the host picks
//! the next Δt from the previous step's maxima without an extra readback.

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::grid::Grid;
use crate::gpu::util::{self, Entry};

/// Twin of WGSL `Speed` (one per face component).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct SpeedParams {
    /// Cells per axis, .w = face component.
    pub n: [u32; 4],
    /// Face extents of the component, .w = face count.
    pub fd: [u32; 4],
}
const _: () = assert!(size_of::<SpeedParams>() == 32);

/// The parameter block of each component (uniforms `speed0..2`).
pub fn params(grid: &Grid) -> [SpeedParams; 3] {
    let n = grid.n.map(|x| x as u32);
    [0, 1, 2].map(|c| {
        let d = grid.face_dims(c);
        SpeedParams {
            n: [n[0], n[1], n[2], c as u32],
            fd: [d[0] as u32, d[1] as u32, d[2] as u32, (d[0] * d[1] * d[2]) as u32],
        }
    })
}

/// `clear`, then `reduce` per component.
pub struct SpeedKernel {
    pub clear: Entry,
    pub reduce: [Entry; 3],
    faces: [u64; 3],
    max_dim: u32,
}

impl SpeedKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<SpeedKernel> {
        let m = crate::shaders::compile(device, "fluid/speed.wgsl")?;
        let mut reduce = Vec::new();
        let mut clear = None;
        for c in 0..3 {
            let map = [("sp", format!("speed{c}")), ("uf", format!("u{c}")), ("mask", format!("mask{c}"))];
            let look = b.bind(&map);
            reduce.push(Entry::new(device, &m, "reduce", &look)?);
            if c == 0 {
                clear = Some(Entry::new(device, &m, "clear", &look)?);
            }
        }
        Ok(SpeedKernel {
            clear: util::entry_once(clear, "fluid speed.clear")?,
            reduce: util::entry_array(reduce, "fluid speed.reduce")?,
            faces: b.faces,
            max_dim: b.max_dim,
        })
    }

    /// Record `clear` and the three `reduce` passes.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.clear.dispatch(pass, [1, 1, 1]);
        for c in 0..3 {
            self.reduce[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }

    /// Decode the 16-byte `smax` (as read back) into max |u_c|, m/s.
    pub fn decode(bytes: &[u8]) -> [f64; 3] {
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[..12]);
        [0, 1, 2].map(|c| f32::from_bits(w[c]) as f64)
    }
}
