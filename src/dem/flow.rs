//! Gravel flow bookkeeping from a [`Snapshot`]: bodies the feed inserted (and those it holds
//! back at entry, [`crate::dem::entry`]), bodies that left through outflow planes, and the
//! volume that crossed each passage plane in each direction (also × β, MODEL.md §2). Computed
//! on the host from per-body integer counters, so the sums are exact and independent of the
//! backend's thread order.

use crate::backend::Snapshot;
use crate::dem::types::{BODY_ACTIVE, BODY_PENDING, BODY_REMOVED};
use crate::scene::Scene;

/// Volume through one passage plane, m³.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Passage {
    pub name: String,
    /// Crossings towards +normal.
    pub forward_m3: f64,
    /// Crossings against the normal.
    pub backward_m3: f64,
    /// forward − backward.
    pub net_m3: f64,
    /// net × β.
    pub net_beta_m3: f64,
    /// Body crossings, forward and backward.
    pub forward_bodies: u64,
    pub backward_bodies: u64,
}

/// The gravel flow at one snapshot.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Flow {
    pub bodies_active: u64,
    /// Bodies not yet inserted by a feed.
    pub bodies_pending: u64,
    /// Pending bodies whose insertion step has passed: held back while a sphere is on their
    /// spot ([`crate::dem::entry`]). A count that keeps growing means the feed is blocked.
    pub bodies_held: u64,
    /// How long the body held back longest has waited so far, s (0 when none is held).
    pub held_longest_s: f64,
    /// Bodies the feed inserted so far (inserted after t = 0).
    pub bodies_inserted: u64,
    pub inserted_m3: f64,
    pub bodies_removed: u64,
    pub removed_m3: f64,
    pub passages: Vec<Passage>,
    pub beta: f64,
}

/// Whether a scene has anything to count (feeds, outflows or passages).
pub fn counts_anything(scene: &Scene) -> bool {
    !scene.feeds.is_empty() || !scene.outflows.is_empty() || !scene.passages.is_empty()
}

pub fn flow(scene: &Scene, snap: &Snapshot) -> Flow {
    let np = scene.passages.len();
    let mut f = Flow {
        passages: scene
            .passages
            .iter()
            .map(|p| Passage { name: p.name.clone(), ..Default::default() })
            .collect(),
        beta: scene.beta,
        ..Default::default()
    };
    for (k, b) in snap.bodies.iter().enumerate() {
        let vol = scene.bodies.get(k).map_or(b.ang_mom[3] as f64, |i| i.volume);
        match b.members[2] {
            BODY_ACTIVE => f.bodies_active += 1,
            BODY_PENDING => {
                f.bodies_pending += 1;
                let due = b.members[3] as u64;
                if due <= snap.step {
                    f.bodies_held += 1;
                    f.held_longest_s = f.held_longest_s.max((snap.step + 1 - due) as f64 * scene.time.dt);
                }
            }
            BODY_REMOVED => {
                f.bodies_removed += 1;
                f.removed_m3 += vol;
            }
            _ => {}
        }
        if b.members[2] != BODY_PENDING && scene.bodies.get(k).is_some_and(|i| i.insert_step > 0) {
            f.bodies_inserted += 1;
            f.inserted_m3 += vol;
        }
        for (p, out) in f.passages.iter_mut().enumerate() {
            let c = &snap.passage[2 * (k * np + p)..2 * (k * np + p) + 2];
            out.forward_bodies += c[0] as u64;
            out.backward_bodies += c[1] as u64;
            out.forward_m3 += c[0] as f64 * vol;
            out.backward_m3 += c[1] as f64 * vol;
        }
    }
    for p in &mut f.passages {
        p.net_m3 = p.forward_m3 - p.backward_m3;
        p.net_beta_m3 = p.net_m3 * scene.beta;
    }
    f
}

/// Extra series.csv columns for a scene that counts flow (empty otherwise).
pub fn columns(scene: &Scene) -> Vec<String> {
    if !counts_anything(scene) {
        return Vec::new();
    }
    let mut c: Vec<String> =
        ["bodies_active", "bodies_inserted", "inserted_m3", "bodies_removed", "removed_m3", "bodies_held"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    for p in &scene.passages {
        for what in ["forward_m3", "backward_m3", "net_m3", "net_beta_m3"] {
            c.push(format!("passage_{}_{what}", p.name));
        }
    }
    c
}

/// Values for [`columns`], in order.
pub fn values(f: &Flow) -> Vec<f64> {
    let mut v = vec![
        f.bodies_active as f64,
        f.bodies_inserted as f64,
        f.inserted_m3,
        f.bodies_removed as f64,
        f.removed_m3,
        f.bodies_held as f64,
    ];
    for p in &f.passages {
        v.extend([p.forward_m3, p.backward_m3, p.net_m3, p.net_beta_m3]);
    }
    v
}
