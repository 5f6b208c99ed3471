//! DEM benchmarks: `cargo bench --bench dem`.
//!
//! 1. Sphere-steps per second on the settled bed of `cases/bed10k.json` (the shared benchmark
//!    bed run as its CSV header specifies, 5000 steps) and on a 100k-sphere bed (the same bed
//!    tiled 5 × 2), CPU path with 1 and 2 threads (and all cores where more), and the GPU path
//!    (adapter named); then the CPU path's scaling: cost per sphere-step at 100k against 10k
//!    (goal ≤ 1.2×) and the 2-thread speed-up on each bed (goal ≥ 1.7×).
//! 2. Speed against error: Chung & Ooi tests 1 (Hertz δ_max, F_max, t_c) and 3 (rebound ratio)
//!    at 10, 20, 50 and 100 steps per contact, with the wall time of each.
//! 3. Clump-steps per second: 10k and 100k three-sphere clumps settling in a box (randomly
//!    packed at 20% solid fraction, falling under gravity onto the floor), CPU and GPU.
//! 4. Bonded-sphere-steps per second: a 100k-sphere concrete slab (r_c = 5 mm, 100 × 100 × 10,
//!    softened E) with 2000 gravel spheres raining onto it, CPU and GPU.
//!
//! 5. The peer: LAMMPS (GRANULAR package) on the same beds with the same laws, run in the same
//!    bench when `lmp` is on PATH (1 rank, and 2 ranks through `mpirun` on a machine with two
//!    or more cores), printed beside the CPU path with the ratio; without `lmp` the bench says
//!    so. Inputs: `benches/lammps/` (README there).
//!
//! `CDEMA_BENCH_SCALE` (default 1) multiplies the step counts, e.g. 0.02 for a CI smoke run.
//! `CDEMA_BENCH_GPU=0` skips the GPU rows. Arguments pick sections by name
//! (`cargo bench --bench dem -- throughput`: `throughput`, `error`, `clumps`, `concrete`;
//! none: all).

use std::time::Instant;

use cdema::backend::Backend;
use cdema::dem::cpu::CpuBackend;
use cdema::dem::types::*;
use cdema::scene::{Material, Scene, WallShape};

fn scale() -> f64 {
    std::env::var("CDEMA_BENCH_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0)
}

fn gpu(scene: &Scene) -> Option<(String, Box<dyn Backend>)> {
    if std::env::var("CDEMA_BENCH_GPU").as_deref() == Ok("0") {
        return None;
    }
    let ctx = match cdema::gpu::GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            println!("  (GPU rows skipped: {e})");
            return None;
        }
    };
    let name = ctx.adapter_info();
    match cdema::dem::gpu::GpuBackend::new(&ctx, scene) {
        Ok(b) => Some((name, Box::new(b))),
        Err(e) => {
            println!("  (GPU rows skipped: {e})");
            None
        }
    }
}

/// Sphere-steps per second of `steps` steps (the first 1% as warm-up, not timed).
fn rate(b: &mut dyn Backend, n: usize, steps: u64) -> f64 {
    let warm = (steps / 100).max(1);
    b.advance(warm).expect("warm-up");
    let _ = b.snapshot();
    let t0 = Instant::now();
    b.advance(steps).expect("run");
    let _ = b.snapshot(); // the GPU path finishes its queue here
    n as f64 * steps as f64 / t0.elapsed().as_secs_f64()
}

fn tiled(base: &Scene, nx: usize, ny: usize) -> Scene {
    let lx = base.domain_max[0] - base.domain_min[0];
    let ly = base.domain_max[1] - base.domain_min[1];
    let mut sc = base.clone();
    sc.name = format!("{}x{}x{}", base.name, nx, ny);
    sc.bodies.clear();
    sc.spheres.clear();
    sc.domain_max[0] = base.domain_min[0] + lx * nx as f64;
    sc.domain_max[1] = base.domain_min[1] + ly * ny as f64;
    for ix in 0..nx {
        for iy in 0..ny {
            for (b, s) in base.bodies.iter().zip(&base.spheres) {
                let mut b = b.clone();
                b.position[0] += lx * ix as f64;
                b.position[1] += ly * iy as f64;
                b.first_sphere = sc.spheres.len();
                let mut s = s.clone();
                s.body = sc.bodies.len();
                sc.bodies.push(b);
                sc.spheres.push(s);
            }
        }
    }
    // Outer walls only: keep the floor, move the far side walls.
    for w in &mut sc.walls {
        if let WallShape::Plane { point, normal } = &mut w.shape {
            if normal[0] < -0.5 {
                point[0] = sc.domain_max[0];
            }
            if normal[1] < -0.5 {
                point[1] = sc.domain_max[1];
            }
        }
    }
    sc
}

/// A LAMMPS `atom_style sphere` data file of the scene's spheres (id type diameter density x y
/// z), at rest like the scene, in the scene's box.
fn lammps_data(sc: &Scene) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "LAMMPS data file written by cdema's DEM bench from {}\n\n{} atoms\n1 atom types\n\n",
        sc.name,
        sc.spheres.len()
    );
    for (a, (lo, hi)) in ["x", "y", "z"].iter().zip(sc.domain_min.iter().zip(&sc.domain_max)) {
        let _ = writeln!(s, "{lo} {hi} {a}lo {a}hi");
    }
    s.push_str("\nAtoms # sphere\n\n");
    for (i, (sp, b)) in sc.spheres.iter().zip(&sc.bodies).enumerate() {
        let density = b.mass / (std::f64::consts::PI / 6.0 * (2.0 * sp.radius).powi(3));
        let p = b.position;
        let _ = writeln!(s, "{} 1 {} {density} {} {} {} 0 0 0", i + 1, 2.0 * sp.radius, p[0], p[1], p[2]);
    }
    s
}

/// Sphere-steps per second of LAMMPS on `input` (a file of `benches/lammps/`) with the bed of
/// `base` as its data file, on `ranks` MPI ranks; `Err` says why it did not run.
fn lammps_rate(base: &Scene, input: &str, steps: u64, ranks: usize) -> Result<f64, String> {
    let dir = std::env::temp_dir().join(format!("cdema_bench_lammps_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("bed10k.data"), lammps_data(base)).map_err(|e| e.to_string())?;
    let src = std::path::Path::new("benches/lammps").join(input);
    std::fs::copy(&src, dir.join(input)).map_err(|e| format!("{}: {e}", src.display()))?;
    let mut cmd = if ranks > 1 {
        let mut c = std::process::Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-np", &ranks.to_string(), "lmp"]);
        c
    } else {
        std::process::Command::new("lmp")
    };
    let out = cmd
        .args(["-in", input, "-var", "nsteps", &steps.to_string(), "-log", "none"])
        .current_dir(&dir)
        .output()
        .map_err(|e| e.to_string())?;
    let _ = std::fs::remove_dir_all(&dir);
    let text = String::from_utf8_lossy(&out.stdout);
    // "Loop time of 12.5 on 1 procs for 5000 steps with 10000 atoms"
    let line = text.lines().find(|l| l.starts_with("Loop time of")).ok_or_else(|| {
        format!("no \"Loop time\" line (exit {:?}): {}", out.status.code(), String::from_utf8_lossy(&out.stderr))
    })?;
    let w: Vec<&str> = line.split_whitespace().collect();
    let num = |i: usize| w.get(i).and_then(|x| x.parse::<f64>().ok()).ok_or_else(|| format!("unreadable: {line}"));
    let (t, s, n) = (num(3)?, num(8)?, num(11)?);
    Ok(n * s / t)
}

fn on_path(exe: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(exe).is_file()))
}

fn throughput() {
    let bed = cdema::case::load(std::path::Path::new("cases/bed10k.json")).expect("bed10k case");
    let threads = std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1);
    println!("## Sphere-steps per second (settled bed, dt = {:e})", bed.time.dt);
    println!("| case | spheres | steps | backend | sphere-steps/s |");
    println!("|---|---|---|---|---|");
    let mut peer_rows = Vec::new();
    // (bed, threads, cdema CPU sphere-steps/s) for the scaling table.
    let mut cpu_rows: Vec<(String, usize, f64)> = Vec::new();
    let mut counts = vec![1, 2];
    if threads > 2 {
        counts.push(threads);
    }
    for (sc, base_steps, input) in
        [(bed.clone(), bed.steps, "in.bench_bed"), (tiled(&bed, 5, 2), 500, "in.bench_bed100k")]
    {
        let n = sc.spheres.len();
        let steps = ((base_steps as f64 * scale()) as u64).max(10);
        let mut rows = Vec::new();
        for &t in &counts {
            let mut b = CpuBackend::new(&sc, t).expect("cpu");
            let r = rate(&mut b, n, steps);
            rows.push((format!("cpu, {t} thread(s)"), r));
            cpu_rows.push((sc.name.clone(), t, r));
            if on_path("lmp") && (t == 1 || on_path("mpirun")) {
                match lammps_rate(&bed, input, steps, t) {
                    Ok(l) => {
                        rows.push((format!("LAMMPS, {t} MPI rank(s)"), l));
                        peer_rows.push((sc.name.clone(), t, l, r));
                    }
                    Err(e) => println!("  (LAMMPS {t} rank(s) did not run: {e})"),
                }
            }
        }
        if let Some((name, mut g)) = gpu(&sc) {
            rows.push((format!("gpu: {name}"), rate(g.as_mut(), n, steps)));
        }
        for (k, r) in rows {
            println!("| {} | {n} | {steps} | {k} | {r:.3e} |", sc.name);
        }
    }
    scaling(&cpu_rows, threads);
    println!();
    println!("## The CPU path beside LAMMPS (same beds, laws and steps; this run, this machine)");
    if peer_rows.is_empty() {
        println!("(LAMMPS rows not run: `lmp` is not on PATH; `apt-get install -y lammps` installs it)");
        return;
    }
    println!("| bed | threads / ranks | LAMMPS sphere-steps/s | cdema CPU sphere-steps/s | cdema / LAMMPS |");
    println!("|---|---|---|---|---|");
    for (name, t, l, r) in peer_rows {
        println!("| {name} | {t} | {l:.3e} | {r:.3e} | {:.2} |", r / l);
    }
}

/// The CPU path's scaling from the throughput rows (first bed: 10k, second: 100k).
fn scaling(rows: &[(String, usize, f64)], cores: usize) {
    let beds: Vec<&String> = rows.iter().map(|r| &r.0).fold(Vec::new(), |mut v, b| {
        if !v.contains(&b) {
            v.push(b);
        }
        v
    });
    let at = |bed: &String, t: usize| rows.iter().find(|r| &r.0 == bed && r.1 == t).map(|r| r.2);
    println!();
    println!("## CPU path scaling ({cores} core(s) on this machine)");
    println!("| threads | {} / {} cost per sphere-step (goal ≤ 1.2) |", beds[1], beds[0]);
    println!("|---|---|");
    let mut ts: Vec<usize> = rows.iter().map(|r| r.1).collect();
    ts.sort_unstable();
    ts.dedup();
    for t in ts {
        if let (Some(a), Some(b)) = (at(beds[0], t), at(beds[1], t)) {
            println!("| {t} | {:.2} |", a / b);
        }
    }
    println!();
    println!("| bed | 2 threads / 1 thread (goal ≥ 1.7) |");
    println!("|---|---|");
    for bed in &beds {
        if let (Some(a), Some(b)) = (at(bed, 1), at(bed, 2)) {
            println!("| {bed} | {:.2} |", b / a);
        }
    }
}

/// Chung & Ooi test 1 (glass) at `spc` steps per contact: (errors δ, F, t_c; wall time).
fn test1(spc: f64, backend: &str) -> Option<(f64, f64, f64, f64)> {
    let (e, nu, rho, r) = (48e9, 0.2, 2800.0, 0.01);
    let (d_ref, f_ref, t_ref) = (274e-6, 10.70e3, 40.4e-6);
    let mut sc = Scene::empty("co1", [-0.1; 3], [0.1; 3]);
    let law = PairParams {
        model: MODEL_HERTZ,
        clip: 1,
        kn: (e / (2.0 * (1.0 - nu * nu))) as f32,
        kt: 1e9,
        ..Default::default()
    };
    let m = sc.add_material(Material { name: "glass".into(), density: rho, youngs_modulus: e, poisson: nu }, law);
    sc.add_sphere([-r - 1e-6, 0.0, 0.0], r, m, [10.0, 0.0, 0.0], [0.0; 3]);
    sc.add_sphere([r + 1e-6, 0.0, 0.0], r, m, [-10.0, 0.0, 0.0], [0.0; 3]);
    sc.time.dt = t_ref / spc;
    sc.neighbor.skin = 0.1 * r;
    let mut b: Box<dyn Backend> = if backend == "cpu" {
        Box::new(CpuBackend::new(&sc, 1).ok()?)
    } else {
        gpu(&sc)?.1
    };
    let steps = (1.5 * spc) as u64 + 2;
    let t0 = Instant::now();
    let (mut dmax, mut fmax, mut n_in) = (0.0f64, 0.0f64, 0u64);
    let mut v_prev = b.snapshot().ok()?.bodies[0].vel[0] as f64;
    let mass = sc.bodies[0].mass;
    for _ in 0..steps {
        b.advance(1).ok()?;
        let s = b.snapshot().ok()?;
        let d = 2.0 * r - (s.spheres[1].position()[0] - s.spheres[0].position()[0]);
        if d > 0.0 {
            n_in += 1;
        }
        dmax = dmax.max(d);
        let v = s.bodies[0].vel[0] as f64;
        fmax = fmax.max(mass * (v_prev - v).abs() / sc.time.dt);
        v_prev = v;
    }
    let wall = t0.elapsed().as_secs_f64();
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    Some((rel(dmax, d_ref), rel(fmax, f_ref), rel(n_in as f64 * sc.time.dt, t_ref), wall))
}

/// Chung & Ooi test 3 (alumina on a wall, linear dashpot unclipped, e = 0.5) at `spc` steps per
/// contact: (|e_measured − e|/e, wall time).
fn test3(spc: f64, backend: &str) -> Option<(f64, f64)> {
    let (r, rho, kn, e) = (2.5e-3f64, 4000.0f64, 1e6f64, 0.5f64);
    let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let l = e.ln();
    let zeta = -l / (std::f64::consts::PI.powi(2) + l * l).sqrt();
    let tc = std::f64::consts::PI * (mass / kn).sqrt() / (1.0 - zeta * zeta).sqrt();
    let mut sc = Scene::empty("co3", [-0.05; 3], [0.05; 3]);
    let law = PairParams { model: MODEL_LINEAR, kn: kn as f32, damp: zeta as f32, ..Default::default() };
    let m = sc.add_material(Material { name: "alumina".into(), density: rho, youngs_modulus: 0.0, poisson: 0.0 }, law);
    sc.add_sphere([0.0, 0.0, r + 1e-7], r, m, [0.0, 0.0, -3.9], [0.0; 3]);
    sc.add_wall(WallShape::Plane { point: [0.0; 3], normal: [0.0, 0.0, 1.0] }, m);
    sc.time.dt = tc / spc;
    sc.neighbor.skin = 0.1 * r;
    let mut b: Box<dyn Backend> = if backend == "cpu" {
        Box::new(CpuBackend::new(&sc, 1).ok()?)
    } else {
        gpu(&sc)?.1
    };
    let t0 = Instant::now();
    b.advance((2.0 * spc) as u64 + 2).ok()?;
    let s = b.snapshot().ok()?;
    let wall = t0.elapsed().as_secs_f64();
    Some(((s.bodies[0].vel[2] as f64 / 3.9 - e).abs() / e, wall))
}

fn speed_vs_error() {
    println!();
    println!("## Speed against error (Chung & Ooi 2011 tests 1 and 3)");
    println!("| backend | steps per contact | test 1 δ_max err | F_max err | t_c err | wall s | test 3 e err | wall s |");
    println!("|---|---|---|---|---|---|---|---|");
    for backend in ["cpu", "gpu"] {
        for spc in [10.0, 20.0, 50.0, 100.0] {
            let (Some(a), Some(b)) = (test1(spc, backend), test3(spc, backend)) else {
                break;
            };
            println!(
                "| {backend} | {spc} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
                a.0, a.1, a.2, a.3, b.0, b.1
            );
        }
    }
}

/// A box of `n` three-sphere clumps (volume-equivalent diameter 10 mm) packed at φ = 0.2.
/// `neighbor.capacity` = 8: the 10k box run for its 1000 steps on the CPU path needs 4 own
/// partners at most (`cdema run`, summary `max_neighbors`), and 8 keeps the 100k box's
/// fixed-stride GPU histories (300k × 8 × 48 B = 115 MB) inside lavapipe's 128 MiB per storage
/// binding; an overflow would stop the run with a capacity error naming the sphere.
fn clump_box(n: usize) -> Scene {
    let d: f64 = 0.01;
    let vol = n as f64 * std::f64::consts::PI * d.powi(3) / 6.0 / 0.2;
    let side = (vol / 2.0).cbrt(); // region side × side × 2 side
    let json = format!(
        r#"{{ "name": "clumps{n}", "domain": {{"min": [0,0,0], "max": [{side},{side},{h}]}},
        "time": {{"dt": "auto", "steps": 1000}},
        "materials": [{{"name": "gravel", "density": 2650}}],
        "default_contact": {{"model": "linear", "k_n": 2e4, "restitution": 0.4, "friction": 0.5}},
        "templates": [{{"name": "tri", "kind": "three"}}],
        "generators": [{{"kind": "clump_pack", "region": {{"min": [0,0,0], "max": [{side},{side},{h2}]}},
          "count": {n}, "templates": [["tri", 1]], "size": {d}, "material": "gravel", "seed": 3}}],
        "walls": [
          {{"kind": "plane", "point": [0,0,0], "normal": [0,0,1], "material": "gravel"}},
          {{"kind": "plane", "point": [0,0,0], "normal": [1,0,0], "material": "gravel"}},
          {{"kind": "plane", "point": [{side},0,0], "normal": [-1,0,0], "material": "gravel"}},
          {{"kind": "plane", "point": [0,0,0], "normal": [0,1,0], "material": "gravel"}},
          {{"kind": "plane", "point": [0,{side},0], "normal": [0,-1,0], "material": "gravel"}}
        ],
        "neighbor": {{"capacity": 8}} }}"#,
        h = 2.2 * side,
        h2 = 2.0 * side,
    );
    cdema::case::parse_str(&json, std::path::Path::new("clump_box.json")).expect("clump box case")
}

fn clumps() {
    println!();
    println!("## Clump-steps per second (three-sphere clumps settling in a box)");
    println!("| clumps | spheres | steps | backend | clump-steps/s | sphere-steps/s |");
    println!("|---|---|---|---|---|---|");
    let threads = std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1);
    for (n, base_steps) in [(10_000usize, 1000u64), (100_000, 100)] {
        let sc = clump_box(n);
        let steps = ((base_steps as f64 * scale()) as u64).max(10);
        let ns = sc.spheres.len();
        let mut rows = Vec::new();
        let mut b = CpuBackend::new(&sc, threads).expect("cpu");
        rows.push((format!("cpu, {threads} thread(s)"), rate(&mut b, ns, steps)));
        if let Some((name, mut g)) = gpu(&sc) {
            rows.push((format!("gpu: {name}"), rate(g.as_mut(), ns, steps)));
        }
        for (k, r) in rows {
            println!("| {n} | {ns} | {steps} | {k} | {:.3e} | {r:.3e} |", r * n as f64 / ns as f64);
        }
    }
}

fn concrete_slab() -> Scene {
    let json = r#"{ "name": "slab100k", "domain": {"min": [0,0,0], "max": [1.0,1.0,0.2]},
      "time": {"dt": "auto", "steps": 100},
      "materials": [{"name": "concrete", "density": 2300}, {"name": "gravel", "density": 2650}],
      "default_contact": {"model": "linear", "k_n": 2e4, "restitution": 0.5, "friction": 0.5},
      "concrete": {"material": "concrete", "radius": 0.005, "youngs_modulus": 3e7,
        "softening_note": "softened 1000x for a practical step (benchmark)",
        "regions": [{"min": [0,0,0], "max": [1.0,1.0,0.1], "anchor_faces": ["z-"]}]},
      "beta": 4800,
      "generators": [{"kind": "random_pack", "region": {"min": [0.01,0.01,0.11], "max": [0.99,0.99,0.19]},
        "count": 2000, "radius": {"uniform": [0.004, 0.006]}, "material": "gravel",
        "velocity": [0, 0, -1.5], "seed": 5}],
      "neighbor": {"skin": 0.001} }"#;
    cdema::case::parse_str(json, std::path::Path::new("slab100k.json")).expect("slab case")
}

fn concrete() {
    println!();
    println!("## Bonded-sphere-steps per second (100k-sphere concrete slab with gravel raining on it)");
    println!("| spheres | bonds | steps | backend | sphere-steps/s |");
    println!("|---|---|---|---|---|");
    let sc = concrete_slab();
    let bonds = sc.concrete.as_ref().map_or(0, |c| c.bonds.len());
    let steps = ((200.0 * scale()) as u64).max(10);
    let threads = std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1);
    let n = sc.spheres.len();
    let mut rows = Vec::new();
    let mut b = CpuBackend::new(&sc, threads).expect("cpu");
    rows.push((format!("cpu, {threads} thread(s)"), rate(&mut b, n, steps)));
    if let Some((name, mut g)) = gpu(&sc) {
        rows.push((format!("gpu: {name}"), rate(g.as_mut(), n, steps)));
    }
    for (k, r) in rows {
        println!("| {n} | {bonds} | {steps} | {k} | {r:.3e} |");
    }
}

// ---- GPU rows: bandwidth, the 1M bed, the 100k clumps (section "bandwidth") ----

/// One GPU row of the bandwidth table: sphere-steps/s, the bytes a step moves (from the
/// kernels' `traffic` and the live counts after the run, the rebuilds of the measured steps
/// amortised over them) and the achieved bandwidth, with the per-pass GPU times.
struct GpuRow {
    steps: u64,
    rate: f64,
    rebuilds: u64,
    bytes_per_step: f64,
    seconds: f64,
    traffic: cdema::dem::gpu::traffic::StepTraffic,
    /// (label, GPU seconds over all steps run) from the sampled timestamps.
    timings: Vec<(String, f64)>,
    /// Steps and rebuilds since the backend started (the timings' span).
    steps_total: u64,
    rebuilds_total: u64,
    /// The split arrays bound as more than one window (`cdema::gpu::window`): (name, windows).
    windows: Vec<(&'static str, u32)>,
}

fn gpu_row(ctx: &cdema::gpu::GpuContext, sc: &Scene, steps: u64) -> Result<GpuRow, String> {
    use cdema::dem::gpu::{traffic::StepTraffic, GpuBackend};
    let mut g = GpuBackend::new(ctx, sc).map_err(|e| e.to_string())?;
    // The warm-up is the first chunk, the one with per-pass timestamps: 10 % of the steps.
    let warm = (steps / 10).max(1);
    g.advance(warm).map_err(|e| e.to_string())?;
    let r0 = g.snapshot().map_err(|e| e.to_string())?.rebuilds;
    let t0 = Instant::now();
    g.advance(steps).map_err(|e| e.to_string())?;
    let snap = g.snapshot().map_err(|e| e.to_string())?; // the queue finishes here
    let seconds = t0.elapsed().as_secs_f64();
    let counts = g.live_counts().map_err(|e| e.to_string())?;
    let traffic = StepTraffic::new(&counts);
    let rebuilds = snap.rebuilds - r0;
    Ok(GpuRow {
        steps,
        rate: sc.spheres.len() as f64 * steps as f64 / seconds,
        rebuilds,
        bytes_per_step: traffic.per_step(steps, rebuilds),
        seconds,
        traffic,
        timings: g.timings(),
        steps_total: warm + steps,
        rebuilds_total: snap.rebuilds.saturating_sub(1), // without the priming rebuild
        windows: cdema::dem::gpu::buffers::SPLIT_ARRAYS
            .iter()
            .map(|a| (a.0, g.buffers.windows(a.0)))
            .filter(|w| w.1 > 1)
            .collect(),
    })
}

/// The GPU DEM step against the adapter's copy bandwidth, measured in this run with the copy
/// kernel (`shaders/common/copy.wgsl`) and `copy_buffer_to_buffer`; the beds of `throughput`
/// plus the 1M-sphere bed (bed10k tiled 10 × 10) and the 100k three-sphere clumps. A scene over
/// the adapter's limits prints the limit check's error (the buffer and the fix) instead.
fn bandwidth() {
    println!();
    println!("## GPU DEM step against the adapter's copy bandwidth (this run)");
    if std::env::var("CDEMA_BENCH_GPU").as_deref() == Ok("0") {
        println!("(GPU rows skipped: CDEMA_BENCH_GPU=0)");
        return;
    }
    let ctx = match cdema::gpu::GpuContext::new() {
        Ok(c) => c,
        Err(e) => {
            println!("(GPU rows skipped: {e})");
            return;
        }
    };
    let adapter = ctx.adapter_info();
    let limit = ctx.device.limits().max_storage_buffer_binding_size.min(ctx.device.limits().max_buffer_size);
    let copy_bytes = (256u64 << 20).min(limit);
    let copy = match cdema::gpu::copy::copy_bandwidth(&ctx.device, &ctx.queue, copy_bytes, 20) {
        Ok(c) => c,
        Err(e) => {
            println!("(copy bandwidth not measured: {e})");
            return;
        }
    };
    let gbs = |b: f64| b / 1e9;
    println!("adapter: {adapter}");
    println!(
        "copy bandwidth (read + write, {} MiB buffers, {} copies per submit): kernel {:.2} GB/s ({}), \
         copy_buffer_to_buffer {:.2} GB/s (wall clock); reference = the better, {:.2} GB/s",
        copy.bytes >> 20,
        copy.reps,
        gbs(copy.kernel),
        if copy.timestamps { "GPU timestamps" } else { "wall clock" },
        gbs(copy.transfer),
        gbs(copy.best())
    );
    println!();
    println!(
        "| case | spheres | steps | rebuilds | backend | sphere-steps/s | bytes/sphere-step | achieved GB/s | of kernel copy | of best copy (goal ≥ 30 %) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let bed = cdema::case::load(std::path::Path::new("cases/bed10k.json")).expect("bed10k case");
    let scenes = [
        (bed.clone(), 1000u64),
        (tiled(&bed, 5, 2), 200),
        (tiled(&bed, 10, 10), 50),
        (clump_box(100_000), 100),
    ];
    let mut rows = Vec::new();
    for (sc, base_steps) in scenes {
        let steps = ((base_steps as f64 * scale()) as u64).max(10);
        let n = sc.spheres.len();
        match gpu_row(&ctx, &sc, steps) {
            Ok(r) => {
                let achieved = r.bytes_per_step * r.steps as f64 / r.seconds;
                println!(
                    "| {} | {n} | {} | {} | gpu: {adapter} | {:.3e} | {:.0} | {:.2} | {:.1} % | {:.1} % |",
                    sc.name,
                    r.steps,
                    r.rebuilds,
                    r.rate,
                    r.bytes_per_step / n as f64,
                    gbs(achieved),
                    100.0 * achieved / copy.kernel,
                    100.0 * achieved / copy.best()
                );
                rows.push((sc.name.clone(), r));
            }
            Err(e) => println!("| {} | {n} | {steps} | – | gpu: {adapter} | did not run: {e} | | | | |", sc.name),
        }
    }
    for (name, r) in &rows {
        pass_table(name, r, copy.best());
    }
}

/// Per-pass GPU time (sampled timestamps, scaled to all steps) and bandwidth of one row.
fn pass_table(name: &str, r: &GpuRow, copy: f64) {
    if r.timings.iter().all(|t| t.0 == "advance wall time") {
        return;
    }
    let total: f64 = r.timings.iter().filter(|t| t.0 != "advance wall time").map(|t| t.1).sum();
    println!();
    println!(
        "{name}: per pass (GPU timestamps, one pass per launch, on the warm-up chunk and 1 chunk in 16 after, \
         scaled to all {} steps; a rebuild pass's GB/s over the {} rebuilds, its empty launches in its time)",
        r.steps_total, r.rebuilds_total
    );
    if !r.windows.is_empty() {
        let w: Vec<String> = r.windows.iter().map(|(n, k)| format!("`{n}` {k}")).collect();
        println!("bound as windows of one buffer (over one storage binding): {}", w.join(", "));
    }
    println!(
        "GPU time {:.2} ms per step (timed chunks) against {:.2} ms per step of wall time in the measured steps",
        1e3 * total / r.steps_total as f64,
        1e3 * r.seconds / r.steps as f64
    );
    println!("| pass | share of GPU time | MB per launch | GB/s | of best copy |");
    println!("|---|---|---|---|---|");
    let passes = r.traffic.every.iter().map(|p| (p, r.steps_total)).chain(r.traffic.rebuild.iter().map(|p| (p, r.rebuilds_total)));
    let mut lines: Vec<(f64, String)> = passes
        .filter_map(|(p, launches)| {
            let t = r.timings.iter().find(|t| t.0 == p.label)?.1;
            let bw = p.bytes() as f64 * launches as f64 / t.max(1e-12);
            let (gb, of) = if launches > 0 {
                (format!("{:.2}", bw / 1e9), format!("{:.1} %", 100.0 * bw / copy))
            } else {
                ("– (no rebuild)".to_string(), "–".to_string())
            };
            Some((t, format!("| {} | {:.1} % | {:.2} | {gb} | {of} |", p.label, 100.0 * t / total, p.bytes() as f64 / 1e6)))
        })
        .collect();
    lines.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, l) in lines {
        println!("{l}");
    }
}

fn main() {
    // `cargo bench` passes --bench; other arguments name the sections to run (none: all).
    let picked: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let run = |name: &str| picked.is_empty() || picked.iter().any(|p| p == name);
    if run("throughput") {
        throughput();
    }
    if run("error") {
        speed_vs_error();
    }
    if run("clumps") {
        clumps();
    }
    if run("concrete") {
        concrete();
    }
    if run("bandwidth") {
        bandwidth();
    }
}
