//! The driver: advances a [`Backend`] in chunks that end at the output steps (series rows,
//! frames, the last step), and after each chunk reads one snapshot, writes what is due and
//! checks the run: non-finite state, and the energy balance
//! E_total(t) − E_total(0) ≤ `blowup.energy_growth` × scale (see [`energy_scale`]).
//!
//! Cost outside `backend.advance` is O(output): one snapshot and its sums per chunk, nothing per
//! step (the GPU backend records a whole chunk of steps per call). When the progress line is on,
//! chunks are split further so it can be redrawn about four times a second.
//!
//! Also here: [`compare_snapshots`], the CPU-vs-GPU comparison behind `cdema compare`.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::backend::{Backend, Snapshot};
use crate::dem::energy::{energy_scale, totals, wall_accounts, Energies};
use crate::dem::{flow, wear};
use crate::dem::types::kahan_value;
use crate::error::{Error, Result};
use crate::output::progress::Progress;
use crate::output::series::SeriesWriter;
use crate::output::summary::{self, AbrasionSummary, CaseInfo, Counts, EnergySummary, Summary, TimeStepSummary};
use crate::output::{abrasion, vtk};
use crate::scene::Scene;

/// What to run and where to write it.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory (created when missing); `None` writes nothing.
    pub out_dir: Option<PathBuf>,
    /// Steps to run.
    pub steps: u64,
    /// Show the progress line (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Write VTK frames every `scene.output.frame_every` steps and at the last step.
    pub write_frames: bool,
}

/// The outcome of a finished run: what summary.json holds, and where the files went.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub summary: Summary,
    pub out_dir: Option<PathBuf>,
}

/// Extra series.csv columns: gravel flow, then concrete wear.
fn extra_columns(scene: &Scene) -> Vec<String> {
    let mut c = flow::columns(scene);
    if scene.concrete.is_some() {
        c.extend(["abraded_volume_m3", "concrete_energy_j", "bonds_broken", "spheres_plucked"].map(String::from));
    }
    c
}

/// Values for [`extra_columns`], from this snapshot's flow and wear.
fn extra_values(fl: Option<&flow::Flow>, w: Option<&wear::WearState>) -> Vec<f64> {
    let mut v = fl.map(flow::values).unwrap_or_default();
    if let Some(w) = w {
        v.extend([w.abraded_volume_m3, w.energy_j, w.bonds_broken as f64, w.spheres_plucked as f64]);
    }
    v
}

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

fn write_breaks(path: &Path, scene: &Scene, snap: &Snapshot) -> Result<()> {
    let mut out = String::from("t_s,x_m,y_m,z_m,mode,foundation\n");
    for b in wear::breaks(scene, snap) {
        out.push_str(&format!(
            "{:e},{:e},{:e},{:e},{},{}\n",
            b.time_s, b.position[0], b.position[1], b.position[2], b.mode, b.foundation as u8
        ));
    }
    std::fs::write(path, out).map_err(|e| Error::io(path, e))
}

/// What the run has reached so far; becomes the summary, also when the run fails.
struct Progressed {
    done: u64,
    e0: Energies,
    scale: f64,
    last: Energies,
    contacts_max: u64,
    last_snap_counts: (u64, u32, u32),
    series_rows: u64,
    frames: Vec<(f64, String)>,
    flow: Option<flow::Flow>,
    wear: Option<AbrasionSummary>,
}

/// Run `opts.steps` steps of `scene` on `backend`, writing the outputs into `opts.out_dir`.
///
/// On an error after the output directory exists, everything already written stays,
/// summary.json is written with `"status": "failed"` and the error's message, and the error is
/// returned.
pub fn run(scene: &Scene, backend: &mut dyn Backend, opts: &RunOptions) -> Result<RunReport> {
    let start = Instant::now();
    if let Some(dir) = &opts.out_dir {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut p = Progressed {
        done: 0,
        e0: Energies::default(),
        scale: 0.0,
        last: Energies::default(),
        contacts_max: 0,
        last_snap_counts: (0, 0, 0),
        series_rows: 0,
        flow: None,
        wear: None,
        frames: Vec::new(),
    };
    let result = drive(scene, backend, opts, &mut p);
    let mut summary = make_summary(scene, &*backend, opts, &p, start.elapsed());
    if let Err(e) = &result {
        summary.status = "failed".into();
        summary.error = Some(e.to_string());
        summary.failed_at_step = match e {
            Error::BlowUp { step, .. } | Error::Capacity { step, .. } => Some(*step),
            _ => None,
        };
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

fn drive(scene: &Scene, backend: &mut dyn Backend, opts: &RunOptions, p: &mut Progressed) -> Result<()> {
    let dt = scene.time.dt;
    let n = opts.steps;
    let series_every = scene.output.series_every.max(1);
    let frame_every = match &opts.out_dir {
        Some(_) if opts.write_frames => scene.output.frame_every,
        _ => 0,
    };
    let mut series = match &opts.out_dir {
        Some(dir) => Some(SeriesWriter::create(&dir.join(SERIES_FILE), &extra_columns(scene))?),
        None => None,
    };
    let frames_dir = opts.out_dir.as_ref().map(|d| d.join(FRAMES_DIR));
    if let (Some(fd), true) = (&frames_dir, frame_every > 0) {
        std::fs::create_dir_all(fd).map_err(|e| Error::io(fd, e))?;
    }
    let mut progress = Progress::new(n, opts.progress);
    let mut pacing = Pacing::new();

    // Step 0.
    let snap = backend.snapshot()?;
    check_finite(&snap, 0)?;
    p.e0 = totals(scene, &snap);
    p.scale = energy_scale(scene, &snap);
    let limit = scene.blowup.energy_growth * p.scale;
    let mut done = 0u64;
    // The initial bed, for the abrasion-depth map.
    let snap0 = scene.concrete.as_ref().map(|_| snap.clone());
    let mut snap = snap;
    loop {
        let e = totals(scene, &snap);
        let balance = e.total() - p.e0.total();
        p.done = done;
        p.last = e;
        p.contacts_max = p.contacts_max.max(e.contacts);
        p.last_snap_counts = (snap.rebuilds, snap.max_contacts, snap.max_neighbors);
        // Gravel flow and concrete wear of this snapshot, once, for the series, frames and summary.
        p.flow = flow::counts_anything(scene).then(|| flow::flow(scene, &snap));
        let worn = wear::state(scene, &snap);
        p.wear = worn.as_ref().map(|w| AbrasionSummary {
            volume_m3: w.abraded_volume_m3,
            energy_j: w.energy_j,
            bonds_broken: w.bonds_broken,
            spheres_plucked: w.spheres_plucked,
            max_depth_m: p.wear.as_ref().map_or(0.0, |a| a.max_depth_m),
            mean_depth_m: p.wear.as_ref().map_or(0.0, |a| a.mean_depth_m),
        });
        let t = done as f64 * dt;
        if done.is_multiple_of(series_every) || done == n {
            if let Some(w) = &mut series {
                w.row(t, done, &e, balance, &extra_values(p.flow.as_ref(), worn.as_ref()))?;
            }
            p.series_rows += 1;
        }
        if let (Some(fd), Some(dir)) = (&frames_dir, &opts.out_dir) {
            // Every `frame_every` steps and the last state (whatever its step).
            if frame_every > 0 && (done.is_multiple_of(frame_every) || done == n) {
                let name = vtk::frame_name(p.frames.len());
                vtk::write_frame_with(&fd.join(&name), &snap, t, worn.as_ref().map(|w| w.gamma.as_slice()))?;
                p.frames.push((t, format!("{FRAMES_DIR}/{name}")));
                vtk::write_pvd(&dir.join(PVD_FILE), &p.frames)?;
            }
        }
        if let (Some(dir), true) = (&opts.out_dir, scene.concrete.is_some() && (done == n || (frame_every > 0 && done.is_multiple_of(frame_every)))) {
            write_breaks(&dir.join(BREAKS_FILE), scene, &snap)?;
            if let (Some(w), Some(s0)) = (&worn, &snap0) {
                let map = abrasion::depth_map(scene, s0, &snap, &w.gamma, &w.plucked);
                map.write_csv(&dir.join(DEPTH_CSV))?;
                map.write_svg(&dir.join(DEPTH_SVG))?;
                if let Some(a) = &mut p.wear {
                    a.max_depth_m = map.max;
                    a.mean_depth_m = map.mean;
                }
            }
        }
        if balance > limit {
            return Err(Error::BlowUp {
                step: done,
                sphere: fastest_sphere(&snap),
                what: format!(
                    "energy grew by {balance:.3e} J since step 0, {:.3} of the energy scale \
                     {:.3e} J (limit blowup.energy_growth = {}); try a smaller time step",
                    balance / p.scale,
                    p.scale,
                    scene.blowup.energy_growth
                ),
            });
        }
        progress.update(done, t);
        if done >= n {
            break;
        }
        let next_series = (done / series_every + 1).saturating_mul(series_every);
        let next_frame = match frame_every {
            0 => u64::MAX,
            f => (done / f + 1).saturating_mul(f),
        };
        let target = next_series.min(next_frame).min(n);
        advance_to(backend, done, target, dt, &mut progress, &mut pacing)?;
        done = target;
        snap = backend.snapshot()?;
        check_finite(&snap, done)?;
    }
    progress.finish();
    Ok(())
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
        let want = crate::output::progress::MIN_INTERVAL.as_secs_f64();
        let rate = steps as f64 / took.as_secs_f64().max(1e-6);
        // At most ×4 per call, so one fast (asynchronous) call does not make the next huge.
        self.chunk = ((rate * want) as u64).clamp(1, self.chunk.saturating_mul(4));
    }
}

fn advance_to(
    backend: &mut dyn Backend,
    from: u64,
    to: u64,
    dt: f64,
    progress: &mut Progress,
    pacing: &mut Pacing,
) -> Result<()> {
    if to <= from {
        return Ok(());
    }
    if !progress.enabled() {
        return backend.advance(to - from);
    }
    let mut s = from;
    while s < to {
        let k = pacing.chunk.min(to - s);
        let t0 = Instant::now();
        backend.advance(k)?;
        pacing.observe(k, t0.elapsed());
        s += k;
        progress.update(s, s as f64 * dt);
    }
    Ok(())
}

fn finite4(v: &[f32; 4], n: usize) -> bool {
    v[..n].iter().all(|x| x.is_finite())
}

/// `Err(BlowUp)` naming the first sphere with a non-finite value (its own state, its energy
/// account, or its body's state).
pub fn check_finite(snap: &Snapshot, step: u64) -> Result<()> {
    let mut first: Option<(u32, String)> = None;
    let mut note = |i: u32, what: String| {
        if first.as_ref().is_none_or(|(j, _)| i < *j) {
            first = Some((i, what));
        }
    };
    for (i, s) in snap.spheres.iter().enumerate() {
        let bad = if !finite4(&s.pos_r, 4) {
            Some("position or radius")
        } else if !finite4(&s.vel_m, 3) {
            Some("velocity")
        } else if !finite4(&s.omega, 3) {
            Some("angular velocity")
        } else {
            None
        };
        if let Some(b) = bad {
            note(i as u32, format!("non-finite {b}"));
            break;
        }
    }
    for (i, e) in snap.energy.iter().enumerate() {
        if !(e.acc[0].is_finite() && e.acc[1].is_finite() && e.elastic.is_finite()) {
            note(i as u32, "non-finite energy account".into());
            break;
        }
    }
    for (k, b) in snap.bodies.iter().enumerate() {
        let ok = finite4(&b.pos_mass, 3) && finite4(&b.quat, 4) && finite4(&b.vel, 3) && finite4(&b.omega, 3);
        if !ok {
            note(b.members[0], format!("non-finite state of body {k}"));
            break;
        }
    }
    match first {
        None => Ok(()),
        Some((i, what)) => Err(Error::BlowUp { step, sphere: Some(i), what }),
    }
}

/// The sphere with the largest speed (the usual suspect of an energy blow-up).
pub fn fastest_sphere(snap: &Snapshot) -> Option<u32> {
    let mut best: Option<(u32, f32)> = None;
    for (i, s) in snap.spheres.iter().enumerate() {
        let v2 = s.vel_m[0] * s.vel_m[0] + s.vel_m[1] * s.vel_m[1] + s.vel_m[2] * s.vel_m[2];
        if best.is_none_or(|(_, b)| v2 > b) {
            best = Some((i as u32, v2));
        }
    }
    best.map(|(i, _)| i)
}

fn make_summary(
    scene: &Scene,
    backend: &dyn Backend,
    opts: &RunOptions,
    p: &Progressed,
    wall: Duration,
) -> Summary {
    let wall_s = wall.as_secs_f64();
    let rate = if wall_s > 0.0 { p.done as f64 / wall_s } else { 0.0 };
    let mut timings = BTreeMap::new();
    for (name, s) in backend.timings() {
        *timings.entry(name).or_insert(0.0) += s;
    }
    let balance = p.last.total() - p.e0.total();
    // `+ 0.0` turns the −0 of empty sums into 0.
    let last = Energies {
        kinetic: p.last.kinetic + 0.0,
        potential: p.last.potential + 0.0,
        elastic: p.last.elastic + 0.0,
        dissipated: p.last.dissipated + 0.0,
        contact_work: p.last.contact_work + 0.0,
        walls: p.last.walls + 0.0,
        bonds: p.last.bonds + 0.0,
        contacts: p.last.contacts,
        inflow: p.last.inflow + 0.0,
        outflow: p.last.outflow + 0.0,
    };
    Summary {
        case: CaseInfo { name: scene.name.clone(), path: scene.source.display().to_string() },
        backend: backend.kind().to_string(),
        adapter: backend.adapter(),
        status: "ok".into(),
        error: None,
        failed_at_step: None,
        steps: p.done,
        steps_requested: opts.steps,
        dt_s: scene.time.dt,
        sim_time_s: p.done as f64 * scene.time.dt,
        wall_time_s: wall_s,
        steps_per_s: rate,
        sphere_steps_per_s: rate * scene.spheres.len() as f64,
        energy_j: EnergySummary {
            kinetic: last.kinetic,
            potential: last.potential,
            elastic: last.elastic,
            dissipated: last.dissipated,
            contact_work: last.contact_work,
            walls: last.walls,
            initial_total: p.e0.total(),
            balance_error: balance,
            balance_relative: if p.scale > 0.0 { balance / p.scale } else { 0.0 },
            scale: p.scale,
        },
        counts: Counts {
            spheres: scene.spheres.len() as u64,
            bodies: scene.bodies.len() as u64,
            walls: scene.walls.len() as u64,
            contacts_final: p.last.contacts,
            contacts_max: p.contacts_max,
            contacts_max_per_sphere: p.last_snap_counts.1,
            rebuilds: p.last_snap_counts.0,
            max_neighbors: p.last_snap_counts.2,
            series_rows: p.series_rows,
            frames: p.frames.len() as u64,
        },
        timings_s: timings,
        gravel: p.flow.clone(),
        abrasion: p.wear.clone(),
        time_step: TimeStepSummary {
            dt_s: scene.time.dt,
            auto: scene.time.auto,
            contact_time_min_s: scene.time.contact_time_min,
            dt_stable_s: scene.time.dt_stable,
            steps_per_contact: scene.time.steps_per_contact,
        },
    }
}

/// The default output directory for a case: `out/<case name>`.
pub fn default_out_dir(scene: &Scene) -> PathBuf {
    Path::new("out").join(&scene.name)
}

// ---------------------------------------------------------------------------------------------
// CPU vs GPU comparison

// Tolerances of `cdema compare` (tuning record, `tests/gpu_vs_cpu_pour.rs`, lavapipe vs the
// CPU path, 1000-sphere pour): the two backends start bit-identical and differ by one-ulp
// rounding (fused multiply-adds, sqrt) that collisions amplify, about ×500 per 1000 steps once
// the pour is in contact: after 1000 steps max |Δx| = 7e-6 r_min, max |Δv| = 6e-6 v_max,
// max |Δω| = 1e-4 of the ω scale; after 2000 steps 3.8e-3 r_min, 6.6e-3 v_max (RMS 3.7e-4)
// and 1.1e-2 of the ω scale, one contact of 48 differs (a pair a rounding away from
// touching), and the energy accounts agree to 7e-6 of the contact work. The bounds below
// hold 2000 steps of that pour with margins of 2 (contacts), 2.6 (x), 4.5 (ω) and 7.6 (v);
// longer runs of chaotic scenes are compared by their energies.

/// Position tolerance, as a fraction of the smallest radius.
pub const POS_TOL_REL_RMIN: f64 = 1e-2;
/// Velocity tolerance, as a fraction of the largest speed (a sphere mid-collision changes
/// speed by O(1) of v_max within ~20 steps, so a rounding-level shift of its contact time shows
/// up here first).
pub const VEL_TOL_REL_VMAX: f64 = 5e-2;
/// Angular-velocity tolerance, as a fraction of max(largest |ω|, largest speed / smallest
/// radius): stick–slip switches amplify rounding in ω more than in v.
pub const OMEGA_TOL_REL: f64 = 5e-2;
/// Energy tolerance: per-sphere and per-wall accounts as a fraction of the total contact work,
/// system energies as a fraction of max(energy scale, |contact work|).
pub const ENERGY_TOL_REL: f64 = 1e-2;
/// Total contact count: allowed difference as a fraction of the larger total, at least
/// `CONTACT_TOTAL_TOL_MIN` (pairs a rounding away from touching).
pub const CONTACT_TOTAL_TOL_REL: f64 = 0.01;
pub const CONTACT_TOTAL_TOL_MIN: f64 = 2.0;

/// One compared quantity.
#[derive(Clone, Debug)]
pub struct CompareRow {
    pub field: String,
    /// Unit of the differences ("m", "m/s", …).
    pub unit: &'static str,
    /// Largest absolute difference (vector fields: Euclidean norm per sphere).
    pub max_abs: f64,
    /// Root mean square of the differences.
    pub rms: f64,
    /// Allowed `max_abs`; `None` for rows shown for information only.
    pub tol: Option<f64>,
    /// How the tolerance was derived, e.g. "1e-3·r_min".
    pub tol_rule: String,
}

impl CompareRow {
    pub fn pass(&self) -> bool {
        match self.tol {
            Some(t) => self.max_abs <= t,
            None => true,
        }
    }
}

/// Field-by-field differences between two snapshots of the same scene.
#[derive(Clone, Debug, Default)]
pub struct CompareReport {
    pub rows: Vec<CompareRow>,
}

impl CompareReport {
    /// True when every row is within its tolerance.
    pub fn pass(&self) -> bool {
        self.rows.iter().all(CompareRow::pass)
    }
    pub fn row(&self, field: &str) -> Option<&CompareRow> {
        self.rows.iter().find(|r| r.field == field)
    }
}

impl fmt::Display for CompareReport {
    /// A table: field, max |Δ|, RMS Δ, tolerance and its rule, verdict.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<28} {:>11} {:>11} {:>11}  {:<30} result",
            "field", "max |Δ|", "rms Δ", "tolerance", "rule"
        )?;
        for r in &self.rows {
            let tol = match r.tol {
                Some(t) => format!("{t:.3e}"),
                None => "-".into(),
            };
            let verdict = match (r.tol, r.pass()) {
                (None, _) => "info",
                (_, true) => "ok",
                (_, false) => "FAIL",
            };
            writeln!(
                f,
                "{:<28} {:>11.3e} {:>11.3e} {:>11}  {:<30} {verdict}",
                format!("{} [{}]", r.field, r.unit),
                r.max_abs,
                r.rms,
                tol,
                r.tol_rule
            )?;
        }
        Ok(())
    }
}

fn diff_stats(d: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut max, mut sq, mut n) = (0.0f64, 0.0f64, 0usize);
    for x in d {
        // NaN differences count as infinitely large.
        let x = if x.is_nan() { f64::INFINITY } else { x.abs() };
        max = max.max(x);
        sq += x * x;
        n += 1;
    }
    (max, if n > 0 { (sq / n as f64).sqrt() } else { 0.0 })
}

fn norm3_diff(a: &[f32; 4], b: &[f32; 4]) -> f64 {
    (0..3).map(|k| (a[k] as f64 - b[k] as f64).powi(2)).sum::<f64>().sqrt()
}

fn norm3(a: &[f32; 4]) -> f64 {
    (0..3).map(|k| (a[k] as f64).powi(2)).sum::<f64>().sqrt()
}

fn total_contacts(c: u32) -> u32 {
    (c & 0xffff) + (c >> 16)
}

/// Compare two snapshots of `scene` (typically CPU `a` and GPU `b` after the same steps).
pub fn compare_snapshots(scene: &Scene, a: &Snapshot, b: &Snapshot) -> CompareReport {
    let mut rows = Vec::new();
    let mut push = |field: &str, unit: &'static str, (max_abs, rms): (f64, f64), tol: Option<f64>, rule: String| {
        rows.push(CompareRow { field: field.into(), unit, max_abs, rms, tol, tol_rule: rule });
    };
    let step_d = a.step.abs_diff(b.step) as f64;
    push("step", "steps", (step_d, step_d), Some(0.0), "equal".into());
    let shape_ok = a.spheres.len() == b.spheres.len()
        && a.energy.len() == b.energy.len()
        && a.bodies.len() == b.bodies.len()
        && a.wall_hist.len() == b.wall_hist.len();
    if !shape_ok {
        let d = a.spheres.len().abs_diff(b.spheres.len()) as f64;
        push("array lengths", "items", (d.max(1.0), d.max(1.0)), Some(0.0), "equal".into());
        return CompareReport { rows };
    }

    let r_min = scene.min_radius();
    let r_min = if r_min.is_finite() && r_min > 0.0 { r_min } else { 1.0 };
    let v_max = a.spheres.iter().chain(&b.spheres).map(|s| norm3(&s.vel_m)).fold(0.0, f64::max);
    let w_max = a.spheres.iter().chain(&b.spheres).map(|s| norm3(&s.omega)).fold(0.0, f64::max);
    let ea = totals(scene, a);
    let eb = totals(scene, b);
    let work = ea.contact_work.abs().max(eb.contact_work.abs());
    let e_scale = energy_scale(scene, a).max(work);

    let pairs = || a.spheres.iter().zip(&b.spheres);
    push(
        "position",
        "m",
        diff_stats(pairs().map(|(x, y)| {
            let (a, b) = (x.position(), y.position());
            (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
        })),
        Some(POS_TOL_REL_RMIN * r_min),
        format!("{POS_TOL_REL_RMIN:e}·r_min"),
    );
    push(
        "velocity",
        "m/s",
        diff_stats(pairs().map(|(x, y)| norm3_diff(&x.vel_m, &y.vel_m))),
        Some(VEL_TOL_REL_VMAX * v_max),
        format!("{VEL_TOL_REL_VMAX:e}·v_max"),
    );
    push(
        "angular velocity",
        "rad/s",
        diff_stats(pairs().map(|(x, y)| norm3_diff(&x.omega, &y.omega))),
        Some(OMEGA_TOL_REL * w_max.max(v_max / r_min)),
        format!("{OMEGA_TOL_REL:e}·max(ω_max, v_max/r_min)"),
    );
    let epairs = || a.energy.iter().zip(&b.energy);
    push(
        "sphere energy account",
        "J",
        diff_stats(epairs().map(|(x, y)| kahan_value(x.acc) - kahan_value(y.acc))),
        Some(ENERGY_TOL_REL * work),
        format!("{ENERGY_TOL_REL:e}·|contact work|"),
    );
    push(
        "sphere elastic share",
        "J",
        diff_stats(epairs().map(|(x, y)| x.elastic as f64 - y.elastic as f64)),
        Some(ENERGY_TOL_REL * work),
        format!("{ENERGY_TOL_REL:e}·|contact work|"),
    );
    let wa = wall_accounts(scene, a);
    let wb = wall_accounts(scene, b);
    if !wa.is_empty() {
        push(
            "wall energy account",
            "J",
            diff_stats(wa.iter().zip(&wb).map(|(x, y)| x - y)),
            Some(ENERGY_TOL_REL * work),
            format!("{ENERGY_TOL_REL:e}·|contact work|"),
        );
    }
    push(
        "contacts per sphere",
        "count",
        diff_stats(epairs().map(|(x, y)| total_contacts(x.contacts) as f64 - total_contacts(y.contacts) as f64)),
        None,
        "shown only".into(),
    );
    let cd = ea.contacts.abs_diff(eb.contacts) as f64;
    push(
        "contacts total",
        "count",
        (cd, cd),
        Some((CONTACT_TOTAL_TOL_REL * ea.contacts.max(eb.contacts) as f64).floor().max(CONTACT_TOTAL_TOL_MIN)),
        format!("max({CONTACT_TOTAL_TOL_REL:e}·total, {CONTACT_TOTAL_TOL_MIN})"),
    );
    let sys = [
        ("kinetic energy", ea.kinetic, eb.kinetic),
        ("potential energy", ea.potential, eb.potential),
        ("elastic energy", ea.elastic, eb.elastic),
        ("dissipated energy", ea.dissipated, eb.dissipated),
        ("contact work", ea.contact_work, eb.contact_work),
    ];
    for (name, x, y) in sys {
        let d = (x - y).abs();
        push(name, "J", diff_stats(std::iter::once(d)), Some(ENERGY_TOL_REL * e_scale), format!("{ENERGY_TOL_REL:e}·max(scale, |work|)"));
    }
    CompareReport { rows }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::cpu::CpuBackend;

    /// Eight spheres falling onto a floor (the CLI tests' tiny case).
    const CASE: &str = r#"{
      "name": "sim_unit",
      "domain": { "min": [0, 0, 0], "max": [0.04, 0.04, 0.06] },
      "time": { "dt": "auto", "steps": 300 },
      "materials": [ { "name": "glass", "density": 2500 } ],
      "default_contact": { "model": "linear", "k_n": 1e4, "restitution": 0.5, "friction": 0.3 },
      "generators": [
        { "kind": "lattice", "min": [0.01, 0.01, 0.006], "max": [0.03, 0.03, 0.03],
          "spacing": 0.02, "radius": 0.005, "material": "glass", "velocity": [0, 0, -0.5] }
      ],
      "walls": [ { "kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "glass" } ],
      "output": { "frame_every": 0, "series_every": 7 }
    }"#;

    fn scene() -> Scene {
        crate::case::parse_str(CASE, Path::new("sim_unit.json")).unwrap()
    }

    fn snapshot_after(scene: &Scene, threads: usize, steps: u64) -> Snapshot {
        let mut b = CpuBackend::new(scene, threads).unwrap();
        b.advance(steps).unwrap();
        b.snapshot().unwrap()
    }

    #[test]
    fn run_without_output_dir_reports() {
        let scene = scene();
        let mut b = CpuBackend::new(&scene, 1).unwrap();
        let opts = RunOptions { out_dir: None, steps: 300, progress: false, write_frames: true };
        let r = run(&scene, &mut b, &opts).unwrap();
        let s = &r.summary;
        assert_eq!(s.status, "ok");
        assert_eq!(s.steps, 300);
        // Rows at 0, 7, …, 294 and the last step.
        assert_eq!(s.counts.series_rows, 300 / 7 + 2);
        assert_eq!(s.counts.frames, 0);
        assert!(s.counts.contacts_max > 0);
        assert!(s.energy_j.balance_relative.abs() < scene.blowup.energy_growth);
    }

    /// Same backend, thread counts 1 and 2: bit-identical (lib.rs "Determinism"), so every
    /// difference is zero and the comparison passes.
    #[test]
    fn compare_identical_runs_pass() {
        let scene = scene();
        let a = snapshot_after(&scene, 1, 300);
        let b = snapshot_after(&scene, 2, 300);
        let r = compare_snapshots(&scene, &a, &b);
        assert!(r.pass(), "{r}");
        for row in &r.rows {
            assert_eq!(row.max_abs, 0.0, "{r}");
        }
        assert!(r.row("contacts total").is_some());
        assert!(format!("{r}").contains("position [m]"));
    }

    #[test]
    fn compare_catches_each_field() {
        let scene = scene();
        let a = snapshot_after(&scene, 1, 300);
        let r_min = scene.min_radius() as f32;

        let mut b = a.clone();
        b.spheres[3].pos_r[1] += 2.0 * POS_TOL_REL_RMIN as f32 * r_min;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.pass() && !r.row("position").unwrap().pass(), "{r}");

        let mut b = a.clone();
        b.spheres[5].vel_m[2] = f32::NAN;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.row("velocity").unwrap().pass(), "NaN must fail: {r}");

        let mut b = a.clone();
        let work: f64 = totals(&scene, &a).contact_work;
        assert!(work > 0.0);
        b.energy[0].acc[0] += (0.05 * work) as f32;
        let r = compare_snapshots(&scene, &a, &b);
        assert!(!r.row("sphere energy account").unwrap().pass(), "{r}");

        let mut b = a.clone();
        b.step += 1;
        assert!(!compare_snapshots(&scene, &a, &b).pass());

        let mut b = a.clone();
        b.spheres.pop();
        assert!(!compare_snapshots(&scene, &a, &b).pass());
    }

    #[test]
    fn non_finite_names_first_sphere() {
        let scene = scene();
        let mut s = snapshot_after(&scene, 1, 10);
        assert!(check_finite(&s, 10).is_ok());
        s.spheres[6].omega[1] = f32::INFINITY;
        s.energy[4].elastic = f32::NAN;
        match check_finite(&s, 10) {
            Err(Error::BlowUp { step: 10, sphere: Some(4), what }) => assert!(what.contains("energy")),
            other => panic!("{other:?}"),
        }
    }
}
