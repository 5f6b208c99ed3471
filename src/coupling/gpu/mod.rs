//! The GPU twin of the coupled step (docs/COUPLING.md), one kernel struct per
//! `shaders/coupling/*.wgsl`:
//!
//! | file | kernel struct | shader |
//! |---|---|---|
//! | `fraction.rs` | [`FractionKernel`] | `shaders/coupling/fraction.wgsl` |
//! | `rigid.rs` | [`RigidKernel`] | `shaders/coupling/rigid.wgsl` |
//! | `refill.rs` | [`RefillKernel`] | `shaders/coupling/refill.wgsl` |
//! | (here) | [`CouplingBuffers`] | the per-cell and per-body coupling state |
//! | (here) | [`GpuCoupling`] | the passes before and after the fluid step, in order |
//! | `stepped.rs` | [`GpuCoupled`] | the whole coupled step: GPU DEM, GPU fluid with particles, the coupling |
//!
//! Kernels bind the DEM's [`SimBuffers`](crate::dem::gpu::SimBuffers) and the coupling's own
//! buffers by WGSL global name; fluid buffers are passed in as explicit `&wgpu::Buffer`s.

pub mod fraction;
pub mod refill;
pub mod rigid;
pub mod stepped;

use bytemuck::{Pod, Zeroable};

use crate::dem::gpu::SimBuffers;
use crate::error::Result;
pub use fraction::{FractionKernel, FractionPass};
pub use refill::{RefillKernel, RefillPass};
pub use rigid::{FluidRefs, RigidKernel, RigidPass, SurfacePass};
pub use stepped::GpuCoupled;

pub use super::fraction::{DEFAULT_SUBSAMPLES, NO_OWNER};
use crate::coupling::case::PartialFaces;
use crate::fluid::grid::{Grid, G};
use crate::gpu::util::{self, STORAGE};
use crate::scene::Scene;

/// Constants of the coupling kernels (WGSL prelude, generated: never typed twice).
pub fn prelude() -> String {
    let mut s = crate::gpu::shaders::u32_constants(
        "cdema::coupling::gpu::prelude() from src/coupling/fraction.rs, src/coupling/refill.rs and src/coupling/gpu/mod.rs",
        &[
            ("NO_OWNER", NO_OWNER),
            ("NO_PART", NO_PART),
            ("REFILL_AIR_REACH", crate::coupling::refill::AIR_REACH as u32),
            ("FACE_UPDATED", crate::coupling::rigid::FACE_UPDATED),
            ("FACE_OPEN", crate::coupling::rigid::FACE_OPEN),
        ],
    );
    s.push_str(&format!("const REFILL_AIR_PHI: f32 = {:e};\n", crate::coupling::refill::AIR_PHI as f32));
    s
}

/// Fluid grid and coupling constants (uniform, 112 bytes; WGSL twin in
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
    /// The material whose bodies get no hydrodynamic load (`rigid::unloaded_material`;
    /// u32::MAX: none).
    pub unloaded: u32,
    /// Water density ρ_w, kg/m³ (`fluid.water.density`): `switch_cells` books the bodies'
    /// excess mass α_p (ρ_p − ρ_w); `advance_parts` gives the fluid parts the water's weight.
    pub water_density: f32,
    /// 1 when the partial faces keep a fluid part (`coupling.partial_faces = "fluid_part"`),
    /// 0 for the blend.
    pub fluid_part: u32,
    /// Skin-friction rate of the fluid parts, k ν_w / h² (`coupling.skin_friction` k), 1/s.
    pub skin_rate: f32,
    /// Per axis (xyz) the grid's open sides (inflow or outflow, `rigid::open_side`): bit 0
    /// the low side, bit 1 the high side; w = 0.
    pub open: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<CouplingParams>() == 112);

impl CouplingParams {
    /// Cells of the fluid's padded cell layout, (n + 2G) per axis.
    pub fn padded_cells(&self) -> u64 {
        (0..3).map(|a| (self.cells[a] + 2 * self.periodic[3]) as u64).product()
    }

    /// Constants for `grid` and the DEM part of `scene`, `subsamples` sub-points per cell edge.
    pub fn new(grid: &Grid, scene: &Scene, subsamples: u32) -> CouplingParams {
        let n = grid.n.map(|x| x as u32);
        // bit s of axis a: side s (0 low, 1 high) is open
        let open = |a: usize| (0..2).filter(|&s| crate::coupling::rigid::open_side(grid, a, s)).map(|s| 1u32 << s).sum();
        CouplingParams {
            origin_h: [grid.origin[0] as f32, grid.origin[1] as f32, grid.origin[2] as f32, grid.h as f32],
            cells: [n[0], n[1], n[2], n[0] * n[1] * n[2]],
            periodic: [u32::from(grid.periodic(0)), u32::from(grid.periodic(1)), u32::from(grid.periodic(2)), G as u32],
            subsamples: subsamples.max(1),
            n_bodies: scene.bodies.len() as u32,
            n_spheres: scene.spheres.len() as u32,
            search: (scene.max_radius() + scene.neighbor.skin) as f32,
            gravity_dt: [scene.gravity[0] as f32, scene.gravity[1] as f32, scene.gravity[2] as f32, 0.0],
            unloaded: super::rigid::unloaded_material(scene).map_or(u32::MAX, |m| m as u32),
            water_density: scene.fluid.as_ref().map_or(1000.0, |f| f.water.density) as f32,
            fluid_part: u32::from(scene.coupling.as_ref().is_some_and(|c| c.partial_faces == PartialFaces::FluidPart)),
            skin_rate: match (&scene.fluid, &scene.coupling) {
                (Some(f), Some(c)) => (c.skin_friction * f.water.viscosity / f.water.density / (grid.h * grid.h)) as f32,
                _ => 0.0,
            },
            open: [open(0), open(1), open(2), 0],
        }
    }
}

/// Per-body coupling state (176 bytes; WGSL twin in `shaders/coupling/types.wgsl`): the motion
/// `impose` uses, the box of fluid cells the body may own, and the field moments of `reduce`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BodyCoupling {
    /// Lowest fluid cell of the box (xyz, may be < 0 or wrap on periodic axes); w = 1 when the
    /// body takes part (active, with spheres, box not empty).
    pub box_lo: [i32; 4],
    /// Highest fluid cell of the box (xyz, inclusive); w = 1 when the body receives the
    /// hydrodynamic load (its material is not `CouplingParams::unloaded`).
    pub box_hi: [i32; 4],
    /// Centre of mass X at tⁿ (xyz), m.
    pub centre: [f32; 4],
    /// Velocity Uⁿ (xyz), m/s.
    pub vel: [f32; 4],
    /// Angular velocity ωⁿ (xyz), rad/s.
    pub omega: [f32; 4],
    /// Field moments with w = a_b ρ_f h³ (kg): [0, 3) M_c; [3, 12) B row c = Σ w (r × e_c);
    /// [12, 18) J = Σ w (r × e_c)(r × e_c)ᵀ as xx, xy, xz, yy, yz, zz; [18, 21) Σ w u_c e_c;
    /// [21, 24) Σ w u_c (r × e_c).
    pub sums: [f32; 24],
}
const _: () = assert!(std::mem::size_of::<BodyCoupling>() == 176);

impl BodyCoupling {
    /// The moments as the CPU's [`crate::coupling::rigid::BodyMoments`] (f64; `faces` = 0:
    /// the GPU does not count them).
    pub fn moments(&self) -> crate::coupling::rigid::BodyMoments {
        let s = self.sums.map(|x| x as f64);
        let mut m = crate::coupling::rigid::BodyMoments::default();
        for c in 0..3 {
            m.k[c][c] = s[c];
            for j in 0..3 {
                m.k[c][3 + j] = s[3 + 3 * c + j];
                m.k[3 + j][c] = s[3 + 3 * c + j];
            }
            m.rhs[c] = s[18 + c];
            m.rhs[3 + c] = s[21 + c];
        }
        let jj = [(0, 0, 12), (0, 1, 13), (0, 2, 14), (1, 1, 15), (1, 2, 16), (2, 2, 17)];
        for (a, b, q) in jj {
            m.k[3 + a][3 + b] = s[q];
            m.k[3 + b][3 + a] = s[q];
        }
        m
    }
}

/// Per-body exchange state kept from one coupled step to the next (48 bytes; WGSL twin in
/// `shaders/coupling/types.wgsl`; docs/COUPLING.md, momentum).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BodyExchange {
    /// The DEM velocity the held load alone gives over the sub-steps, in the DEM's f32 kicks
    /// (xyz), m/s; w = 1 once a step has written it.
    pub free_vel: [f32; 4],
    /// The field's ω̃ of the last `reduce` (xyz; the DEM's ω where it has none), rad/s.
    pub field_omega: [f32; 4],
    /// Field momentum the change of the fractions made, booked to this body (xyz), kg m/s.
    pub switched: [f32; 4],
    /// The body's excess mass over water beyond the grid's open sides per axis at this step's
    /// `prepare` (xyz; `coupling::rigid::outside_excess`), kg.
    pub outside: [f32; 4],
    /// The same at the last step's `prepare` (xyz), kg.
    pub outside_last: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<BodyExchange>() == 80);

/// Per-body sums of the refill of the φ hole (8 bytes; WGSL twin in
/// `shaders/coupling/types.wgsl`; `coupling::refill`), in cell volumes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BodyRefill {
    /// Water hidden in the body's reach, Σ max(0, φ − (1 − α_p)).
    pub hidden: f32,
    /// Air of the open cells of its reach that are not shut, Σ max(0, 1 − α_p − φ).
    pub air: f32,
}
const _: () = assert!(std::mem::size_of::<BodyRefill>() == 8);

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
    /// `alpha_p`, `rho_p` in the fluid's padded cell layout (G ghosts), for its properties.
    pub alpha_pad: wgpu::Buffer,
    pub rho_pad: wgpu::Buffer,
    /// [`BodyCoupling`] per body.
    pub body_c: wgpu::Buffer,
    /// [`BodyExchange`] per body (zero: no step yet).
    pub body_x: wgpu::Buffer,
    /// `owner`, `alpha_p` and `rho_p` of the last step, copied before this step's `fraction`
    /// ([`GpuCoupling::record_keep`]).
    pub owner_old: wgpu::Buffer,
    pub alpha_old: wgpu::Buffer,
    pub rho_p_old: wgpu::Buffer,
    /// u32 pair per fluid cell: the body its density change is booked to, the change (f32 bits).
    pub cell_sw: wgpu::Buffer,
    /// u32 per face of each component (compact, x fastest, components in order):
    /// `FACE_UPDATED` on the faces the fluid step updates, `FACE_OPEN` on the open sides'
    /// boundary faces that only `switch_momentum` books, else 0
    /// ([`crate::coupling::rigid::coupling_mask`]).
    pub face_mask: wgpu::Buffer,
    /// With `params.fluid_part` (else 16 bytes each, never read), per face in `face_mask`'s
    /// layout: `u_part` the fluid part as its slip from the face value, u_f − u (f32, m/s;
    /// [`NO_PART`] where the last step listed no part; between `impose` and `advance_parts` it
    /// holds u_f − u_imposed), `u_save` the face
    /// value while `parts_out` has the body part in `u_*` for a `reduce`, `face_a` the total
    /// body weight A of the faces the coupling visits (0: not listed).
    pub u_part: wgpu::Buffer,
    pub u_save: wgpu::Buffer,
    pub face_a: wgpu::Buffer,
    /// u32 per fluid cell (fluid part only): the ping-pong masks of the free-surface test
    /// (`near_a` ends with the cells next to a free surface, `rigid::SurfaceMask`).
    pub near_a: wgpu::Buffer,
    pub near_b: wgpu::Buffer,
    /// In a case with a free surface (else 4 bytes each, never read), the refill of the φ hole
    /// (`coupling::refill`): `reach` u32 per cell, the body whose reach the cell is in
    /// (NO_OWNER: none); `shut` u32 per cell, 1 where real air is within reach;
    /// `body_fill` [`BodyRefill`] per body.
    pub reach: wgpu::Buffer,
    pub shut: wgpu::Buffer,
    pub body_fill: wgpu::Buffer,
    pub params: CouplingParams,
}

/// The bits of `u_part` for "no fluid part yet" (a NaN pattern, compared as bits).
pub const NO_PART: u32 = u32::MAX;

/// Faces of the three components of a grid of `n` cells.
pub fn face_count(n: [u64; 3]) -> u64 {
    (0..3)
        .map(|a| {
            let mut e = n;
            e[a] += 1;
            e[0] * e[1] * e[2]
        })
        .sum()
}

impl CouplingBuffers {
    /// The buffers for `grid`; `free_surface`: the case has one (the refill's buffers are
    /// sized for it, else placeholders).
    pub fn new(device: &wgpu::Device, grid: &Grid, params: CouplingParams, free_surface: bool) -> CouplingBuffers {
        let cells = params.cells[3] as u64;
        let nb = params.n_bodies as u64;
        let on = params.fluid_part != 0;
        let faces = if on { face_count(grid.n.map(|x| x as u64)) } else { 4 };
        let part_cells = if on { cells } else { 4 };
        let (fill_cells, fill_bodies) = if free_surface { (cells, nb) } else { (1, 1) };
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
            alpha_pad: util::buffer(device, "alpha_pad", params.padded_cells() * 4, STORAGE),
            rho_pad: util::buffer(device, "rho_pad", params.padded_cells() * 4, STORAGE),
            body_c: util::buffer(device, "body_c", nb * std::mem::size_of::<BodyCoupling>() as u64, STORAGE),
            body_x: util::buffer(device, "body_x", nb * std::mem::size_of::<BodyExchange>() as u64, STORAGE),
            owner_old: util::buffer(device, "owner_old", cells * 4, STORAGE),
            alpha_old: util::buffer(device, "alpha_old", cells * 4, STORAGE),
            rho_p_old: util::buffer(device, "rho_p_old", cells * 4, STORAGE),
            cell_sw: util::buffer(device, "cell_sw", cells * 8, STORAGE),
            face_mask: util::buffer_init(
                device,
                "face_mask",
                bytemuck::cast_slice(&(0..3).flat_map(|c| crate::coupling::rigid::coupling_mask(grid, c)).collect::<Vec<u32>>()),
                STORAGE,
            ),
            u_part: util::buffer_init(device, "u_part", bytemuck::cast_slice(&vec![NO_PART; faces as usize]), STORAGE),
            u_save: util::buffer(device, "u_save", faces * 4, STORAGE),
            face_a: util::buffer(device, "face_a", faces * 4, STORAGE),
            near_a: util::buffer(device, "near_a", part_cells * 4, STORAGE),
            near_b: util::buffer(device, "near_b", part_cells * 4, STORAGE),
            reach: util::buffer(device, "reach", fill_cells * 4, STORAGE),
            shut: util::buffer(device, "shut", fill_cells * 4, STORAGE),
            body_fill: util::buffer(device, "body_fill", fill_bodies * std::mem::size_of::<BodyRefill>() as u64, STORAGE),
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
            "alpha_pad" => &self.alpha_pad,
            "rho_pad" => &self.rho_pad,
            "body_c" => &self.body_c,
            "body_x" => &self.body_x,
            "owner_old" => &self.owner_old,
            "alpha_old" => &self.alpha_old,
            "rho_p_old" => &self.rho_p_old,
            "cell_sw" => &self.cell_sw,
            "face_mask" => &self.face_mask,
            "u_part" => &self.u_part,
            "u_save" => &self.u_save,
            "face_a" => &self.face_a,
            "near_a" => &self.near_a,
            "near_b" => &self.near_b,
            "reach" => &self.reach,
            "shut" => &self.shut,
            "body_fill" => &self.body_fill,
            _ => return None,
        })
    }
}

/// The GPU coupling passes of one coupled step around the fluid step (docs/COUPLING.md §4,
/// AMENDMENT 2 §1): kernels built once, bound to the DEM's buffers, the coupling's own and the
/// fluid buffers given at construction. After `record_after_fluid` the DEM's `body_ext` holds
/// (F_h, T_h): the DEM sub-steps (`Backend::advance(n_sub)`) use it with no host round trip.
pub struct GpuCoupling {
    pub buffers: CouplingBuffers,
    pub fraction: FractionKernel,
    pub rigid: RigidKernel,
    /// The refill of the φ hole; `None` exactly when the fluid has no free surface
    /// (`FluidSpec::free_surface`), which is also when the fluid parts' free-surface test is not
    /// run and `near_a` stays zero (`rigid::SurfaceMask`).
    pub refill: Option<RefillKernel>,
}

impl GpuCoupling {
    /// Coupling of the DEM state in `dem` with the fluid on `grid` whose buffers are `fluid`;
    /// `subsamples` sub-points per cell edge (case `coupling.subsamples`).
    pub fn new(
        device: &wgpu::Device,
        dem: &SimBuffers,
        grid: &Grid,
        scene: &Scene,
        subsamples: u32,
        fluid: FluidRefs<'_>,
    ) -> Result<GpuCoupling> {
        let free_surface = scene.fluid.as_ref().is_some_and(|f| f.free_surface());
        let buffers = CouplingBuffers::new(device, grid, CouplingParams::new(grid, scene, subsamples), free_surface);
        let fraction = FractionKernel::new(device, dem, &buffers)?;
        let rigid = RigidKernel::new(device, dem, &buffers, fluid)?;
        let refill = if free_surface { Some(RefillKernel::new(device, &buffers, fluid)?) } else { None };
        Ok(GpuCoupling { buffers, fraction, rigid, refill })
    }

    /// Before step 1: keep this step's old `owner`, `alpha_p` and `rho_p` for `switch_cells`.
    pub fn record_keep(&self, enc: &mut wgpu::CommandEncoder) {
        let b = &self.buffers;
        enc.copy_buffer_to_buffer(&b.owner, 0, &b.owner_old, 0, b.owner.size());
        enc.copy_buffer_to_buffer(&b.alpha_p, 0, &b.alpha_old, 0, b.alpha_p.size());
        enc.copy_buffer_to_buffer(&b.rho_p, 0, &b.rho_p_old, 0, b.rho_p.size());
    }

    /// Step 1: `fraction` from the DEM state at tⁿ and its padded copy (`alpha_pad`, `rho_pad`
    /// for the fluid's properties; the caller copies them into the fluid's particle cells).
    pub fn record_fraction(&self, pass: &mut wgpu::ComputePass<'_>) {
        for which in [FractionPass::Fraction, FractionPass::Pad] {
            pass.push_debug_group(&self.fraction.entry(which).label);
            self.fraction.dispatch(pass, which);
            pass.pop_debug_group();
        }
        if self.fluid_part() {
            self.record_rigid(pass, &[RigidPass::FaceWeight]);
        }
    }

    /// Whether the partial faces keep a fluid part (`coupling.partial_faces = "fluid_part"`).
    pub fn fluid_part(&self) -> bool {
        self.buffers.params.fluid_part != 0
    }

    fn record_rigid(&self, pass: &mut wgpu::ComputePass<'_>, list: &[RigidPass]) {
        for &which in list {
            pass.push_debug_group(&self.rigid.entry(which).label);
            self.rigid.dispatch(pass, which);
            pass.pop_debug_group();
        }
    }

    /// `reduce`, with the faces' body parts in `u_*` around it when the faces keep fluid parts.
    fn record_reduce(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.fluid_part() {
            self.record_rigid(pass, &[RigidPass::PartsOut, RigidPass::Reduce, RigidPass::PartsBack]);
        } else {
            self.record_rigid(pass, &[RigidPass::Reduce]);
        }
    }

    /// Step 1b, after `fraction`: the bodies' motion and cell boxes (`prepare`), then the
    /// refill of the φ hole against the new fractions (with a free surface; the caller runs
    /// the fluid's ghost fill of φ next).
    pub fn record_prepare(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.record_rigid(pass, &[RigidPass::Prepare]);
        self.record_refill(pass);
    }

    /// The refill of the φ hole (`coupling::refill`; its four passes, nothing without a free
    /// surface) against the fractions in `alpha_p`, `owner` and the boxes `prepare` left. The
    /// caller runs the fluid's ghost fill of φ next. Steps 1b and 3b.
    pub fn record_refill(&self, pass: &mut wgpu::ComputePass<'_>) {
        let Some(k) = &self.refill else { return };
        for which in RefillPass::ALL {
            pass.push_debug_group(&k.entry(which).label);
            k.dispatch(pass, which);
            pass.pop_debug_group();
        }
    }

    /// Whether the case has a free surface: the step runs the refill (and, with fluid parts,
    /// the free-surface test).
    pub fn refills(&self) -> bool {
        self.refill.is_some()
    }

    /// Step 2, after [`GpuCoupling::record_prepare`] and the fluid's properties of the new
    /// fractions: the field's moments at the new fractions (`reduce`), the momentum the
    /// change of the fractions made (`switch_cells`, `switch_momentum`), the motions that keep
    /// the field's momentum (`exchange`) and `impose` (the fluid's ghost fill runs next, then
    /// its step).
    pub fn record_impose(&self, pass: &mut wgpu::ComputePass<'_>) {
        use RigidPass::*;
        self.record_reduce(pass);
        self.record_rigid(pass, &[SwitchCells, Switch, Exchange, Impose]);
    }

    /// Step 2 with every body held at the motion `prepare` left (its DEM motion): `impose`
    /// alone, no moments and no exchange ([`super::GpuCoupled::held_step`]).
    pub fn record_impose_held(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.record_rigid(pass, &[RigidPass::Impose]);
    }

    /// Step 4's first part, with fluid parts only: the free-surface test (with a free surface)
    /// and the parts' update (`advance_parts`) after the fluid step.
    pub fn record_advance_parts(&self, pass: &mut wgpu::ComputePass<'_>) {
        if !self.fluid_part() {
            return;
        }
        if self.refills() {
            for s in SurfacePass::ALL {
                self.record_rigid(pass, &[RigidPass::Surface(s)]);
            }
        }
        self.record_rigid(pass, &[RigidPass::AdvanceParts]);
    }

    /// Step 4: with fluid parts, the free-surface test and the parts' update first
    /// ([`GpuCoupling::record_advance_parts`]); `reduce` of the fluid's u* and `hydro_force`
    /// into the DEM's `body_ext` (Δt from [`CouplingBuffers::set_dt`]).
    pub fn record_after_fluid(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.record_advance_parts(pass);
        self.record_reduce(pass);
        self.record_rigid(pass, &[RigidPass::HydroForce]);
    }
}
