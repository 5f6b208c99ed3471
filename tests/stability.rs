//! Hard cases at the automatic time step: a 50 m/s impact, a 10⁴ stiffness contrast, a dense
//! pile of 10⁴ spheres. Reference: conservation of energy — total energy (mechanical +
//! dissipated) stays at its initial value to rounding, and mechanical energy never rises.
//! And a blow-up forced by a too-large fixed Δt stops the run naming the step and the sphere,
//! with no NaN in what was written.

mod common;

use cdema::backend::Backend;
use cdema::dem::energy::{energy_scale, totals};
use cdema::Error;
use common::backends;

fn scene(json: &str) -> cdema::scene::Scene {
    cdema::case::parse_str(json, std::path::Path::new("stability.json")).expect("valid case")
}

/// Advance in `chunks` pieces; returns (max rise of mechanical energy between samples,
/// max |E_total − E_total(0)|, the same at the end), relative to the energy scale.
///
/// Mid-contact, kinetic energy sampled at whole steps differs from the conserved leapfrog
/// energy by Σ m Δt² a²/8 (it telescopes away once contacts end), so strong contacts show an
/// O((ωΔt)²) excursion that is not drift; the end value, with contacts closed, is the check.
fn watch(b: &mut dyn Backend, sc: &cdema::scene::Scene, steps: u64, chunks: u64) -> (f64, f64, f64) {
    let s0 = b.snapshot().unwrap();
    let scale = energy_scale(sc, &s0);
    let e0 = totals(sc, &s0);
    let mut prev = e0.mechanical();
    let (mut rise, mut drift, mut last) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..chunks {
        b.advance(steps / chunks).unwrap_or_else(|e| panic!("{}: {e}", b.kind()));
        let s = b.snapshot().unwrap();
        let e = totals(sc, &s);
        rise = rise.max((e.mechanical() - prev) / scale);
        last = (e.total() - e0.total()).abs() / scale;
        drift = drift.max(last);
        prev = e.mechanical();
        for sp in &s.spheres {
            assert!(sp.pos_r.iter().all(|x| x.is_finite()), "non-finite state");
        }
    }
    (rise, drift, last)
}

#[test]
fn impact_at_50_m_per_s_is_stable_at_the_auto_step() {
    let sc = scene(
        r#"{ "name": "impact50", "domain": {"min": [-0.1,-0.1,-0.1], "max": [0.1,0.1,0.1]},
      "gravity": [0,0,0], "time": {"dt": "auto", "steps": 400},
      "materials": [{"name": "steel", "density": 7800, "youngs_modulus": 2.1e11, "poisson": 0.3}],
      "default_contact": {"model": "hertz", "restitution": 0.8, "friction": 0.3},
      "spheres": [
        {"position": [-0.0101, 0.0, 0.0], "radius": 0.01, "material": "steel", "velocity": [25, 0, 0]},
        {"position": [0.0101, 0.002, 0.0], "radius": 0.01, "material": "steel", "velocity": [-25, 0, 0]}
      ] }"#,
    );
    assert!(sc.time.auto);
    for mut b in backends(&sc) {
        let steps = (3.0 * sc.time.contact_time_min / sc.time.dt) as u64 + 40;
        let (rise, drift, last) = watch(b.as_mut(), &sc, steps, steps / 4);
        let s = b.snapshot().unwrap();
        let e = totals(&sc, &s);
        eprintln!("{}: rise {rise:e} mid-contact {drift:e} end {last:e}", b.kind());
        assert_eq!(e.contacts, 0, "the spheres must have separated");
        assert!(e.dissipated > 0.0);
        assert!(rise < 1e-5, "{}: mechanical energy rose by {rise:e}", b.kind());
        // (π/20)²/8 ≈ 3e-3 of the energy at 20 steps per contact; 1e-2 bounds it.
        assert!(drift < 1e-2, "{}: mid-contact excursion {drift:e}", b.kind());
        assert!(last < 1e-5, "{}: total energy drifted by {last:e}", b.kind());
    }
}

#[test]
fn stiffness_contrast_of_ten_thousand_is_stable_at_the_auto_step() {
    let sc = scene(
        r#"{ "name": "contrast", "domain": {"min": [0,0,0], "max": [0.06,0.06,0.12]},
      "time": {"dt": "auto", "steps": 6000},
      "materials": [{"name": "soft", "density": 1000}, {"name": "hard", "density": 2600}],
      "contacts": [
        {"materials": ["soft","soft"], "model": "linear", "k_n": 1e3, "restitution": 0.3, "friction": 0.5},
        {"materials": ["soft","hard"], "model": "linear", "k_n": 1e5, "restitution": 0.3, "friction": 0.5},
        {"materials": ["hard","hard"], "model": "linear", "k_n": 1e7, "restitution": 0.3, "friction": 0.5}
      ],
      "generators": [
        {"kind": "random_pack", "region": {"min": [0,0,0.0], "max": [0.06,0.06,0.06]}, "count": 150,
         "radius": {"uniform": [0.003, 0.004]}, "material": "soft", "seed": 4},
        {"kind": "random_pack", "region": {"min": [0,0,0.0], "max": [0.06,0.06,0.06]}, "count": 150,
         "radius": {"uniform": [0.003, 0.004]}, "material": "hard", "seed": 5}
      ],
      "walls": [
        {"kind": "box", "min": [-0.01,-0.01,-0.01], "max": [0.07,0.07,0.0], "material": "hard"},
        {"kind": "plane", "point": [0,0,0], "normal": [1,0,0], "material": "hard"},
        {"kind": "plane", "point": [0.06,0,0], "normal": [-1,0,0], "material": "hard"},
        {"kind": "plane", "point": [0,0,0], "normal": [0,1,0], "material": "hard"},
        {"kind": "plane", "point": [0,0.06,0], "normal": [0,-1,0], "material": "hard"}
      ] }"#,
    );
    for mut b in backends(&sc) {
        let (rise, drift, _) = watch(b.as_mut(), &sc, sc.steps, 30);
        eprintln!("{}: rise {rise:e} drift {drift:e}", b.kind());
        assert!(rise < 1e-5, "{}: mechanical energy rose by {rise:e}", b.kind());
        assert!(drift < 1e-4, "{}: total energy drifted by {drift:e}", b.kind());
    }
}

#[test]
fn dense_pile_of_ten_thousand_spheres_is_stable_at_the_auto_step() {
    // 22 × 22 × 21 spheres touching on a simple-cubic lattice, collapsing under gravity.
    let sc = scene(
        r#"{ "name": "pile", "domain": {"min": [0,0,0], "max": [0.22,0.22,0.5]},
      "time": {"dt": "auto", "steps": 1500},
      "materials": [{"name": "glass", "density": 2500}],
      "default_contact": {"model": "linear", "k_n": 5e4, "restitution": 0.5, "friction": 0.5},
      "generators": [{"kind": "lattice", "min": [0.005,0.005,0.005], "max": [0.215,0.215,0.205],
        "spacing": 0.01, "radius": 0.00499, "jitter": 0.00001, "material": "glass"}],
      "walls": [
        {"kind": "plane", "point": [0,0,0], "normal": [0,0,1], "material": "glass"},
        {"kind": "plane", "point": [0,0,0], "normal": [1,0,0], "material": "glass"},
        {"kind": "plane", "point": [0.22,0,0], "normal": [-1,0,0], "material": "glass"},
        {"kind": "plane", "point": [0,0,0], "normal": [0,1,0], "material": "glass"},
        {"kind": "plane", "point": [0,0.22,0], "normal": [0,-1,0], "material": "glass"}
      ] }"#,
    );
    assert!(sc.spheres.len() >= 10_000, "{} spheres", sc.spheres.len());
    for mut b in backends(&sc) {
        let steps = if b.kind() == "gpu" { 300 } else { sc.steps };
        let (rise, drift, _) = watch(b.as_mut(), &sc, steps, 15);
        eprintln!("{}: rise {rise:e} drift {drift:e}", b.kind());
        assert!(rise < 1e-5, "{}: mechanical energy rose by {rise:e}", b.kind());
        assert!(drift < 1e-4, "{}: total energy drifted by {drift:e}", b.kind());
    }
}

#[test]
fn a_too_large_fixed_step_stops_with_a_diagnostic_and_no_nan_output() {
    let json = r#"{ "name": "blowup", "domain": {"min": [0,0,0], "max": [0.05,0.05,0.1]},
      "time": {"dt": 2e-3, "allow_unstable": true, "steps": 3000},
      "materials": [{"name": "glass", "density": 2500}],
      "default_contact": {"model": "linear", "k_n": 1e5, "restitution": 0.5, "friction": 0.5},
      "generators": [{"kind": "lattice", "min": [0.005,0.005,0.005], "max": [0.045,0.045,0.045],
        "spacing": 0.0101, "radius": 0.005, "material": "glass"}],
      "walls": [{"kind": "plane", "point": [0,0,0], "normal": [0,0,1], "material": "glass"}],
      "output": {"series_every": 1, "frame_every": 50},
      "blowup": {"check_every": 10} }"#;
    // Without the override the same step is refused at load time.
    let refused = cdema::case::parse_str(
        &json.replace(r#""allow_unstable": true, "#, ""),
        std::path::Path::new("blowup.json"),
    );
    match refused {
        Err(Error::Case { path, msg, .. }) => {
            assert!(path.contains("time.dt"), "{path}: {msg}");
        }
        other => panic!("expected a time-step error, got {other:?}"),
    }
    let sc = scene(json);
    for b in backends(&sc) {
        let dir = std::env::temp_dir().join(format!("cdema_blowup_{}_{}", b.kind(), std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let opts = cdema::sim::RunOptions {
            out_dir: Some(dir.clone()),
            length: cdema::sim::Length::Case,
            progress: false,
            write_frames: true,
            ..Default::default()
        };
        let kind = b.kind();
        let mut st = cdema::sim::DemStepper::new(&sc, b, opts.length);
        let err = cdema::sim::drive(&sc, &mut st, &opts).expect_err("must blow up");
        eprintln!("{kind}: {err}");
        match &err {
            Error::BlowUp { step, sphere, .. } => {
                assert!(*step > 0 && *step < sc.steps, "step {step}");
                assert!(sphere.is_some(), "the diagnostic names a sphere");
            }
            other => panic!("expected a blow-up, got {other}"),
        }
        let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
        assert!(series.lines().count() >= 2);
        let low = series.to_lowercase();
        assert!(!low.contains("nan") && !low.contains("inf"), "NaN/inf in series.csv");
        for f in std::fs::read_dir(dir.join("frames")).unwrap() {
            let t = std::fs::read_to_string(f.unwrap().path()).unwrap().to_lowercase();
            assert!(!t.contains("nan"), "NaN in a frame");
        }
        let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        assert!(summary.contains("failed"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
