//! The interface every backend (CPU reference, wgpu) implements, and the state snapshot they
//! hand back. The driver in [`crate::sim`] only talks to this trait.

use crate::dem::types::{Body, Bond, ContactHist, ForceTorque, SphereEnergy, Sphere, WallHist, Wear};
use crate::error::Result;

/// Full DEM state at one step, in the shared device layout (see [`crate::dem::types`]).
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    /// Steps completed.
    pub step: u64,
    pub bodies: Vec<Body>,
    pub spheres: Vec<Sphere>,
    pub energy: Vec<SphereEnergy>,
    /// Per (sphere, wall): index sphere * n_walls + wall.
    pub wall_hist: Vec<WallHist>,
    /// Passage crossings per (body, passage plane): [forward, backward] at index
    /// 2·(body·n_passage + plane).
    pub passage: Vec<u32>,
    /// Bonds of the concrete (empty without concrete).
    pub bonds: Vec<Bond>,
    /// Per-sphere wear accounts (abrasion Σ ΔE_nm, bond work).
    pub wear: Vec<Wear>,
    /// Neighbour-list rebuilds so far.
    pub rebuilds: u64,
    /// Largest per-sphere contact count seen so far.
    pub max_contacts: u32,
    /// Largest per-sphere neighbour count seen so far.
    pub max_neighbors: u32,
}

/// Neighbour lists and histories, for comparisons and tests (expensive to read back).
#[derive(Clone, Debug, Default)]
pub struct ContactState {
    /// Count per sphere.
    pub counts: Vec<u32>,
    /// `n_spheres × capacity` partner ids (NO_PARTNER past the count).
    pub partners: Vec<u32>,
    pub hist: Vec<ContactHist>,
}

pub trait Backend {
    /// "cpu" or "gpu".
    fn kind(&self) -> &'static str;
    /// Human-readable adapter / thread description.
    fn adapter(&self) -> String;
    /// Advance `n` steps. Blow-ups and capacity overflows return an error naming the step and
    /// sphere (the CPU path checks every step; the GPU path every `blowup.check_every` steps).
    fn advance(&mut self, n: u64) -> Result<()>;
    /// Read the state back (the GPU path's only large readback; call at output cadence).
    fn snapshot(&mut self) -> Result<Snapshot>;
    /// Neighbour lists and contact histories.
    fn contact_state(&mut self) -> Result<ContactState>;
    /// Accumulated wall time per pass, seconds (GPU: timestamp queries where available).
    fn timings(&self) -> Vec<(String, f64)>;
}

/// External loads on the bodies (the water's hydrodynamic force in a coupled step,
/// `docs/COUPLING.md` §5). A separate trait from [`Backend`] so that a backend gets it with its
/// implementation, not as a placeholder: the CPU reference implements it
/// ([`crate::dem::cpu::CpuBackend`]); the GPU twin comes with the GPU coupling.
pub trait ExternalForces {
    /// External force (N) and torque (N·m, about the centre of mass) on every body, held until
    /// the next call (length n_bodies; none at start). Added to the contact and bond sums in
    /// both half-kicks of every step (`body_ft` itself keeps the contact and bond sums only);
    /// its work F·v_{n+½} Δt + T·ω_{n+½} Δt per step (exact for a constant load under the KDK
    /// kick–drift–kick) is booked in the per-body external-work account.
    fn set_external(&mut self, ext: &[ForceTorque]) -> Result<()>;
    /// Work the external loads did on each body since t = 0, J (body index order).
    fn external_work(&mut self) -> Result<Vec<f64>>;
}
