//! Host side of `shaders/fluid/fill.wgsl` ([`FillKernel`]): the ghost layers of a padded cell
//! scalar along x, y, z, the twin of `grid::fill_scalar`. Two bindings of the same pipeline:
//! φ (uniforms `fill.phi0..2`, rw `phi`; for the VOF) and μ (uniforms `fill.mu0..2`, rw `mu`;
//! mirror, periodic wrap, the air viscosity on inflow sides; after the Smagorinsky pass).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::{cell_np, groups, inflow_depth, lines, side_code};
use crate::error::Result;
use crate::fluid::grid::Grid;
use crate::gpu::util::{self, Entry};

/// Scalar ghost fill along one axis (twin of WGSL `Fill`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct FillParams {
    pub np: [u32; 4],
    pub n: [u32; 4],
    pub sides: [u32; 4],
    pub depth: [f32; 4],
}
const _: () = assert!(size_of::<FillParams>() == 64);

/// Parameter blocks of φ's fill per axis (`fill.phi0..2`), or with `mu_air` = Some(μ_a, Pa s)
/// of μ's fill (`fill.mu0..2`: sides.z = 1 selects the viscosity rule).
pub fn params(grid: &Grid, mu_air: Option<f64>) -> [FillParams; 3] {
    let np = cell_np(grid);
    let n = grid.n.map(|x| x as u32);
    [0, 1, 2].map(|a| {
        let s = grid.sides[a];
        FillParams {
            np: [np[0] as u32, np[1] as u32, np[2] as u32, a as u32],
            n: [n[0], n[1], n[2], 0],
            sides: [side_code(s[0]), side_code(s[1]), u32::from(mu_air.is_some()), 0],
            depth: [inflow_depth(s[0]), inflow_depth(s[1]), grid.h as f32, mu_air.unwrap_or(0.0) as f32],
        }
    })
}

/// `fill_scalar` bound to φ and (with Smagorinsky) to μ, per axis.
pub struct FillKernel {
    pub phi: Option<[Entry; 3]>,
    pub mu: Option<[Entry; 3]>,
    lines: [u64; 3],
    max_dim: u32,
}

impl FillKernel {
    /// `with_phi`: bind φ (the VOF runs); μ is bound when the set has Smagorinsky's buffers.
    pub fn new(device: &wgpu::Device, b: &FluidBuffers, with_phi: bool) -> Result<FillKernel> {
        let m = crate::shaders::compile(device, "fluid/fill.wgsl")?;
        let build = |field: &str, params: &str| -> Result<[Entry; 3]> {
            let mut v = Vec::new();
            for a in 0..3 {
                let map = [("fp", format!("{params}{a}")), ("phi", field.to_string())];
                v.push(Entry::new(device, &m, "fill_scalar", &b.bind(&map))?);
            }
            util::entry_array(v, "fluid fill")
        };
        let np = cell_np(&b.grid);
        Ok(FillKernel {
            phi: if with_phi { Some(build("phi", "fill.phi")?) } else { None },
            mu: if b.smagorinsky { Some(build("mu", "fill.mu")?) } else { None },
            lines: [0, 1, 2].map(|a| lines(np, a)),
            max_dim: b.max_dim,
        })
    }

    fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, e: &Option<[Entry; 3]>) {
        if let Some(e) = e {
            for a in 0..3 {
                e[a].dispatch(pass, groups(self.lines[a], self.max_dim));
            }
        }
    }

    /// Record φ's ghost fill (x, y, z).
    pub fn dispatch_phi(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.dispatch(pass, &self.phi);
    }

    /// Record μ's ghost fill (x, y, z).
    pub fn dispatch_mu(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.dispatch(pass, &self.mu);
    }
}
