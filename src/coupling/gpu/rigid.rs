//! Host side of `shaders/coupling/rigid.wgsl`: the rigid projection (docs/COUPLING.md §2, §4,
//! AMENDMENT 1 §3) — `prepare` (body motion and cell box), `impose` (per face), `reduce` (one
//! workgroup per body, fixed-order tree), `hydro_force` (F_h, T_h straight into the DEM's
//! `body_ext`), `switch_momentum` and `exchange` (the momentum-keeping motions `impose` writes).

use crate::dem::gpu::SimBuffers;
use crate::dem::types::WG;
use crate::error::Result;
use crate::gpu::util::{self, Entry};

use super::CouplingBuffers;

/// The fluid buffers the kernels bind (whoever owns them): padded face velocities per
/// component, the padded cell mixture density and water fraction, all f32 in the
/// `grid::Field` layout.
#[derive(Clone, Copy)]
pub struct FluidRefs<'a> {
    /// `u_x`, `u_y`, `u_z`, m/s.
    pub u: [&'a wgpu::Buffer; 3],
    /// `rho`, kg/m³ (the last `properties`).
    pub rho: &'a wgpu::Buffer,
    /// `phi`, the water fraction of the whole cell (the free-surface test of the fluid parts,
    /// the refill of the bodies' φ hole).
    pub phi: &'a wgpu::Buffer,
    /// `solid`, the static solid fraction α_s per cell (compact; the refill).
    pub solid: &'a wgpu::Buffer,
}

impl<'a> FluidRefs<'a> {
    pub(crate) fn get(&self, name: &str) -> Option<&'a wgpu::Buffer> {
        Some(match name {
            "u_x" => self.u[0],
            "u_y" => self.u[1],
            "u_z" => self.u[2],
            "rho" => self.rho,
            "phi" => self.phi,
            "solid" => self.solid,
            _ => return None,
        })
    }
}

/// The passes of `rigid.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigidPass {
    Prepare,
    Impose,
    Reduce,
    HydroForce,
    SwitchCells,
    Switch,
    Exchange,
    /// The fluid parts (`coupling.partial_faces = "fluid_part"`): per face the total body
    /// weight, the body parts in and out of `u_*` around a `reduce`, the free-surface test's
    /// seven cell passes and the parts' update after the fluid step.
    FaceWeight,
    PartsOut,
    PartsBack,
    Surface(SurfacePass),
    AdvanceParts,
}

/// The cell passes of the fluid parts' free-surface test, in order (`rigid.wgsl`; the
/// discriminant is the place in [`SurfacePass::ALL`] and in `RigidKernel::surface`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SurfacePass {
    SolidX,
    SolidY,
    SolidZ,
    Air,
    NearX,
    NearY,
    NearZ,
}

impl SurfacePass {
    pub const ALL: [SurfacePass; 7] = [
        SurfacePass::SolidX,
        SurfacePass::SolidY,
        SurfacePass::SolidZ,
        SurfacePass::Air,
        SurfacePass::NearX,
        SurfacePass::NearY,
        SurfacePass::NearZ,
    ];
    fn entry(self) -> &'static str {
        match self {
            SurfacePass::SolidX => "solid_x",
            SurfacePass::SolidY => "solid_y",
            SurfacePass::SolidZ => "solid_z",
            SurfacePass::Air => "air",
            SurfacePass::NearX => "near_x",
            SurfacePass::NearY => "near_y",
            SurfacePass::NearZ => "near_z",
        }
    }
}

pub struct RigidKernel {
    pub prepare: Entry,
    pub impose: Entry,
    pub reduce: Entry,
    pub hydro_force: Entry,
    pub switch_cells: Entry,
    pub switch_momentum: Entry,
    pub exchange: Entry,
    pub face_weight: Entry,
    pub parts_out: Entry,
    pub parts_back: Entry,
    /// In [`SurfacePass::ALL`]'s order.
    pub surface: Vec<Entry>,
    pub advance_parts: Entry,
    body_groups: [u32; 3],
    face_groups: [u32; 3],
    cell_groups: [u32; 3],
    reduce_groups: [u32; 3],
}

impl RigidKernel {
    /// Binds the DEM's `params`, `bodies`, `spheres`, `body_ext`, the coupling's `coupling`,
    /// `body_c`, `body_x`, `alpha_p`, `owner`, `owner_old`, `alpha_old`, `rho_p_old`, `rho_p`,
    /// `cell_sw`, `face_mask`, `u_part`, `u_save`, `face_a`, `near_a`, `near_b` and the fluid's
    /// `u_x`, `u_y`, `u_z`, `rho`, `phi`.
    pub fn new(
        device: &wgpu::Device,
        dem: &SimBuffers,
        cb: &CouplingBuffers,
        fluid: FluidRefs<'_>,
    ) -> Result<RigidKernel> {
        let m = crate::shaders::compile(device, "coupling/rigid.wgsl")?;
        let get = |name: &str| cb.get(name).or_else(|| dem.get(name)).or_else(|| fluid.get(name));
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let p = &cb.params;
        let faces = super::face_count([p.cells[0] as u64, p.cells[1] as u64, p.cells[2] as u64]);
        Ok(RigidKernel {
            prepare: Entry::new(device, &m, "prepare", &get)?,
            impose: Entry::new(device, &m, "impose", &get)?,
            reduce: Entry::new(device, &m, "reduce", &get)?,
            hydro_force: Entry::new(device, &m, "hydro_force", &get)?,
            switch_cells: Entry::new(device, &m, "switch_cells", &get)?,
            switch_momentum: Entry::new(device, &m, "switch_momentum", &get)?,
            exchange: Entry::new(device, &m, "exchange", &get)?,
            face_weight: Entry::new(device, &m, "face_weight", &get)?,
            parts_out: Entry::new(device, &m, "parts_out", &get)?,
            parts_back: Entry::new(device, &m, "parts_back", &get)?,
            surface: SurfacePass::ALL.iter().map(|s| Entry::new(device, &m, s.entry(), &get)).collect::<Result<_>>()?,
            advance_parts: Entry::new(device, &m, "advance_parts", &get)?,
            body_groups: util::groups_2d(p.n_bodies as u64, WG, max_dim),
            face_groups: util::groups_2d(faces, WG, max_dim),
            cell_groups: util::groups_2d(p.cells[3] as u64, WG, max_dim),
            reduce_groups: util::groups_2d(p.n_bodies as u64, 1, max_dim),
        })
    }

    pub fn entry(&self, which: RigidPass) -> &Entry {
        match which {
            RigidPass::Prepare => &self.prepare,
            RigidPass::Impose => &self.impose,
            RigidPass::Reduce => &self.reduce,
            RigidPass::HydroForce => &self.hydro_force,
            RigidPass::SwitchCells => &self.switch_cells,
            RigidPass::Switch => &self.switch_momentum,
            RigidPass::Exchange => &self.exchange,
            RigidPass::FaceWeight => &self.face_weight,
            RigidPass::PartsOut => &self.parts_out,
            RigidPass::PartsBack => &self.parts_back,
            RigidPass::Surface(s) => &self.surface[s as usize],
            RigidPass::AdvanceParts => &self.advance_parts,
        }
    }

    /// Record `which`: over bodies (prepare, hydro_force, exchange), faces (impose and the
    /// fluid parts' face passes), cells (switch_cells, the free-surface test), one workgroup per
    /// body (reduce, switch_momentum).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, which: RigidPass) {
        let groups = match which {
            RigidPass::Impose
            | RigidPass::FaceWeight
            | RigidPass::PartsOut
            | RigidPass::PartsBack
            | RigidPass::AdvanceParts => self.face_groups,
            RigidPass::SwitchCells | RigidPass::Surface(_) => self.cell_groups,
            RigidPass::Reduce | RigidPass::Switch => self.reduce_groups,
            _ => self.body_groups,
        };
        self.entry(which).dispatch(pass, groups);
    }
}
