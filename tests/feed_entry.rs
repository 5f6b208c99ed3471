//! Feed entry (`cdema::dem::entry`) on both backends: a fed body whose spot is taken waits,
//! with its initial state, until the sphere on it has moved off; a body due later waits behind
//! it; of two due at one step on one spot the first in the case enters first. The entry steps
//! are worked out here from the free-flight geometry; without the test at entry the bodies
//! would appear inside one another (overlaps past `max_overlap_ratio`) and blow up.

mod common;

use cdema::dem::energy::totals;
use cdema::dem::flow::flow;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene};

const DT: f64 = 1e-4;
const R: f64 = 0.01;
const V: f64 = 0.5;
/// Where the blocker A starts, where B and C (C: two members at ±Y_C across the stream) are fed.
const X_B: f64 = 0.00127;
const X_C: f64 = X_B - 3e-5;
const Y_C: f64 = 0.0085;
/// Insertion steps of B and C.
const W_B: u64 = 10;
const W_C: u64 = 20;

fn law() -> PairParams {
    PairParams {
        model: MODEL_LINEAR,
        damping: DAMP_RESTITUTION,
        clip: 1,
        kn: 1e4,
        kt: 1e4 * 2.0 / 7.0,
        damp: 0.2,
        friction: 0.5,
        ..Default::default()
    }
}

/// A moves off at V from x = 0; B (at rest on A's start) is due at W_B with velocity V; C, two
/// spheres side by side just behind B's spot, is due at W_C with velocity V. No gravity, no walls.
fn queue() -> (Scene, usize, usize) {
    let mut sc = Scene::empty("feed_entry", [-0.1, -0.1, -0.1], [0.5, 0.1, 0.1]);
    let m = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(),
    );
    sc.add_sphere([0.0; 3], R, m, [V, 0.0, 0.0], [0.0; 3]);
    let b = sc.add_sphere([X_B, 0.0, 0.0], R, m, [V, 0.0, 0.0], [0.0; 3]);
    sc.bodies[b].insert_step = W_B;
    let mass = 2.0 * sc.bodies[b].mass;
    let i = [2.0 * 0.4 * sc.bodies[b].mass * R * R + mass * Y_C * Y_C; 3];
    let members = [([0.0, Y_C, 0.0], R), ([0.0, -Y_C, 0.0], R)];
    let vol = 2.0 * sc.bodies[b].volume;
    let c = sc.add_body([X_C, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [V, 0.0, 0.0], [0.0; 3], mass, i, vol, &members, m);
    sc.bodies[c].insert_step = W_C;
    sc.time.dt = DT;
    sc.neighbor.skin = 1e-3;
    (sc, b, c)
}

/// The first step n ≥ `due` at which `gap(n − 1)` (the distance the test sees, from the state
/// step n − 1 left) reaches `need`.
fn entry_step(due: u64, need: f64, gap: impl Fn(u64) -> f64) -> u64 {
    (due..).find(|&n| gap(n - 1) >= need).unwrap()
}

#[test]
fn a_fed_body_waits_for_its_spot_and_the_next_waits_behind_it() {
    let (sc, b, c) = queue();
    // B is free once A (at V·s·Δt after step s) is 2R ahead of it.
    let n_b = entry_step(W_B, 2.0 * R, |s| V * s as f64 * DT - X_B);
    // C's members reach B's centre across Y_C; B has moved since it entered at n_b. A left C's
    // spot earlier: only B holds C back, though B was due before C and not yet in.
    let reach = ((2.0 * R).powi(2) - Y_C * Y_C).sqrt();
    let n_c = entry_step(W_C, reach, |s| (X_B - X_C) + V * s.saturating_sub(n_b - 1) as f64 * DT);
    let a_leaves_c = entry_step(W_C, reach, |s| V * s as f64 * DT - X_C);
    assert!(a_leaves_c < n_b && n_b < n_c, "the geometry tests the queue ({a_leaves_c}, {n_b}, {n_c})");
    eprintln!("B enters at step {n_b}, C at {n_c} (A clears C's spot at {a_leaves_c})");
    for mut be in common::backends(&sc) {
        let kind = be.kind();
        let state = |be: &mut Box<dyn cdema::backend::Backend>| {
            let s = be.snapshot().unwrap();
            (s.bodies[b].members[2], s.bodies[c].members[2], s)
        };
        be.advance(n_b - 1).unwrap();
        let (sb, sc_, snap) = state(&mut be);
        assert_eq!((sb, sc_), (BODY_PENDING, BODY_PENDING), "{kind}: both wait at step {}", n_b - 1);
        let f = flow(&sc, &snap);
        assert_eq!(f.bodies_held, 2, "{kind}");
        let waited = (n_b - W_B) as f64 * DT;
        assert!((f.held_longest_s - waited).abs() < 1e-9, "{kind}: held {} s, expected {waited}", f.held_longest_s);
        // Held back with its initial state.
        assert_eq!(snap.bodies[b].pos_mass[0], X_B as f32, "{kind}");
        be.advance(1).unwrap();
        let (sb, sc_, _) = state(&mut be);
        assert_eq!((sb, sc_), (BODY_ACTIVE, BODY_PENDING), "{kind}: B enters at step {n_b}");
        be.advance(n_c - 1 - n_b).unwrap();
        assert_eq!(state(&mut be).1, BODY_PENDING, "{kind}: C waits at step {}", n_c - 1);
        be.advance(1).unwrap();
        let (_, sc_, snap) = state(&mut be);
        assert_eq!(sc_, BODY_ACTIVE, "{kind}: C enters at step {n_c}");
        let f = flow(&sc, &snap);
        assert_eq!((f.bodies_held, f.bodies_inserted), (0, 2), "{kind}");
        // Nobody touched anybody: no spring energy, nothing dissipated, all at V.
        let e = totals(&sc, &snap);
        assert_eq!((e.contacts, e.elastic, e.dissipated), (0, 0.0, 0.0), "{kind}");
        for bd in &snap.bodies {
            assert_eq!(bd.vel[0], V as f32, "{kind}");
        }
        eprintln!("{kind}: B at step {n_b}, C at step {n_c}, no contact");
    }
}

/// Two bodies due at one step on overlapping spots (two feeds whose regions meet): the one of
/// lower index enters, moving away at V; the other waits until it is 2R off.
#[test]
fn of_two_bodies_due_at_one_step_on_one_spot_the_first_enters() {
    const X_E: f64 = 0.00513;
    const W: u64 = 5;
    let mut sc = Scene::empty("feed_tie", [-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]);
    let m = sc.add_material(
        Material { name: "gravel".into(), density: 2650.0, youngs_modulus: 0.0, poisson: 0.0 },
        law(),
    );
    let d = sc.add_sphere([0.0; 3], R, m, [-V, 0.0, 0.0], [0.0; 3]);
    let e = sc.add_sphere([X_E, 0.0, 0.0], R, m, [-V, 0.0, 0.0], [0.0; 3]);
    sc.bodies[d].insert_step = W;
    sc.bodies[e].insert_step = W;
    sc.time.dt = DT;
    sc.neighbor.skin = 1e-3;
    // D enters at W and has moved s − (W − 1) steps after step s.
    let n_e = entry_step(W, 2.0 * R, |s| X_E + V * s.saturating_sub(W - 1) as f64 * DT);
    assert!(n_e > W + 10);
    for mut be in common::backends(&sc) {
        let kind = be.kind();
        be.advance(W).unwrap();
        let s = be.snapshot().unwrap();
        assert_eq!((s.bodies[d].members[2], s.bodies[e].members[2]), (BODY_ACTIVE, BODY_PENDING), "{kind}: step {W}");
        be.advance(n_e - 1 - W).unwrap();
        assert_eq!(be.snapshot().unwrap().bodies[e].members[2], BODY_PENDING, "{kind}: E waits at step {}", n_e - 1);
        be.advance(1).unwrap();
        let s = be.snapshot().unwrap();
        assert_eq!(s.bodies[e].members[2], BODY_ACTIVE, "{kind}: E enters at step {n_e}");
        let en = totals(&sc, &s);
        assert_eq!((en.contacts, en.elastic, en.dissipated), (0, 0.0, 0.0), "{kind}");
        eprintln!("{kind}: D at step {W}, E at step {n_e}");
    }
}
