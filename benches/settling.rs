//! Settling-sphere speed against error: `cargo bench --bench settling` (issue 9 §4, first
//! bullet).
//!
//! The ten Cate et al. (2002) E1 set-up of `cases/settling_sphere.json` (d = 15 mm, ρ_p = 1120
//! kg/m³ in 970 kg/m³, 0.373 Pa s, a 100 × 100 × 160 mm box) rebuilt in code at d/h cells per
//! diameter (the box rounded to whole cells, the sphere centred in x, y at 127.5 mm), run from
//! rest to `CDEMA_SETTLING_END` s (default 1.0: the E1 speed is within 0.6 % of its 1.5 s value
//! by then). Per row: the largest settling speed u_max against the measured u_∞ = 0.038 m/s
//! (`cdema::reference::ten_cate`), the coupled steps, and the wall time on the CPU reference
//! with 1 thread and with all cores, and on the GPU (`GpuCoupled`, adapter named) where one
//! exists and `CDEMA_BENCH_GPU` is not 0. Rows with `dt/2` halve the fluid step
//! (`fluid.time.max_dt` = half the automatic one): the coupled method's time error.
//!
//! Knobs: `CDEMA_SETTLING_RUN` (default "E1"; "E3": ten Cate's run E3, 962 kg/m³ and
//! 0.113 Pa s, u_∞ = 0.091 m/s, Re = 11.6), `CDEMA_SETTLING_FACES` ("blend" or "fluid_part";
//! default: the case's), `CDEMA_SETTLING_DH` (default "4,6,8"; 12 and 16 take hours on a 2-core machine),
//! `CDEMA_SETTLING_HALF_DT` (default "4": the d/h values that also run at half the step),
//! `CDEMA_SETTLING_GPU_DH` (default "4": GPU rows; lavapipe is slow), `CDEMA_SETTLING_THREADS`
//! ("1,all" by default).

use std::path::Path;
use std::time::Instant;

use cdema::coupling::gpu::GpuCoupled;
use cdema::coupling::CpuCoupled;
use cdema::gpu::GpuContext;
use cdema::scene::Scene;
use serde_json::{json, Value};

/// Sphere diameter, m (ten Cate E1).
const D: f64 = 0.015;

fn env_list(name: &str, default: &str) -> Vec<String> {
    std::env::var(name).unwrap_or_else(|_| default.into()).split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect()
}

/// The case file (E1) with the fluid of ten Cate's run `run` (density and viscosity from the
/// reference table; the sphere and the box are the same in every run) and the partial-face
/// mode `faces` (`None`: the case's default).
fn with_run(base: &Value, run: &cdema::reference::TenCateRun, faces: Option<&str>) -> Value {
    let mut d = base.clone();
    d["name"] = json!(format!("settling_sphere_{}", run.case));
    for phase in ["water", "air"] {
        d["fluid"][phase]["density"] = json!(run.rho_f);
        d["fluid"][phase]["viscosity"] = json!(run.mu_f);
    }
    if let Some(f) = faces {
        d["coupling"]["partial_faces"] = json!(f);
    }
    d
}

/// The case `base` at `dh` cells per diameter, to `end` s, the fluid step capped at `max_dt` s.
fn scene(base: &Value, dh: usize, end: f64, max_dt: Option<f64>) -> Scene {
    let mut d = base.clone();
    let h = D / dh as f64;
    let n = [(0.1 / h).round(), (0.1 / h).round(), (0.16 / h).round()];
    let l = n.map(|x| x * h);
    d["name"] = json!(format!("{}_dh{dh}", base["name"].as_str().unwrap_or("settling_sphere")));
    d["domain"] = json!({ "min": [0.0, 0.0, 0.0], "max": l });
    d["time"]["end"] = json!(end);
    let f = &mut d["fluid"];
    f["cells"] = json!(n.map(|x| x as usize));
    f["cell_size"] = json!(h);
    f["water_boxes"] = json!([{ "min": [0.0, 0.0, 0.0], "max": l }]);
    f["time"]["end"] = json!(end);
    if let Some(m) = max_dt {
        f["time"]["max_dt"] = json!(m);
    }
    d["spheres"][0]["position"] = json!([0.5 * l[0], 0.5 * l[1], 0.1275]);
    for w in d["walls"].as_array_mut().unwrap() {
        let normal: Vec<f64> = serde_json::from_value(w["normal"].clone()).unwrap();
        if let Some(a) = (0..3).find(|&a| normal[a] < 0.0) {
            let mut p = [0.0; 3];
            p[a] = l[a];
            w["point"] = json!(p);
        }
    }
    cdema::case::parse_str(&d.to_string(), Path::new("cases/settling_sphere.json (bench copy)"))
        .unwrap_or_else(|e| panic!("d/h = {dh}: {e}"))
}

/// (u_max m/s and its time s, coupled steps, wall s, first Δt s) of one run.
struct Run {
    u_max: f64,
    t_max: f64,
    steps: u64,
    wall: f64,
    dt: f64,
}

fn settle_speed(v: [f32; 4]) -> f64 {
    -(v[2] as f64)
}

fn run_cpu(sc: &Scene, threads: usize) -> Run {
    let t0 = Instant::now();
    let mut c = CpuCoupled::new(sc, threads).unwrap();
    let end = sc.fluid.as_ref().unwrap().time.end;
    let (mut u_max, mut t_max, mut dt) = (0.0f64, 0.0, 0.0);
    while c.time() < end - 1e-9 {
        let s = c.step().unwrap();
        if dt == 0.0 {
            dt = s.dt;
        }
        let snap = c.snapshot().unwrap();
        let u = settle_speed(snap.bodies[0].vel);
        if u > u_max {
            (u_max, t_max) = (u, c.time());
        }
    }
    Run { u_max, t_max, steps: c.steps(), wall: t0.elapsed().as_secs_f64(), dt }
}

fn run_gpu(ctx: &GpuContext, sc: &Scene) -> Run {
    let t0 = Instant::now();
    let mut g = GpuCoupled::new(ctx.clone(), sc).unwrap();
    let end = sc.fluid.as_ref().unwrap().time.end;
    let (mut u_max, mut t_max, mut dt, mut steps) = (0.0f64, 0.0, 0.0, 0u64);
    while g.time() < end - 1e-9 {
        let s = g.step().unwrap();
        if dt == 0.0 {
            dt = s.dt;
        }
        steps += 1;
        let snap = g.snapshot().unwrap();
        let u = settle_speed(snap.bodies[0].vel);
        if u > u_max {
            (u_max, t_max) = (u, g.time());
        }
    }
    Run { u_max, t_max, steps, wall: t0.elapsed().as_secs_f64(), dt }
}

fn main() {
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string("cases/settling_sphere.json").expect("run from the repository root"))
            .unwrap();
    let run_name = std::env::var("CDEMA_SETTLING_RUN").unwrap_or_else(|_| "E1".into());
    let faces = std::env::var("CDEMA_SETTLING_FACES").ok();
    let run = cdema::reference::ten_cate()
        .into_iter()
        .find(|r| r.case == run_name)
        .unwrap_or_else(|| panic!("CDEMA_SETTLING_RUN={run_name}: not a run of the ten Cate table (E1, E3)"));
    let base = with_run(&file, &run, faces.as_deref());
    let end: f64 = std::env::var("CDEMA_SETTLING_END").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
    let dhs: Vec<usize> = env_list("CDEMA_SETTLING_DH", "4,6,8").iter().filter_map(|s| s.parse().ok()).collect();
    let half: Vec<usize> = env_list("CDEMA_SETTLING_HALF_DT", "4").iter().filter_map(|s| s.parse().ok()).collect();
    let gpu_dh: Vec<usize> = env_list("CDEMA_SETTLING_GPU_DH", "4").iter().filter_map(|s| s.parse().ok()).collect();
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads: Vec<usize> = env_list("CDEMA_SETTLING_THREADS", "1,all")
        .iter()
        .map(|s| if s == "all" { all } else { s.parse().unwrap_or(1) })
        .collect();
    let ctx = if std::env::var("CDEMA_BENCH_GPU").as_deref() == Ok("0") {
        None
    } else {
        GpuContext::new().ok()
    };
    let u_inf = run.u_inf;
    println!(
        "Settling sphere (ten Cate {}: rho_f = {} kg/m3, mu_f = {} Pa s, u_inf = {u_inf} m/s; partial faces: {}) to t = {end} s; CPU threads {threads:?}; GPU: {}",
        run.case,
        run.rho_f,
        run.mu_f,
        faces.as_deref().unwrap_or("the case's default"),
        ctx.as_ref().map_or("none".to_string(), |c| c.adapter_info())
    );
    println!();
    println!("| d/h | cells | fluid Δt | backend | coupled steps | u_max m/s | at t s | error vs u_inf | wall s |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for &dh in &dhs {
        let mut variants = vec![(None, "auto")];
        if half.contains(&dh) {
            variants.push((Some(()), "auto/2"));
        }
        for (halved, label) in variants {
            let sc0 = scene(&base, dh, end, None);
            let sc = match halved {
                None => sc0,
                Some(()) => {
                    // the first automatic step (from rest: the gravity rule and the viscous bound)
                    let mut c = CpuCoupled::new(&sc0, 1).unwrap();
                    let snap = c.snapshot().unwrap();
                    let dt0 = c.time_step(&snap).0;
                    scene(&base, dh, end, Some(0.5 * dt0))
                }
            };
            let cells: usize = sc.fluid.as_ref().unwrap().cells.iter().product();
            let row = |backend: String, r: &Run| {
                println!(
                    "| {dh} | {cells} | {label} ({:.2e} s) | {backend} | {} | {:.5} | {:.3} | {:+.2} % | {:.1} |",
                    r.dt,
                    r.steps,
                    r.u_max,
                    r.t_max,
                    100.0 * (r.u_max / u_inf - 1.0),
                    r.wall
                )
            };
            for &t in &threads {
                row(format!("CPU {t} thr"), &run_cpu(&sc, t));
            }
            if let (Some(ctx), true) = (&ctx, gpu_dh.contains(&dh) && halved.is_none()) {
                row(format!("GPU {}", ctx.adapter_info()), &run_gpu(ctx, &sc));
            }
        }
    }
}
