//! # The driver: one loop, one cadence, for every kind of run
//!
//! [`run`] builds the [`Stepper`] of the scene's kind ([`stepper`]: [`dem::DemStepper`] for a
//! case with spheres and no water, [`water::WaterStepper`] for a water-only case,
//! [`coupled::CoupledStepper`] for a case with both) and
//! [`drive`]s it. The driver owns what every kind shares — when series rows, frames, the
//! progress line and summary.json are written, when the run ends, what happens when it fails —
//! and each stepper owns what its parts step, read back, write and check. So every run flag
//! (`--steps`, `--until`, `--no-frames`, `--out`, the progress line) works for every kind.
//!
//! ## The order of one run ([`drive`])
//! 1. The output directory is created; [`Stepper::open`] creates the series file(s) (and the
//!    frames folder when frames are on).
//! 2. At each *stop* — step 0, every series row, every frame, the end:
//!    [`Stepper::observe`] reads the state back (non-finite state stops the run here) →
//!    [`Stepper::series_row`] when a row is due → [`Stepper::frame`] when a frame is due →
//!    [`Stepper::state_files`] at frame stops and the end (files rewritten in place: the DEM's
//!    breaks.csv and depth map, written even with `--no-frames`) → at a frame stop with
//!    `output.figures` = "frames", the figures ([`crate::output::plot`], from the files just
//!    written) → [`Stepper::check`] (the kind's blow-up test, after this stop's outputs, so
//!    the state that failed is on disk) → the progress line.
//! 3. The next stop is the nearest of the next series row, the next frame and the end;
//!    [`Stepper::advance`] goes there, in chunks of about [`MIN_INTERVAL`] of work when the
//!    progress line is drawn.
//! 4. After the last stop [`Stepper::finish`] flushes and the figures are written into
//!    `figures/` (`output.figures` "end" or "frames"; CPU renderer); summary.json ([`Summary`]) gets the
//!    driver's header (case, backend, status, steps, times, rows, frames) and each part's typed
//!    section from [`Stepper::summary`] — also when the run fails: status "failed", the error,
//!    what was reached; every file written so far stays.
//!
//! ## Long runs ([`crate::checkpoint`])
//! * With [`RunOptions::checkpoint_every`] = T, the first stop at or past each multiple of T
//!   (a DEM run stops at ceil(T / Δt) for it: [`Stepper::steps_to`]) writes a checkpoint after
//!   its outputs: the files flushed, the appended files' lengths, the driver's counts and next
//!   frame and checkpoint times, the stepper's state ([`Stepper::save`]).
//! * A stop request ([`RunOptions::stop`], set by the CLI's SIGINT / SIGTERM handlers; the
//!   driver then advances in chunks of about [`MIN_INTERVAL`]) is seen after the chunk it came
//!   in: that state is a stop (its due outputs written), a checkpoint is written, summary.json
//!   gets status "interrupted", and the run returns [`Error::Interrupted`].
//! * [`RunOptions::resume`]: the checkpoint's header is checked against the case and backend,
//!   the appended files are cut back to their checkpointed lengths and reopened to append,
//!   the state is loaded, and the loop starts at the checkpoint's stop without repeating its
//!   outputs: the files end as those of a run that never stopped.
//! * A GPU failure seen by [`crate::gpu::GpuContext::watch_errors`] (device loss, out of
//!   memory) stops the run after the advance that saw it, naming it and the last checkpoint.
//!
//! ## Cadence ([`Cadence`], from the stepper)
//! * Series rows every `series_every` steps (the DEM: `output.series_every`; the water and a
//!   coupled run: every step, its row holds that step's Δt and solver statistics), at step 0
//!   when the kind has a row for it, and at the last step.
//! * Frames ([`Frames`]): every N steps (the DEM: `output.frame_every`) or at the first step at
//!   or past each multiple of T seconds (the water and a coupled run: `fluid.output.every`;
//!   none: the first and last only), always at step 0 and at the last step; `--no-frames` or no output directory:
//!   none.
//! * The end ([`End`]): a step count, a simulated time, or both (whichever comes first).
//!   [`Length`] is what the run was asked for: the case's own, `--steps N` or `--until T`. A
//!   DEM run turns a time into steps (ceil(T / Δt)); a water run ends at T exactly (its last
//!   Δt is shortened to land on it) and with `--steps N` runs N steps whatever its case's end.
//!
//! Cost of the driver: O(output); nothing per step beyond the stepper's own work (the GPU
//! backends record whole chunks of steps per call; a water stop is every step anyway).
//!
//! ## A coupled run ([`coupled::CoupledStepper`])
//! Water and DEM bodies in one step: a [`crate::coupling::CpuCoupled`] (owning a `CpuFluid`
//! and a DEM backend) with the outputs of both kinds apart from their steppers —
//! [`dem::DemRecord`] (snapshot sums, series.csv, `.vtp` frames, breaks/depth map, the energy
//! check, here net of the hydrodynamic work) and [`water::WaterRecord`] (fluid_series.csv,
//! `.vti` and surface frames, the water section) — and its own [`coupled::CouplingRecord`]
//! (coupled_series.csv, the `coupling` section); each frame stop writes both frames and
//! [`COUPLED_PVD_FILE`] lists them per time. The driver's loop is the same for all three.
//!
//! Also here: [`compare_snapshots`], the CPU-vs-GPU comparison behind `cdema compare`.
//!
//! [`MIN_INTERVAL`]: crate::output::progress::MIN_INTERVAL

pub mod compare;
pub mod coupled;
pub mod dem;
pub mod water;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub use compare::*;
pub use coupled::CoupledStepper;
pub use dem::{check_finite, fastest_sphere, DemStepper};
pub use water::WaterStepper;

use crate::checkpoint::{self as ckpt, Dec, Enc, Header};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::output::plot;
use crate::output::progress::MIN_INTERVAL;
use crate::output::progress::{Goal, Progress};
use crate::output::summary::{self, CaseInfo, Parts, Summary};
use crate::scene::{FiguresWhen, Scene};

/// File names inside the output directory.
pub const SERIES_FILE: &str = "series.csv";
pub const SUMMARY_FILE: &str = "summary.json";
pub const PVD_FILE: &str = "frames.pvd";
pub const FRAMES_DIR: &str = "frames";
/// Broken concrete bonds so far: time, position, mode (scenes with concrete).
pub const BREAKS_FILE: &str = "breaks.csv";
/// Abrasion-depth map (x, y, depth) and its contour image (scenes with concrete; written with
/// the frames and at the end).
pub const DEPTH_CSV: &str = "depth.csv";
pub const DEPTH_SVG: &str = "depth.svg";
/// The water's per-step series and its frame collection (water runs).
pub const FLUID_SERIES_FILE: &str = "fluid_series.csv";
pub const FLUID_PVD_FILE: &str = "fluid.pvd";
/// A coupled run's own series (Δt, n_sub, water volume, hydrodynamic work, bodies) and its
/// collection of both parts' frames per time (open this one in ParaView).
pub const COUPLED_SERIES_FILE: &str = "coupled_series.csv";
pub const COUPLED_PVD_FILE: &str = "coupled.pvd";

/// How long a run is: the case's own length, a number of steps, or a simulated time (s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Length {
    /// The case's `time.steps` / `time.end` (DEM) or `fluid.time.end` (water).
    #[default]
    Case,
    /// This many steps (DEM steps, or fluid steps).
    Steps(u64),
    /// To this simulated time, s (> 0).
    Until(f64),
}

impl Length {
    /// (code, value) for a checkpoint header: 0 the case's, 1 steps, 2 until (f64 bits).
    pub fn code(&self) -> (u8, u64) {
        match *self {
            Length::Case => (0, 0),
            Length::Steps(n) => (1, n),
            Length::Until(t) => (2, t.to_bits()),
        }
    }
    /// Back from [`Length::code`].
    pub fn from_code(c: (u8, u64)) -> Option<Length> {
        match c {
            (0, _) => Some(Length::Case),
            (1, n) => Some(Length::Steps(n)),
            (2, b) => Some(Length::Until(f64::from_bits(b))),
            _ => None,
        }
    }
}

/// What to run and where to write it.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output directory (created when missing); `None` writes nothing.
    pub out_dir: Option<PathBuf>,
    pub length: Length,
    /// Show the progress line (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Write frames (see [`Frames`]); false writes none (`--no-frames`).
    pub write_frames: bool,
    /// Simulated seconds between checkpoints (the case's `output.checkpoint_every`; `None`:
    /// none, except when the run is interrupted). Needs `out_dir`.
    pub checkpoint_every: Option<f64>,
    /// Continue from this checkpoint (`cdema run --resume`): the run's files in `out_dir` are
    /// kept and continued.
    pub resume: Option<Resume>,
    /// Set by a signal handler to the signal's number (0: run on): the run stops after the
    /// step it is in, writes a checkpoint and summary.json with status "interrupted", and
    /// returns [`Error::Interrupted`]. Also makes the driver advance in chunks of about
    /// [`MIN_INTERVAL`] of work, so the flag is seen soon.
    pub stop: Option<Arc<AtomicUsize>>,
    /// Behave as interrupted once this many steps are done (tests: a deterministic stand-in
    /// for a signal).
    pub stop_at_step: Option<u64>,
    /// Where a GPU device-loss callback leaves its reason ([`GpuContext::lost`]): a run that
    /// fails with it set says so and points at the last checkpoint.
    pub device_lost: Option<crate::gpu::LostFlag>,
}

/// A checkpoint to continue from: its file and payload ([`crate::checkpoint::newest`]).
#[derive(Clone, Debug)]
pub struct Resume {
    pub file: PathBuf,
    pub payload: Vec<u8>,
}

/// The devices a run may use: the GPU context (`None`: the CPU reference paths) and the CPU
/// threads (the same bits for any count).
#[derive(Clone, Copy)]
pub struct Backends<'a> {
    pub gpu: Option<&'a GpuContext>,
    pub threads: usize,
}

/// Where a run is: steps done and simulated time, s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Clock {
    pub step: u64,
    pub time: f64,
}

/// When a run ends: after `steps` steps or at simulated time `time` (s), whichever comes first
/// (at least one is set).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    pub steps: Option<u64>,
    pub time: Option<f64>,
}

impl End {
    /// Has `c` reached the end? A time counts as reached within 1e-12 of it (relative).
    pub fn reached(&self, c: Clock) -> bool {
        self.steps.is_some_and(|n| c.step >= n) || self.time.is_some_and(|t| c.time >= t * (1.0 - 1e-12))
    }
    fn goal(&self) -> Goal {
        match (self.steps, self.time) {
            (Some(n), _) => Goal::Steps(n),
            (None, Some(t)) => Goal::Time(t),
            (None, None) => Goal::Steps(0),
        }
    }
}

/// When frames are written (besides step 0 and the last step, which always get one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Frames {
    /// No frames at all (not even the first and last).
    Off,
    /// Every N ≥ 1 steps.
    Steps(u64),
    /// At the first step at or past each multiple of T seconds (`f64::INFINITY`: the first
    /// and last only).
    Seconds(f64),
}

/// The output cadence of a kind of run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cadence {
    /// Steps between series rows (≥ 1); there is always a row at the last step.
    pub series_every: u64,
    /// Whether step 0 has a row (the DEM's energies do; the water's rows are per step).
    pub series_at_start: bool,
    pub frames: Frames,
}

/// One kind of run, as the driver sees it. The driver calls, per run: [`open`](Self::open)
/// once; per stop [`observe`](Self::observe), then as due [`series_row`](Self::series_row),
/// [`frame`](Self::frame), [`state_files`](Self::state_files), then [`check`](Self::check);
/// [`advance`](Self::advance) between stops; [`finish`](Self::finish) after a run that ended
/// well; [`summary`](Self::summary) always (also after an error).
pub trait Stepper {
    /// The parts this kind steps (summary.json `parts`).
    fn parts(&self) -> Parts;
    /// "cpu" or "gpu".
    fn backend(&self) -> &'static str;
    /// The adapter or thread description.
    fn adapter(&self) -> String;
    /// One line saying what runs (the CLI prints it before the run).
    fn describe(&self) -> String;
    fn cadence(&self) -> Cadence;
    fn end(&self) -> End;
    /// Steps advanced so far and their simulated time.
    fn clock(&self) -> Clock;
    /// "dem", "water" or "coupled" (checkpoint headers).
    fn kind(&self) -> &'static str;
    /// Create the series file(s) in `dir` (and what frames need, when `frames`); `append`: a
    /// resumed run's, opened to append (the driver cut them to their checkpointed length).
    fn open(&mut self, dir: Option<&Path>, frames: bool, append: bool) -> Result<()>;
    /// The files in the output directory this kind appends rows to (checkpoints record their
    /// lengths; a resumed run cuts them back to those and appends).
    fn appended_files(&self) -> Vec<&'static str>;
    /// The steps at which the clock reaches simulated time `t` (s), when the kind knows them
    /// in advance (the DEM's fixed Δt): checkpoint stops. `None`: every step is a stop anyway.
    fn steps_to(&self, _t: f64) -> Option<u64> {
        None
    }
    /// Write everything later steps and outputs read into a checkpoint (after
    /// [`finish`](Self::finish) flushed the files).
    fn save(&mut self, e: &mut Enc) -> Result<()>;
    /// Restore a [`save`](Self::save) of a stepper built from the same case (after
    /// [`open`](Self::open) with `append`); the driver then observes the state again.
    fn load(&mut self, d: &mut Dec) -> Result<()>;
    /// Advance `steps` steps.
    fn advance(&mut self, steps: u64) -> Result<()>;
    /// Look at the state reached (read back what the outputs and checks need); an error
    /// (non-finite state) stops the run before this stop's outputs.
    fn observe(&mut self) -> Result<()>;
    /// Append the series row(s) of the state observed (a no-op without a directory).
    fn series_row(&mut self) -> Result<()>;
    /// Write frame number `index` of the state observed into `dir`.
    fn frame(&mut self, dir: &Path, index: usize) -> Result<()>;
    /// Rewrite the files that describe the state so far (at frame stops and the end).
    fn state_files(&mut self, _dir: &Path) -> Result<()> {
        Ok(())
    }
    /// The kind's blow-up test on the state observed, after its outputs were written.
    fn check(&mut self) -> Result<()> {
        Ok(())
    }
    /// Flush what is buffered (after the last stop of a run that ended well).
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
    /// Fill this kind's sections of `s` (its header is set: steps, times, rows, frames).
    fn summary(&self, s: &mut Summary);
}

/// The outcome of a finished run: what summary.json holds, and where the files went.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub summary: Summary,
    pub out_dir: Option<PathBuf>,
}

/// The stepper for `scene` on `backends`, sized by `length`: DEM for a case without water,
/// water for a case with only water, coupled for a case with both (its `coupling` section);
/// errors name the case file.
pub fn stepper<'a>(scene: &'a Scene, backends: Backends<'a>, length: Length) -> Result<Box<dyn Stepper + 'a>> {
    match &scene.fluid {
        None => Ok(Box::new(DemStepper::on(scene, backends, length)?)),
        Some(spec) if scene.spheres.is_empty() => Ok(Box::new(WaterStepper::new(scene, spec, backends, length)?)),
        Some(_) if scene.coupling.is_some() => Ok(Box::new(CoupledStepper::new(scene, backends, length)?)),
        Some(_) => Err(Error::case(
            &scene.source,
            "coupling",
            "a case with water and spheres is a coupled case and needs a `coupling` section (`{}` takes the defaults)",
        )),
    }
}

/// Run `scene` on `backends` as `opts` says, writing the outputs into `opts.out_dir`
/// ([`stepper`], then [`drive`]).
pub fn run(scene: &Scene, backends: Backends, opts: &RunOptions) -> Result<RunReport> {
    let mut s = stepper(scene, backends, opts.length)?;
    drive(scene, s.as_mut(), opts)
}

/// What the driver has counted so far.
#[derive(Default)]
struct Tally {
    /// The clock of the last state observed without error.
    reached: Clock,
    series_rows: u64,
    frames: u64,
    /// Wall time of the earlier legs of a resumed run, s.
    wall_before: f64,
    /// The last checkpoint written (or resumed from).
    checkpoint: Option<PathBuf>,
}

/// Drive `stepper` to its end, writing into `opts.out_dir` (module doc: the order of one run).
///
/// On an error after the output directory exists, everything already written stays,
/// summary.json is written with `"status": "failed"` and the error's message, and the error is
/// returned. An interruption ([`RunOptions::stop`]) writes a checkpoint, then summary.json
/// with `"status": "interrupted"`, and returns [`Error::Interrupted`].
pub fn drive(scene: &Scene, stepper: &mut dyn Stepper, opts: &RunOptions) -> Result<RunReport> {
    let start = Instant::now();
    if let Some(dir) = &opts.out_dir {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut tally = Tally::default();
    let result = stops(scene, stepper, opts, &mut tally, start).map_err(|e| with_device_lost(e, opts, &tally));
    // The figures of the finished run (from the files just written; `output.figures`).
    let figures = scene.output.figures;
    let result = match (&opts.out_dir, result) {
        (Some(dir), Ok(())) if figures != FiguresWhen::Off => figures_of(dir, None),
        (_, r) => r,
    };
    let mut summary = header(scene, &*stepper, &tally, tally.wall_before + start.elapsed().as_secs_f64());
    stepper.summary(&mut summary);
    if let Err(e) = &result {
        summary.status = match e {
            Error::Interrupted { .. } => "interrupted".into(),
            _ => "failed".into(),
        };
        summary.error = Some(e.to_string());
        summary.failed_at_step = match e {
            Error::BlowUp { step, .. } | Error::Capacity { step, .. } => Some(*step),
            _ => None,
        };
        summary.checkpoint = tally.checkpoint.as_ref().map(|p| p.display().to_string());
    }
    if let Some(dir) = &opts.out_dir {
        let written = summary::write(&dir.join(SUMMARY_FILE), &summary);
        // The run's own error comes first; a failing summary write only matters on success.
        if result.is_ok() {
            written?;
        }
    }
    result?;
    Ok(RunReport { summary, out_dir: opts.out_dir.clone() })
}

/// A GPU error of a run whose device was lost names the loss, the step reached and the last
/// checkpoint to resume from.
fn with_device_lost(e: Error, opts: &RunOptions, tally: &Tally) -> Error {
    let Some(reason) = opts.device_lost.as_ref().and_then(|l| l.lock().ok().and_then(|g| g.clone())) else {
        return e;
    };
    let resume = match (&tally.checkpoint, &opts.out_dir) {
        (Some(c), Some(dir)) => {
            format!("the last checkpoint is {} (resume with `cdema run --resume {}`)", c.display(), dir.display())
        }
        _ => "no checkpoint was written (set output.checkpoint_every to resume runs)".into(),
    };
    Error::Gpu(format!(
        "the GPU failed ({reason}) after step {} (t = {:e} s): {e}; {resume}",
        tally.reached.step, tally.reached.time
    ))
}

/// The driver's own part of a checkpoint: the counts, the next frame and checkpoint times,
/// the appended files' lengths, the wall time so far.
struct DriverState {
    series_rows: u64,
    frames: u64,
    frame_next: Option<f64>,
    checkpoint_next: f64,
    files: Vec<(String, u64)>,
    wall: f64,
}

impl DriverState {
    fn save(&self, e: &mut Enc) {
        e.tag("driver");
        e.u64(self.series_rows);
        e.u64(self.frames);
        e.opt_f64(self.frame_next);
        e.f64(self.checkpoint_next);
        e.u64(self.files.len() as u64);
        for (name, len) in &self.files {
            e.str(name);
            e.u64(*len);
        }
        e.f64(self.wall);
    }
    fn load(d: &mut Dec) -> Result<DriverState> {
        d.tag("driver")?;
        let series_rows = d.u64()?;
        let frames = d.u64()?;
        let frame_next = d.opt_f64()?;
        let checkpoint_next = d.f64()?;
        let n = d.usize()?;
        let mut files = Vec::with_capacity(n.min(64));
        for _ in 0..n {
            files.push((d.str()?, d.u64()?));
        }
        Ok(DriverState { series_rows, frames, frame_next, checkpoint_next, files, wall: d.f64()? })
    }
}

/// The header of a checkpoint of `st` for `scene` run as `opts`.
fn checkpoint_header(scene: &Scene, st: &dyn Stepper, opts: &RunOptions) -> Header {
    let c = st.clock();
    Header {
        crate_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: scene.case_hash,
        // Absolute, so `--resume` finds it from any working directory.
        case_path: std::fs::canonicalize(&scene.source).unwrap_or_else(|_| scene.source.clone()).display().to_string(),
        case_name: scene.name.clone(),
        backend: st.backend().into(),
        adapter: st.adapter(),
        kind: st.kind().into(),
        step: c.step,
        time: c.time,
        length: opts.length.code(),
        write_frames: opts.write_frames,
    }
}

/// The output directory's checkpoint folder.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join(ckpt::CHECKPOINT_DIR)
}

/// Write a checkpoint of the state reached (its outputs written): files flushed, their
/// lengths, the driver's state, the stepper's.
fn write_checkpoint(
    scene: &Scene,
    st: &mut dyn Stepper,
    opts: &RunOptions,
    dir: &Path,
    mut state: DriverState,
) -> Result<PathBuf> {
    st.finish()?;
    for name in st.appended_files() {
        let path = dir.join(name);
        let len = std::fs::metadata(&path).map_err(|e| Error::io(&path, e))?.len();
        state.files.push((name.to_string(), len));
    }
    let mut e = Enc::new();
    checkpoint_header(scene, &*st, opts).save(&mut e);
    state.save(&mut e);
    st.save(&mut e)?;
    ckpt::write_atomic(&checkpoint_dir(dir), st.clock().step, &e.into_bytes())
}

/// Restore a run from `r` into `st` (built for the same case): the header checked, the
/// appended files cut back to their checkpointed lengths and reopened, the state loaded.
fn resume(scene: &Scene, st: &mut dyn Stepper, r: &Resume, dir: Option<&Path>, frames: bool) -> Result<DriverState> {
    let mut d = Dec::new(&r.payload, &r.file);
    let h = Header::load(&mut d)?;
    h.check(&r.file, scene.case_hash, &scene.source, st.backend())?;
    if h.kind != st.kind() {
        return Err(d.corrupt(format!("a {} run's checkpoint for a {} run", h.kind, st.kind())));
    }
    let state = DriverState::load(&mut d)?;
    let dir = dir.ok_or_else(|| Error::Other("a resumed run needs its output directory".into()))?;
    for (name, len) in &state.files {
        let path = dir.join(name);
        let f = std::fs::OpenOptions::new().write(true).open(&path).map_err(|e| Error::io(&path, e))?;
        let have = f.metadata().map_err(|e| Error::io(&path, e))?.len();
        if have < *len {
            return Err(Error::case(
                &path,
                "checkpoint",
                format!(
                    "{have} bytes, shorter than the {len} bytes the checkpoint {} recorded: the run's files were \
                     changed after it; start the run again",
                    r.file.display()
                ),
            ));
        }
        f.set_len(*len).map_err(|e| Error::io(&path, e))?;
    }
    st.open(Some(dir), frames, true)?;
    st.load(&mut d)?;
    d.finish()?;
    Ok(state)
}

/// The signal number of a stop request, or a stand-in for the test's stop step.
fn stop_requested(opts: &RunOptions, at: Clock) -> Option<usize> {
    let sig = opts.stop.as_ref().map_or(0, |s| s.load(Ordering::SeqCst));
    if sig != 0 {
        return Some(sig);
    }
    opts.stop_at_step.filter(|&n| at.step >= n).map(|_| 0)
}

/// The name of signal `sig` (0: the test's stop step).
fn signal_name(sig: usize) -> String {
    match sig {
        0 => "the requested stop step".into(),
        2 => "SIGINT (Ctrl-C)".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// Frame times of a [`Frames::Seconds`] cadence: the next one, advanced by T after each frame
/// it caused (so a long step skips none: the next frame comes at the next step).
struct FrameClock {
    every: f64,
    next: f64,
}

impl FrameClock {
    /// Is a frame due at `t` (before the end)? Moves on to the next frame time when it is.
    fn due(&mut self, t: f64) -> bool {
        if t >= self.next * (1.0 - 1e-12) {
            self.next += self.every;
            true
        } else {
            false
        }
    }
}

/// Is a series row due at step `s` (a stop that is neither the first nor the last)?
fn series_due(c: &Cadence, s: u64) -> bool {
    s.is_multiple_of(c.series_every.max(1))
}

/// Write the figures of run directory `dir` on the CPU renderer (`frame`: the Fig. 5 picture of
/// that frame index, else of the last frame).
fn figures_of(dir: &Path, frame: Option<usize>) -> Result<()> {
    plot::plot_dir(dir, &plot::PlotOptions { frame, renderer: plot::Renderer::Cpu, window: None }).map(|_| ())
}

/// When checkpoints are due: every `every` s of simulated time (`None`: only on a stop
/// request), the next at `next`.
struct CheckpointClock {
    every: Option<f64>,
    next: f64,
}

impl CheckpointClock {
    fn new(every: Option<f64>) -> CheckpointClock {
        let every = every.filter(|t| t.is_finite() && *t > 0.0);
        CheckpointClock { every, next: every.unwrap_or(f64::INFINITY) }
    }
    /// Is one due at `t`?
    fn due(&self, t: f64) -> bool {
        t >= self.next * (1.0 - 1e-12)
    }
    /// Past a checkpoint at `t`: the next is the first multiple of `every` after it.
    fn passed(&mut self, t: f64) {
        while self.next <= t * (1.0 + 1e-12) {
            self.next += self.every.unwrap_or(f64::INFINITY);
        }
    }
}

/// The outputs due at the stop `at` (`last`: the run's end): a series row, a frame, the state
/// files.
#[allow(clippy::too_many_arguments)]
fn stop_outputs(
    st: &mut dyn Stepper,
    cadence: &Cadence,
    frames: Frames,
    seconds: &mut Option<FrameClock>,
    dir: Option<&Path>,
    tally: &mut Tally,
    at: Clock,
    last: bool,
    figures: FiguresWhen,
) -> Result<()> {
    let first = at.step == 0;
    if (first && cadence.series_at_start) || (!first && (last || series_due(cadence, at.step))) {
        st.series_row()?;
        tally.series_rows += 1;
    }
    let frame_due = match frames {
        Frames::Off => false,
        Frames::Steps(n) => first || last || at.step.is_multiple_of(n),
        // Every state of a time cadence is checked, in order (a Seconds stepper stops at
        // every step: see `next_stop`); the last state is a frame whatever its time.
        Frames::Seconds(_) => first || seconds.as_mut().is_some_and(|c| !last && c.due(at.time)) || last,
    };
    if let (Some(d), true) = (dir, frame_due) {
        st.frame(d, tally.frames as usize)?;
        tally.frames += 1;
        if figures == FiguresWhen::Frames {
            figures_of(d, Some(tally.frames as usize - 1))?;
        }
    }
    if let (Some(d), true) = (dir, frame_due || last) {
        st.state_files(d)?;
    }
    Ok(())
}

/// The error of a run stopped by signal `sig` (0: the test's stop step) at `at`.
fn interrupted(sig: usize, at: Clock, tally: &Tally, dir: Option<&Path>) -> Error {
    let saved = match (&tally.checkpoint, dir) {
        (Some(c), Some(d)) => {
            format!("checkpoint {} written; continue with `cdema run --resume {}`", c.display(), d.display())
        }
        _ => "no output directory: nothing written".into(),
    };
    Error::Interrupted {
        what: format!("by {} after step {} (t = {:e} s); {saved}", signal_name(sig), at.step, at.time),
        code: if sig == 0 { 1 } else { 128 + sig as i32 },
    }
}

fn stops(scene: &Scene, st: &mut dyn Stepper, opts: &RunOptions, tally: &mut Tally, start: Instant) -> Result<()> {
    let cadence = st.cadence();
    let end = st.end();
    let dir = opts.out_dir.as_deref();
    let frames = match dir {
        Some(_) if opts.write_frames => cadence.frames,
        _ => Frames::Off,
    };
    let mut seconds = match frames {
        Frames::Seconds(every) => Some(FrameClock { every, next: every }),
        _ => None,
    };
    let mut checkpoints = CheckpointClock::new(opts.checkpoint_every);
    // A resumed run skips the outputs of the stop it resumes at: they were written before
    // its checkpoint.
    let mut resumed = false;
    match &opts.resume {
        Some(r) => {
            let s = resume(scene, st, r, dir, frames != Frames::Off)?;
            tally.series_rows = s.series_rows;
            tally.frames = s.frames;
            tally.wall_before = s.wall;
            tally.checkpoint = Some(r.file.clone());
            if let (Some(c), Some(next)) = (seconds.as_mut(), s.frame_next) {
                c.next = next;
            }
            if checkpoints.every.is_some() {
                checkpoints.next = s.checkpoint_next;
            }
            resumed = true;
        }
        None => st.open(dir, frames != Frames::Off, false)?,
    }
    let series_every = cadence.series_every.max(1);
    let mut progress = Progress::new(end.goal(), opts.progress);
    let mut pacing = Pacing::new();
    loop {
        st.observe()?;
        let at = st.clock();
        tally.reached = at;
        let last = end.reached(at);
        if !resumed {
            stop_outputs(st, &cadence, frames, &mut seconds, dir, tally, at, last, scene.output.figures)?;
        }
        st.check()?;
        progress.update(at.step, at.time);
        if last {
            break;
        }
        let stop = stop_requested(opts, at);
        if let (Some(d), true) = (dir, (!resumed && checkpoints.due(at.time)) || stop.is_some()) {
            checkpoints.passed(at.time);
            let state = DriverState {
                series_rows: tally.series_rows,
                frames: tally.frames,
                frame_next: seconds.as_ref().map(|c| c.next),
                checkpoint_next: checkpoints.next,
                files: Vec::new(),
                wall: tally.wall_before + start.elapsed().as_secs_f64(),
            };
            tally.checkpoint = Some(write_checkpoint(scene, st, opts, d, state)?);
        }
        if let Some(sig) = stop {
            progress.finish();
            return Err(interrupted(sig, at, tally, dir));
        }
        resumed = false;
        let mut to = next_stop(at.step, series_every, frames, end);
        if let Some(n) = checkpoints.every.and_then(|_| st.steps_to(checkpoints.next)) {
            to = to.min(n.max(at.step + 1));
        }
        if let Some(n) = opts.stop_at_step {
            to = to.min(n.max(at.step + 1));
        }
        advance_to(st, at.step, to, &mut progress, &mut pacing, opts.stop.as_deref())?;
        if opts.device_lost.as_ref().is_some_and(|l| l.lock().is_ok_and(|g| g.is_some())) {
            // `drive` names the cause (`with_device_lost`).
            return Err(Error::Gpu("reported during the steps after it; the state they left is not used".into()));
        }
    }
    progress.finish();
    st.finish()
}

/// The step of the next stop after `step`: the next series row, the next frame of a step
/// cadence, the end's step count; a time cadence or a time end stops at every step it cannot
/// place, which only the steppers with per-step rows use (the water: `series_every` = 1).
fn next_stop(step: u64, series_every: u64, frames: Frames, end: End) -> u64 {
    let next_series = (step / series_every + 1).saturating_mul(series_every);
    let next_frame = match frames {
        Frames::Steps(f) if f > 0 => (step / f + 1).saturating_mul(f),
        Frames::Seconds(_) => step + 1,
        _ => u64::MAX,
    };
    let next_end = match end {
        End { steps: Some(n), .. } => n,
        End { time: Some(_), .. } => step + 1,
        _ => u64::MAX,
    };
    next_series.min(next_frame).min(next_end).max(step + 1)
}

/// Chunk sizes for the progress line: about [`progress::MIN_INTERVAL`] of work per call.
///
/// [`progress::MIN_INTERVAL`]: crate::output::progress::MIN_INTERVAL
struct Pacing {
    chunk: u64,
}

impl Pacing {
    fn new() -> Self {
        Pacing { chunk: 16 }
    }
    fn observe(&mut self, steps: u64, took: Duration) {
        let want = MIN_INTERVAL.as_secs_f64();
        let rate = steps as f64 / took.as_secs_f64().max(1e-6);
        // At most ×4 per call, so one fast (asynchronous) call does not make the next huge.
        self.chunk = ((rate * want) as u64).clamp(1, self.chunk.saturating_mul(4));
    }
}

/// Advance from step `from` to `to`: in one call, or in chunks of about [`MIN_INTERVAL`] of
/// work when the progress line is drawn or a stop flag is watched (a set flag ends the
/// advance early, after a whole chunk).
fn advance_to(
    st: &mut dyn Stepper,
    from: u64,
    to: u64,
    progress: &mut Progress,
    pacing: &mut Pacing,
    stop: Option<&AtomicUsize>,
) -> Result<()> {
    if to <= from {
        return Ok(());
    }
    if !progress.enabled() && stop.is_none() {
        return st.advance(to - from);
    }
    let mut s = from;
    while s < to {
        let k = pacing.chunk.min(to - s);
        let t0 = Instant::now();
        st.advance(k)?;
        pacing.observe(k, t0.elapsed());
        s += k;
        let c = st.clock();
        progress.update(c.step, c.time);
        if stop.is_some_and(|f| f.load(Ordering::SeqCst) != 0) {
            break;
        }
    }
    Ok(())
}

/// The driver's part of summary.json (the stepper adds its sections).
fn header(scene: &Scene, st: &dyn Stepper, tally: &Tally, wall_s: f64) -> Summary {
    let steps = tally.reached.step;
    Summary {
        case: CaseInfo { name: scene.name.clone(), path: scene.source.display().to_string() },
        backend: st.backend().to_string(),
        adapter: st.adapter(),
        status: "ok".into(),
        error: None,
        failed_at_step: None,
        parts: st.parts(),
        steps,
        steps_requested: st.end().steps,
        sim_time_s: tally.reached.time,
        wall_time_s: wall_s,
        steps_per_s: if wall_s > 0.0 { steps as f64 / wall_s } else { 0.0 },
        series_rows: tally.series_rows,
        frames: tally.frames,
        checkpoint: None,
        dem: None,
        water: None,
        coupling: None,
    }
}

/// The default output directory for a case: `out/<case name>`.
pub fn default_out_dir(scene: &Scene) -> PathBuf {
    Path::new("out").join(&scene.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_stop_is_the_nearest_output_or_the_end() {
        let steps = |n| End { steps: Some(n), time: None };
        // series every 7, frames every 10, 30 steps
        assert_eq!(next_stop(0, 7, Frames::Steps(10), steps(30)), 7);
        assert_eq!(next_stop(7, 7, Frames::Steps(10), steps(30)), 10);
        assert_eq!(next_stop(28, 7, Frames::Steps(10), steps(30)), 30);
        assert_eq!(next_stop(28, 7, Frames::Off, steps(29)), 29);
        // a time end or a time cadence: every step
        assert_eq!(next_stop(3, 1000, Frames::Off, End { steps: None, time: Some(1.0) }), 4);
        assert_eq!(next_stop(3, 1000, Frames::Seconds(0.1), steps(100)), 4);
    }

    #[test]
    fn end_by_steps_or_time_whichever_first() {
        let e = End { steps: Some(10), time: Some(1.0) };
        assert!(!e.reached(Clock { step: 9, time: 0.5 }));
        assert!(e.reached(Clock { step: 10, time: 0.5 }));
        assert!(e.reached(Clock { step: 3, time: 1.0 - 1e-13 }));
        assert!(!e.reached(Clock { step: 3, time: 1.0 - 1e-9 }));
    }

    /// The time cadence writes at the first state at or past each multiple of T; a step that
    /// jumps over several multiples gets one frame and the next states catch up, one frame
    /// each (the behaviour water runs had before the driver, kept for the same files).
    #[test]
    fn frame_clock_takes_the_first_state_past_each_time() {
        let mut c = FrameClock { every: 0.1, next: 0.1 };
        let due: Vec<bool> = [0.05, 0.1, 0.15, 0.35, 0.36, 0.41].iter().map(|&t| c.due(t)).collect();
        assert_eq!(due, [false, true, false, true, true, true]);
    }
}
