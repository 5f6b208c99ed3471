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
    /// Write everything later steps read into a checkpoint ([`crate::checkpoint`]).
    fn save_state(&mut self, e: &mut crate::checkpoint::Enc) -> Result<()>;
    /// Restore a [`Backend::save_state`] of a backend of the same kind built from the same case.
    fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()>;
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

impl Snapshot {
    /// Into a checkpoint ([`crate::checkpoint`]).
    pub fn save(&self, e: &mut crate::checkpoint::Enc) {
        e.tag("snapshot");
        e.u64(self.step);
        e.pods(&self.bodies);
        e.pods(&self.spheres);
        e.pods(&self.energy);
        e.pods(&self.wall_hist);
        e.pods(&self.passage);
        e.pods(&self.bonds);
        e.pods(&self.wear);
        e.u64(self.rebuilds);
        e.u32(self.max_contacts);
        e.u32(self.max_neighbors);
    }
    /// Back from [`Snapshot::save`].
    pub fn load(d: &mut crate::checkpoint::Dec) -> Result<Snapshot> {
        d.tag("snapshot")?;
        Ok(Snapshot {
            step: d.u64()?,
            bodies: d.pods()?,
            spheres: d.pods()?,
            energy: d.pods()?,
            wall_hist: d.pods()?,
            passage: d.pods()?,
            bonds: d.pods()?,
            wear: d.pods()?,
            rebuilds: d.u64()?,
            max_contacts: d.u32()?,
            max_neighbors: d.u32()?,
        })
    }
}
