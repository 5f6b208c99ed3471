//! The coupled run's host-memory estimate against the operating system's count: the peak
//! resident memory this process gains while a coupled run (`cdema::sim::run`) of a 3-D tank
//! with ten spheres builds its state, takes two coupled steps and writes its frames, against
//! `coupling::memory::run_host_sizes` (what `cdema check` prints and `cdema run`'s memory gate
//! uses). Linux only (/proc/self/status); one test in this file, so no other test allocates
//! meanwhile.

#[cfg(target_os = "linux")]
#[test]
fn coupled_estimate_matches_the_resident_memory() {
    let status = |key: &str| -> u64 {
        let s = std::fs::read_to_string("/proc/self/status").unwrap();
        let l = s.lines().find(|l| l.starts_with(key)).unwrap();
        l.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap() * 1024
    };
    // 80 × 48 × 64 cells of 5 mm (~246k, ~110 MiB: well above the allocator's and the binary's
    // noise), water 0.2 m deep, ten spheres of r = 12 mm (d/h = 4.8) in it.
    let case = r#"{
      "name": "memory_estimate_coupled",
      "domain": { "min": [0, 0, 0], "max": [0.4, 0.24, 0.32] },
      "gravity": [0, 0, -9.81],
      "time": { "dt": "auto", "impact_speed": 0.5, "end": 1.0 },
      "materials": [ { "name": "grain", "density": 2500 } ],
      "default_contact": { "model": "linear", "k_n": 1e4, "restitution": 0.3, "friction": 0.3 },
      "generators": [
        { "kind": "lattice", "min": [0.05, 0.06, 0.08], "max": [0.35, 0.18, 0.1], "spacing": 0.06,
          "radius": 0.012, "material": "grain" }
      ],
      "walls": [ { "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "grain" } ],
      "fluid": {
        "cells": [80, 48, 64], "cell_size": 0.005, "gravity": [0, 0, -9.81],
        "boundaries": {
          "x_min": { "kind": "no_slip" }, "x_max": { "kind": "no_slip" },
          "y_min": { "kind": "no_slip" }, "y_max": { "kind": "no_slip" },
          "z_min": { "kind": "no_slip" }, "z_max": { "kind": "free_slip" }
        },
        "water_boxes": [ { "min": [0, 0, 0], "max": [0.4, 0.24, 0.2] } ],
        "time": { "end": 1.0 },
        "output": { "vti": true, "surface": false }
      },
      "coupling": {}
    }"#;
    let scene = cdema::case::parse_str(case, std::path::Path::new("memory_estimate_coupled.json")).unwrap();
    assert!(scene.spheres.len() >= 10, "{} spheres", scene.spheres.len());
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("memory_estimate_coupled");
    let before = status("VmRSS:");
    let opts = cdema::sim::RunOptions {
        out_dir: Some(out.clone()),
        length: cdema::sim::Length::Steps(2),
        progress: false,
        write_frames: true,
        ..Default::default()
    };
    let r = cdema::sim::run(&scene, cdema::sim::Backends { gpu: None, threads: 2 }, &opts).unwrap();
    assert_eq!(r.summary.steps, 2);
    let peak = status("VmHWM:");
    let grew = peak.saturating_sub(before) as f64;
    let sizes = cdema::coupling::memory::run_host_sizes(&scene);
    let est = sizes.iter().map(|(_, b)| b).sum::<u64>() as f64;
    let ratio = grew / est;
    eprintln!("peak RSS grew {grew:.4e} B, estimate {est:.4e} B ({sizes:?}), ratio {ratio:.3}");
    // ±20 %, as for the water estimate (tests/memory_estimate.rs): the estimate counts
    // allocations whose pages the first step and the frames touch; RSS adds output buffers
    // and allocator slack and misses unused capacity. Measured 0.876 here (RSS 1.075e8 B
    // against 1.227e8 B: the two fraction and particle-cell copies the estimate counts need not
    // both be resident at the peak).
    assert!((0.8..=1.2).contains(&ratio), "peak RSS grew {grew:.3e} B, estimate {est:.3e} B (ratio {ratio:.3})");
}
