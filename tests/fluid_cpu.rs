//! CPU reference fluid: analytic, published and conservation checks (see docs/FLUID.md for the
//! measured figures). All 2-D cases live in the x–z plane with a 1-cell periodic y axis.

use std::path::Path;

use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec, Phase};
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;
use cdema::validate::fluid::metrics;

mod common;

fn periodic2d() -> Boundaries {
    Boundaries::all(Side::Periodic)
}

/// Closed-box Poisson problem (`common::fluid::mg_problem`; CDEMA_FLUID_BIG=0 skips 128³):
/// MG-PCG iterations to 1e-6 from p = 0 and the final relative residual.
fn mg_iterations(n: usize, ratio: f64) -> (u32, f64) {
    let (mut mg, _, mut b) = common::fluid::mg_problem(n, ratio);
    let mut p = vec![0.0; n * n * n];
    let s = mg.solve(&mut p, &mut b, 1e-6, 200);
    assert!(s.converged, "{n}^3: {s:?}");
    (s.iterations, s.residual)
}

#[test]
fn mg_pcg_iterations_grow_little_from_32_to_128() {
    let big = std::env::var("CDEMA_FLUID_BIG").map(|v| v != "0").unwrap_or(true);
    for ratio in [1.0, 1000.0] {
        let mut its = Vec::new();
        for n in if big { vec![32, 64, 128] } else { vec![32, 64] } {
            let t = std::time::Instant::now();
            let (it, res) = mg_iterations(n, ratio);
            println!(
                "MG-PCG {n}^3, density ratio {ratio}: {it} iterations, residual {res:.2e}, {:.2} s",
                t.elapsed().as_secs_f64()
            );
            its.push(it);
        }
        let growth = *its.last().unwrap() as f64 / its[0] as f64;
        println!("growth {growth:.2}");
        assert!(growth <= 1.5, "density ratio {ratio}: iterations {its:?}");
    }
}

/// Taylor–Green vortex (MODEL.md §5) in x–z on [0, 2π]², U = 1, k = 1, ν = 0.05, to t = 0.5 at a
/// fixed Δt = 0.2 h (Courant ≤ 0.4). Returns the L2 error of u and w over all faces.
fn taylor_green(n: usize) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let h = two_pi / n as f64;
    let nu = 0.05;
    let mut spec = FluidSpec::new([n, 1, n], h, periodic2d(), 0.5);
    common::fluid::single_phase(&mut spec, 1.0, nu);
    spec.time.dt = Some(0.2 * h);
    let mut f = CpuFluid::new(&spec).unwrap();
    f.set_velocity(metrics::taylor_green_initial);
    while f.t < spec.time.end - 1e-12 {
        f.step().unwrap();
    }
    metrics::taylor_green_error(&f)
}

#[test]
fn taylor_green_l2_order_at_least_1_8() {
    let ns = [32usize, 64, 128];
    let errs: Vec<f64> = ns.iter().map(|&n| taylor_green(n)).collect();
    for (n, e) in ns.iter().zip(&errs) {
        println!("Taylor-Green {n}^2: L2 error {e:.3e}");
    }
    for w in 0..2 {
        let order = (errs[w] / errs[w + 1]).log2();
        println!("order {}->{}: {order:.2}", ns[w], ns[w + 1]);
    }
    let order = metrics::order(errs[0], errs[2], 4.0);
    println!("order 32->128: {order:.2}");
    assert!(order >= 1.8, "errors {errs:?}, order {order}");
}

/// Water of density 1000 under air of density 1 (ratio 1000) at rest in a closed tank.
fn tank_spec(depth: f64) -> FluidSpec {
    let n = 32;
    let h = 0.4 / n as f64;
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    let mut spec = FluidSpec::new([n, 1, n], h, b, 1.0);
    spec.air = Phase { density: 1.0, viscosity: 1.8e-5 };
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [0.4, h, depth] }];
    spec
}

/// Hydrostatic tank: spurious velocity after 1 s < 1e-4 m/s and bottom pressure ρ_w g D within
/// 0.5 % (pressure from the bottom row extrapolated to z = 0, gauge at the lid).
#[test]
fn hydrostatic_tank_ratio_1000_stays_at_rest() {
    for depth in [0.2, 0.2031] {
        let spec = tank_spec(depth);
        let mut f = CpuFluid::new(&spec).unwrap();
        let v0 = f.water_volume();
        let mut steps = 0;
        let mut maxit = 0;
        while f.t < 1.0 - 1e-12 {
            let s = f.step().unwrap();
            maxit = maxit.max(s.solves[0].iterations.max(s.solves[1].iterations));
            steps += 1;
        }
        let vmax = metrics::max_speed(&f);
        let worst = metrics::hydrostatic_bottom_error(&f, depth);
        let dv = (f.water_volume() - v0).abs() / v0;
        println!(
            "tank depth {depth} m: {steps} steps, max |u| {vmax:.2e} m/s, bottom pressure error {:.3} %, \
             volume change {dv:.1e}, max PCG iterations {maxit}",
            worst * 100.0
        );
        assert!(vmax < 1e-4, "spurious velocity {vmax}");
        assert!(worst < 5e-3, "bottom pressure error {worst}");
    }
}

/// Martin & Moyce (1952) column: width a, height 2a, on a dry bed, in a 5a × 2.5a tank
/// (no-slip walls), `per_a` cells per a.
fn dam_break_spec(per_a: usize) -> FluidSpec {
    let a: f64 = 0.05715;
    let h = a / per_a as f64;
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    let t_end = 3.0 / (2.0 * 9.81 / a).sqrt();
    let mut spec = FluidSpec::new([5 * per_a, 1, 5 * per_a / 2], h, b, t_end);
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [a, h, 2.0 * a] }];
    spec
}

/// Dam break against Martin & Moyce (1952): surge front Z(T), residual column height H(τ),
/// the Ritter bound on the front speed, and water volume to 1e-4.
///
/// Measured (examples/dam_study.rs has the sweep; docs/FLUID.md the tables): the simulated front
/// runs ahead of the experiment by up to +13.8 % (16/a) / +16.5 % (32/a) for 0.8 ≤ T ≤ 2.2 and
/// within 5.2 % for 2.3 ≤ T ≤ 3, whereas the residual column height of the same experiments
/// agrees within 2.6 % (16/a) / 3.2 % (32/a) for τ ≤ 2 with no time shift. The early lead is
/// insensitive to the bed (no/free slip), THINC β (2–10), CFL (0.1–0.5), limiter and grid
/// (8→32/a it grows: 8.8, 13.8, 16.5 %); it sits in the thin tip (the front taken where the water
/// column is 0.1a deep leads by only 8.5 %). A uniform time shift of the experiment would fix the
/// front but spoils the height (ΔT = 0.175: front 9.9 %, height 7.0 %), so it is not applied: the
/// bulk collapse matches and what the model lacks is the retardation of the dry-bed tip (bed
/// resistance / wetting; Whitham 1955, Dressler 1952, Castro-Orgaz & Chanson 2017). The
/// acceptance is settled on this envelope: OpenFOAM interFoam v1912 on the same 2-D set-up
/// leads the experiment by 13–18 % (0.8 ≤ T ≤ 2.2) and 7–9 % (2.3 ≤ T ≤ 3) at 8–64 cells per a
/// (its rows in `cargo bench --bench fluid -- dam`), so the early lead is the experiment's.
/// Asserted: front within 5 % for T ∈ [2.3, 3] and 18 % for T < 2.3, column height within 5 %
/// for τ ≤ 2, front speed dZ/dT < 2 (Ritter's frictionless front, an upper bound), volume
/// change < 1e-4.
#[test]
fn dam_break_front_matches_martin_moyce_and_keeps_volume() {
    let per_a = std::env::var("CDEMA_DAM_PER_A").ok().and_then(|v| v.parse().ok()).unwrap_or(16);
    let spec = dam_break_spec(per_a);
    let a: f64 = 0.05715;
    let mut f = CpuFluid::new(&spec).unwrap();
    let v0 = f.water_volume();
    let mut rec = metrics::DamBreak::new(a, 9.81);
    let mut clamp: f64 = 0.0;
    let mut maxit = 0;
    let t0 = std::time::Instant::now();
    while f.t < spec.time.end - 1e-12 {
        let s = f.step().unwrap();
        clamp = clamp.max(s.vof_clamp);
        maxit = maxit.max(s.solves[0].iterations.max(s.solves[1].iterations));
        rec.record(&f);
    }
    let dv = (f.water_volume() - v0).abs() / v0;
    println!(
        "dam break {}x{}: {} steps in {:.2} s, volume change {dv:.2e}, max clamp {clamp:.1e}, max PCG iterations {maxit}",
        spec.cells[0],
        spec.cells[2],
        f.step,
        t0.elapsed().as_secs_f64()
    );
    let e = rec.errors().expect("the run reaches T = 3");
    for &(tt, zs, z, err) in &e.front {
        println!("  T = {tt:.2}: Z sim {zs:.3}, Martin-Moyce {z:.2}, {:+.1} %", err * 100.0);
    }
    let (worst, worst_early) = (e.front_late, e.front_early);
    println!("max front error: T < 2.3 {:.1} %, 2.3 <= T <= 3 {:.1} %", worst_early * 100.0, worst * 100.0);
    for &(tau, hs, hm, err) in &e.height {
        println!("  tau = {tau:.2}: H sim {hs:.3}, Martin-Moyce {hm:.2}, {:+.1} %", err * 100.0);
    }
    // speed: the front's over windows of ΔT = 0.25, against Ritter's 2 sqrt(g 2a) = 2 in (Z, T) units
    let (worst_h, speed) = (e.height_max, e.speed);
    println!("max column-height error {:.1} %, max front speed dZ/dT {speed:.2} (Ritter 2)", worst_h * 100.0);
    assert!(dv < 1e-4, "volume change {dv}");
    assert!(worst_h < 0.05, "column height error for tau <= 2: {worst_h}");
    assert!(speed < 2.0, "front faster than Ritter's frictionless front: dZ/dT = {speed}");
    assert!(worst < 0.05, "front error for T in [2.3, 3]: {worst}");
    assert!(worst_early < 0.18, "front error for T < 2.3: {worst_early}");
}

fn cavity_spec(n: usize) -> FluidSpec {
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    b.z_max = Side::Moving { velocity: [1.0, 0.0, 0.0] };
    let mut spec = FluidSpec::new([n, 1, n], 1.0 / n as f64, b, 100.0);
    common::fluid::single_phase(&mut spec, 1.0, 0.01);
    spec
}

/// Advance until max |Δu|/Δt < `rate` (1/s, U = L = 1) or `t_max`; returns (steps, rate).
fn run_steady(f: &mut CpuFluid, rate: f64, t_max: f64) -> (u64, f64) {
    let mut r = f64::INFINITY;
    let mut monitor = metrics::SteadyRate::new(f);
    let s0 = f.step;
    while f.t < t_max && r > rate {
        let s = f.step().unwrap();
        r = monitor.update(f, s.dt);
    }
    (f.step - s0, r)
}

/// Largest |sim − Ghia| over both centreline tables.
fn cavity_error(f: &CpuFluid) -> f64 {
    metrics::ghia_error(f).expect("the cavity has a moving lid")
}

/// Lid-driven cavity Re = 100 (U = 1, L = 1, ν = 0.01) against Ghia et al. (1982) within 0.02 on
/// both centrelines, at 128² reached by grid sequencing (32² → 64² → 128², each to a steady state).
#[test]
fn cavity_re100_matches_ghia_at_128() {
    let t0 = std::time::Instant::now();
    let mut prev: Option<CpuFluid> = None;
    let last = std::env::var("CAVITY_N").ok().and_then(|v| v.parse().ok()).unwrap_or(128usize);
    let mut n = 32;
    let mut err = 1.0;
    while n <= last {
        let spec = cavity_spec(n);
        let mut f = CpuFluid::new(&spec).unwrap();
        if let Some(c) = &prev {
            f.set_velocity(|comp, x| c.sample(comp, x));
        }
        let rate = if n == last { 1e-3 } else { 1e-2 };
        let (steps, r) = run_steady(&mut f, rate, 60.0);
        err = cavity_error(&f);
        println!(
            "cavity {n}^2: {steps} steps to t = {:.2} (rate {r:.1e}), max |sim - Ghia| {err:.4}, {:.1} s",
            f.t,
            t0.elapsed().as_secs_f64()
        );
        prev = Some(f);
        n *= 2;
    }
    assert!(err < 0.02, "max deviation from Ghia {err}");
}

/// Same spec, same bytes: two runs of a short dam break give identical velocity, φ and pressure.
#[test]
fn cpu_fluid_is_deterministic() {
    let mut spec = dam_break_spec(8);
    spec.time.end = 0.03;
    let run = || {
        let mut f = CpuFluid::new(&spec).unwrap();
        while f.t < spec.time.end - 1e-12 {
            f.step().unwrap();
        }
        let mut bytes: Vec<u8> = Vec::new();
        for c in 0..3 {
            bytes.extend(f.u[c].data.iter().flat_map(|x| x.to_le_bytes()));
        }
        bytes.extend(f.phi.data.iter().flat_map(|x| x.to_le_bytes()));
        bytes.extend(f.p.iter().flat_map(|x| x.to_le_bytes()));
        bytes
    };
    assert!(run() == run());
}

/// Bad input names the field (`fluid.<path>`) and what is expected.
#[test]
fn bad_fluid_input_is_reported_with_its_path() {
    let file = Path::new("case.json");
    let good = r#"{"cells":[8,1,8],"cell_size":0.1,
        "boundaries":{"x_min":{"kind":"no_slip"},"x_max":{"kind":"no_slip"},
          "y_min":{"kind":"periodic"},"y_max":{"kind":"periodic"},
          "z_min":{"kind":"no_slip"},"z_max":{"kind":"free_slip"}},
        "time":{"end":1.0}}"#;
    FluidSpec::from_json(file, good).unwrap();
    let cases: &[(&str, &str, &str)] = &[
        ("\"cell_size\":0.1", "\"cell_size\":-1", "fluid.cell_size"),
        ("\"cells\":[8,1,8]", "\"cells\":[8,0,8]", "fluid.cells[1]"),
        ("\"y_max\":{\"kind\":\"periodic\"}", "\"y_max\":{\"kind\":\"no_slip\"}", "fluid.boundaries.y_max"),
        ("\"end\":1.0", "\"end\":1.0,\"cfl\":0.9", "fluid.time.cfl"),
        ("\"end\":1.0", "\"end\":0", "fluid.time.end"),
        ("\"cell_size\":0.1", "\"cell_size\":0.1,\"solver\":{\"tolerance\":2}", "fluid.solver.tolerance"),
        ("\"cell_size\":0.1", "\"cell_size\":0.1,\"water\":{\"density\":0,\"viscosity\":1e-3}", "fluid.water.density"),
        ("\"z_min\":{\"kind\":\"no_slip\"}", "\"z_min\":{\"kind\":\"inflow\",\"velocity\":[0,0,1],\"depth\":1}", "fluid.boundaries.z_min"),
        ("\"x_min\":{\"kind\":\"no_slip\"}", "\"x_min\":{\"kind\":\"inflow\",\"velocity\":[-1,0,0],\"depth\":1}", "fluid.boundaries.x_min.velocity"),
        ("\"cell_size\":0.1", "\"cell_size\":0.1,\"water_boxes\":[{\"min\":[0,0,0],\"max\":[0,1,1]}]", "fluid.water_boxes[0]"),
        ("\"cell_size\":0.1", "\"cell_size\":0.1,\"colour\":3", "fluid"),
        ("{\"kind\":\"free_slip\"}", "{\"kind\":\"free_slip\",\"velocity\":[1,0,0]}", "fluid"),
        // a fixed Δt above the CFL limit of the initial speed (0.5 · 0.1 m / 1 m/s = 0.05 s)
        ("\"time\":{\"end\":1.0}", "\"time\":{\"end\":1.0,\"dt\":0.2},\"initial_velocity\":[1,0,0]", "fluid.time.dt"),
        // an inflow reaching above the domain (0.8 m high), one wetting no face (h/2 = 0.05 m)
        ("\"x_min\":{\"kind\":\"no_slip\"}", "\"x_min\":{\"kind\":\"inflow\",\"velocity\":[1,0,0],\"depth\":2}", "fluid.boundaries.x_min.depth"),
        ("\"x_min\":{\"kind\":\"no_slip\"}", "\"x_min\":{\"kind\":\"inflow\",\"velocity\":[1,0,0],\"depth\":0.02}", "fluid.boundaries.x_min.depth"),
        // a water box outside the domain
        ("\"cell_size\":0.1", "\"cell_size\":0.1,\"water_boxes\":[{\"min\":[2,0,0],\"max\":[3,1,1]}]", "fluid.water_boxes[0]"),
    ];
    // ... and of an inflow's speed (2 m/s: limit 0.025 s)
    let inflow_dt = good
        .replacen("\"x_min\":{\"kind\":\"no_slip\"}", "\"x_min\":{\"kind\":\"inflow\",\"velocity\":[2,0,0],\"depth\":0.3}", 1)
        .replacen("\"time\":{\"end\":1.0}", "\"time\":{\"end\":1.0,\"dt\":0.03}", 1);
    let e = FluidSpec::from_json(file, &inflow_dt).expect_err(&inflow_dt).to_string();
    println!("{e}");
    assert!(e.starts_with("case.json: fluid.time.dt:") && e.contains("2.5000e-2"), "{e}");
    for (from, to, path) in cases {
        assert!(good.contains(from), "{from}");
        let bad = good.replacen(from, to, 1);
        let e = FluidSpec::from_json(file, &bad).expect_err(&bad);
        let msg = e.to_string();
        println!("{msg}");
        assert!(msg.starts_with(&format!("case.json: {path}:")), "{msg}");
        assert_eq!(e.exit_code(), 2);
    }
}

/// A fixed Δt that passes the start-time check but becomes unstable as the flow accelerates
/// (dam break, Δt = 5e-3 s ≈ 1.4 h per m/s): the run stops with a blow-up error naming
/// `time.dt` and the Courant number instead of going on; the series written so far is kept.
#[test]
fn fixed_dt_that_becomes_unstable_stops_the_run() {
    let mut spec = dam_break_spec(16);
    spec.time.dt = Some(5e-3);
    let dir = std::env::temp_dir().join(format!("cdema_fluid_fixed_dt_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let e = run_water(&spec, &dir).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert_eq!(e.exit_code(), 3);
    assert!(msg.contains("time.dt") && msg.contains("Courant"), "{msg}");
    let series = std::fs::read_to_string(dir.join("fluid_series.csv")).unwrap();
    assert!(series.lines().count() > 2, "the steps before the stop are kept");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Energy-explosion guard: after a normal first step of the dam break, velocities of 100 m/s
/// (far above the 10 × √(2 g D) + 1 ≈ 26 m/s the column's potential energy allows) make the
/// next step stop with a blow-up error naming the bound, instead of running on.
#[test]
fn speed_beyond_the_energy_bound_stops_the_step() {
    let mut f = CpuFluid::new(&dam_break_spec(8)).unwrap();
    f.step().unwrap();
    f.set_velocity(|c, _| if c == 0 { 100.0 } else { 0.0 });
    let e = f.step().unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert_eq!(e.exit_code(), 3);
    assert!(msg.contains("energy bound") && msg.contains("2.6"), "{msg}");
}

/// A water-only scene of `spec` run by the driver on the CPU (2 threads) into `dir`, to the
/// spec's end time.
fn run_water(spec: &FluidSpec, dir: &std::path::Path) -> cdema::Result<cdema::sim::RunReport> {
    use cdema::sim::{Backends, Length, RunOptions};
    let mut scene = cdema::scene::Scene::empty("water", [0.0; 3], [1.0; 3]);
    scene.fluid = Some(spec.clone());
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        length: Length::Case,
        progress: false,
        write_frames: true,
        ..Default::default()
    };
    cdema::sim::run(&scene, Backends { gpu: None, threads: 2 }, &opts)
}

/// A water run writes the series, `.vti` frames (velocity, pressure, φ) and surface
/// elevations, and reports solver statistics.
#[test]
fn water_run_writes_frames_series_and_surface() {
    let mut spec = dam_break_spec(8);
    spec.time.end = 0.02;
    spec.output.every = Some(0.01);
    let dir = std::env::temp_dir().join(format!("cdema_fluid_run_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = run_water(&spec, &dir).unwrap().summary;
    println!("{s:?}");
    let w = s.water.as_ref().unwrap();
    assert!(s.steps > 0 && (s.sim_time_s - 0.02).abs() < 1e-12);
    assert!(s.frames >= 3 && w.pressure_solver.unconverged_solves == 0 && w.pressure_solver.max_residual <= 1e-6);
    assert!(w.volume_m3.relative_error < 1e-6);
    let rep = s;
    let vti = std::fs::read_to_string(dir.join("fluid_00000.vti")).unwrap();
    assert!(vti.contains("<ImageData WholeExtent=\"0 40 0 1 0 20\""));
    for name in ["velocity", "pressure", "phi", "solid", "TimeValue"] {
        assert!(vti.contains(&format!("Name=\"{name}\"")), "{name}");
    }
    let series = std::fs::read_to_string(dir.join("fluid_series.csv")).unwrap();
    assert_eq!(series.lines().count() as u64, rep.steps + 1);
    let surf = std::fs::read_to_string(dir.join(format!("surface_{:05}.csv", rep.frames - 1))).unwrap();
    let first: Vec<f64> = surf.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!(first[2] > 0.05 && first[2] < 2.0 * 0.05715 + 1e-9, "{first:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The bytes of every face velocity (ghosts included), φ and p.
fn state_bits(f: &CpuFluid) -> Vec<u64> {
    f.u.iter()
        .flat_map(|c| c.data.iter())
        .chain(f.phi.data.iter())
        .chain(f.p.iter())
        .map(|v| v.to_bits())
        .collect()
}

/// Threads change nothing: the CPU step gives the same bytes of u, φ and p with 1, 2, 3 and 8
/// threads. (1) A 3-D dam break, 48×32×32 cells, air 1000:1, Smagorinsky on, an outflow x_max
/// side (Dirichlet p: a regular system), 10 steps; (2) a fully periodic 32×32×17 box (singular
/// system: mean removal; odd periodic z: the smoother's serial path) with a water blob and a
/// shear velocity, 4 steps. The loops split their output into z-slabs computed as the serial
/// loop does, and the PCG dots and mean sums run over fixed chunks, so any slab count must
/// agree bit for bit.
#[test]
fn threads_give_identical_bytes() {
    let mut b = Boundaries::all(Side::NoSlip);
    b.x_max = Side::Outflow;
    let h = 1.0 / 32.0;
    let mut dam = FluidSpec::new([48, 32, 32], h, b, 10.0);
    dam.air = Phase { density: 1.0, viscosity: 1.8e-5 };
    dam.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [0.5, 1.0, 0.6] }];
    dam.smagorinsky = Some(0.17);
    let mut per = FluidSpec::new([32, 32, 17], h, Boundaries::all(Side::Periodic), 10.0);
    per.air = Phase { density: 1.0, viscosity: 1.8e-5 };
    per.gravity = [0.0; 3];
    per.water_boxes = vec![BoxRegion { min: [0.25, 0.25, 0.1], max: [0.75, 0.6, 0.4] }];
    for (spec, steps) in [(dam, 10), (per, 4)] {
        let run = |threads: usize| {
            let mut f = CpuFluid::new(&spec).unwrap();
            f.set_threads(threads);
            if spec.gravity == [0.0; 3] {
                f.set_velocity(|c, x| if c == 0 { 0.3 * (6.0 * x[2]).sin() } else if c == 2 { 0.2 * (5.0 * x[0]).cos() } else { 0.0 });
            }
            let mut its = Vec::new();
            for _ in 0..steps {
                let s = f.step().unwrap();
                its.push([s.solves[0].iterations, s.solves[1].iterations]);
            }
            assert!(its.iter().all(|i| i[1] > 0), "{its:?}");
            (state_bits(&f), its)
        };
        let (b1, i1) = run(1);
        for t in [2, 3, 8] {
            let (bt, it) = run(t);
            assert_eq!(i1, it, "PCG iterations with {t} threads");
            let diff = b1.iter().zip(&bt).filter(|(a, b)| a != b).count();
            assert_eq!(diff, 0, "{diff} values differ with {t} threads (cells {:?})", spec.cells);
        }
    }
}
