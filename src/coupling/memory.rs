//! What a coupled run needs: the host memory of a [`super::CpuCoupled`] run ([`run_host_sizes`]:
//! its water, its DEM part and the coupling state, [`host_bytes`]) and the GPU buffers of the
//! coupled step ([`run_gpu_sizes`]: the DEM's, the fluid's and the coupling's own,
//! [`gpu_buffer_sizes`]), for `cdema check` and `cdema run`'s memory gate and adapter-limit
//! check.

use crate::error::{Error, Result};
use crate::fluid::grid::G;
use crate::scene::Scene;

/// Host bytes of the coupling state of a [`super::CpuCoupled`] of `scene` (its water and its
/// DEM part are counted by their own estimates), by what holds them:
/// * `fraction` (α_p f64, owner u32, ρ_p f64 per water cell), twice: the new one is built while
///   the last is alive;
/// * `particle cells` (α_p, ρ_p f64 per padded cell in the fluid), twice for the same reason;
/// * `fraction bins` (a `Vec<u32>` header per cell and 4 bytes per sphere–cell candidate, each
///   sphere in at most (⌊(2r + h/s)/h⌋ + 2)³ cells);
/// * `density copy` (the fluid's padded ρ, f64, kept through a step for the exchange) and
///   `exchange state` (per body a free velocity f32×3, ω̃ f64×3 and its excess mass beyond the
///   grid's open sides now and at the last step, f64×3 each);
/// * `refill scratch` (a case with a free surface only, [`super::refill`]; transient, twice a
///   step): per water cell a φ copy (f64), the reach (u32), the real-air mask and the two of
///   the shut cells' dilation (bool each), per body two f64 sums;
/// * `scene copy` (the scene's spheres and bodies, which `CpuCoupled` keeps).
///
/// Zero for a scene that is not coupled.
pub fn host_bytes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let (Some(f), Some(c)) = (&scene.fluid, &scene.coupling) else { return Vec::new() };
    let cells: u64 = f.cells.iter().map(|&n| n as u64).product();
    let padded: u64 = f.cells.iter().map(|&n| (n + 2 * G) as u64).product();
    let h = f.cell_size;
    let delta = h / c.subsamples.max(1) as f64;
    let candidates: u64 = scene
        .spheres
        .iter()
        .map(|s| {
            let per_axis = ((2.0 * s.radius + delta) / h).floor() as u64 + 2;
            let capped: Vec<u64> = f.cells.iter().map(|&n| per_axis.min(n as u64)).collect();
            capped.iter().product::<u64>()
        })
        .sum();
    let refill = if f.free_surface() { cells * (8 + 4 + 3) + 16 * scene.bodies.len() as u64 } else { 0 };
    let mut v = vec![
        ("fraction", 2 * cells * (8 + 4 + 8)),
        ("particle cells", 2 * padded * 16),
        ("fraction bins", cells * std::mem::size_of::<Vec<u32>>() as u64 + 4 * candidates),
        ("density copy", 8 * padded),
        ("exchange state", (36 + 48) * scene.bodies.len() as u64),
        (
            "scene copy",
            (std::mem::size_of_val(scene.spheres.as_slice()) + std::mem::size_of_val(scene.bodies.as_slice())) as u64,
        ),
    ];
    if refill > 0 {
        v.push(("refill scratch", refill));
    }
    v
}

/// Host bytes of a coupled run of `scene` on the CPU, by part: the water grid (fields,
/// multigrid) and a frame being written ([`crate::fluid::cpu::host_bytes`],
/// [`crate::fluid::cpu::frame_bytes`]), the DEM state twice (the backend's arrays and the
/// snapshots the step and the outputs take, [`crate::dem::setup::buffer_sizes`]) and the
/// coupling state ([`host_bytes`]). Empty for a scene without water.
pub fn run_host_sizes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let Some(f) = &scene.fluid else { return Vec::new() };
    let dem: u64 = crate::dem::setup::buffer_sizes(scene).iter().map(|(_, b)| b).sum();
    let mut v = vec![
        ("water grid", crate::fluid::cpu::host_bytes(f)),
        ("water frame", crate::fluid::cpu::frame_bytes(f)),
        ("DEM state and snapshots", 2 * dem),
    ];
    v.extend(host_bytes(scene));
    v
}

/// GPU buffers of the coupled step of `scene`: the DEM's (state and the GPU path's extras), the
/// fluid's and the coupling's own ([`gpu_buffer_sizes`]).
pub fn run_gpu_sizes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let mut v = crate::dem::setup::buffer_sizes(scene);
    v.extend(crate::dem::gpu::extra_buffer_sizes(scene));
    if let Some(f) = &scene.fluid {
        v.extend(crate::fluid::gpu::buffer_sizes(f));
    }
    v.extend(gpu_buffer_sizes(scene));
    v
}

/// Bytes of one `BodyCoupling` (per-body coupling state of the GPU coupled step, branch
/// `gcouple`'s `coupling::gpu::BodyCoupling`: 176 bytes, asserted there).
const BODY_COUPLING_BYTES: u64 = 176;

/// The coupling's own GPU buffers for `scene` (the GPU coupled step's `CouplingBuffers`):
/// `alpha_p`, `owner`, `rho_p` (4 bytes per water cell each), their padded copies `alpha_pad`,
/// `rho_pad` and the fluid's particle cells (`FluidBuffers::alpha_p`, `rho_p`; 4 bytes per
/// padded cell each), `body_c` (one `BodyCoupling` per body), `body_x` (one 80-byte
/// `BodyExchange` per body), `owner_old`, `alpha_old`, `rho_p_old` (4 bytes per water cell
/// each), `cell_sw` (8 per water cell) and `face_mask` (4 bytes per face of each component);
/// with `coupling.partial_faces = "fluid_part"` also `u_part`, `u_save`, `face_a` (4 bytes per
/// face each) and `near_a`, `near_b` (4 per water cell each; 16 bytes each without); with a
/// free surface the refill's `reach`, `shut` (4 bytes per water cell each) and `body_fill`
/// (8 bytes per body; 4 bytes each without). The fluid's particle cells include its `rho_fl`.
/// Empty for a scene that is not coupled.
pub fn gpu_buffer_sizes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let Some(f) = &scene.fluid else { return Vec::new() };
    let Some(spec) = &scene.coupling else { return Vec::new() };
    let part = spec.partial_faces == crate::coupling::case::PartialFaces::FluidPart;
    let n = f.cells.map(|x| x as u64);
    let cells = n[0] * n[1] * n[2];
    let g = 2 * crate::fluid::grid::G as u64;
    let padded = (n[0] + g) * (n[1] + g) * (n[2] + g);
    let faces = super::gpu::face_count(n);
    let fs = f.free_surface();
    vec![
        ("alpha_p", 4 * cells),
        ("owner", 4 * cells),
        ("rho_p", 4 * cells),
        ("alpha_pad, rho_pad", 8 * padded),
        ("fluid particle cells (alpha_p, rho_p, rho_fl)", 12 * padded),
        ("body_c", BODY_COUPLING_BYTES * scene.bodies.len().max(1) as u64),
        ("body_x", std::mem::size_of::<crate::coupling::gpu::BodyExchange>() as u64 * scene.bodies.len().max(1) as u64),
        ("owner_old", 4 * cells),
        ("alpha_old", 4 * cells),
        ("rho_p_old", 4 * cells),
        ("cell_sw", 8 * cells),
        ("face_mask", 4 * faces),
        ("u_part", 4 * if part { faces } else { 4 }),
        ("u_save", 4 * if part { faces } else { 4 }),
        ("face_a", 4 * if part { faces } else { 4 }),
        ("near_a", 4 * if part { cells } else { 4 }),
        ("near_b", 4 * if part { cells } else { 4 }),
        ("reach", 4 * if fs { cells } else { 1 }),
        ("shut", 4 * if fs { cells } else { 1 }),
        ("body_fill", if fs { 8 * scene.bodies.len().max(1) as u64 } else { 8 }),
    ]
}

/// The coupling's GPU buffers against the adapter's storage-buffer limits; the error names the
/// buffer and the fix. (The DEM's and the fluid's buffers have their own checks.)
pub fn check_limits(scene: &Scene, limits: &wgpu::Limits) -> Result<()> {
    let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    for (name, need) in gpu_buffer_sizes(scene) {
        if need > limit {
            let fix = match name {
                "body_c" | "body_x" => "use fewer bodies or run on the CPU (--backend cpu)",
                _ => {
                    "use fewer water cells (fluid.cells, with a larger fluid.cell_size for the same box) or run on the \
                      CPU (--backend cpu)"
                }
            };
            return Err(Error::Limits { what: format!("coupling GPU buffer `{name}`"), need, limit, fix: fix.into() });
        }
    }
    Ok(())
}
