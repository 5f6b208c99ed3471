//! Water–particle coupling (docs/COUPLING.md): solid fraction per fluid cell, rigid projection,
//! hydrodynamic force into the DEM. `gpu` holds the wgpu kernels.

pub mod gpu;
