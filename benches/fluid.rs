//! Fluid benchmarks: `cargo bench --bench fluid`.
//!
//! 1. Full steps (VOF, two MUSCL/RK2 stages, two MG-PCG projections to 1e-6) of a 3-D dam
//!    break (water column in a closed box, air 1000:1) at 64³ and 128³: cell-steps per second
//!    on the CPU reference (f64; one thread and all cores, `CpuFluid::set_threads`, the same
//!    bits either way) and on the GPU (`GpuFluid`, f32, adapter named), with PCG iterations per
//!    solve; the GPU/CPU ratio of the same run.
//! 2. Speed against error, CPU and GPU: Taylor–Green 2-D at 32², 64², 128² (velocity L2
//!    error against the analytic decay, wall time), and the Martin & Moyce dam break at 8, 16
//!    and 32 cells per column width a (largest front error for T ≤ 3 and for 2.3 ≤ T ≤ 3,
//!    water volume change, wall time), with OpenFOAM's interFoam on the same set-up at the
//!    same resolutions beside cdema when `interFoam` is on PATH (`benches/openfoam/`: the case
//!    is built from the dictionaries there; a notice otherwise).
//!
//! `CDEMA_BENCH_SMALL=1` shrinks the 3-D grids to 32³ / 64³ and drops the finest resolution of
//! the speed-against-error tables (smoke run); `CDEMA_BENCH_GPU=0` skips the GPU rows;
//! `CDEMA_BENCH_KEEP=1` keeps the interFoam case folders. Arguments pick tables by name:
//! `cargo bench --bench fluid -- dam` runs only the dam break (`full`, `taylor`, `dam`; none:
//! all).

use std::time::Instant;

#[path = "openfoam/interfoam.rs"]
mod interfoam;

use cdema::fluid::case::{Boundaries, BoxRegion, FluidSpec, Phase};
use cdema::fluid::gpu::GpuFluid;
use cdema::fluid::grid::Side;
use cdema::fluid::CpuFluid;
use cdema::gpu::GpuContext;

fn small() -> bool {
    std::env::var("CDEMA_BENCH_SMALL").is_ok_and(|v| v == "1")
}

fn gpu() -> Option<GpuContext> {
    if std::env::var("CDEMA_BENCH_GPU").as_deref() == Ok("0") {
        return None;
    }
    match GpuContext::new() {
        Ok(c) => Some(c),
        Err(e) => {
            println!("(GPU rows skipped: {e})");
            None
        }
    }
}

fn dam3d(n: usize) -> FluidSpec {
    let h = 1.0 / n as f64;
    let mut spec = FluidSpec::new([n, n, n], h, Boundaries::all(Side::NoSlip), 10.0);
    spec.air = Phase { density: 1.0, viscosity: 1.8e-5 };
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [0.25, 1.0, 0.5] }];
    spec
}

/// (wall s per step, mean PCG iterations per solve) of `steps` steps after one warm-up step.
fn time_steps(mut step: impl FnMut() -> [u32; 2], steps: usize) -> (f64, f64) {
    step();
    let t0 = Instant::now();
    let mut its = 0u32;
    for _ in 0..steps {
        let s = step();
        its += s[0] + s[1];
    }
    (t0.elapsed().as_secs_f64() / steps as f64, its as f64 / (2 * steps) as f64)
}

fn full_step_rows(sizes: &[usize], ctx: Option<&GpuContext>) {
    println!("Full fluid step, 3-D dam break (air 1000:1, PCG to 1e-6)");
    if let Some(c) = ctx {
        println!("GPU: {}", c.adapter_info());
    }
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut thread_counts = vec![1];
    if all > 1 {
        thread_counts.push(all);
    }
    println!("| grid | CPU threads | CPU s/step | CPU cell-steps/s | CPU PCG its | speed-up | GPU s/step | GPU cell-steps/s | GPU PCG its | GPU/CPU |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for &n in sizes {
        let spec = dam3d(n);
        let cells = (n * n * n) as f64;
        let steps = if n >= 128 { 2 } else { 4 };
        let cpu_rows: Vec<(usize, f64, f64)> = thread_counts
            .iter()
            .map(|&t| {
                let mut f = CpuFluid::new(&spec).expect("spec");
                f.set_threads(t);
                let (s, it) = time_steps(
                    || {
                        let s = f.step().expect("CPU step");
                        [s.solves[0].iterations, s.solves[1].iterations]
                    },
                    steps,
                );
                (t, s, it)
            })
            .collect();
        let gpu_row = ctx.map(|c| {
            let mut g = GpuFluid::new(c, &spec).expect("GPU fluid");
            time_steps(
                || {
                    let s = g.step(c).expect("GPU step");
                    [s.solves[0].iterations, s.solves[1].iterations]
                },
                steps,
            )
        });
        let one = cpu_rows[0].1;
        for &(t, cpu_s, cpu_it) in &cpu_rows {
            let cpu = format!("| {n}³ | {t} | {cpu_s:.3} | {:.3e} | {cpu_it:.1} | {:.2} |", cells / cpu_s, one / cpu_s);
            match gpu_row {
                Some((gs, git)) => {
                    println!("{cpu} {gs:.3} | {:.3e} | {git:.1} | {:.2} |", cells / gs, cpu_s / gs)
                }
                None => println!("{cpu} – | – | – | – |"),
            }
        }
    }
}

fn taylor_green(n: usize) -> FluidSpec {
    let two_pi = 2.0 * std::f64::consts::PI;
    let h = two_pi / n as f64;
    let mut spec = FluidSpec::new([n, 1, n], h, Boundaries::all(Side::Periodic), 0.5);
    let ph = Phase { density: 1.0, viscosity: 0.05 };
    spec.water = ph;
    spec.air = ph;
    spec.gravity = [0.0; 3];
    spec.time.dt = Some(0.2 * h);
    spec
}

fn tg_velocity(c: usize, x: [f64; 3]) -> f64 {
    match c {
        0 => x[0].sin() * x[2].cos(),
        2 => -x[0].cos() * x[2].sin(),
        _ => 0.0,
    }
}

/// Velocity L2 error of `f` against the decayed Taylor–Green field.
fn tg_error(f: &CpuFluid) -> f64 {
    let n = f.grid.n[0] as isize;
    let decay = (-2.0 * 0.05 * f.t).exp();
    let (mut e2, mut m) = (0.0, 0);
    for c in [0usize, 2] {
        for k in 0..n {
            for i in 0..n {
                let x = f.face_position(c, [i, 0, k]);
                e2 += (f.u[c].at(i, 0, k) - decay * tg_velocity(c, x)).powi(2);
                m += 1;
            }
        }
    }
    (e2 / m as f64).sqrt()
}

fn taylor_green_rows(sizes: &[usize], ctx: Option<&GpuContext>) {
    println!("Speed against error: Taylor–Green 2-D, t = 0.5, Δt = 0.2 h, ν = 0.05");
    println!("| grid | CPU L2 error | CPU wall s | GPU L2 error | GPU wall s |");
    println!("|---|---|---|---|---|");
    for &n in sizes {
        let spec = taylor_green(n);
        let t0 = Instant::now();
        let mut f = CpuFluid::new(&spec).expect("spec");
        f.set_velocity(tg_velocity);
        while f.t < spec.time.end - 1e-12 {
            f.step().expect("step");
        }
        let cpu_wall = t0.elapsed().as_secs_f64();
        let gpu = ctx.map(|c| {
            let t0 = Instant::now();
            let mut g = GpuFluid::new(c, &spec).expect("GPU fluid");
            g.host.set_velocity(tg_velocity);
            g.upload(c);
            while g.t < spec.time.end - 1e-12 {
                g.step(c).expect("GPU step");
            }
            g.download(c).expect("download");
            (tg_error(&g.host), t0.elapsed().as_secs_f64())
        });
        let (ge, gw) = gpu.map_or(("–".into(), "–".into()), |(e, w)| (format!("{e:.3e}"), format!("{w:.3}")));
        println!("| {n}² | {:.3e} | {cpu_wall:.3} | {ge} | {gw} |", tg_error(&f));
    }
}

const A: f64 = 0.05715;

/// Martin & Moyce column (a wide, 2a high) in a 5a × 2.5a tank, no-slip walls, `per_a` cells
/// per a, y periodic (2-D), to T = 3.
fn dam_break(per_a: usize) -> FluidSpec {
    let h = A / per_a as f64;
    let mut b = Boundaries::all(Side::NoSlip);
    b.y_min = Side::Periodic;
    b.y_max = Side::Periodic;
    let t_end = 3.0 / (2.0 * 9.81 / A).sqrt();
    let mut spec = FluidSpec::new([5 * per_a, 1, 5 * per_a / 2], h, b, t_end);
    spec.water_boxes = vec![BoxRegion { min: [0.0; 3], max: [A, h, 2.0 * A] }];
    spec
}

/// Surge front Z = x/a (`cdema::fluid::surge_front`, the test's definition).
fn front(f: &CpuFluid) -> f64 {
    cdema::fluid::surge_front(f) / A
}

/// Largest relative front error over T ≤ 3 and over 2.3 ≤ T ≤ 3 from (T, Z_sim) samples at
/// the reference times.
fn front_errors(samples: &[(f64, f64)], reference: &[(f64, f64)]) -> (f64, f64) {
    let (mut all, mut late): (f64, f64) = (0.0, 0.0);
    for (&(_, zs), &(t, z)) in samples.iter().zip(reference) {
        let e = ((zs - z) / z).abs();
        all = all.max(e);
        if t >= 2.3 {
            late = late.max(e);
        }
    }
    (all, late)
}

fn dam_break_rows(resolutions: &[usize], ctx: Option<&GpuContext>) {
    let mm: Vec<(f64, f64)> =
        cdema::reference::martin_moyce_front().into_iter().filter(|&(t, _)| t <= 3.0).collect();
    let tscale = (2.0 * 9.81 / A).sqrt();
    println!("Speed against error: dam break (Martin & Moyce 1952), to T = 3");
    let foam = interfoam::find();
    match &foam {
        Some(p) => println!(
            "interFoam ({}): serial, maxCo 0.5, MULES, σ = 0, open top (benches/openfoam/damBreak2d); \
             wall s of the solver process alone",
            p.display()
        ),
        None => println!("({})", interfoam::NOT_INSTALLED),
    }
    println!("| cells per a | grid | backend | steps | wall s | max front error T ≤ 3 | 2.3 ≤ T ≤ 3 | volume change |");
    println!("|---|---|---|---|---|---|---|---|");
    for &per_a in resolutions {
        let spec = dam_break(per_a);
        let grid = format!("{}×{}", spec.cells[0], spec.cells[2]);
        // Both backends land exactly on the reference times (Δt cut there) to sample the front.
        let t0 = Instant::now();
        let mut f = CpuFluid::new(&spec).expect("spec");
        let v0 = f.water_volume();
        let mut zs = Vec::new();
        for &(tt, _) in &mm {
            let target = tt / tscale;
            while f.t < target * (1.0 - 1e-12) {
                f.spec.time.end = target;
                f.step().expect("CPU step");
            }
            zs.push((tt, front(&f)));
        }
        let wall = t0.elapsed().as_secs_f64();
        let (all, late) = front_errors(&zs, &mm);
        let dv = (f.water_volume() - v0).abs() / v0;
        println!(
            "| {per_a} | {grid} | CPU | {} | {wall:.2} | {:.1} % | {:.1} % | {dv:.1e} |",
            f.step,
            all * 100.0,
            late * 100.0
        );
        if let Some(c) = ctx {
            let t0 = Instant::now();
            let mut g = GpuFluid::new(c, &spec).expect("GPU fluid");
            let v0 = g.volume;
            let mut zs = Vec::new();
            for &(tt, _) in &mm {
                let target = tt / tscale;
                while g.t < target * (1.0 - 1e-12) {
                    g.host.spec.time.end = target;
                    g.step(c).expect("GPU step");
                }
                g.download(c).expect("download");
                zs.push((tt, front(&g.host)));
            }
            let wall = t0.elapsed().as_secs_f64();
            let (all, late) = front_errors(&zs, &mm);
            let dv = (g.volume - v0).abs() / v0;
            println!(
                "| {per_a} | {grid} | GPU | {} | {wall:.2} | {:.1} % | {:.1} % | {dv:.1e} |",
                g.step,
                all * 100.0,
                late * 100.0
            );
        }
        if foam.is_some() {
            match interfoam::run(per_a, A, spec.time.end) {
                Ok(r) => {
                    let zs: Vec<(f64, f64)> =
                        mm.iter().map(|&(tt, _)| (tt, interfoam::front_at(&r.fronts, tt / tscale) / A)).collect();
                    let (all, late) = front_errors(&zs, &mm);
                    println!(
                        "| {per_a} | {grid} | interFoam ({}) | {} | {:.2} | {:.1} % | {:.1} % | {:.1e} |",
                        r.build,
                        r.steps,
                        r.wall_s,
                        all * 100.0,
                        late * 100.0,
                        r.volume_change
                    );
                }
                Err(e) => println!("| {per_a} | {grid} | interFoam | failed: {} |", e.replace('\n', " / ")),
            }
        }
    }
}

fn main() {
    // Before any thread: keeps Mesa's device-select layer quiet on a headless machine.
    cdema::gpu::quiet_headless_probe();
    // Table names among the arguments (cargo adds flags such as `--bench`).
    let picks: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let want = |name: &str| picks.is_empty() || picks.iter().any(|p| name.starts_with(p.as_str()));
    let ctx = gpu();
    if want("full") {
        let sizes: &[usize] = if small() { &[32, 64] } else { &[64, 128] };
        full_step_rows(sizes, ctx.as_ref());
    }
    if want("taylor") {
        let tg: &[usize] = if small() { &[32, 64] } else { &[32, 64, 128] };
        taylor_green_rows(tg, ctx.as_ref());
    }
    if want("dam") {
        let per_a: &[usize] = if small() { &[8, 16] } else { &[8, 16, 32] };
        dam_break_rows(per_a, ctx.as_ref());
    }
}
