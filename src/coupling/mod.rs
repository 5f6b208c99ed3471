//! # Coupling of water and DEM bodies (APM rigid projection, docs/COUPLING.md)
//!
//! | module | role |
//! |---|---|
//! | [`fraction`] | α_p, owner body and ρ_p per water cell from the spheres |
//! | [`rigid`] | impose the bodies' rigid motion on the faces, reduce the field's momenta, the hydrodynamic load |
//! | [`gpu`] | the wgpu twins of the above, one kernel struct per `shaders/coupling/*.wgsl` |
pub mod fraction;
pub mod gpu;
pub mod rigid;
