//! Output writers: `series.csv` ([`series`]), the abrasion-depth map ([`abrasion`]) and the
//! abrasion rate per sediment volume passed ([`abrasion_rate`]), `summary.json` ([`summary`], typed for every kind
//! of run), VTK `.vtp` frames
//! and the `.pvd` collection ([`vtk`], inline binary through [`base64`]), and the terminal
//! progress line ([`progress`]). The driver in [`crate::sim`] decides when each is written.

pub mod abrasion;
pub mod abrasion_rate;
pub mod base64;
pub mod progress;
pub mod series;
pub mod summary;
pub mod vtk;
