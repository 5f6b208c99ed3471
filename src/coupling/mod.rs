//! # Coupling of water and DEM bodies (APM rigid projection, docs/COUPLING.md)
//!
//! | module | role |
//! |---|---|
//! | [`fraction`] | α_p, owner body and ρ_p per water cell from the spheres |
pub mod fraction;
