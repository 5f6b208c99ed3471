//! Host side of `shaders/fluid/momentum.wgsl` ([`MomentumKernel`]): the twin (f32) of the CPU
//! step's mixture properties and F(u) = advection (MUSCL, the same limiter) + explicit
//! viscosity + gravity on the updated faces (`CpuFluid::momentum_rhs` is the reference;
//! `tests/fluid_gpu_momentum.rs` compares them), and the SSP-RK2 stage combination.
//!
//! Passes and buffers (names of [`FluidBuffers`]): `properties` (r `phi` → w `rho`, `mu`);
//! `properties_mixture` (r `phi`, `alpha_p`, `rho_p` → w `rho`, `mu`, `rho_fl`: the coupled
//! step's); `rhs_mixture` (as `rhs`, plus `rho_fl` for the advective term's share);
//! `rhs` per component c (r `u0..2`, `rho`, `mu`, `mask{c}` → w `f{c}`; 0 on faces not
//! updated); `stage` per component (r `u{c}`, `f{c}`, `ubase{c}`, uniform `stage` → w
//! `pred{c}` = s_a·ubase + s_b·(u + Δt f); ghosts not written).

use std::mem::size_of;

use bytemuck::{Pod, Zeroable};

use super::buffers::FluidBuffers;
use super::groups;
use crate::error::Result;
use crate::fluid::case::{FluidSpec, Limiter};
use crate::fluid::grid::{Field, Grid};
use crate::gpu::util::{self, Entry};

/// Twin of WGSL `Momentum` (one per face component).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct MomentumParams {
    /// Cells per axis, .w = face component.
    pub n: [u32; 4],
    /// Face extents of the component, .w = face count.
    pub fd: [u32; 4],
    /// Active-axis flags, .w = padded cell count.
    pub axes: [u32; 4],
    /// h, g_c, limiter code (0 van Leer, 1 minmod, 2 central), 0.
    pub par: [f32; 4],
    /// ρ_w, ρ_a, μ_w, μ_a.
    pub phase: [f32; 4],
}
const _: () = assert!(size_of::<MomentumParams>() == 80);

/// Twin of WGSL `Stage`: Δt, s_a, s_b, 0 (see [`FluidBuffers::set_stage`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct StageParams {
    pub c: [f32; 4],
}
const _: () = assert!(size_of::<StageParams>() == 16);

/// Limiter code shared with `momentum.wgsl`.
pub fn limiter_code(l: Limiter) -> u32 {
    match l {
        Limiter::VanLeer => 0,
        Limiter::Minmod => 1,
        Limiter::None => 2,
    }
}

/// The parameter block of each face component (uniforms `momentum0..2`).
pub fn params(grid: &Grid, spec: &FluidSpec) -> [MomentumParams; 3] {
    let padded = Field::new(grid.n).data.len() as u32;
    let n = grid.n.map(|x| x as u32);
    let active = [0, 1, 2].map(|a| u32::from(!(grid.n[a] == 1 && grid.periodic(a))));
    let (w, a) = (spec.water, spec.air);
    [0, 1, 2].map(|c| {
        let d = grid.face_dims(c);
        let count = d[0] * d[1] * d[2];
        MomentumParams {
            n: [n[0], n[1], n[2], c as u32],
            fd: [d[0] as u32, d[1] as u32, d[2] as u32, count as u32],
            axes: [active[0], active[1], active[2], padded],
            par: [grid.h as f32, spec.gravity[c] as f32, limiter_code(spec.advection.limiter) as f32, 0.0],
            phase: [w.density as f32, a.density as f32, w.viscosity as f32, a.viscosity as f32],
        }
    })
}

/// The pipelines of `momentum.wgsl`: `properties`, and `rhs`, `stage` per face component.
pub struct MomentumKernel {
    pub properties: Entry,
    /// The coupled step's mixture with the particle cells `alpha_p`, `rho_p`.
    pub properties_mixture: Entry,
    pub rhs: [Entry; 3],
    /// The coupled step's F(u) (advective term × ρ_fl,f/ρ_f).
    pub rhs_mixture: [Entry; 3],
    pub stage: [Entry; 3],
    padded: u64,
    faces: [u64; 3],
    max_dim: u32,
}

impl MomentumKernel {
    pub fn new(device: &wgpu::Device, b: &FluidBuffers) -> Result<MomentumKernel> {
        let m = crate::shaders::compile(device, "fluid/momentum.wgsl")?;
        let mut rhs = Vec::new();
        let mut rhs_mixture = Vec::new();
        let mut stage = Vec::new();
        let mut properties = None;
        let mut mixture = None;
        for c in 0..3 {
            let map = [
                ("mp", format!("momentum{c}")),
                ("st", "stage".to_string()),
                ("us", format!("u{c}")),
                ("f", format!("f{c}")),
                ("mask", format!("mask{c}")),
                ("base", format!("ubase{c}")),
                ("pred", format!("pred{c}")),
            ];
            let look = b.bind(&map);
            rhs.push(Entry::new(device, &m, "rhs", &look)?);
            rhs_mixture.push(Entry::new(device, &m, "rhs_mixture", &look)?);
            stage.push(Entry::new(device, &m, "stage", &look)?);
            if c == 0 {
                properties = Some(Entry::new(device, &m, "properties", &look)?);
                mixture = Some(Entry::new(device, &m, "properties_mixture", &look)?);
            }
        }
        Ok(MomentumKernel {
            properties: util::entry_once(properties, "fluid momentum.properties")?,
            properties_mixture: util::entry_once(mixture, "fluid momentum.properties_mixture")?,
            rhs: util::entry_array(rhs, "fluid momentum.rhs")?,
            rhs_mixture: util::entry_array(rhs_mixture, "fluid momentum.rhs_mixture")?,
            stage: util::entry_array(stage, "fluid momentum.stage")?,
            padded: b.padded_cells,
            faces: b.faces,
            max_dim: b.max_dim,
        })
    }

    /// Record `properties` (ρ, μ from φ).
    pub fn dispatch_properties(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.properties.dispatch(pass, groups(self.padded, self.max_dim));
    }

    /// Record `properties_mixture` (ρ, μ from φ and the particle cells `alpha_p`, `rho_p`).
    pub fn dispatch_properties_mixture(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.properties_mixture.dispatch(pass, groups(self.padded, self.max_dim));
    }

    /// Record the three `rhs` passes.
    pub fn dispatch_rhs(&self, pass: &mut wgpu::ComputePass<'_>) {
        for c in 0..3 {
            self.rhs[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }

    /// Record the three `rhs_mixture` passes (a coupled step).
    pub fn dispatch_rhs_mixture(&self, pass: &mut wgpu::ComputePass<'_>) {
        for c in 0..3 {
            self.rhs_mixture[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }

    /// Record the three `stage` passes (after [`MomentumKernel::dispatch_rhs`]).
    pub fn dispatch_stage(&self, pass: &mut wgpu::ComputePass<'_>) {
        for c in 0..3 {
            self.stage[c].dispatch(pass, groups(self.faces[c], self.max_dim));
        }
    }
}
