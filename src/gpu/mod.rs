//! GPU plumbing shared by every part, with no physics in it: adapter/device creation
//! ([`context`]), WGSL files, module assembly and validation ([`shaders`]; the registry of
//! modules and the parts' constant preludes are [`crate::shaders`]), compute entries, buffers,
//! readback and pass timing ([`util`]), the prefix scan ([`scan`]), the copy-bandwidth probe ([`copy`]) and
//! arrays bound as several windows of one buffer ([`window`]). The parts' GPU code
//! lives with the parts: `crate::dem::gpu`, `crate::fluid::gpu`.

pub mod context;
pub mod copy;
pub mod scan;
pub mod shaders;
pub mod util;
pub mod window;

pub use context::{adapters_report, quiet_headless_probe, GpuContext, LostFlag};
