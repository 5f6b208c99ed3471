//! `cdema validate`: the bundled validation cases run against their references, one table out.
//!
//! Every benchmark is a case file in `cases/validation/` (each also runnable with `cdema run`)
//! plus a function that runs it on one backend and returns [`Metric`]s: a value, the reference
//! it is compared with (closed form, published table or the other backend), and a
//! [`Tolerance`]. [`run`] runs the selected benchmarks on the selected backends, times each run,
//! and returns a [`Report`] that prints as a table and writes `validation.md` and
//! `validation.json` ([`report`]).
//!
//! `--quick` runs each benchmark's reduced form (coarser grid, shorter run: the tolerance a
//! metric uses there is its own and says so in the metric's name) and leaves out those marked
//! [`Benchmark::in_quick`] = false; on two cores it finishes in under two minutes. On the GPU,
//! `--quick` leaves out the benchmarks marked [`OnGpu::FullOnly`] too.
//!
//! | module | benchmarks |
//! |---|---|
//! | [`dem`] | Chung & Ooi (2011) tests 1–4, impacts with spin and with Hertz damping, Ishibashi's energy–volume relation on a bonded block |
//! | [`fluid`] | lid-driven cavity (Ghia 1982), Taylor–Green order, hydrostatic tank, Poiseuille, Torricelli, Martin & Moyce front and column height |
//! | [`coupled`] | Stokes drag of a periodic array of held spheres (Hasimoto 1959) under refinement, both partial-face updates (GPU: the full form) |

pub mod coupled;
pub mod dem;
pub mod fluid;
pub mod report;

use std::path::PathBuf;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

pub use report::{Report, Row};

/// Where a benchmark runs.
#[derive(Clone, Copy)]
pub enum Target<'a> {
    /// The CPU reference path with this many threads.
    Cpu { threads: usize },
    /// The GPU path on this device.
    Gpu(&'a GpuContext),
}

impl Target<'_> {
    /// `cpu` or `gpu`.
    pub fn name(&self) -> &'static str {
        match self {
            Target::Cpu { .. } => "cpu",
            Target::Gpu(_) => "gpu",
        }
    }
}

/// How a metric's value is judged against its reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tolerance {
    /// |value − reference| ≤ tol · |reference|.
    Relative(f64),
    /// |value − reference| ≤ tol (in the metric's unit).
    Absolute(f64),
    /// value ≥ reference (e.g. a convergence order at least 1.8); the reference is the bound.
    AtLeast,
    /// value ≤ reference (e.g. an error at most 1e-6); the reference is the bound.
    AtMost,
}

impl Tolerance {
    /// Does `value` pass against `reference`? NaN never passes.
    pub fn pass(&self, value: f64, reference: f64) -> bool {
        if !value.is_finite() {
            return false;
        }
        match *self {
            Tolerance::Relative(t) => (value - reference).abs() <= t * reference.abs(),
            Tolerance::Absolute(t) => (value - reference).abs() <= t,
            Tolerance::AtLeast => value >= reference,
            Tolerance::AtMost => value <= reference,
        }
    }

    /// `±1 %`, `±0.02`, `≥`, `≤`: the tolerance as the table prints it.
    pub fn describe(&self) -> String {
        match *self {
            Tolerance::Relative(t) => format!("±{} %", trim(t * 100.0)),
            Tolerance::Absolute(t) => format!("±{}", trim(t)),
            Tolerance::AtLeast => "≥ ref".into(),
            Tolerance::AtMost => "≤ ref".into(),
        }
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        format!("{x:.1e}")
    } else {
        s.to_string()
    }
}

/// One number a benchmark checks.
#[derive(Clone, Debug)]
pub struct Metric {
    /// What is measured, with its unit in brackets, e.g. `delta_max [m]`.
    pub name: String,
    pub value: f64,
    /// The reference value (or bound, for [`Tolerance::AtLeast`]/[`Tolerance::AtMost`]).
    pub reference: f64,
    pub tolerance: Tolerance,
}

impl Metric {
    pub fn new(name: impl Into<String>, value: f64, reference: f64, tolerance: Tolerance) -> Metric {
        Metric { name: name.into(), value, reference, tolerance }
    }
    pub fn pass(&self) -> bool {
        self.tolerance.pass(self.value, self.reference)
    }
}

/// What a benchmark function gets.
pub struct Ctx<'a> {
    /// The benchmark's case file (`cases/validation/<case>`).
    pub case: PathBuf,
    pub target: Target<'a>,
    /// Run the reduced form.
    pub quick: bool,
    /// A directory of its own for run outputs (series, frames), created before the call.
    pub out: PathBuf,
}

/// A benchmark: a case file and the function that runs and judges it.
pub struct Benchmark {
    /// Short name, e.g. `chung_ooi_1`.
    pub name: &'static str,
    /// What it is and its reference, one line, e.g. `Chung & Ooi (2011) test 1: Hertz head-on impact`.
    pub title: &'static str,
    /// File name in the validation case directory.
    pub case: &'static str,
    /// Part of `--quick` (in its reduced form).
    pub in_quick: bool,
    /// Which of its forms run on the GPU path too.
    pub gpu: OnGpu,
    pub run: fn(&Ctx) -> Result<Vec<Metric>>,
}

/// Which forms of a benchmark run on the GPU path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnGpu {
    /// The full and the `--quick` form.
    Always,
    /// The full form only: the GPU's reduced form does not fit `--quick`'s time on a software
    /// adapter (lavapipe), e.g. a steady state reached over thousands of steps.
    FullOnly,
}

impl Benchmark {
    /// Does this benchmark run on the GPU in this form (`quick`)?
    pub fn on_gpu(&self, quick: bool) -> bool {
        match self.gpu {
            OnGpu::Always => true,
            OnGpu::FullOnly => !quick,
        }
    }
}

/// Every benchmark: DEM, water, then coupled.
pub fn benchmarks() -> Vec<Benchmark> {
    let mut v = dem::benchmarks();
    v.extend(fluid::benchmarks());
    v.extend(coupled::benchmarks());
    v
}

/// Which backends `cdema validate` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backends {
    Cpu,
    Gpu,
    Both,
}

/// Options of one `cdema validate`.
pub struct Options<'a> {
    /// The validation case directory (`cases/validation`).
    pub cases: PathBuf,
    /// Output directory: `validation.md`, `validation.json`, one subdirectory per run.
    pub out: PathBuf,
    pub quick: bool,
    pub threads: usize,
    /// The GPU to run on (required when the backends include the GPU).
    pub gpu: Option<&'a GpuContext>,
    pub backends: Backends,
    /// Only benchmarks whose name contains one of these (all when empty).
    pub filter: Vec<String>,
}

/// Run the selected benchmarks; `progress` is called with each finished row group (for live
/// printing). A benchmark that fails to run (bad case, blow-up) gives one failing row with the
/// error, and the others still run.
pub fn run(opts: &Options, mut progress: impl FnMut(&[Row])) -> Result<Report> {
    if !opts.cases.is_dir() {
        return Err(Error::Other(format!(
            "{}: no such directory; run `cdema validate` from the repository root or pass --cases DIR",
            opts.cases.display()
        )));
    }
    let t_all = Instant::now();
    let mut rows = Vec::new();
    let selected: Vec<Benchmark> = benchmarks()
        .into_iter()
        .filter(|b| opts.filter.is_empty() || opts.filter.iter().any(|f| b.name.contains(f.as_str())))
        .filter(|b| !opts.quick || b.in_quick)
        .collect();
    if selected.is_empty() {
        return Err(Error::Other(format!(
            "validate: no benchmark matches {:?}{} (`cdema validate --list` lists them)",
            opts.filter,
            if opts.quick { " in --quick" } else { "" }
        )));
    }
    for b in &selected {
        let mut targets = Vec::new();
        if opts.backends != Backends::Gpu {
            targets.push(Target::Cpu { threads: opts.threads });
        }
        if opts.backends != Backends::Cpu && b.on_gpu(opts.quick) {
            match opts.gpu {
                Some(ctx) => targets.push(Target::Gpu(ctx)),
                None => return Err(Error::Gpu("validate: the GPU backend was asked for but no adapter was given".into())),
            }
        }
        for target in targets {
            let group = run_one(b, target, opts);
            progress(&group);
            rows.extend(group);
        }
    }
    Ok(Report {
        rows,
        quick: opts.quick,
        wall_s: t_all.elapsed().as_secs_f64(),
        adapter: opts.gpu.map(|c| c.adapter_info()),
        threads: opts.threads,
    })
}

fn run_one(b: &Benchmark, target: Target, opts: &Options) -> Vec<Row> {
    let out = opts.out.join(format!("{}_{}", b.name, target.name()));
    let ctx = Ctx { case: opts.cases.join(b.case), target, quick: opts.quick, out: out.clone() };
    let t0 = Instant::now();
    let result = std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e)).and_then(|()| (b.run)(&ctx));
    let wall_s = t0.elapsed().as_secs_f64();
    let row = |metric: String, value, reference, tolerance: String, pass, error| Row {
        benchmark: b.name.to_string(),
        title: b.title.to_string(),
        metric,
        value,
        reference,
        tolerance,
        pass,
        wall_s,
        backend: target.name().to_string(),
        error,
    };
    match result {
        Ok(metrics) if !metrics.is_empty() => metrics
            .iter()
            .map(|m| row(m.name.clone(), m.value, m.reference, m.tolerance.describe(), m.pass(), None))
            .collect(),
        Ok(_) => vec![row("(no metric)".into(), f64::NAN, f64::NAN, "-".into(), false, Some("the benchmark returned no metric".into()))],
        Err(e) => vec![row("(run failed)".into(), f64::NAN, f64::NAN, "-".into(), false, Some(e.to_string()))],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_judge_as_documented() {
        assert!(Tolerance::Relative(0.01).pass(1.009, 1.0));
        assert!(!Tolerance::Relative(0.01).pass(1.011, 1.0));
        assert!(Tolerance::Absolute(0.02).pass(-0.21, -0.2));
        assert!(!Tolerance::Absolute(0.02).pass(-0.23, -0.2));
        assert!(Tolerance::AtLeast.pass(1.9, 1.8) && !Tolerance::AtLeast.pass(1.7, 1.8));
        assert!(Tolerance::AtMost.pass(1e-7, 1e-6) && !Tolerance::AtMost.pass(2e-6, 1e-6));
        assert!(!Tolerance::AtMost.pass(f64::NAN, 1.0));
        assert_eq!(Tolerance::Relative(0.01).describe(), "±1 %");
    }

    #[test]
    fn benchmark_names_are_unique_and_have_case_files() {
        let all = benchmarks();
        let mut names: Vec<&str> = all.iter().map(|b| b.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len(), "duplicate benchmark names");
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/validation");
        for b in &all {
            assert!(dir.join(b.case).is_file(), "{}: case file {} missing", b.name, b.case);
        }
    }
}
