//! The water memory estimate against the operating system's count: the peak resident memory
//! this process gains while a water run (`cdema::sim::run`) of a 3-D grid builds its state, steps and writes its
//! frames, against `host_bytes + frame_bytes` (what `cdema check` prints and `cdema run` checks).
//! Linux only (/proc/self/status); one test in this file, so no other test allocates meanwhile.

#[cfg(target_os = "linux")]
#[test]
fn water_estimate_matches_the_resident_memory() {
    use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec};
    use cdema::fluid::grid::Side;
    let status = |key: &str| -> u64 {
        let s = std::fs::read_to_string("/proc/self/status").unwrap();
        let l = s.lines().find(|l| l.starts_with(key)).unwrap();
        l.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap() * 1024
    };
    // 80 × 48 × 64 cells (~246k): ~90 MiB, well above the allocator's and the binary's noise.
    let n = [80, 48, 64];
    let h = 0.01;
    let mut spec = FluidSpec::new(n, h, Boundaries::all(Side::NoSlip), 1e-3);
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [0.3, 0.48, 0.4] }];
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("memory_estimate");
    let before = status("VmRSS:");
    let mut scene = cdema::scene::Scene::empty("memory_estimate", [0.0; 3], [1.0; 3]);
    scene.fluid = Some(spec.clone());
    let opts = cdema::sim::RunOptions {
        out_dir: Some(out.clone()),
        length: cdema::sim::Length::Case,
        progress: false,
        write_frames: true,
        ..Default::default()
    };
    let r = cdema::sim::run(&scene, cdema::sim::Backends { gpu: None, threads: 1 }, &opts).unwrap();
    assert!(r.summary.steps >= 1);
    let peak = status("VmHWM:");
    let grew = peak.saturating_sub(before) as f64;
    let est = (cdema::fluid::cpu::host_bytes(&spec) + cdema::fluid::cpu::frame_bytes(&spec)) as f64;
    // ±20 %: the estimate counts allocations (every page of them is touched by the first
    // step and the frames); RSS adds the output buffers and allocator slack and misses the
    // updated-face lists' unused capacity. Measured 0.96 here, 0.93 for `cdema run` on
    // 96 × 64 × 64 (/usr/bin/time); the 16 f64 per cell `check` printed before would give 2.96.
    let ratio = grew / est;
    eprintln!("peak RSS grew {grew:.4e} B, estimate {est:.4e} B, ratio {ratio:.3}");
    assert!((0.8..=1.2).contains(&ratio), "peak RSS grew {grew:.3e} B, estimate {est:.3e} B (ratio {ratio:.3})");
}
