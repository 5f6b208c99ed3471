//! Host side of `shaders/fluid/correct.wgsl` ([`CorrectKernel`]): the projection's face
//! correction u_f −= (τ/h) w_f Δp (r `w{c}`, `pcg_base`, `pcg_delta`, uniform
//! `correct{s}.{c}` → rw `u{c}`); twin of the correction loop in `CpuFluid::project`. The
//! pressure is the solver's split solution p = p₀ + δ (`pcg_base` + `pcg_delta`,
//! [`super::SolverBuffers`]): Δp is taken as Δp₀ + Δδ, the gradient of the unrounded sum. One
//! parameter block per (RK stage s: τ = Δt, Δt/2; component c).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::grid::Grid;
use crate::gpu::util::{self, Entry};

/// Twin of WGSL `Correct`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct CorrectParams {
    /// Cells per axis, .w = face component.
    pub n: [u32; 4],
    /// Face extents of the component, .w = face count.
    pub fd: [u32; 4],
    /// h, τ, periodic flag, 0.
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<CorrectParams>() == 48);

/// The parameter block of each component with τ = 1 s (the step writes τ per stage).
pub fn params(grid: &Grid) -> [CorrectParams; 3] {
    let n = grid.n.map(|x| x as u32);
    [0, 1, 2].map(|c| {
        let d = grid.face_dims(c);
        CorrectParams {
            n: [n[0], n[1], n[2], c as u32],
            fd: [d[0] as u32, d[1] as u32, d[2] as u32, (d[0] * d[1] * d[2]) as u32],
            par: [grid.h as f32, 1.0, if grid.periodic(c) { 1.0 } else { 0.0 }, 0.0],
        }
    })
}

/// `correct` per (RK stage, component).
pub struct CorrectKernel {
    pub entry: [[Entry; 3]; 2],
    faces: [u64; 3],
    max_dim: u32,
}

impl CorrectKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<CorrectKernel> {
        let m = crate::shaders::compile(device, "fluid/correct.wgsl")?;
        let mut stages = Vec::new();
        for s in 0..2 {
            let mut entries = Vec::new();
            for c in 0..3 {
                let map = [
                    ("cp", format!("correct{s}.{c}")),
                    ("wf", format!("w{c}")),
                    ("p", "pcg_delta".to_string()),
                    ("p0", "pcg_base".to_string()),
                    ("uf", format!("u{c}")),
                ];
                entries.push(Entry::new(device, &m, "correct", &b.bind(&map))?);
            }
            stages.push(util::entry_array(entries, "fluid correct")?);
        }
        let entry: [[Entry; 3]; 2] =
            stages.try_into().map_err(|_| crate::error::Error::Gpu("fluid correct: stages".into()))?;
        Ok(CorrectKernel { entry, faces: b.faces, max_dim: b.max_dim })
    }

    /// Record the correction of RK stage `stage` (0 or 1), three components.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, stage: usize) {
        for c in 0..3 {
            self.entry[stage][c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }
}
