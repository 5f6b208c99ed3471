//! The GPU twin of the coupled step (docs/COUPLING.md), one kernel struct per
//! `shaders/coupling/*.wgsl`:
//!
//! | file | kernel struct | shader |
//! |---|---|---|
//! | `fraction.rs` | [`FractionKernel`] | `shaders/coupling/fraction.wgsl` |
//! | `buffers.rs` (here) | [`CouplingBuffers`] | the per-cell and per-body coupling state |
//!
//! Kernels bind the DEM's [`SimBuffers`](crate::dem::gpu::SimBuffers) and the coupling's own
//! buffers by WGSL global name; fluid buffers are passed in as explicit `&wgpu::Buffer`s.

pub mod fraction;

use bytemuck::{Pod, Zeroable};

pub use fraction::FractionKernel;

pub use super::fraction::{DEFAULT_SUBSAMPLES, NO_OWNER};
use crate::fluid::grid::{Grid, G};
use crate::gpu::util::{self, STORAGE};
use crate::scene::Scene;

/// Fluid grid and coupling constants (uniform, 80 bytes; WGSL twin in
/// `shaders/coupling/types.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct CouplingParams {
    /// Fluid grid lower corner (xyz), m; w = cell edge h, m.
    pub origin_h: [f32; 4],
    /// Fluid cells per axis (xyz); w = their product.
    pub cells: [u32; 4],
    /// 1 where the fluid axis is periodic (xyz); w = ghost layers G of the padded face fields.
    pub periodic: [u32; 4],
    /// s: sub-points per cell edge (case `coupling.subsamples`, default 4).
    pub subsamples: u32,
    pub n_bodies: u32,
    pub n_spheres: u32,
    /// Candidate search widening beyond r + δ/2: r_max + skin, m (spheres move at most skin/2
    /// from where the DEM binned them).
    pub search: f32,
    /// Gravity (xyz), m/s²; w = the coupled step Δt, s.
    pub gravity_dt: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<CouplingParams>() == 80);

impl CouplingParams {
    /// Constants for `grid` and the DEM part of `scene`, `subsamples` sub-points per cell edge.
    pub fn new(grid: &Grid, scene: &Scene, subsamples: u32) -> CouplingParams {
        let n = grid.n.map(|x| x as u32);
        CouplingParams {
            origin_h: [grid.origin[0] as f32, grid.origin[1] as f32, grid.origin[2] as f32, grid.h as f32],
            cells: [n[0], n[1], n[2], n[0] * n[1] * n[2]],
            periodic: [
                u32::from(grid.periodic(0)),
                u32::from(grid.periodic(1)),
                u32::from(grid.periodic(2)),
                G as u32,
            ],
            subsamples: subsamples.max(1),
            n_bodies: scene.bodies.len() as u32,
            n_spheres: scene.spheres.len() as u32,
            search: (scene.max_radius() + scene.neighbor.skin) as f32,
            gravity_dt: [scene.gravity[0] as f32, scene.gravity[1] as f32, scene.gravity[2] as f32, 0.0],
        }
    }
}

/// Momentum sums of one body over its faces (80 bytes; docs/COUPLING.md §4 step 4).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BodyMomentum {
    /// M_c = Σ a_b ρ_p h³ over the faces of component c (xyz), kg.
    pub mass: [f32; 4],
    /// P_c = Σ a_b ρ_p u_c h³ (xyz), kg m/s.
    pub momentum: [f32; 4],
    /// L = Σ_c Σ a_b ρ_p ((x_f − X) × e_c u_c) h³ (xyz), kg m²/s.
    pub ang: [f32; 4],
    /// Field inertia J = Σ_c Σ a_b ρ_p h³ (r × e_c)(r × e_c)ᵀ about X: diagonal (xyz), kg m².
    pub j_diag: [f32; 4],
    /// Off-diagonal (xy, xz, yz) of J, kg m².
    pub j_off: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<BodyMomentum>() == 80);

/// The coupling's own device state, by WGSL global name.
pub struct CouplingBuffers {
    /// Uniform [`CouplingParams`].
    pub coupling: wgpu::Buffer,
    /// f32 per fluid cell (compact, x fastest): particle solid fraction.
    pub alpha_p: wgpu::Buffer,
    /// u32 per fluid cell: owner body or NO_OWNER.
    pub owner: wgpu::Buffer,
    /// f32 per fluid cell: owner density, kg/m³.
    pub rho_p: wgpu::Buffer,
    /// [`BodyMomentum`] per body, twice: [2b] after `impose` (Pⁿ), [2b + 1] after the fluid step (P*).
    pub body_mom: wgpu::Buffer,
    pub params: CouplingParams,
}

impl CouplingBuffers {
    pub fn new(device: &wgpu::Device, params: CouplingParams) -> CouplingBuffers {
        let cells = params.cells[3] as u64;
        let nb = params.n_bodies as u64;
        CouplingBuffers {
            coupling: util::buffer_init(
                device,
                "coupling",
                bytemuck::bytes_of(&params),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            ),
            alpha_p: util::buffer(device, "alpha_p", cells * 4, STORAGE),
            owner: util::buffer(device, "owner", cells * 4, STORAGE),
            rho_p: util::buffer(device, "rho_p", cells * 4, STORAGE),
            body_mom: util::buffer(device, "body_mom", 2 * nb * std::mem::size_of::<BodyMomentum>() as u64, STORAGE),
            params,
        }
    }

    /// Change the coupled step Δt (s) the next kernels use.
    pub fn set_dt(&mut self, queue: &wgpu::Queue, dt: f64) {
        self.params.gravity_dt[3] = dt as f32;
        queue.write_buffer(&self.coupling, 0, bytemuck::bytes_of(&self.params));
    }

    /// The buffer bound to the WGSL global `name`.
    pub fn get(&self, name: &str) -> Option<&wgpu::Buffer> {
        Some(match name {
            "coupling" => &self.coupling,
            "alpha_p" => &self.alpha_p,
            "owner" => &self.owner,
            "rho_p" => &self.rho_p,
            "body_mom" => &self.body_mom,
            _ => return None,
        })
    }
}
