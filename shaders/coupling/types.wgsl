//! WGSL twins of the coupling's host structs (`src/coupling/gpu/mod.rs`; same names, fields and
//! byte offsets: `tests/shader_layout.rs` checks them against naga's layouter).

/// Fluid grid and coupling constants (uniform, 80 bytes).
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
}

/// Momentum sums of one body over its faces (80 bytes; docs/COUPLING.md §4 step 4).
struct BodyMomentum {
    /// M_c = Σ a_b ρ_p h³ over the faces of component c (xyz), kg.
    mass: vec4<f32>,
    /// P_c = Σ a_b ρ_p u_c h³ (xyz), kg m/s.
    momentum: vec4<f32>,
    /// L = Σ_c Σ a_b ρ_p ((x_f − X) × e_c u_c) h³ (xyz), kg m²/s.
    ang: vec4<f32>,
    /// Field inertia J = Σ_c Σ a_b ρ_p h³ (r × e_c)(r × e_c)ᵀ about X: diagonal (xyz), kg m².
    j_diag: vec4<f32>,
    /// Off-diagonal (xy, xz, yz) of J, kg m².
    j_off: vec4<f32>,
}
