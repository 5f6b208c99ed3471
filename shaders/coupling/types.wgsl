//! WGSL twins of the coupling's host structs (`src/coupling/gpu/mod.rs`; same names, fields and
//! byte offsets: `tests/shader_layout.rs` checks them against naga's layouter).

/// Fluid grid and coupling constants (uniform, 96 bytes).
struct CouplingParams {
    /// Fluid grid lower corner (xyz), m; w = cell edge h, m.
    origin_h: vec4<f32>,
    /// Fluid cells per axis (xyz); w = their product.
    cells: vec4<u32>,
    /// 1 where the fluid axis is periodic (xyz); w = ghost layers G of the padded face fields.
    periodic: vec4<u32>,
    /// s: sub-points per cell edge (case `coupling.subsamples`, default 4).
    subsamples: u32,
    n_bodies: u32,
    n_spheres: u32,
    /// Candidate search widening beyond r + δ/2: r_max + skin, m.
    search: f32,
    /// Gravity (xyz), m/s²; w = the coupled step Δt, s.
    gravity_dt: vec4<f32>,
    /// The material whose bodies get no hydrodynamic load (0xffffffff: none).
    unloaded: u32,
    /// Water density ρ_w, kg/m³.
    water_density: f32,
    /// 1 when the partial faces keep a fluid part (`coupling.partial_faces = "fluid_part"`).
    fluid_part: u32,
    /// Skin-friction rate of the fluid parts, k ν_w / h², 1/s.
    skin_rate: f32,
    /// Per axis (xyz) the grid's open sides (inflow or outflow): bit 0 the low side, bit 1 the
    /// high side; w = 0.
    open: vec4<u32>,
}

/// Per-body coupling state (176 bytes; docs/COUPLING.md §4 and AMENDMENT 1 §3): the motion
/// `impose` uses, the box of fluid cells the body may own, and the field moments of `reduce`.
struct BodyCoupling {
    /// Lowest fluid cell of the box (xyz, may be < 0 or wrap on periodic axes); w = 1 when
    /// the body takes part (active, with spheres, box not empty).
    box_lo: vec4<i32>,
    /// Highest fluid cell of the box (xyz, inclusive); w = 1 when the body receives the
    /// hydrodynamic load (its material is not `unloaded`).
    box_hi: vec4<i32>,
    /// Centre of mass X at tⁿ (xyz), m.
    centre: vec4<f32>,
    /// Velocity Uⁿ (xyz), m/s.
    vel: vec4<f32>,
    /// Angular velocity ωⁿ (xyz), rad/s.
    omega: vec4<f32>,
    /// Field moments with w = a_b ρ_f h³ (kg): [0, 3) M_c; [3, 12) B row c = Σ w (r × e_c);
    /// [12, 18) J = Σ w (r × e_c)(r × e_c)ᵀ as xx, xy, xz, yy, yz, zz; [18, 21) Σ w u_c e_c;
    /// [21, 24) Σ w u_c (r × e_c).
    sums: array<f32, 24>,
}

/// Per-body exchange state kept from one coupled step to the next (80 bytes; docs/COUPLING.md,
/// momentum): written by `hydro_force`, read by the next step's `exchange`; `switch_momentum`
/// writes `switched`.
struct BodyExchange {
    /// The DEM velocity the held load alone gives over the sub-steps, in the DEM's f32 kicks
    /// (xyz), m/s; w = 1 once a step has written it.
    free_vel: vec4<f32>,
    /// The field's ω̃ of the last `reduce` (xyz; the DEM's ω where it has none), rad/s.
    field_omega: vec4<f32>,
    /// Field momentum the change of the fractions made, booked to this body (xyz), kg m/s.
    switched: vec4<f32>,
    /// The body's excess mass over water beyond the grid's open sides per axis at this step's
    /// `prepare` (xyz; `coupling::rigid::outside_excess`), kg.
    outside: vec4<f32>,
    /// The same at the last step's `prepare` (xyz), kg.
    outside_last: vec4<f32>,
}

/// Per-body sums of the refill of the φ hole (8 bytes; `shaders/coupling/refill.wgsl`), in cell
/// volumes: the water hidden in the body's reach (φ > 1 − α_p) and the air of its open cells
/// that are not shut (φ < 1 − α_p).
struct BodyRefill {
    hidden: f32,
    air: f32,
}
