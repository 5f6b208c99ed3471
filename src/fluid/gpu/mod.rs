//! The water's GPU step (f32), in the DEM's shape (`crate::dem::gpu`): one buffer set bound by
//! name ([`FluidBuffers`], with the pressure solver's [`SolverBuffers`]), one kernel struct per
//! `shaders/fluid/*.wgsl` file owning only its pipelines (bind groups built once from the
//! buffer set by name), all kernels compiled at start-up in [`FluidPipelines`], and the step
//! ([`GpuFluid`]) recording the passes in the order of `CpuFluid::step` (the reference;
//! `tests/fluid_gpu_step.rs` compares them).
//!
//! | file | kernel struct | shader |
//! |---|---|---|
//! | `momentum.rs` | [`MomentumKernel`] | `shaders/fluid/momentum.wgsl`: ρ, μ from φ (or the coupled mixture with the particle cells); F(u); RK stage |
//! | `vof.rs` | [`VofKernel`] | `shaders/fluid/vof.wgsl`: THINC indicator, fluxes, update per axis |
//! | `fill.rs` | [`FillKernel`] | `shaders/fluid/fill.wgsl`: scalar ghosts of φ and (Smagorinsky) μ |
//! | `fillu.rs` | [`FillVelocityKernel`] | `shaders/fluid/fillu.wgsl`: velocity ghosts, boundary faces, outflow extrapolation |
//! | `weights.rs` | [`WeightsKernel`] | `shaders/fluid/weights.wgsl`: fine face weights 1/ρ_f from ρ and `solid` |
//! | `smagorinsky.rs` | [`SmagorinskyKernel`] | `shaders/fluid/smagorinsky.wgsl`: eddy viscosity |
//! | `divergence.rs` | [`DivergenceKernel`] | `shaders/fluid/divergence.wgsl`: projection right-hand side |
//! | `mg.rs` | [`MgKernel`] | `shaders/fluid/mg.wgsl` (+ `level.wgsl`): V-cycle, coarse weights, diagonals |
//! | `pcg.rs` | [`PcgKernel`] | `shaders/fluid/pcg.wgsl` (+ `level.wgsl`): CG on the device, the solve loop |
//! | `correct.rs` | [`CorrectKernel`] | `shaders/fluid/correct.wgsl`: face correction u −= (τ/h) w Δp |
//! | `speed.rs` | [`SpeedKernel`] | `shaders/fluid/speed.wgsl`: max \|u_c\| for the next Δt |
//! | `stats.rs` | [`StatsKernel`] | `shaders/fluid/stats.wgsl` (+ `faces.wgsl`): water volume, max \|∇·u\| |
//! | `buffers.rs` | [`FluidBuffers`], [`SolverBuffers`] | the state the kernels bind |
//! | `step.rs` | [`GpuFluid`] | the step: passes in order, Δt, upload / download |
//! | `harness.rs` | [`harness::Kernels`], [`harness::Projection`] | upload + readback around single kernels, for the tests |
//!
//! The modules are assembled by the crate's one registry ([`crate::shaders`]) from
//! [`prelude`] (the constants below) + includes + main file.
//!
//! Solid cells: the set holds α_s once (`solid`); every kernel that needs it binds that buffer,
//! and the `weights` pass re-derives the fine face weights from it and ρ every step, so a
//! coupling kernel that writes `solid` between steps changes the projection's faces. The
//! updated-face masks `mask0..2` (momentum, max speed) start as the host's
//! ([`crate::fluid::grid::Grid::updated_mask`]); [`WeightsKernel::dispatch_masks`] re-derives
//! them from `solid` on the device (the same bits for a static solid, so the step does not
//! record it; a pass that moves solids records it after writing `solid`).

pub mod buffers;
pub mod correct;
pub mod divergence;
pub mod fill;
pub mod fillu;
pub mod harness;
pub mod mg;
pub mod momentum;
pub mod pcg;
pub mod smagorinsky;
pub mod speed;
pub mod stats;
pub mod step;
pub mod vof;
pub mod weights;

pub use buffers::{FluidBuffers, SolverBuffers};
pub use correct::CorrectKernel;
pub use divergence::DivergenceKernel;
pub use fill::FillKernel;
pub use fillu::FillVelocityKernel;
pub use mg::MgKernel;
pub use momentum::MomentumKernel;
pub use pcg::PcgKernel;
pub use smagorinsky::SmagorinskyKernel;
pub use speed::SpeedKernel;
pub use stats::StatsKernel;
pub use step::{buffer_sizes, check_limits, check_supported, GpuFluid};
pub use vof::VofKernel;
pub use weights::WeightsKernel;

use super::grid::{Field, Grid, Side, G};
use crate::error::Result;
use crate::gpu::shaders;

/// Threads per workgroup of every fluid kernel.
pub const WG_FLUID: u32 = 256;

/// Side codes shared with WGSL.
pub const SIDE_NO_SLIP: u32 = 0;
pub const SIDE_FREE_SLIP: u32 = 1;
pub const SIDE_MOVING: u32 = 2;
pub const SIDE_INFLOW: u32 = 3;
pub const SIDE_OUTFLOW: u32 = 4;
pub const SIDE_PERIODIC: u32 = 5;

pub fn side_code(s: Side) -> u32 {
    match s {
        Side::NoSlip => SIDE_NO_SLIP,
        Side::FreeSlip => SIDE_FREE_SLIP,
        Side::Moving { .. } => SIDE_MOVING,
        Side::Inflow { .. } => SIDE_INFLOW,
        Side::Outflow => SIDE_OUTFLOW,
        Side::Periodic => SIDE_PERIODIC,
    }
}

/// The fluid's constants for WGSL, generated from their Rust definitions.
pub fn prelude() -> String {
    let mut s = shaders::u32_constants(
        "cdema::fluid::gpu::prelude()",
        &[
            ("WG_FLUID", WG_FLUID),
            ("G_FLUID", G as u32),
            ("SIDE_NO_SLIP", SIDE_NO_SLIP),
            ("SIDE_FREE_SLIP", SIDE_FREE_SLIP),
            ("SIDE_MOVING", SIDE_MOVING),
            ("SIDE_INFLOW", SIDE_INFLOW),
            ("SIDE_OUTFLOW", SIDE_OUTFLOW),
            ("SIDE_PERIODIC", SIDE_PERIODIC),
        ],
    );
    s.push_str(&format!("const THINC_EPS: f32 = {:e};\n", super::vof::THINC_EPS as f32));
    s.push_str(&format!("const SHARE_SKIP: f32 = {:e};\n", super::cpu::SHARE_SKIP as f32));
    s.push_str(&format!("const THINC_GAMMA_EPS: f32 = {:e};\n", super::vof::THINC_GAMMA_EPS as f32));
    s
}

/// Faces of component `a` on a grid of `n` cells.
pub(crate) fn faces(n: [usize; 3], a: usize) -> usize {
    let mut d = n;
    d[a] += 1;
    d[0] * d[1] * d[2]
}

/// Ghost-fill lines of a padded field of extents `np` along `axis` (one thread per line).
pub(crate) fn lines(np: [usize; 3], axis: usize) -> u64 {
    let (a1, a2) = match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    (np[a1] * np[a2]) as u64
}

/// Workgroups of WG_FLUID threads for `n` items.
pub(crate) fn groups(n: u64, max_dim: u32) -> [u32; 3] {
    crate::gpu::util::groups_2d(n, WG_FLUID, max_dim)
}

/// Inflow depth of a side (m), 0 for other kinds.
pub(crate) fn inflow_depth(s: Side) -> f32 {
    if let Side::Inflow { depth, .. } = s {
        depth as f32
    } else {
        0.0
    }
}

/// Padded extents of the cell field of `grid`.
pub(crate) fn cell_np(grid: &Grid) -> [usize; 3] {
    Field::new(grid.n).np
}

/// Every kernel of the fluid step, compiled once, bind groups built once from `b` by name.
/// The step is assembled from the parts the case enables: no VOF for one phase, no
/// Smagorinsky pass without a Smagorinsky constant.
pub struct FluidPipelines {
    pub momentum: MomentumKernel,
    pub vof: Option<VofKernel>,
    pub fill: FillKernel,
    pub weights: WeightsKernel,
    pub smagorinsky: Option<SmagorinskyKernel>,
    pub divergence: DivergenceKernel,
    pub fillu: FillVelocityKernel,
    pub mg: MgKernel,
    pub pcg: PcgKernel,
    pub correct: CorrectKernel,
    pub speed: SpeedKernel,
    pub stats: StatsKernel,
}

impl FluidPipelines {
    /// `with_vof`: build the VOF kernels (two phases; the harness always builds them).
    pub fn new(device: &wgpu::Device, b: &FluidBuffers, with_vof: bool) -> Result<FluidPipelines> {
        Ok(FluidPipelines {
            momentum: MomentumKernel::new(device, b)?,
            vof: if with_vof { Some(VofKernel::new(device, b)?) } else { None },
            fill: FillKernel::new(device, b, with_vof)?,
            weights: WeightsKernel::new(device, b)?,
            smagorinsky: if b.smagorinsky { Some(SmagorinskyKernel::new(device, b)?) } else { None },
            divergence: DivergenceKernel::new(device, b)?,
            fillu: FillVelocityKernel::new(device, b)?,
            mg: MgKernel::new(device, &b.solver)?,
            pcg: PcgKernel::new(device, &b.solver)?,
            correct: CorrectKernel::new(device, b)?,
            speed: SpeedKernel::new(device, b)?,
            stats: StatsKernel::new(device, b)?,
        })
    }
}
