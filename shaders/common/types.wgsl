//! WGSL twins of the structs in `src/dem/types.rs` (same names, same field names, same byte
//! offsets: `tests/shader_layout.rs` checks every field against naga's layouter).
//!
//! Constants (`WG`, `MAX_MATERIALS`, `ERR_*`, ...) come from the prelude that
//! `cdema::gpu::shaders::prelude()` generates from `types.rs`; this file only declares types.
//! Rust `[T; N]` padding arrays that WGSL cannot place at their offset (uniform arrays need a
//! 16-byte stride, vec3 a 16-byte alignment) are spelled as scalars `name_0 .. name_{N-1}`.

/// Contact law of one material pair (48 bytes).
struct PairParams {
    /// MODEL_LINEAR or MODEL_HERTZ.
    model: u32,
    /// DAMP_RESTITUTION or DAMP_GAMMA.
    damping: u32,
    /// 1: total normal force clipped at >= 0; 0: unclipped.
    clip: u32,
    _pad0: u32,
    /// Linear: k_n, N/m. Hertz: E*, Pa.
    kn: f32,
    /// Linear: k_t, N/m. Hertz: G*, Pa.
    kt: f32,
    /// DAMP_RESTITUTION: linear zeta, Hertz Tsuji alpha (`PairParams::damp`). DAMP_GAMMA: gamma_n, 1/s.
    damp: f32,
    /// Tangential damping c_t as a fraction of c_n.
    tdamp: f32,
    /// Coulomb friction coefficient mu.
    friction: f32,
    _pad1_0: f32,
    _pad1_1: f32,
    _pad1_2: f32,
}

/// A wall at t = 0 (80 bytes); it translates with `vel`.
struct WallGpu {
    /// PLANE: point; RECT: centre; BOX: min corner (xyz).
    a: vec4<f32>,
    /// PLANE: unit normal; RECT: half_u; BOX: max corner.
    b: vec4<f32>,
    /// RECT: half_v.
    c: vec4<f32>,
    /// Translation velocity (xyz), m/s.
    vel: vec4<f32>,
    /// WALL_PLANE, WALL_RECT or WALL_BOX.
    kind: u32,
    /// Material index.
    material: u32,
    _pad: vec2<u32>,
}

/// An outflow or passage plane (32 bytes).
struct PlaneGpu {
    /// A point of the plane (xyz), m.
    point: vec4<f32>,
    /// Unit normal (xyz).
    normal: vec4<f32>,
}

/// Scene constants (uniform): pair table (row length MAX_MATERIALS), walls, outflow planes
/// [0, MAX_PLANES) and passage planes [MAX_PLANES, 2 MAX_PLANES).
struct SceneUniform {
    pairs: array<PairParams, MAX_MATERIALS * MAX_MATERIALS>,
    walls: array<WallGpu, MAX_WALLS>,
    planes: array<PlaneGpu, 2u * MAX_PLANES>,
    n_materials: u32,
    n_walls: u32,
    n_outflow: u32,
    n_passage: u32,
}

/// Per-run parameters (uniform, 112 bytes).
struct Params {
    n_spheres: u32,
    n_bodies: u32,
    n_walls: u32,
    /// Neighbour slots per sphere.
    nbr_cap: u32,
    /// Grid cells along x, y, z; w = their product.
    grid_dims: vec4<u32>,
    /// Grid origin (xyz), cell edge (w), m.
    grid_origin: vec4<f32>,
    /// m/s^2 (xyz).
    gravity: vec4<f32>,
    /// Time step, s.
    dt: f32,
    /// Exactly 1.0, unknown to the compiler: keeps compensated sums from being reassociated.
    one: f32,
    /// Verlet skin, m.
    skin: f32,
    /// delta / min(r_i, r_j) that counts as a blow-up.
    max_overlap_ratio: f32,
    /// 1 during the priming pass at t = 0 (forces only, no energy, no xi increment).
    prime: u32,
    _pad_0: u32,
    _pad_1: u32,
    _pad_2: u32,
    _pad2: vec4<u32>,
}

/// A rigid body (128 bytes). Position = pos_mass.xyz + pos_lo.xyz (split f32, two-sum update).
struct Body {
    /// Centre of mass, high part (xyz), m; w = mass, kg.
    pos_mass: vec4<f32>,
    /// Centre of mass, low part (xyz), m.
    pos_lo: vec4<f32>,
    /// Orientation quaternion (x, y, z, w), body -> world.
    quat: vec4<f32>,
    /// Velocity (xyz), m/s.
    vel: vec4<f32>,
    /// Angular velocity (xyz), world frame, rad/s: R I^-1 R^T L.
    omega: vec4<f32>,
    /// Angular momentum (xyz), world frame, kg m^2/s; w = union volume, m^3.
    ang_mom: vec4<f32>,
    /// Principal inertia, body frame (xyz), kg m^2.
    inertia: vec4<f32>,
    /// (first member sphere, member count, state BODY_*, insertion step).
    members: vec4<u32>,
}

/// A member sphere in world frame (80 bytes).
struct Sphere {
    /// Centre, high part (xyz), m; w = radius, m.
    pos_r: vec4<f32>,
    /// Centre, low part (xyz), m. Separations: (hi_j - hi_i) + (lo_j - lo_i).
    pos_lo: vec4<f32>,
    /// Centre velocity (xyz), m/s; w = mass of the owning body, kg.
    vel_m: vec4<f32>,
    /// Angular velocity of the owning body (xyz), rad/s.
    omega: vec4<f32>,
    /// (body, material, 1 while the body is active else 0, 0).
    ids: vec4<u32>,
}

/// A member's motion at the start of the step (32 bytes): centre velocity and omega with the
/// half-kicked momenta at the orientation before the drift (the energy trapezoid's old term).
struct SphereOld {
    /// V + w_old x R(q_old) o (xyz), m/s.
    vel: vec4<f32>,
    /// omega at the old orientation (xyz), rad/s.
    omega: vec4<f32>,
}

/// History of one own neighbour slot (48 bytes).
struct ContactHist {
    /// Tangential spring xi (xyz), m; w = overlap delta at the last step (0 when apart), m.
    xi_d: vec4<f32>,
    /// Total contact force on the owner at the last step (xyz), N.
    force: vec4<f32>,
    /// Unit normal towards the partner at the last step (xyz).
    normal: vec4<f32>,
}

/// What `contact.pairs` leaves for `contact.gather`, per own slot (48 bytes).
struct PairOut {
    /// Force on the owner (xyz), N; w = energy the pair lost this step (both halves), J.
    f_de: vec4<f32>,
    /// Torque on the owner about its centre (xyz), N m; w = elastic energy of the contact, J.
    ti_el: vec4<f32>,
    /// Torque on the partner about its centre (xyz), N m; w = 1 while touching, else 0.
    tj_on: vec4<f32>,
}

/// Sphere-wall contact state (64 bytes), one per (sphere, wall).
struct WallHist {
    xi_d: vec4<f32>,
    force: vec4<f32>,
    normal: vec4<f32>,
    /// The wall's share of the contact energy: compensated sum (s, c, -, -), J.
    energy: vec4<f32>,
}

/// Per-sphere energy account (16 bytes).
struct SphereEnergy {
    /// Compensated sum (s, c) of this sphere's 1/2 shares, J.
    acc: vec2<f32>,
    /// Elastic energy in this sphere's contacts now: 1/2 of each sphere contact, all of each
    /// wall contact, J.
    elastic: f32,
    /// Sphere contacts (low 16 bits) | wall contacts << 16.
    contacts: u32,
}

/// Sphere force and torque about the sphere centre (32 bytes).
struct ForceTorque {
    force: vec4<f32>,
    torque: vec4<f32>,
}

/// Run status (48 bytes), written with atomics by the kernels, read by the host at check
/// cadence. On the GPU `err_sphere` holds 2 * sphere + (1 for ERR_NONFINITE) and `err_kind`
/// is ERR_NEIGHBOR_OVERFLOW or ERR_OVERLAP; the host decodes them (see `common/status.wgsl`).
struct Status {
    /// Steps completed.
    step: atomic<u32>,
    /// Set by `neighbors.check` when a sphere moved more than skin/2 since the last rebuild.
    rebuild_flag: atomic<u32>,
    /// Neighbour-list rebuilds so far (the priming rebuild included).
    rebuilds: atomic<u32>,
    /// First step with an error (0xffffffff = none).
    err_step: atomic<u32>,
    /// Packed lowest sphere flagged at err_step (see above).
    err_sphere: atomic<u32>,
    /// ERR_* kind (see above).
    err_kind: atomic<u32>,
    /// Largest neighbour count seen at a rebuild.
    max_neighbors: atomic<u32>,
    /// Largest contact count of one sphere seen.
    max_contacts: atomic<u32>,
    _pad: vec4<u32>,
}

/// Bonded-concrete constants (uniform, 48 bytes).
struct ConcreteParams {
    /// Bond normal stiffness k_n = E A / (2 r_c), N/m.
    kn: f32,
    /// Bond shear stiffness, N/m.
    ks: f32,
    /// sigma_t,max^(0), Pa.
    sigma0: f32,
    /// Bond area A = 4 r_c^2, m^2.
    area: f32,
    /// Mohr-Coulomb cohesion (Pa) and friction coefficient.
    cohesion: f32,
    shear_mu: f32,
    /// beta C_w / V, 1/J: gamma_f = min(1, gamma_factor * sum dE_nm).
    gamma_factor: f32,
    shear_on: u32,
    /// Concrete material index (0xffffffff = none).
    material: u32,
    /// 1: concrete-concrete contacts also feed abrasion.
    concrete_feed: u32,
    n_bonds: u32,
    /// Incident-bond slots per sphere.
    bond_cap: u32,
}

/// Per-sphere wear accounts (16 bytes), compensated sums (s, c), J.
struct Wear {
    /// sum dE_nm from the contacts that feed abrasion.
    abrasion: vec2<f32>,
    /// Work of the sphere's bonds.
    bond: vec2<f32>,
}

/// A bond (112 bytes): owner a, partner b (NO_PARTNER = the fixed foundation).
struct Bond {
    /// (a, b, BOND_INTACT or 0, break mode).
    ids: vec4<u32>,
    /// Sphere-sphere: rest separation d0 (xyz); foundation: anchor high part; w = L0, m.
    anchor: vec4<f32>,
    /// Foundation anchor, low part (xyz).
    anchor_lo: vec4<f32>,
    /// Shear spring (xyz), m; w = stretch at the last step, m.
    xi: vec4<f32>,
    /// Force on a at the last step (xyz), N.
    force: vec4<f32>,
    /// Unit normal a -> b at the last step (xyz); w = distance, m.
    normal: vec4<f32>,
    /// Where it broke (owner's centre, xyz); w = the step.
    broken: vec4<f32>,
}

/// What `bonds.forces` leaves for `bonds.gather` (48 bytes).
struct BondOut {
    /// Force on a (xyz); w = energy the bond took this step, J.
    f_de: vec4<f32>,
    /// Torque on a (xyz); w = elastic energy, J.
    ta_el: vec4<f32>,
    /// Torque on b (xyz); w = 1 for a foundation bond.
    tb: vec4<f32>,
}
