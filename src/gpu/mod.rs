//! GPU plumbing shared by every part: adapter/device creation ([`context`]), WGSL assembly and
//! validation ([`shaders`]), compute entries, buffers, readback and pass timing ([`util`]),
//! and the prefix scan ([`scan`]). The DEM's GPU backend is [`crate::dem::gpu::GpuBackend`].

pub mod context;
pub mod scan;
pub mod shaders;
pub mod util;

pub use context::{adapters_report, check_limits, quiet_headless_probe, GpuContext};
