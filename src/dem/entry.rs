//! Feed entry: a pending body whose insertion step has come enters only onto a free spot.
//!
//! A feed's schedule ([`crate::case::gravel::feed`]) is made before the run, assuming every
//! body it fed flies freely at the feed velocity (and gravity) from its entry. Bodies in a real
//! run do not: water slows them, they collide, some come to rest. A body entering on top of one
//! that lagged would start with an overlap the contact law turns into a burst of elastic energy
//! (channel_short, fluid part, 5 mm: 0.26 J in one step against an energy scale of 0.36 J).
//! So at each step n, before the kick–drift, every pending body B with insertion step
//! w_B ≤ n is tested, and enters only if none of its member spheres i overlaps a sphere j of
//! another body that is
//! * active at the end of step n − 1 (`ids.z = 1`), or
//! * pending and due before it: `ids.w` = its insertion step, 0 < ids.w < w_B, or ids.w = w_B
//!   and a lower body index (`ids.x`, the case's order on both backends). The earlier entry
//!   keeps its place, so the first of a queue is held only by active spheres and no two bodies
//!   wait on each other; two bodies due at one step (two feeds whose regions meet) cannot
//!   both enter onto each other,
//!
//! overlap being |(hi_i − hi_j) + (lo_i − lo_j)|² < (r_i + r_j)² on the split positions of the
//! `spheres` array as step n − 1 left them. A body held back keeps its initial state (position,
//! velocity, orientation) and is tested again at the next step; its kinetic and potential
//! energy enter the energy account when it enters ([`crate::dem::energy`] books the initial
//! state, unchanged by the wait).
//!
//! The same test runs on both backends from the same data: the CPU before
//! `kick_drift_members`, deciding for every due body before any enters, against every sphere;
//! the GPU in `integrate.admit` (`spot_free`, one thread per body, before `kick_drift`), whose
//! `spheres` reads see step n − 1, against the spheres of the last rebuild's grid cells within
//! 1.01 reach + cell edge of the body's centre (each sphere is within skin/2 of where it was
//! binned, and the edge is at least 2 r_max + skin, so no sphere that reaches a member is
//! missed). A first test of each sphere against the body's bounding sphere (reach = the
//! largest |offset| + r of its members), with 1 % to spare, skips the members' test and
//! cannot change its outcome. So the backends take the same decisions wherever their states
//! agree; the CPU pays O(spheres) per due body and step, the GPU a few cells.
//!
//! `ids.w` of a sphere is its body's insertion step while the body is pending, else 0:
//! [`mark_pending`] sets it from the bodies (setup, checkpoint load), the CPU clears it on
//! entry and the GPU's `update_members` writes it every step.

use super::types::{Body, Sphere, BODY_PENDING};

/// Whether sphere `j` may hold back body `body` (its `ids.x`), due at step `entry` (module
/// doc). The body's own members never do. `ids.x` is the body's index in the case's order on
/// both backends (the CPU's cell sort moves bodies but keeps the label), so the body is named
/// by its members' label, not by where it sits now.
#[inline]
pub fn holds_back(j: &Sphere, body: u32, entry: u32) -> bool {
    j.ids[2] != 0 || (j.ids[3] != 0 && (j.ids[3] < entry || (j.ids[3] == entry && j.ids[0] < body)))
}

/// Squared separation of two split positions, in the shader's operation order.
#[inline]
fn dist2(a: &Sphere, b: &Sphere) -> f32 {
    let d = [0, 1, 2].map(|c| (a.pos_r[c] - b.pos_r[c]) + (a.pos_lo[c] - b.pos_lo[c]));
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Whether the pending body `bd` (its members `spheres[first..first + count]`, offsets
/// `offsets`) finds its spot free of every sphere that holds it back.
pub fn spot_free(bd: &Body, spheres: &[Sphere], offsets: &[[f32; 4]]) -> bool {
    let first = bd.members[0] as usize;
    let members = &spheres[first..first + bd.members[1] as usize];
    let reach = members
        .iter()
        .zip(&offsets[first..first + members.len()])
        .map(|(s, o)| (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt() + s.pos_r[3])
        .fold(0.0f32, f32::max);
    let centre = Sphere { pos_r: bd.pos_mass, pos_lo: bd.pos_lo, ..Sphere::default() };
    spheres.iter().all(|j| {
        if !holds_back(j, members[0].ids[0], bd.members[3]) {
            return true;
        }
        let near = 1.01 * (reach + j.pos_r[3]);
        if dist2(&centre, j) >= near * near {
            return true;
        }
        members.iter().all(|i| {
            let rr = i.pos_r[3] + j.pos_r[3];
            dist2(i, j) >= rr * rr
        })
    })
}

/// Set every sphere's `ids.w` from its body: the insertion step while pending, else 0.
pub fn mark_pending(bodies: &[Body], spheres: &mut [Sphere]) {
    for bd in bodies {
        let first = bd.members[0] as usize;
        let w = if bd.members[2] == BODY_PENDING { bd.members[3] } else { 0 };
        for s in &mut spheres[first..first + bd.members[1] as usize] {
            s.ids[3] = w;
        }
    }
}

/// The earliest step at which a pending body is due (`u64::MAX`: none pending).
pub fn next_due(bodies: &[Body]) -> u64 {
    bodies
        .iter()
        .filter(|b| b.members[2] == BODY_PENDING)
        .map(|b| b.members[3] as u64)
        .min()
        .unwrap_or(u64::MAX)
}
