//! Host side of `shaders/fluid/fillu.wgsl` ([`FillVelocityKernel`]): the ghost layers and the
//! wall/inflow boundary faces of the padded face velocities `u0..2`, per component along x, y,
//! z in that order (uniforms `fillu{c}.{axis}`); twin of `grid::fill_velocity` (every side
//! kind: no-slip, free-slip, moving, inflow with depth, outflow, periodic). Also the outflow
//! extrapolation of the normal component on a predicted velocity (twin of
//! `cpu::extrapolate_outflow`).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::{groups, inflow_depth, lines, side_code};
use crate::error::Result;
use crate::fluid::grid::{Field, Grid, Side};
use crate::gpu::util::Entry;

/// Twin of WGSL `FillU`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct FillUParams {
    /// Padded extents of the component's field, .w = axis.
    pub np: [u32; 4],
    /// Cells per axis, .w = component.
    pub n: [u32; 4],
    /// Side codes low, high, 0, 0.
    pub sides: [u32; 4],
    /// `velocity[c]` low, high; depth low, high (m/s, m).
    pub vel: [f32; 4],
    /// h, 0, 0, 0.
    pub par: [f32; 4],
}
const _: () = assert!(size_of::<FillUParams>() == 80);

/// The parameter block of (component c, axis) at `[c][axis]` (uniforms `fillu{c}.{axis}`).
pub fn params(grid: &Grid) -> [[FillUParams; 3]; 3] {
    let n = grid.n.map(|x| x as u32);
    [0, 1, 2].map(|c| {
        let np = Field::new(grid.face_dims(c)).np;
        [0, 1, 2].map(|axis| {
            let sides = grid.sides[axis];
            let vel = |s: Side| match s {
                Side::Moving { velocity } | Side::Inflow { velocity, .. } => velocity[c] as f32,
                _ => 0.0,
            };
            FillUParams {
                np: [np[0] as u32, np[1] as u32, np[2] as u32, axis as u32],
                n: [n[0], n[1], n[2], c as u32],
                sides: [side_code(sides[0]), side_code(sides[1]), 0, 0],
                vel: [vel(sides[0]), vel(sides[1]), inflow_depth(sides[0]), inflow_depth(sides[1])],
                par: [grid.h as f32, 0.0, 0.0, 0.0],
            }
        })
    })
}

/// `fill_velocity` per (component, axis), and `extrapolate_outflow` per component with an
/// outflow side on its own axis.
pub struct FillVelocityKernel {
    pub fill: Vec<(Entry, u64)>,
    pub extrapolate: Vec<(Entry, u64)>,
    max_dim: u32,
}

impl FillVelocityKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<FillVelocityKernel> {
        let m = crate::shaders::compile(device, "fluid/fillu.wgsl")?;
        let grid = &b.grid;
        let mut fill = Vec::new();
        let mut extrapolate = Vec::new();
        for c in 0..3 {
            let np = Field::new(grid.face_dims(c)).np;
            for axis in 0..3 {
                let map = [("fu", format!("fillu{c}.{axis}")), ("uf", format!("u{c}"))];
                let look = b.bind(&map);
                fill.push((Entry::new(device, &m, "fill_velocity", &look)?, lines(np, axis)));
                if axis == c && grid.sides[axis].contains(&Side::Outflow) {
                    extrapolate.push((Entry::new(device, &m, "extrapolate_outflow", &look)?, lines(np, axis)));
                }
            }
        }
        Ok(FillVelocityKernel { fill, extrapolate, max_dim: b.max_dim })
    }

    /// Record the nine fills (component-major, axes x, y, z).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>) {
        for (e, l) in &self.fill {
            e.dispatch(pass, groups(*l, self.max_dim));
        }
    }

    /// Record the outflow extrapolation (before [`FillVelocityKernel::dispatch`], on a
    /// predicted velocity). Records nothing without outflow sides.
    pub fn dispatch_extrapolate(&self, pass: &mut wgpu::ComputePass<'_>) {
        for (e, l) in &self.extrapolate {
            e.dispatch(pass, groups(*l, self.max_dim));
        }
    }
}
