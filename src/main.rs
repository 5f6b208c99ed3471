//! `cdema`: the command line. `run`, `check`, `compare`, `info` and `validate`; see `cdema --help`.
//!
//! Errors print `error: <message>` on stderr and exit with [`cdema::Error::exit_code`] (2: invalid case
//! or adapter limits, or a checkpoint that cannot be resumed, 3: blow-up or capacity, 128 + the signal
//! for a run stopped by SIGINT / SIGTERM, 1: anything else); usage errors exit 2 (clap).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};

use cdema::backend::Backend;
use cdema::dem::cpu::CpuBackend;
use cdema::dem::setup::buffer_sizes;
use cdema::memory::{self, human_bytes};
use cdema::fluid::case::ViscousScheme;
use cdema::scene::Scene;
use cdema::output::summary::Summary;
use cdema::sim::{self, Backends, Length, RunOptions};
use cdema::{case, Result};

use cdema::dem::gpu::GpuBackend;
use cdema::gpu::{self, GpuContext};

#[derive(Parser)]
#[command(name = "cdema", version, about = "DEM simulator on wgpu with a CPU reference path")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a case and write series.csv, summary.json and VTK frames. Ctrl-C or SIGTERM stops it
    /// at a whole step (within about 0.25 s of work) with a checkpoint and summary.json status
    /// "interrupted" (exit 130 / 143); `--resume DIR` continues it.
    Run(RunArgs),
    /// Validate a case and show what it would run: parts, time step, memory, adapter limits.
    Check(CheckArgs),
    /// Run a case on the CPU and the GPU for the same steps and compare the states.
    Compare(CompareArgs),
    /// List the GPU adapters.
    Info,
    /// Run the bundled validation cases against their references; one table, validation.md
    /// and validation.json; exit 1 when a metric is outside its tolerance.
    Validate(ValidateArgs),
    /// Write the paper's figures of a run directory into DIR/figures/ (also while the run goes
    /// on): Fig. 5 scene picture (PNG), Fig. 6 depth map (PNG, SVG), Fig. 7 rate profile and
    /// history (PNG, SVG), the abraded-volume history.
    Plot(PlotArgs),
    /// Split each gravel grain's path in DIR/tracks.csv (case `output.tracks`) into hops and
    /// compare hop length, height and velocity with Sklar & Dietrich (2004) at the transport
    /// stage of the run's water; prints the table, writes DIR/saltation.csv and .json.
    Saltation(SaltationArgs),
}

#[derive(Args)]
struct SaltationArgs {
    /// Run directory (what `cdema run --out` wrote, with tracks.csv and the water's .vti frames).
    dir: PathBuf,
    /// Case file [default: the one DIR/summary.json names].
    #[arg(long)]
    case: Option<PathBuf>,
    /// Bed top z_b, m [default: the top of the case's concrete spheres, else its highest
    /// upward plane wall].
    #[arg(long, allow_negative_numbers = true)]
    bed_z: Option<f64>,
    /// Contact threshold on the bottom height above the bed, in grain diameters.
    #[arg(long, default_value_t = cdema::output::saltation::THRESHOLD_D)]
    threshold: f64,
    /// Critical Shields number τ*_c of the transport stage τ*/τ*_c − 1.
    #[arg(long, default_value_t = cdema::output::saltation::TAU_C)]
    tau_c: f64,
    /// Average the water over X0 ≤ x ≤ X1 only (m) [default: the grid].
    #[arg(long, num_args = 2, value_names = ["X0", "X1"], allow_negative_numbers = true)]
    reach: Option<Vec<f64>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RendererChoice {
    /// The wgpu render pipeline on any adapter (a software one counts), else the CPU.
    Auto,
    Cpu,
    Gpu,
}

#[derive(Args)]
struct PlotArgs {
    /// Run directory (what `cdema run --out` wrote).
    dir: PathBuf,
    /// Frame index of the Fig. 5 picture [default: the last complete frame]; writes
    /// fig5_scene_NNNNN.png.
    #[arg(long)]
    frame: Option<usize>,
    /// Renderer of the Fig. 5 picture.
    #[arg(long, value_enum, default_value_t = RendererChoice::Auto)]
    renderer: RendererChoice,
    /// Draw Fig. 5 of the slab X0 ≤ x ≤ X1 only (m), e.g. a reach of a long channel.
    #[arg(long, num_args = 2, value_names = ["X0", "X1"], allow_negative_numbers = true)]
    window: Option<Vec<f64>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum BackendChoice {
    /// A hardware GPU when there is one, else the CPU.
    Auto,
    Cpu,
    Gpu,
}

#[derive(Args)]
struct RunArgs {
    /// Case file (JSON); with --resume, the checkpoint's case file by default.
    #[arg(required_unless_present = "resume")]
    case: Option<PathBuf>,
    /// Backend [default: auto; with --resume, the checkpoint's].
    #[arg(long, value_enum)]
    backend: Option<BackendChoice>,
    /// Continue the run whose output directory is DIR from its newest valid checkpoint
    /// (`DIR/checkpoints/`; an unreadable newest one is reported and the older one taken): its
    /// files are kept and continued, the length is the checkpoint's run's unless --steps or
    /// --until say otherwise. A checkpoint of another case, cdema version or backend is refused.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Output directory [default: out/<case name>; with --resume, DIR].
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Steps to run instead of the case's (water: fluid steps, coupled: coupled steps, whatever
    /// the case's end time).
    #[arg(long, conflicts_with = "until")]
    steps: Option<u64>,
    /// Simulated time to run to instead of the case's, s (DEM: ceil(T / dt) steps; water: its
    /// last step lands on T; coupled: the last coupled step ends within one DEM step past T).
    #[arg(long, value_parser = positive_seconds)]
    until: Option<f64>,
    /// CPU threads [default: all cores].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    threads: Option<u64>,
    /// Write no frames (DEM `.vtp`, water `.vti` and surface files); series and summary still.
    #[arg(long)]
    no_frames: bool,
    /// Run even when the memory estimate is over the machine's available memory (the run
    /// would otherwise stop with exit 2 before allocating).
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct CheckArgs {
    /// Case file (JSON).
    case: PathBuf,
    /// Backend whose limits to check (auto and gpu check the adapter's, cpu none).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
}

#[derive(Args)]
struct CompareArgs {
    /// Case file (JSON).
    case: PathBuf,
    /// Steps to run on both [default: min(case steps, 2000); water cases: 50 fluid steps].
    #[arg(long)]
    steps: Option<u64>,
    /// CPU threads [default: all cores].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    threads: Option<u64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum ValidateBackends {
    Cpu,
    Gpu,
    Both,
}

#[derive(Args)]
struct ValidateArgs {
    /// The reduced forms only (coarser, shorter; under 2 min on 2 cores).
    #[arg(long)]
    quick: bool,
    /// Backends to validate (gpu and both need an adapter; a software one counts).
    #[arg(long, value_enum, default_value_t = ValidateBackends::Cpu)]
    backend: ValidateBackends,
    /// Directory of the validation cases.
    #[arg(long, default_value = "cases/validation")]
    cases: PathBuf,
    /// Output directory for validation.md, validation.json and the runs' outputs.
    #[arg(long, default_value = "out/validation")]
    out: PathBuf,
    /// CPU threads [default: all cores].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    threads: Option<u64>,
    /// Only benchmarks whose name contains this (repeatable).
    #[arg(long)]
    only: Vec<String>,
    /// List the benchmarks and exit.
    #[arg(long)]
    list: bool,
}

fn positive_seconds(s: &str) -> std::result::Result<f64, String> {
    let t: f64 = s.parse().map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if t.is_finite() && t > 0.0 {
        Ok(t)
    } else {
        Err(format!("`{s}`: the time must be positive and finite"))
    }
}

fn main() -> ExitCode {
    // Before any thread exists: it may set NODEVICE_SELECT (see the function).
    gpu::quiet_headless_probe();
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Run(a) => cmd_run(a),
        Cmd::Check(a) => cmd_check(a),
        Cmd::Compare(a) => cmd_compare(a),
        Cmd::Info => cmd_info(),
        Cmd::Validate(a) => cmd_validate(a),
        Cmd::Plot(a) => cmd_plot(a),
        Cmd::Saltation(a) => cmd_saltation(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code().clamp(1, 255) as u8)
        }
    }
}

fn cmd_plot(a: PlotArgs) -> Result<ExitCode> {
    use cdema::output::plot::{plot_dir, PlotOptions, Renderer};
    if !a.dir.is_dir() {
        return Err(cdema::Error::Other(format!(
            "{}: not a run directory (expected the folder `cdema run --out` wrote)",
            a.dir.display()
        )));
    }
    let ctx = match a.renderer {
        RendererChoice::Cpu => None,
        RendererChoice::Gpu => Some(GpuContext::new()?),
        RendererChoice::Auto => GpuContext::new().ok(),
    };
    let renderer = ctx.as_ref().map_or(Renderer::Cpu, Renderer::Gpu);
    match &ctx {
        Some(c) => println!("renderer: wgpu on {}", c.adapter_info()),
        None => println!("renderer: CPU rasteriser"),
    }
    let window = a.window.map(|w| [w[0].min(w[1]), w[0].max(w[1])]);
    let done = plot_dir(&a.dir, &PlotOptions { frame: a.frame, renderer, window })?;
    for f in &done.written {
        println!("wrote {}", f.display());
    }
    for s in &done.skipped {
        println!("skipped {s}");
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_saltation(a: SaltationArgs) -> Result<ExitCode> {
    use cdema::output::saltation::{analyse_dir, table, Options};
    if !a.dir.is_dir() {
        return Err(cdema::Error::Other(format!(
            "{}: not a run directory (expected the folder `cdema run --out` wrote)",
            a.dir.display()
        )));
    }
    let case_path = match a.case {
        Some(c) => c,
        None => {
            let p = a.dir.join(sim::SUMMARY_FILE);
            let text = std::fs::read_to_string(&p).map_err(|e| {
                cdema::Error::Other(format!("{}: {e} (give the case with --case FILE)", p.display()))
            })?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| cdema::Error::Other(format!("{}: {e} (give the case with --case FILE)", p.display())))?;
            match v.pointer("/case/path").and_then(|c| c.as_str()) {
                Some(c) => PathBuf::from(c),
                None => {
                    return Err(cdema::Error::Other(format!(
                        "{}: no case.path (give the case with --case FILE)",
                        p.display()
                    )))
                }
            }
        }
    };
    let scene = case::load(&case_path)?;
    let bad = |field: &str, fix: &str| Err(cdema::Error::case(&case_path, field.to_string(), fix.to_string()));
    if !(a.threshold.is_finite() && a.threshold > 0.0) {
        return bad("--threshold", "must be a number of grain diameters > 0 (default 0.1)");
    }
    if !(a.tau_c.is_finite() && a.tau_c > 0.0) {
        return bad("--tau-c", "must be a critical Shields number > 0 (default 0.03)");
    }
    let o = Options {
        bed_z: a.bed_z,
        threshold: Some(a.threshold),
        tau_c: Some(a.tau_c),
        reach: a.reach.map(|w| [w[0].min(w[1]), w[0].max(w[1])]),
    };
    let (report, files) = analyse_dir(&a.dir, &scene, &o)?;
    print!("{}", table(&report));
    for f in &files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn threads_or_all(t: Option<u64>) -> usize {
    match t {
        Some(t) => t as usize,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
}

/// The GPU context the choice asks for: `None` runs on the CPU. `auto` takes a hardware adapter
/// only and says on stderr why it falls back to the CPU.
fn gpu_for(choice: BackendChoice) -> Result<Option<GpuContext>> {
    match choice {
        BackendChoice::Cpu => Ok(None),
        BackendChoice::Gpu => GpuContext::new().map(Some),
        BackendChoice::Auto => match GpuContext::new() {
            Ok(ctx) if !ctx.is_software() => Ok(Some(ctx)),
            Ok(ctx) => {
                eprintln!(
                    "note: only a software GPU adapter ({}); running on the CPU \
                     (--backend gpu runs on it anyway)",
                    ctx.adapter_info()
                );
                Ok(None)
            }
            Err(e) => {
                eprintln!("note: no GPU adapter ({e}); running on the CPU (--backend gpu forces the GPU)");
                Ok(None)
            }
        },
    }
}

/// Host-memory estimate of running `scene` (bytes, what it covers). Water: the grid fields and
/// multigrid hierarchy ([`cdema::fluid::cpu::host_bytes`]; the GPU path keeps the same host
/// mirror) plus a frame being written. DEM: the state buffers and the GPU path's extras (the CPU
/// path holds the same arrays). `software_gpu`: a software adapter (lavapipe) keeps its device
/// buffers in host memory too, so they are added.
fn memory_need(scene: &Scene, software_gpu: bool) -> (u64, &'static str) {
    if is_coupled(scene) {
        // The GPU coupled step keeps the same host mirror (fluid fields, DEM snapshots).
        let mut total: u64 = cdema::coupling::memory::run_host_sizes(scene).iter().map(|(_, b)| b).sum();
        if software_gpu {
            total += cdema::coupling::memory::run_gpu_sizes(scene).iter().map(|(_, b)| b).sum::<u64>();
        }
        return (total, "the coupled step (water grid, DEM state, coupling arrays)");
    }
    match &scene.fluid {
        Some(f) => {
            let mut need = cdema::fluid::cpu::host_bytes(f) + cdema::fluid::cpu::frame_bytes(f);
            if software_gpu {
                need += cdema::fluid::gpu::buffer_sizes(f).iter().map(|(_, b)| b).sum::<u64>();
            }
            (need, "the water grid (fields, multigrid, frame output)")
        }
        None => {
            let mut sizes = buffer_sizes(scene);
            sizes.extend(cdema::dem::gpu::extra_buffer_sizes(scene));
            let total: u64 = sizes.iter().map(|(_, b)| b).sum();
            (if software_gpu { 2 * total } else { total }, "the DEM state buffers")
        }
    }
}

/// `run`'s memory gate, before anything big is allocated: over the available memory is an
/// error (exit 2) naming both numbers, unless `force`; an unknown machine memory is a notice.
fn memory_gate(scene: &Scene, ctx: Option<&GpuContext>, force: bool) -> Result<()> {
    let (need, what) = memory_need(scene, ctx.is_some_and(|c| c.is_software()));
    let Some(have) = memory::host_memory()? else {
        eprintln!("note: memory check skipped: {}", memory::unavailable_reason());
        return Ok(());
    };
    match memory::check(&format!("{}: {what}", scene.source.display()), need, Some(&have)) {
        Err(_) if force => {
            eprintln!(
                "warning: --force: {what} needs about {}, more than the memory the machine has: {have}; running anyway",
                human_bytes(need)
            );
            Ok(())
        }
        r => r,
    }
}

/// `check`'s memory lines: the estimate against the machine's memory (a warning when over).
fn report_memory(scene: &Scene) -> Result<()> {
    let (need, what) = memory_need(scene, false);
    match memory::host_memory()? {
        None => println!("memory check: skipped: {}", memory::unavailable_reason()),
        Some(have) => match memory::check(what, need, Some(&have)) {
            Ok(()) => println!("memory check: ok (needs about {}; {have})", human_bytes(need)),
            Err(_) => println!(
                "warning: memory: {what} needs about {} ({need} bytes), more than the memory the machine has: {have}; \
                 `cdema run` refuses this case (exit 2) unless --force",
                human_bytes(need)
            ),
        },
    }
    Ok(())
}

/// Can the GPU run this water case? Errors name the case file, the field and the fix.
fn water_gpu_ok(scene: &Scene, spec: &cdema::fluid::FluidSpec, ctx: &GpuContext) -> Result<()> {
    cdema::fluid::gpu::check_limits(spec, &ctx.device.limits()).map_err(|e| match e {
        cdema::Error::Limits { what, need, limit, fix } => {
            cdema::Error::Limits { what: format!("{}: {what}", scene.source.display()), need, limit, fix }
        }
        e => e,
    })
}

/// Tolerances of `compare` on water cases (see [`cdema::fluid::FluidDiff`]).
const WATER_PHI_L1: f64 = 1e-2;
const WATER_U_L2: f64 = 1e-2;
const WATER_P_L2: f64 = 1e-2;

/// `compare` on a water case: the CPU reference and the GPU to the same time, then the
/// differences of volume, φ, water velocity and p ([`cdema::fluid::fluid_diff`]) and the
/// solver iterations.
fn compare_water(a: &CompareArgs, scene: &Scene, spec: &cdema::fluid::FluidSpec) -> Result<ExitCode> {
    let ctx = GpuContext::new()?;
    water_gpu_ok(scene, spec, &ctx)?;
    // The CPU takes `steps` steps (or runs to the end); the GPU replays the CPU's Δt sequence
    // (its own would follow its own max speeds), so both compare the same times.
    let mut cpu = cdema::fluid::CpuFluid::new(spec)?;
    cpu.set_threads(threads_or_all(a.threads));
    let steps = a.steps.unwrap_or(u64::MAX);
    let (mut it_c, mut it_g) = (0u64, 0u64);
    let mut dts = Vec::new();
    let t0 = Instant::now();
    while cpu.step < steps && cpu.t < spec.time.end * (1.0 - 1e-12) {
        let s = cpu.step()?;
        dts.push(s.dt);
        it_c += (s.solves[0].iterations + s.solves[1].iterations) as u64;
    }
    let t_cpu = t0.elapsed().as_secs_f64();
    let mut g = cdema::fluid::gpu::GpuFluid::new(&ctx, spec)?;
    println!("case: {} ({}), water only, {} steps to t = {:.6e} s", scene.name, a.case.display(), cpu.step, cpu.t);
    println!("cpu: CPU reference path (f64)");
    println!("gpu: {} (f32), replaying the CPU's time steps", ctx.adapter_info());
    let t0 = Instant::now();
    for dt in dts {
        let s = g.step_dt(&ctx, dt)?;
        it_g += (s.solves[0].iterations + s.solves[1].iterations) as u64;
    }
    g.download(&ctx)?;
    let t_gpu = t0.elapsed().as_secs_f64();
    println!("wall time: cpu {t_cpu:.3} s, gpu {t_gpu:.3} s");
    let d = cdema::fluid::fluid_diff(&g.host, &cpu);
    let rows = [
        ("water volume (relative)", d.volume, Some(1e-5)),
        ("water displaced (sum|dphi| / sum phi)", d.phi_l1, Some(WATER_PHI_L1)),
        ("water velocity (phi-weighted L2)", d.u_water_l2, Some(WATER_U_L2)),
        ("pressure (L2, relative)", d.p_l2, Some(WATER_P_L2)),
        ("max|du| / max|u| (faces, air incl.)", d.u_max, None),
        ("max|dphi| (cells)", d.phi_max, None),
    ];
    let mut bad = Vec::new();
    verdict_table(&rows, &mut bad);
    println!("PCG iterations: cpu {it_c}, gpu {it_g}");
    Ok(compare_exit(&bad))
}

/// Print `rows` (quantity, difference, tolerance or `None` for an informative row) as the
/// compare table; the names of rows over their tolerance go into `bad`.
fn verdict_table(rows: &[(&str, f64, Option<f64>)], bad: &mut Vec<String>) {
    println!("{:<40} {:>12} {:>10}  verdict", "quantity", "difference", "tolerance");
    for &(name, v, tol) in rows {
        match tol {
            Some(t) => {
                let ok = v <= t;
                println!("{name:<40} {v:>12.3e} {t:>10.1e}  {}", if ok { "ok" } else { "FAIL" });
                if !ok {
                    bad.push(name.into());
                }
            }
            None => println!("{name:<40} {v:>12.3e} {:>10}  (informative)", "-"),
        }
    }
}

/// `compare`'s closing line and exit code: 0 when nothing failed, 1 otherwise.
fn compare_exit(bad: &[String]) -> ExitCode {
    if bad.is_empty() {
        println!("compare: ok");
        ExitCode::SUCCESS
    } else {
        println!("compare: FAIL ({})", bad.join(", "));
        ExitCode::from(1)
    }
}

/// Coupled steps `compare` takes on a coupled case by default.
const COUPLED_COMPARE_STEPS: u64 = 10;
/// Tolerance of the water volume in `compare` on a coupled case (relative): the GPU's volume is
/// an f32 sum over the cells (measured 4.8e-8 on a 16³ settling sphere, 1.3e-7 with a free
/// surface), the CPU's f64; 1e-5 as for water cases.
const COUPLED_VOLUME_TOL: f64 = 1e-5;

/// `compare` on a coupled case: `CpuCoupled` and `GpuCoupled` the same number of coupled steps
/// (each by its own time-step rule on its own speeds: the (Δt, n_sub) sequences must be equal),
/// then the DEM snapshots field by field ([`sim::compare_snapshots`], the DEM's tolerances:
/// the measured GPU–CPU differences of the coupled step, ≤ 1.2e-6 of |v| over 8–10 steps, are
/// far inside them), the water volume and the water fields ([`cdema::fluid::fluid_diff`], the
/// water cases' tolerances: the fluid step is the same f32 vs f64 pair).
fn compare_coupled(a: &CompareArgs, scene: &Scene) -> Result<ExitCode> {
    let ctx = GpuContext::new()?;
    gpu_limits_ok(scene, &ctx)?;
    let steps = a.steps.unwrap_or(COUPLED_COMPARE_STEPS);
    let mut cpu = cdema::coupling::CpuCoupled::new(scene, threads_or_all(a.threads))?;
    let mut gpu = cdema::coupling::gpu::GpuCoupled::new(ctx.clone(), scene)?;
    println!("case: {} ({}), coupled, {steps} coupled steps", scene.name, a.case.display());
    println!("cpu: CPU reference path (fluid f64, DEM {})", cpu.dem.adapter());
    println!("gpu: {} (f32)", ctx.adapter_info());
    let end = scene.fluid.as_ref().map_or(f64::INFINITY, |f| f.time.end);
    let (mut t_cpu, mut t_gpu, mut dt_differs) = (0.0, 0.0, 0u64);
    while cpu.steps() < steps && cpu.time() < end * (1.0 - 1e-12) {
        let t0 = Instant::now();
        let c = cpu.step()?.clone();
        t_cpu += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let g = gpu.step()?.clone();
        t_gpu += t0.elapsed().as_secs_f64();
        dt_differs += u64::from((c.dt, c.n_sub) != (g.dt, g.n_sub));
    }
    println!("wall time: cpu {t_cpu:.3} s, gpu {t_gpu:.3} s; t = {:.6e} s", cpu.time());
    let report = sim::compare_snapshots(scene, &cpu.snapshot()?, &gpu.snapshot()?);
    print!("{report}");
    let mut bad: Vec<String> = report.rows.iter().filter(|r| !r.pass()).map(|r| r.field.clone()).collect();
    gpu.download()?;
    let d = cdema::fluid::fluid_diff(&gpu.fluid.host, &cpu.fluid);
    let vol = (gpu.water_volume() - cpu.water_volume()).abs() / cpu.water_volume().max(f64::MIN_POSITIVE);
    let rows = [
        ("coupled steps with another (dt, n_sub)", dt_differs as f64, Some(0.0)),
        ("water volume (relative)", vol, Some(COUPLED_VOLUME_TOL)),
        ("water displaced (sum|dphi| / sum phi)", d.phi_l1, Some(WATER_PHI_L1)),
        ("water velocity (phi-weighted L2)", d.u_water_l2, Some(WATER_U_L2)),
        ("pressure (L2, relative)", d.p_l2, Some(WATER_P_L2)),
        ("max|du| / max|u| (faces, air incl.)", d.u_max, None),
    ];
    verdict_table(&rows, &mut bad);
    Ok(compare_exit(&bad))
}

/// The adapter limits `run` checks before building anything: the water grid's buffers for a
/// case with water, the DEM's buffers for a case with spheres, the coupling's for a case with
/// both.
fn gpu_limits_ok(scene: &Scene, ctx: &GpuContext) -> Result<()> {
    if let Some(spec) = &scene.fluid {
        water_gpu_ok(scene, spec, ctx)?;
    }
    if scene.fluid.is_none() || is_coupled(scene) {
        cdema::dem::gpu::check_limits(scene, &ctx.adapter.limits()).map_err(|e| named(scene, e))?;
    }
    if is_coupled(scene) {
        cdema::coupling::memory::check_limits(scene, &ctx.device.limits()).map_err(|e| named(scene, e))?;
    }
    Ok(())
}

/// A limits error with the case file in front of what it names.
fn named(scene: &Scene, e: cdema::Error) -> cdema::Error {
    match e {
        cdema::Error::Limits { what, need, limit, fix } => {
            cdema::Error::Limits { what: format!("{}: {what}", scene.source.display()), need, limit, fix }
        }
        e => e,
    }
}

/// Water and DEM bodies in one case (a `coupling` section, `{}` by default with both parts).
fn is_coupled(scene: &Scene) -> bool {
    scene.fluid.is_some() && scene.coupling.is_some() && !scene.spheres.is_empty()
}

/// The device of a coupled run, chosen as for any run ([`gpu_for`]: `gpu` the adapter, `auto` a
/// hardware adapter, else the CPU), with the case's buffers checked against the adapter's
/// limits (an over-limits case names its buffer, exit 2).
fn coupled_gpu_for(scene: &Scene, choice: BackendChoice) -> Result<Option<GpuContext>> {
    let ctx = gpu_for(choice)?;
    if let Some(ctx) = &ctx {
        gpu_limits_ok(scene, ctx)?;
    }
    Ok(ctx)
}

/// The checkpoint `--resume DIR` continues from: the run's output directory (DIR, or DIR's
/// parent when DIR is its `checkpoints/` folder), the checkpoint and its header; notes about
/// skipped damaged checkpoints go to stderr.
fn resume_from(dir: &std::path::Path) -> Result<(PathBuf, sim::Resume, cdema::checkpoint::Header)> {
    let is_ckpt_dir = dir.file_name().is_some_and(|n| n == cdema::checkpoint::CHECKPOINT_DIR);
    let (out, cdir) = if is_ckpt_dir && !sim::checkpoint_dir(dir).is_dir() {
        (dir.parent().map_or_else(|| PathBuf::from("."), |p| p.to_path_buf()), dir.to_path_buf())
    } else {
        (dir.to_path_buf(), sim::checkpoint_dir(dir))
    };
    let (file, payload, notes) = cdema::checkpoint::newest(&cdir)?;
    for n in notes {
        eprintln!("{n}");
    }
    let header = cdema::checkpoint::Header::load(&mut cdema::checkpoint::Dec::new(&payload, &file))?;
    Ok((out, sim::Resume { file, payload }, header))
}

/// SIGINT and SIGTERM set the returned flag to their number (signal-hook's `flag`: an atomic
/// store in the handler, nothing else), which the driver reads between chunks of steps.
fn stop_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_usize(sig, flag.clone(), sig as usize)
            .map_err(|e| cdema::Error::Other(format!("cannot install the handler of signal {sig}: {e}")))?;
    }
    Ok(flag)
}

fn cmd_run(a: RunArgs) -> Result<ExitCode> {
    let resumed = a.resume.as_deref().map(resume_from).transpose()?;
    let case_path = match (&a.case, &resumed) {
        (Some(c), _) => c.clone(),
        (None, Some((_, _, h))) => PathBuf::from(&h.case_path),
        (None, None) => unreachable!("clap requires the case without --resume"),
    };
    let scene = case::load(&case_path)?;
    let length = match (a.steps, a.until, &resumed) {
        (Some(n), _, _) => Length::Steps(n),
        (None, Some(t), _) => Length::Until(t),
        (None, None, Some((_, r, h))) => Length::from_code(h.length).ok_or_else(|| {
            cdema::Error::case(&r.file, "checkpoint.length", "unknown run length code (damaged checkpoint)")
        })?,
        (None, None, None) => Length::Case,
    };
    let choice = match (a.backend, &resumed) {
        (Some(b), _) => b,
        (None, Some((_, _, h))) if h.backend == "gpu" => BackendChoice::Gpu,
        (None, Some(_)) => BackendChoice::Cpu,
        (None, None) => BackendChoice::Auto,
    };
    let cpu_only = scene.fluid.as_ref().is_some_and(|f| f.solver.viscous == ViscousScheme::Implicit);
    let choice = if cpu_only && choice == BackendChoice::Auto {
        eprintln!("note: fluid.solver.viscous = \"implicit\" runs on the CPU path only; running on the CPU");
        BackendChoice::Cpu
    } else {
        choice
    };
    let ctx = if is_coupled(&scene) { coupled_gpu_for(&scene, choice)? } else { gpu_for(choice)? };
    if let Some(ctx) = &ctx {
        if let Some(f) = &scene.fluid {
            cdema::fluid::gpu::check_supported(f, &scene.source)?;
        }
        gpu_limits_ok(&scene, ctx)?;
    }
    memory_gate(&scene, ctx.as_ref(), a.force)?;
    let backends = Backends { gpu: ctx.as_ref(), threads: threads_or_all(a.threads) };
    let mut stepper = sim::stepper(&scene, backends, length)?;
    let out_dir = match (&resumed, &a.out) {
        (Some((out, _, _)), _) => out.clone(),
        (None, Some(o)) => o.clone(),
        (None, None) => sim::default_out_dir(&scene),
    };
    let write_frames = !a.no_frames && resumed.as_ref().is_none_or(|(_, _, h)| h.write_frames);
    let opts = RunOptions {
        out_dir: Some(out_dir.clone()),
        length,
        progress: true,
        write_frames,
        checkpoint_every: scene.output.checkpoint_every,
        stop: Some(stop_flag()?),
        device_lost: ctx.as_ref().map(|c| c.watch_errors()),
        ..Default::default()
    };
    eprintln!("cdema: {}", stepper.describe());
    let opts = match resumed {
        Some((_, r, h)) => {
            eprintln!("cdema: resuming from {} (step {}, t = {:e} s)", r.file.display(), h.step, h.time);
            RunOptions { resume: Some(r), ..opts }
        }
        None => opts,
    };
    let report = match sim::drive(&scene, stepper.as_mut(), &opts) {
        Ok(r) => r,
        Err(e) => {
            let status = if matches!(e, cdema::Error::Interrupted { .. }) { "interrupted" } else { "failed" };
            eprintln!("cdema: stopped; what was written is in {} (summary.json: {status})", out_dir.display());
            return Err(e);
        }
    };
    print_summary(&report.summary, &out_dir);
    Ok(ExitCode::SUCCESS)
}

/// The closing lines of `run`: steps and time, then each part's figures.
fn print_summary(s: &Summary, out_dir: &std::path::Path) {
    println!("steps      {} (t = {:.6e} s)", s.steps, s.sim_time_s);
    if let Some(d) = &s.dem {
        let e = &d.energy_j;
        println!(
            "wall time  {:.3} s, {:.3e} steps/s, {:.3e} sphere-steps/s",
            s.wall_time_s, s.steps_per_s, d.sphere_steps_per_s
        );
        println!(
            "energy     kinetic {:.6e} J, potential {:.6e} J, elastic {:.6e} J, dissipated {:.6e} J",
            e.kinetic, e.potential, e.elastic, e.dissipated
        );
        match e.external_work {
            Some(w) => println!(
                "balance    E(t) - E(0) - W_hydro = {:.3e} J ({:.3e} of the energy scale {:.3e} J, {:.3e} of |W_hydro| = {:.6e} J)",
                e.balance_error,
                e.balance_relative,
                e.scale,
                e.balance_error / w.abs().max(1e-300),
                w
            ),
            None => println!(
                "balance    E(t) - E(0) = {:.3e} J ({:.3e} of the energy scale {:.3e} J)",
                e.balance_error, e.balance_relative, e.scale
            ),
        }
        println!(
            "contacts   {} now, {} at most; {} neighbour-list rebuilds",
            d.counts.contacts_final, d.counts.contacts_max, d.counts.rebuilds
        );
    }
    if let Some(g) = s.dem.as_ref().and_then(|d| d.gravel.as_ref()).filter(|g| g.bodies_inserted + g.bodies_pending > 0) {
        println!(
            "gravel     {} fed ({:.4e} m³), {} still to come, {} removed ({:.4e} m³)",
            g.bodies_inserted, g.inserted_m3, g.bodies_pending, g.bodies_removed, g.removed_m3
        );
        if g.bodies_held > 0 {
            println!(
                "warning: {} fed bodies wait at entry, their spot taken by a grain (the longest for {:.3e} s): \
                 a count that keeps growing means the feed region is blocked (see README, Known limits)",
                g.bodies_held, g.held_longest_s
            );
        }
    }
    if let Some(c) = &s.coupling {
        println!(
            "coupling   {} coupled steps, {:.1} DEM sub-steps each on average ({} to {}), Δt {:.3e} to {:.3e} s",
            c.steps, c.dem_substeps.mean, c.dem_substeps.min, c.dem_substeps.max, c.dt_min_s, c.dt_max_s
        );
    }
    if let Some(w) = &s.water {
        if s.dem.is_none() {
            println!(
                "wall time  {:.3} s, {:.3e} steps/s, {:.3e} cell-steps/s",
                s.wall_time_s, s.steps_per_s, w.cell_steps_per_s
            );
        }
        println!("water      volume change {:.3e} (relative)", w.volume_m3.relative_error);
        println!(
            "pressure   {:.1} PCG iterations on average, {} at most",
            w.pressure_solver.mean_iterations, w.pressure_solver.max_iterations
        );
        println!("output     {} ({} frames)", out_dir.display(), s.frames);
    } else {
        println!("output     {}", out_dir.display());
    }
}

/// The `gpu limits:` line of `check`: `fits` says whether the case fits an adapter (Ok: a
/// detail to print). With `--backend gpu` a missing adapter or a case over the limits is an
/// error; with `auto` it is reported.
fn report_gpu_limits(backend: BackendChoice, fits: impl Fn(&GpuContext) -> Result<String>) -> Result<()> {
    match backend {
        BackendChoice::Cpu => println!("gpu limits: not checked (--backend cpu)"),
        BackendChoice::Auto | BackendChoice::Gpu => match GpuContext::new() {
            Ok(ctx) => match fits(&ctx) {
                Ok(detail) => println!("gpu limits: ok on {}{detail}", ctx.adapter_info()),
                Err(e) => {
                    println!("gpu limits: exceeded on {}: {e}", ctx.adapter_info());
                    if backend == BackendChoice::Gpu {
                        return Err(e);
                    }
                }
            },
            Err(e) => {
                if backend == BackendChoice::Gpu {
                    return Err(e);
                }
                println!("gpu limits: no adapter: GPU limits not checked");
            }
        },
    }
    Ok(())
}

fn cmd_check(a: CheckArgs) -> Result<ExitCode> {
    let scene = case::load(&a.case)?;
    let t = &scene.time;
    println!("case: {} ({})", scene.name, a.case.display());
    if is_coupled(&scene) {
        return check_coupled(&a, &scene);
    }
    if let Some(f) = &scene.fluid {
        println!("dem: off (no spheres in this case)");
        print_fluid_part(f);
        println!(
            "memory: about {} for the grid fields and multigrid, {} more while a frame is written (CPU; the GPU path keeps the same host mirror)",
            human_bytes(cdema::fluid::cpu::host_bytes(f)),
            human_bytes(cdema::fluid::cpu::frame_bytes(f))
        );
        report_memory(&scene)?;
        print_estimate(&scene);
        match f.time.dt {
            Some(dt) => println!(
                "time step: fixed dt = {dt:.4e} s (start-time limit {:.4e} s; the run stops if the Courant number passes {})",
                f.start_dt_limit(),
                cdema::fluid::cpu::MAX_FIXED_COURANT
            ),
            None => println!(
                "time step: adaptive, CFL ≤ {}, first step {:.4e} s",
                f.time.cfl,
                f.adaptive_dt(f.initial_velocity.map(f64::abs))
            ),
        }
        let largest = cdema::fluid::gpu::buffer_sizes(f).into_iter().map(|(_, b)| b).max().unwrap_or(0);
        report_gpu_limits(a.backend, |ctx| {
            water_gpu_ok(&scene, f, ctx).map(|()| format!(" (largest fluid buffer {})", human_bytes(largest)))
        })?;
        return Ok(ExitCode::SUCCESS);
    }
    print_dem_parts(&scene);
    println!("fluid: off (no water in this case)");
    let margin = t.dt / t.dt_stable;
    println!(
        "time step: dt = {:.4e} s ({}), contact time {:.4e} s, stability limit dt_stable {:.4e} s, \
         dt/dt_stable = {:.3}, {:.1} steps per contact",
        t.dt,
        if t.auto { "auto" } else { "fixed" },
        t.contact_time_min,
        t.dt_stable,
        margin,
        t.steps_per_contact
    );
    if margin > 1.0 {
        println!("warning: dt is above the stability limit");
    }
    println!("steps: {} (simulated time {:.6e} s)", scene.steps, scene.steps as f64 * t.dt);
    // State buffers (both backends) and the GPU path's own extras (scan blocks, indirect
    // arguments, status).
    let mut sizes = buffer_sizes(&scene);
    sizes.extend(cdema::dem::gpu::extra_buffer_sizes(&scene));
    let total: u64 = sizes.iter().map(|(_, b)| b).sum();
    let (big_name, big) = sizes.iter().copied().max_by_key(|&(_, b)| b).unwrap_or(("-", 0));
    println!(
        "memory: {} in {} buffers (largest: {} {})",
        human_bytes(total),
        sizes.len(),
        big_name,
        human_bytes(big)
    );
    report_memory(&scene)?;
    print_estimate(&scene);
    report_gpu_limits(a.backend, |ctx| cdema::dem::gpu::check_limits(&scene, &ctx.adapter.limits()).map(|()| String::new()))?;
    Ok(ExitCode::SUCCESS)
}

/// The `wall time` lines of `check`: per backend, steps × the unit costs of `cdema::estimate`
/// (measured on the development machine; the H100 row scaled from lavapipe by bandwidth).
fn print_estimate(scene: &Scene) {
    for e in cdema::estimate::wall_time(scene) {
        let sub = if e.n_sub > 0.0 { format!(", {:.0} DEM sub-steps each", e.n_sub) } else { String::new() };
        println!(
            "wall time (estimate): {} about {} ({:.3e} steps{sub}; unit costs: src/estimate.rs)",
            e.backend,
            cdema::estimate::human_seconds(e.seconds),
            e.steps
        );
    }
}

/// The `dem:` line of `check`.
fn print_dem_parts(scene: &Scene) {
    println!(
        "dem: {} spheres, {} bodies, {} walls, {} materials",
        scene.spheres.len(),
        scene.bodies.len(),
        scene.walls.len(),
        scene.materials.len()
    );
}

/// The `fluid:` line of `check`.
fn print_fluid_part(f: &cdema::fluid::FluidSpec) {
    println!(
        "fluid: on, {}×{}×{} cells of {:.4e} m, water {} kg/m³ / air {} kg/m³, until t = {:.4e} s, CFL ≤ {}",
        f.cells[0], f.cells[1], f.cells[2], f.cell_size, f.water.density, f.air.density, f.time.end, f.time.cfl
    );
}

/// `check` on a coupled case: the parts, the two time steps and the DEM sub-steps of the first
/// coupled step, host memory of the CPU coupled step and the GPU buffers of the coupled step by
/// part, the memory check and the adapter limits.
fn check_coupled(a: &CheckArgs, scene: &Scene) -> Result<ExitCode> {
    let Some(f) = &scene.fluid else { return Ok(ExitCode::SUCCESS) };
    let c = scene.coupling.clone().unwrap_or_default();
    let t = &scene.time;
    print_dem_parts(scene);
    print_fluid_part(f);
    println!(
        "coupling: on, {} sub-points per cell edge, smallest sphere d/h = {:.2}{}",
        c.subsamples,
        2.0 * scene.min_radius() / f.cell_size,
        if c.allow_coarse_cells { " (coupling.allow_coarse_cells)" } else { "" }
    );
    let dt_f = match f.time.dt {
        Some(dt) => dt,
        None => f.adaptive_dt(f.initial_velocity.map(f64::abs)),
    };
    let n_sub = ((dt_f / t.dt).floor() as u64).max(1);
    println!(
        "time step: DEM dt = {:.4e} s ({}, dt/dt_stable = {:.3}); fluid Δt {} {:.4e} s at the start → {} DEM sub-steps \
         per coupled step (Δt = {:.4e} s; it follows the flow and body speeds)",
        t.dt,
        if t.auto { "auto" } else { "fixed" },
        t.dt / t.dt_stable,
        if f.time.dt.is_some() { "fixed" } else { "adaptive," },
        dt_f,
        n_sub,
        n_sub as f64 * t.dt
    );
    let host = cdema::coupling::memory::run_host_sizes(scene);
    let list =
        |v: &[(&str, u64)]| v.iter().map(|(n, b)| format!("{n} {}", human_bytes(*b))).collect::<Vec<_>>().join(", ");
    println!("memory (cpu): about {} on the host: {}", human_bytes(host.iter().map(|(_, b)| b).sum()), list(&host));
    let gpu = cdema::coupling::memory::run_gpu_sizes(scene);
    let (big_name, big) = gpu.iter().copied().max_by_key(|&(_, b)| b).unwrap_or(("-", 0));
    let part = |v: Vec<(&str, u64)>| v.iter().map(|(_, b)| b).sum::<u64>();
    let mut dem = buffer_sizes(scene);
    dem.extend(cdema::dem::gpu::extra_buffer_sizes(scene));
    println!(
        "memory (gpu): {} in {} buffers (largest: {} {}): DEM {}, fluid {}, coupling {}",
        human_bytes(gpu.iter().map(|(_, b)| b).sum()),
        gpu.len(),
        big_name,
        human_bytes(big),
        human_bytes(part(dem)),
        human_bytes(part(cdema::fluid::gpu::buffer_sizes(f))),
        human_bytes(part(cdema::coupling::memory::gpu_buffer_sizes(scene)))
    );
    report_memory(scene)?;
    print_estimate(scene);
    report_gpu_limits(a.backend, |ctx| {
        gpu_limits_ok(scene, ctx).map(|()| format!(" (largest buffer {})", human_bytes(big)))
    })?;
    Ok(ExitCode::SUCCESS)
}

fn cmd_compare(a: CompareArgs) -> Result<ExitCode> {
    let scene = case::load(&a.case)?;
    if is_coupled(&scene) {
        return compare_coupled(&a, &scene);
    }
    if let Some(spec) = &scene.fluid {
        return compare_water(&a, &scene, spec);
    }
    let steps = a.steps.unwrap_or(scene.steps.min(2000));
    let ctx = GpuContext::new()?;
    cdema::dem::gpu::check_limits(&scene, &ctx.adapter.limits())?;
    let mut cpu = CpuBackend::new(&scene, threads_or_all(a.threads))?;
    let mut gpu_b = GpuBackend::new(&ctx, &scene)?;
    println!("case: {} ({}), {} steps", scene.name, a.case.display(), steps);
    println!("cpu: {}", cpu.adapter());
    println!("gpu: {}", gpu_b.adapter());
    let t0 = Instant::now();
    cpu.advance(steps)?;
    let a_snap = cpu.snapshot()?;
    let t_cpu = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    gpu_b.advance(steps)?;
    let b_snap = gpu_b.snapshot()?;
    let t_gpu = t0.elapsed().as_secs_f64();
    println!("wall time: cpu {t_cpu:.3} s, gpu {t_gpu:.3} s");
    let report = sim::compare_snapshots(&scene, &a_snap, &b_snap);
    print!("{report}");
    let bad: Vec<String> = report.rows.iter().filter(|r| !r.pass()).map(|r| r.field.clone()).collect();
    Ok(compare_exit(&bad))
}

fn cmd_info() -> Result<ExitCode> {
    let report = gpu::adapters_report();
    if report.trim().is_empty() {
        println!("no GPU adapter found");
    } else {
        println!("{}", report.trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_validate(a: ValidateArgs) -> Result<ExitCode> {
    use cdema::validate;
    if a.list {
        for b in validate::benchmarks() {
            let quick = if b.in_quick { "quick" } else { "full only" };
            let gpu = match b.gpu {
                validate::OnGpu::Always => "cpu+gpu",
                validate::OnGpu::FullOnly => "cpu+gpu (gpu full only)",
            };
            println!("{:<28} {:<10} {:<23} {}  ({})", b.name, quick, gpu, b.title, b.case);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let backends = match a.backend {
        ValidateBackends::Cpu => validate::Backends::Cpu,
        ValidateBackends::Gpu => validate::Backends::Gpu,
        ValidateBackends::Both => validate::Backends::Both,
    };
    let ctx = match backends {
        validate::Backends::Cpu => None,
        _ => Some(GpuContext::new()?),
    };
    let opts = validate::Options {
        cases: a.cases.clone(),
        out: a.out.clone(),
        quick: a.quick,
        threads: threads_or_all(a.threads),
        gpu: ctx.as_ref(),
        backends,
        filter: a.only.clone(),
    };
    eprintln!(
        "cdema validate{}: cases in {}, backends {:?}{}",
        if a.quick { " --quick" } else { "" },
        a.cases.display(),
        a.backend,
        ctx.as_ref().map_or(String::new(), |c| format!(" (gpu: {})", c.adapter_info()))
    );
    let report = validate::run(&opts, |rows| {
        if let Some(r) = rows.first() {
            let failed = rows.iter().filter(|r| !r.pass).count();
            let verdict = if failed == 0 { "pass".to_string() } else { format!("{failed} FAILED") };
            eprintln!("  {} on {}: {} metrics, {verdict}, {:.2} s", r.benchmark, r.backend, rows.len(), r.wall_s);
        }
    })?;
    report.write(&a.out)?;
    print!("{}", report.table());
    println!(
        "wall time {:.1} s; {} and {}",
        report.wall_s,
        a.out.join("validation.md").display(),
        a.out.join("validation.json").display()
    );
    // The closing line counts metrics, in the form test runners use.
    println!("validate: {} passed, {} failed", report.rows.len() - report.failures(), report.failures());
    Ok(if report.failures() == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
