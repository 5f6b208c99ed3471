//! Host ↔ shader data layout of the DEM. Every struct here has a WGSL twin of the same name in
//! `shaders/common/types.wgsl`; `tests/shader_layout.rs` checks field offsets against naga's
//! layouter. All are `#[repr(C)]`, `Pod`, padded explicitly with 16-byte members. The CPU
//! backend stores its state in the same structs, so readback and comparison are one format.

use bytemuck::{Pod, Zeroable};

/// Workgroup size of every 1-D DEM kernel (WGSL: `WG`, from the generated prelude).
pub const WG: u32 = 64;
/// Workgroup size of the prefix-scan kernels (WGSL: `SCAN_WG`; defined with the scan).
pub use crate::gpu::scan::SCAN_WG;
/// Most materials a case may define (WGSL: `MAX_MATERIALS`); the pair table is MAX² entries.
pub const MAX_MATERIALS: usize = 8;
/// Most walls a case may define (WGSL: `MAX_WALLS`).
pub const MAX_WALLS: usize = 16;
/// Most outflow planes and most passage planes a case may define (WGSL: `MAX_PLANES`).
pub const MAX_PLANES: usize = 4;
/// Body states (`Body::members[2]`).
pub const BODY_ACTIVE: u32 = 0;
/// Waiting for its insertion step (`Body::members[3]`): no forces, no contacts.
pub const BODY_PENDING: u32 = 1;
/// Left through an outflow plane: frozen, no forces, no contacts.
pub const BODY_REMOVED: u32 = 2;
/// Partner id that marks an empty neighbour slot.
pub const NO_PARTNER: u32 = u32::MAX;

/// Contact-law model ids (`PairParams::model`).
pub const MODEL_LINEAR: u32 = 0;
pub const MODEL_HERTZ: u32 = 1;
/// Normal-damping modes (`PairParams::damping`).
/// From restitution: linear c_n = 2ζ√(m* k_n) (`damp` = ζ); Hertz c_n = α √(m* k_H √δ),
/// k_H = (4/3)E*√R* (`damp` = α, the Tsuji dashpot: see `dem::restitution`).
pub const DAMP_RESTITUTION: u32 = 0;
/// LAMMPS-style coefficient: c_n = γ_n m*  (γ_n in 1/s).
pub const DAMP_GAMMA: u32 = 1;

/// Wall kinds (`WallGpu::kind`).
pub const WALL_PLANE: u32 = 0;
pub const WALL_RECT: u32 = 1;
pub const WALL_BOX: u32 = 2;

/// Status error kinds (`Status::err_kind`).
pub const ERR_NONE: u32 = 0;
pub const ERR_OVERLAP: u32 = 1;
pub const ERR_NONFINITE: u32 = 2;
pub const ERR_NEIGHBOR_OVERFLOW: u32 = 3;
pub const ERR_INCOMING_OVERFLOW: u32 = 4;

/// Contact law of one material pair (48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PairParams {
    /// MODEL_LINEAR or MODEL_HERTZ.
    pub model: u32,
    /// DAMP_RESTITUTION or DAMP_GAMMA.
    pub damping: u32,
    /// 1: total normal force clipped at ≥ 0 (the dashpot may not pull); 0: unclipped.
    pub clip: u32,
    pub _pad0: u32,
    /// Linear: normal stiffness k_n, N/m. Hertz: effective modulus E*, Pa.
    pub kn: f32,
    /// Linear: tangential stiffness k_t, N/m. Hertz: effective shear modulus G*, Pa.
    pub kt: f32,
    /// DAMP_RESTITUTION, linear: damping ratio ζ; Hertz: Tsuji coefficient α (both
    /// dimensionless; the case resolves them from `restitution`). DAMP_GAMMA: γ_n, 1/s.
    pub damp: f32,
    /// Tangential damping c_t as a fraction of c_n (0 = none; the shared bed uses 0.5).
    pub tdamp: f32,
    /// Coulomb friction coefficient μ.
    pub friction: f32,
    pub _pad1: [f32; 3],
}
const _: () = assert!(std::mem::size_of::<PairParams>() == 48);

/// A wall as the shaders see it (80 bytes). Geometry at t = 0; it translates with `vel`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct WallGpu {
    /// PLANE: point; RECT: centre; BOX: min corner. (xyz, w unused)
    pub a: [f32; 4],
    /// PLANE: unit normal; RECT: half_u; BOX: max corner.
    pub b: [f32; 4],
    /// RECT: half_v; otherwise unused.
    pub c: [f32; 4],
    /// m/s, translation velocity (xyz).
    pub vel: [f32; 4],
    pub kind: u32,
    /// Material index.
    pub material: u32,
    pub _pad: [u32; 2],
}
const _: () = assert!(std::mem::size_of::<WallGpu>() == 80);

/// An outflow or passage plane (32 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PlaneGpu {
    /// A point of the plane (xyz), m.
    pub point: [f32; 4],
    /// Unit normal (xyz): outflow removes bodies on its positive side; passage counts
    /// crossings towards it as forward.
    pub normal: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<PlaneGpu>() == 32);

/// Scene constants (uniform): the pair table, the walls, the outflow and passage planes.
/// 64·48 + 16·80 + 8·32 + 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct SceneUniform {
    pub pairs: [PairParams; MAX_MATERIALS * MAX_MATERIALS],
    pub walls: [WallGpu; MAX_WALLS],
    /// Outflow planes `[0, MAX_PLANES)`, then passage planes `[MAX_PLANES, 2·MAX_PLANES)`.
    pub planes: [PlaneGpu; 2 * MAX_PLANES],
    /// Number of materials (row length of `pairs` is always MAX_MATERIALS).
    pub n_materials: u32,
    pub n_walls: u32,
    pub n_outflow: u32,
    pub n_passage: u32,
}
const _: () = assert!(std::mem::size_of::<SceneUniform>() == 64 * 48 + 16 * 80 + 8 * 32 + 16);

/// Per-run parameters (uniform, 112 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Params {
    pub n_spheres: u32,
    pub n_bodies: u32,
    pub n_walls: u32,
    /// Neighbour slots per sphere.
    pub nbr_cap: u32,
    /// Grid cells along x, y, z and their product.
    pub grid_dims: [u32; 4],
    /// Grid origin (xyz) and cell edge length (w), m.
    pub grid_origin: [f32; 4],
    /// m/s² (xyz).
    pub gravity: [f32; 4],
    /// s.
    pub dt: f32,
    /// Exactly 1.0: multiplies sums inside compensated additions so no compiler can
    /// reassociate them away (a value the compiler cannot see).
    pub one: f32,
    /// m, Verlet skin.
    pub skin: f32,
    /// δ / min(r_i, r_j) that counts as a blow-up.
    pub max_overlap_ratio: f32,
    /// 1 during the priming contact pass at t = 0: forces are evaluated, histories and energy
    /// accounts are left untouched.
    pub prime: u32,
    pub _pad: [u32; 3],
    pub _pad2: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<Params>() == 112);

/// A rigid body (128 bytes). Positions are split in two f32 (`pos_mass.xyz` + `pos_lo.xyz`,
/// updated by an exact two-sum): a plain f32 position at 20 m has a 2 µm grain, as large as
/// the per-step displacement of a slowly settling sphere, and rounds that motion away.
/// Rotation state is the world angular momentum `ang_mom` (ω is derived from it each step).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Body {
    /// Centre of mass, high part (xyz), m; w = mass, kg.
    pub pos_mass: [f32; 4],
    /// Centre of mass, low part (xyz), m: position = pos_mass.xyz + pos_lo.xyz.
    pub pos_lo: [f32; 4],
    /// Orientation quaternion [x, y, z, w], body → world.
    pub quat: [f32; 4],
    /// Velocity (xyz), m/s.
    pub vel: [f32; 4],
    /// Angular velocity (xyz), world frame, rad/s: ω = R I⁻¹ Rᵀ L.
    pub omega: [f32; 4],
    /// Angular momentum about the centre of mass (xyz), world frame, kg m²/s; w = union
    /// volume of the members, m³.
    pub ang_mom: [f32; 4],
    /// Principal inertia in the body frame (xyz), kg m².
    pub inertia: [f32; 4],
    /// [first member sphere, member count, state (BODY_*), insertion step].
    pub members: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<Body>() == 128);

/// A member sphere in world frame (80 bytes), refreshed from its body every step.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Sphere {
    /// Centre, high part (xyz), m; w = radius, m.
    pub pos_r: [f32; 4],
    /// Centre, low part (xyz), m. Separations are (hi_j − hi_i) + (lo_j − lo_i).
    pub pos_lo: [f32; 4],
    /// Velocity of the centre (xyz), m/s; w = mass of the owning body, kg.
    pub vel_m: [f32; 4],
    /// Angular velocity of the owning body (xyz), rad/s.
    pub omega: [f32; 4],
    /// [body, material, 1 while the body is active (else 0), the body's insertion step while
    /// it is pending (else 0; `dem::entry`)].
    pub ids: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<Sphere>() == 80);

/// Bond states (`Bond::ids[2]`).
pub const BOND_INTACT: u32 = 1;
/// Bond break modes (`Bond::broken[3]` is the step; `Bond::ids[3]` the mode).
pub const BREAK_NONE: u32 = 0;
pub const BREAK_TENSION: u32 = 1;
pub const BREAK_SHEAR: u32 = 2;
/// An end's fracture ratio reached γ_f = 1 (MODEL.md §2: every bond of a fully abraded sphere
/// breaks; it holds by contact only).
pub const BREAK_ABRADED: u32 = 3;

/// Bonded-concrete constants (uniform, 48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ConcreteParams {
    /// Bond normal stiffness k_n = E A / (2 r_c), N/m.
    pub kn: f32,
    /// Bond shear stiffness k_s, N/m.
    pub ks: f32,
    /// σ_t,max⁽⁰⁾, Pa.
    pub sigma0: f32,
    /// Bond area A = 4 r_c², m².
    pub area: f32,
    /// Mohr–Coulomb cohesion, Pa, and friction coefficient (used when `shear_on` = 1).
    pub cohesion: f32,
    pub shear_mu: f32,
    /// β C_w / V: γ_f = min(1, gamma_factor · Σ ΔE_nm), 1/J.
    pub gamma_factor: f32,
    pub shear_on: u32,
    /// Material index of the concrete spheres (u32::MAX = no concrete).
    pub material: u32,
    /// 1: concrete–concrete contacts also feed Σ ΔE_nm.
    pub concrete_feed: u32,
    pub n_bonds: u32,
    /// Incident-bond slots per sphere (`bond_inc`).
    pub bond_cap: u32,
}
const _: () = assert!(std::mem::size_of::<ConcreteParams>() == 48);

/// Per-sphere wear accounts (16 bytes), compensated sums [s, c], J.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Wear {
    /// Σ ΔE_nm of a concrete sphere from the contacts that feed abrasion (its ½ shares).
    pub abrasion: [f32; 2],
    /// Work of its bonds (its ½ shares; all of a foundation bond's).
    pub bond: [f32; 2],
}
const _: () = assert!(std::mem::size_of::<Wear>() == 16);

/// A bond (112 bytes): owner sphere a, partner b (NO_PARTNER = the fixed foundation).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Bond {
    /// [a, b, BOND_INTACT or 0, break mode BREAK_*].
    pub ids: [u32; 4],
    /// Sphere–sphere: rest separation d₀ = x_b − x_a at t = 0 (xyz), m; foundation: the
    /// anchor (the sphere's initial centre, high part). w = rest length L0 = |d₀|, m.
    pub anchor: [f32; 4],
    /// Foundation anchor, low part (xyz), m.
    pub anchor_lo: [f32; 4],
    /// Shear spring (xyz), m; w = stretch d − L0 at the last step, m.
    pub xi: [f32; 4],
    /// Force on a at the last step (xyz), N (0 once broken).
    pub force: [f32; 4],
    /// Unit normal a → b at the last step (xyz); w = distance d, m.
    pub normal: [f32; 4],
    /// Where it broke (xyz, m; the owner's centre); w = the step, as f32.
    pub broken: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<Bond>() == 112);

/// What `bonds.forces` leaves for `bonds.gather`, per bond (48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BondOut {
    /// Force on a (xyz), N; w = energy the bond took from the pair this step, J.
    pub f_de: [f32; 4],
    /// Torque on a about its centre (xyz); w = elastic energy in the bond, J.
    pub ta_el: [f32; 4],
    /// Torque on b about its centre (xyz); w = 1 for a foundation bond (a books it all).
    pub tb: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<BondOut>() == 48);

/// A member sphere's motion at the start of the step (32 bytes): the centre velocity and ω
/// with the half-kicked momenta but the orientation before the drift. The energy trapezoid's
/// old term needs them at the old contact arms; for a single sphere they equal the current
/// ones, for a clump the lever arms and ω = R I⁻¹ Rᵀ L rotate during the drift.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SphereOld {
    /// V + ω_old × R(q_old) o (xyz), m/s.
    pub vel: [f32; 4],
    /// ω at the old orientation (xyz), rad/s.
    pub omega: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<SphereOld>() == 32);

/// History of one neighbour slot (48 bytes). The energy account's trapezoid rule needs the
/// force and the contact arms of the last step (arms from `normal` and δ).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ContactHist {
    /// Tangential spring displacement ξ (xyz), m; w = overlap δ at the last step, m (0 when apart).
    pub xi_d: [f32; 4],
    /// Total contact force on this sphere at the last step (xyz), N (0 when apart).
    pub force: [f32; 4],
    /// Unit normal towards the partner at the last step (xyz).
    pub normal: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<ContactHist>() == 48);

/// What the pair pass leaves for the gather pass, per neighbour slot of the owner (the lower
/// sphere index of the pair; 48 bytes). Zero when the pair neither touches nor just separated.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PairOut {
    /// Force on the owner (xyz), N; w = energy the pair lost this step ΔE (both halves), J.
    pub f_de: [f32; 4],
    /// Torque on the owner about its centre (xyz), N m; w = elastic energy of the contact, J.
    pub ti_el: [f32; 4],
    /// Torque on the partner about its centre (xyz), N m; w = 1 while touching, else 0.
    pub tj_on: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<PairOut>() == 48);

/// Sphere–wall contact state (64 bytes), one per (sphere, wall).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct WallHist {
    pub xi_d: [f32; 4],
    pub force: [f32; 4],
    pub normal: [f32; 4],
    /// The wall's share of this sphere's wall-contact energy: compensated sum [s, c], J.
    pub energy: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<WallHist>() == 64);

/// Per-sphere energy account (16 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct SphereEnergy {
    /// Σ ΔE_nm credited to this sphere (its ½ share of every contact), compensated [s, c], J.
    pub acc: [f32; 2],
    /// Elastic energy stored in this sphere's contact springs now: ½ of each sphere contact,
    /// all of each wall contact, J.
    pub elastic: f32,
    /// Number of contacts now: sphere contacts (low 16 bits) | wall contacts << 16.
    pub contacts: u32,
}
const _: () = assert!(std::mem::size_of::<SphereEnergy>() == 16);

/// Sphere force and torque about the sphere centre (32 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ForceTorque {
    pub force: [f32; 4],
    pub torque: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<ForceTorque>() == 32);

/// Run status written by the kernels, read by the host at check cadence (48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Status {
    /// Steps completed.
    pub step: u32,
    /// Set when some sphere moved more than skin/2 since the last rebuild.
    pub rebuild_flag: u32,
    /// Neighbour-list rebuilds so far.
    pub rebuilds: u32,
    /// First step at which an error was flagged (u32::MAX = none).
    pub err_step: u32,
    /// Lowest sphere index flagged at err_step (u32::MAX = none).
    pub err_sphere: u32,
    /// ERR_* kind.
    pub err_kind: u32,
    /// Largest neighbour count seen at a rebuild.
    pub max_neighbors: u32,
    /// Largest contact count of one sphere seen.
    pub max_contacts: u32,
    pub _pad: [u32; 4],
}
const _: () = assert!(std::mem::size_of::<Status>() == 48);

impl Body {
    /// Centre of mass, m (high + low part).
    pub fn position(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| self.pos_mass[k] as f64 + self.pos_lo[k] as f64)
    }
}

impl Sphere {
    /// Centre, m (high + low part).
    pub fn position(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| self.pos_r[k] as f64 + self.pos_lo[k] as f64)
    }
}

/// Error-free sum of two f32 (Knuth's two-sum): returns (s, e) with s + e = a + b exactly.
/// `one` is 1.0 from where the compiler cannot see it (see [`Params::one`]). Mirrors `two_sum`
/// in WGSL.
#[inline]
pub fn two_sum(a: f32, b: f32, one: f32) -> (f32, f32) {
    let s = (a + b) * one;
    let bp = (s - a) * one;
    let ap = (s - bp) * one;
    (s, (a - ap) + (b - bp))
}

/// Add `d` to the split coordinate (hi, lo), renormalised.
#[inline]
pub fn split_add(hi: f32, lo: f32, d: f32, one: f32) -> (f32, f32) {
    let (s, e) = two_sum(hi, lo + d, one);
    (s, e)
}

impl Status {
    pub fn new() -> Self {
        Status { err_step: u32::MAX, err_sphere: u32::MAX, ..Default::default() }
    }
}

/// Compensated (Kahan) addition into a two-float account [s, c]; `one` must be 1.0 from a
/// place the compiler cannot see (GPU: `Params::one`). Mirrors `kahan_add` in WGSL.
#[inline]
pub fn kahan_add(acc: &mut [f32; 2], x: f32, one: f32) {
    let y = x - acc[1];
    let t = (acc[0] + y) * one;
    acc[1] = (t - acc[0]) - y;
    acc[0] = t;
}

/// Value of a compensated account.
#[inline]
pub fn kahan_value(acc: [f32; 2]) -> f64 {
    acc[0] as f64 - acc[1] as f64
}
