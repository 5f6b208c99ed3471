//! The one shader registry: every kernel module of every part (DEM, fluid; coupling modules
//! join the same list), each with the constant preludes and the common files it sees. The
//! machinery (WGSL files, assembly, naga validation) is [`crate::gpu::shaders`], which knows no
//! physics; the preludes come from the parts that own the constants:
//!
//! | prelude | constants |
//! |---|---|
//! | [`crate::gpu::scan::prelude`] | `SCAN_WG`, `SCAN_ITEMS` |
//! | [`crate::gpu::copy::prelude`] | `COPY_WG`, `COPY_ITEMS` (the bandwidth probe) |
//! | [`crate::dem::gpu::prelude`] | DEM workgroup size, table sizes, state, model, wall and error codes (`crate::dem::types`) |
//! | [`crate::fluid::gpu::prelude`] | fluid workgroup size, ghost layers, side codes, THINC ε |
//!
//! A module that needs the DEM types and the fluid grid constants (a coupling kernel) lists
//! `DEM` and `FLUID` preludes and `common/types.wgsl` with the fluid includes it uses.
//! `tests/shaders_naga.rs` validates every module listed here without a device.

use crate::error::{Error, Result};
use crate::gpu::shaders::{self, ModuleSpec, Prelude};
use crate::gpu::util::{self, CompiledModule};

/// Preludes of the scan module.
pub const SCAN: &[Prelude] = &[crate::gpu::scan::prelude];
/// Preludes of the copy-bandwidth probe.
pub const COPY: &[Prelude] = &[crate::gpu::copy::prelude];
/// Preludes of a DEM module (the DEM's buffers also feed scans: the scan constants come too).
pub const DEM: &[Prelude] = &[crate::gpu::scan::prelude, crate::dem::gpu::prelude];
/// Preludes of a fluid module.
pub const FLUID: &[Prelude] = &[crate::fluid::gpu::prelude];
/// Preludes of a module that binds DEM and fluid buffers together.
pub const COUPLING: &[Prelude] = &[
    crate::gpu::scan::prelude,
    crate::dem::gpu::prelude,
    crate::fluid::gpu::prelude,
    crate::coupling::gpu::prelude,
];

/// Includes of the coupling kernels: the DEM types, the coupling's types, the DEM contact grid.
const COUPLING_BASE: &[&str] = &["common/types.wgsl", "common/math.wgsl", "coupling/types.wgsl", "common/grid.wgsl"];

/// The coupling kernels that walk a body's cells: the types and `coupling/cells.wgsl`.
const COUPLING_CELLS: &[&str] = &["common/types.wgsl", "common/math.wgsl", "coupling/types.wgsl", "coupling/cells.wgsl"];

const DEM_BASE: &[&str] = &["common/types.wgsl", "common/math.wgsl", "common/kahan.wgsl", "common/status.wgsl"];

/// Every kernel module the runtime builds.
pub const MODULES: &[ModuleSpec] = &[
    ModuleSpec { main: "common/scan.wgsl", preludes: SCAN, includes: &[] },
    // The copy-bandwidth probe of the benches: no physics constants.
    ModuleSpec { main: "common/copy.wgsl", preludes: COPY, includes: &[] },
    ModuleSpec {
        main: "dem/integrate.wgsl",
        preludes: DEM,
        includes: &[
            "common/types.wgsl",
            "common/math.wgsl",
            "common/kahan.wgsl",
            "common/status.wgsl",
            "common/grid.wgsl",
        ],
    },
    ModuleSpec {
        main: "dem/bin.wgsl",
        preludes: DEM,
        includes: &["common/types.wgsl", "common/math.wgsl", "common/grid.wgsl"],
    },
    ModuleSpec {
        main: "dem/neighbors.wgsl",
        preludes: DEM,
        includes: &[
            "common/types.wgsl",
            "common/math.wgsl",
            "common/kahan.wgsl",
            "common/grid.wgsl",
            "common/status.wgsl",
        ],
    },
    ModuleSpec { main: "dem/bonds.wgsl", preludes: DEM, includes: DEM_BASE },
    ModuleSpec { main: "dem/contact.wgsl", preludes: DEM, includes: DEM_BASE },
    ModuleSpec { main: "fluid/mg.wgsl", preludes: FLUID, includes: &["fluid/level.wgsl"] },
    ModuleSpec { main: "fluid/pcg.wgsl", preludes: FLUID, includes: &["fluid/level.wgsl"] },
    ModuleSpec { main: "fluid/fill.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/vof.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/momentum.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/speed.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/divergence.wgsl", preludes: FLUID, includes: &["fluid/faces.wgsl"] },
    ModuleSpec { main: "fluid/correct.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/fillu.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/weights.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "fluid/stats.wgsl", preludes: FLUID, includes: &["fluid/faces.wgsl"] },
    ModuleSpec { main: "fluid/smagorinsky.wgsl", preludes: FLUID, includes: &[] },
    ModuleSpec { main: "coupling/fraction.wgsl", preludes: COUPLING, includes: COUPLING_BASE },
    ModuleSpec { main: "coupling/rigid.wgsl", preludes: COUPLING, includes: COUPLING_CELLS },
    ModuleSpec { main: "coupling/refill.wgsl", preludes: COUPLING, includes: COUPLING_CELLS },
    // The figure renderer (Fig. 5): a render module, no physics constants.
    ModuleSpec { main: "output/render.wgsl", preludes: &[], includes: &[] },
];

/// The registered module whose main file is `main` (path under `shaders/`).
pub fn module(main: &str) -> Result<&'static ModuleSpec> {
    MODULES.iter().find(|m| m.main == main).ok_or_else(|| Error::Gpu(format!("shaders/{main} is not a kernel module")))
}

/// The full source of the kernel module whose main file is `main`.
pub fn assemble(main: &str) -> Result<String> {
    shaders::assemble_spec(module(main)?)
}

/// `preludes` + the given files + `body` (tests and tools that need their own kernel).
pub fn assemble_with(preludes: &[Prelude], includes: &[&str], body: &str) -> Result<String> {
    shaders::join(preludes, includes, "custom", body)
}

/// Assemble and compile the kernel module whose main file is `main` (naga validation, then
/// the wgpu module inside an error scope that names the file).
pub fn compile(device: &wgpu::Device, main: &str) -> Result<CompiledModule> {
    util::compile_source(device, &format!("shaders/{main}"), &assemble(main)?)
}
