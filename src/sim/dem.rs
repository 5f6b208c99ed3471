//! A DEM run: what the driver's calls do for a [`Backend`] ([`DemStepper`]), and the DEM's
//! outputs apart from the backend ([`DemRecord`], for any stepper that steps a DEM part).
//!
//! At each stop: one snapshot and its sums (energies, gravel flow, concrete wear); rows of
//! series.csv; `.vtp` frames in `frames/` listed in frames.pvd; breaks.csv and the
//! abrasion-depth map (concrete); the checks: non-finite state (on the snapshot, before the
//! outputs), the energy balance E_total(t) − E_total(0) ≤ `blowup.energy_growth` × scale
//! (see [`energy_scale`]) and the contacts' dissipated energy no more than
//! `blowup.dissipation_drop` × scale below its largest value so far (after the outputs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{Backends, Cadence, Clock, End, Frames, Length, Stepper};
use super::{BREAKS_FILE, DEPTH_CSV, DEPTH_SVG, FRAMES_DIR, PVD_FILE, SERIES_FILE};
use crate::backend::{Backend, Snapshot};
use crate::checkpoint::{Dec, Enc};
use crate::dem::cpu::CpuBackend;
use crate::dem::energy::{energy_scale, totals, Energies};
use crate::dem::gpu::GpuBackend;
use crate::dem::{flow, wear};
use crate::error::{Error, Result};
use crate::output::series::SeriesWriter;
use crate::output::tracks::{TracksWriter, TRACKS_FILE};
use crate::output::summary::{AbrasionSummary, Counts, DemSummary, EnergySummary, Parts, Summary, TimeStepSummary};
use crate::output::abrasion_rate::{self, RateProfile};
use crate::output::{abrasion, vtk};
use crate::scene::Scene;

/// Steps of `scene` that reach simulated time `t` (s): ceil(t / Δt), a whole number of steps
/// exactly when t is one (rounding tolerated).
pub fn steps_until(scene: &Scene, t: f64) -> u64 {
    let n = t / scene.time.dt;
    (n - n.abs() * 1e-12).ceil().max(0.0) as u64
}

/// Steps of a DEM run of `length`.
pub fn steps_of(scene: &Scene, length: Length) -> u64 {
    match length {
        Length::Case => scene.steps,
        Length::Steps(n) => n,
        Length::Until(t) => steps_until(scene, t),
    }
}

/// A DEM-only run on a [`Backend`].
pub struct DemStepper<'a> {
    scene: &'a Scene,
    backend: Box<dyn Backend + 'a>,
    /// Steps to run, steps advanced.
    steps: u64,
    done: u64,
    rec: DemRecord,
}

impl<'a> DemStepper<'a> {
    /// `length` of `scene` on `backend` (built by the caller: a test's, or [`Self::on`]).
    pub fn new(scene: &'a Scene, backend: Box<dyn Backend + 'a>, length: Length) -> DemStepper<'a> {
        DemStepper { scene, backend, steps: steps_of(scene, length), done: 0, rec: DemRecord::new(scene) }
    }
    /// The backend of `backends`: the GPU one with a context, else the CPU on its threads.
    pub fn on(scene: &'a Scene, backends: Backends<'a>, length: Length) -> Result<DemStepper<'a>> {
        let backend: Box<dyn Backend + 'a> = match backends.gpu {
            Some(ctx) => Box::new(GpuBackend::new(ctx, scene)?),
            None => Box::new(CpuBackend::new(scene, backends.threads)?),
        };
        Ok(DemStepper::new(scene, backend, length))
    }
    fn time(&self) -> f64 {
        self.done as f64 * self.scene.time.dt
    }
}

impl Stepper for DemStepper<'_> {
    fn parts(&self) -> Parts {
        Parts { dem: true, fluid: false }
    }
    fn backend(&self) -> &'static str {
        self.backend.kind()
    }
    fn adapter(&self) -> String {
        self.backend.adapter()
    }
    fn describe(&self) -> String {
        format!(
            "{} ({} spheres, {} steps of {:.3e} s) on {}: {}",
            self.scene.name,
            self.scene.spheres.len(),
            self.steps,
            self.scene.time.dt,
            self.backend.kind(),
            self.backend.adapter()
        )
    }
    fn cadence(&self) -> Cadence {
        DemRecord::cadence(self.scene)
    }
    fn end(&self) -> End {
        End { steps: Some(self.steps), time: None }
    }
    fn clock(&self) -> Clock {
        Clock { step: self.done, time: self.time() }
    }
    fn kind(&self) -> &'static str {
        "dem"
    }
    fn open(&mut self, dir: Option<&Path>, frames: bool, append: bool) -> Result<()> {
        self.rec.open(self.scene, dir, frames, append)
    }
    fn appended_files(&self) -> Vec<&'static str> {
        DemRecord::appended_files(self.scene)
    }
    fn steps_to(&self, t: f64) -> Option<u64> {
        Some(steps_until(self.scene, t))
    }
    fn save(&mut self, e: &mut Enc) -> Result<()> {
        e.tag("stepper.dem");
        e.u64(self.done);
        self.backend.save_state(e)?;
        self.rec.save(e);
        Ok(())
    }
    fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("stepper.dem")?;
        self.done = d.u64()?;
        self.backend.load_state(d)?;
        self.rec.load(d)
    }
    fn advance(&mut self, steps: u64) -> Result<()> {
        self.backend.advance(steps)?;
        self.done += steps;
        Ok(())
    }
    fn observe(&mut self) -> Result<()> {
        let snap = self.backend.snapshot()?;
        self.rec.observe(self.scene, snap, self.done)
    }
    fn series_row(&mut self) -> Result<()> {
        self.rec.series_row(self.time())
    }
    fn frame(&mut self, dir: &Path, index: usize) -> Result<()> {
        self.rec.frame(dir, index, self.time()).map(|_| ())
    }
    fn state_files(&mut self, dir: &Path) -> Result<()> {
        self.rec.state_files(self.scene, dir)
    }
    fn check(&mut self) -> Result<()> {
        self.rec.check(self.scene)
    }
    fn summary(&self, s: &mut Summary) {
        s.dem = Some(self.rec.summary(self.scene, &*self.backend, s.steps_per_s, s.series_rows, s.frames));
    }
}

/// Whether the scene writes the abrasion rate per sediment volume passed (the paper's Fig. 7):
/// concrete and at least one passage plane (the first counts V(x₀)).
fn has_rate(scene: &Scene) -> bool {
    scene.concrete.is_some() && !scene.passages.is_empty()
}

/// The Fig. 7 profile of the depth `map` at time `t` (s): along the centre of the concrete's y
/// extent, with the net volume through `passages[0]` of `fl`.
fn rate_profile(scene: &Scene, map: &abrasion::DepthMap, fl: Option<&flow::Flow>, t: f64) -> Option<RateProfile> {
    let c = scene.concrete.as_ref()?;
    let volume = fl?.passages.first()?.net_m3;
    let y_c = 0.5 * (c.map_min[1] + c.map_max[1]);
    Some(abrasion_rate::centre_profile(map, y_c, volume, scene.beta, t))
}

/// Extra series.csv columns: gravel flow, then concrete wear (and the Fig. 7 centre-line
/// depth and rate with a passage), then (runs with external loads: coupled runs) the external
/// work.
fn extra_columns(scene: &Scene, external: bool) -> Vec<String> {
    let mut c = flow::columns(scene);
    if scene.concrete.is_some() {
        c.extend(["abraded_volume_m3", "concrete_energy_j", "bonds_broken", "spheres_plucked"].map(String::from));
    }
    if has_rate(scene) {
        c.extend(abrasion_rate::SERIES_COLUMNS.map(String::from));
    }
    if external {
        c.push("external_work_j".into());
    }
    c
}

/// Values for [`extra_columns`], from this snapshot's flow, wear, Fig. 7 profile (mean depth
/// and its rate, NaN while nothing has passed x₀) and external work.
fn extra_values(
    fl: Option<&flow::Flow>,
    w: Option<&wear::WearState>,
    rate: Option<&RateProfile>,
    external: Option<f64>,
) -> Vec<f64> {
    let mut v = fl.map(flow::values).unwrap_or_default();
    if let Some(w) = w {
        v.extend([w.abraded_volume_m3, w.energy_j, w.bonds_broken as f64, w.spheres_plucked as f64]);
    }
    if let Some(p) = rate {
        let d = p.mean_depth();
        v.extend([d, p.rate(d).unwrap_or(f64::NAN)]);
    }
    v.extend(external);
    v
}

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

/// The DEM's outputs and checks, fed one snapshot per stop: its state at step 0 (energy, scale,
/// the initial bed), the stop observed last, and what the run reached (the summary's section).
///
/// A run with external loads on the bodies (a coupled run: the hydrodynamic force) is made
/// with [`DemRecord::with_external_work`] and given the loads' work since t = 0 at each stop
/// ([`DemRecord::observe_with_work`]): the balance is then E_total(t) − E_total(0) − W_ext
/// (the energy the loads put in is not growth), series.csv gets an `external_work_j` column
/// and the summary's energies an `external_work` field.
#[derive(Default)]
pub struct DemRecord {
    /// Whether the bodies carry external loads ([`Self::with_external_work`]).
    external: bool,
    /// Work of the external loads since t = 0 at the stop observed last, J.
    work: Option<f64>,
    series: Option<SeriesWriter>,
    frames_dir: Option<PathBuf>,
    /// (time, file) of each frame, for frames.pvd.
    pvd: Vec<(f64, String)>,
    /// The concrete's material index, for the frames (scenes with concrete; set by `open`).
    concrete_material: Option<u32>,
    /// Whether step 0 was observed (E_total(0), the scale and the initial bed are set).
    started: bool,
    e0: Energies,
    scale: f64,
    /// The largest dissipated energy of a stop so far, J, and its step (`blowup.dissipation_drop`).
    dissipated_peak: (f64, u64),
    /// The initial bed, for the abrasion-depth map (scenes with concrete).
    snap0: Option<Snapshot>,
    /// The stop observed last: its step, snapshot, energies, balance and wear.
    step: u64,
    snap: Snapshot,
    e: Energies,
    balance: f64,
    worn: Option<wear::WearState>,
    contacts_max: u64,
    /// (rebuilds, largest contacts of one sphere, largest neighbour count) of the last snapshot.
    snap_counts: (u64, u32, u32),
    flow: Option<flow::Flow>,
    wear: Option<AbrasionSummary>,
    /// The Fig. 7 profile of the stop observed last, and those written at frame stops.
    rate: Option<RateProfile>,
    rate_history: Vec<RateProfile>,
    /// `tracks.csv` (case `output.tracks`, with an output directory).
    tracks: Option<TracksWriter>,
}

impl DemRecord {
    pub fn new(_scene: &Scene) -> DemRecord {
        DemRecord::default()
    }
    /// A record of a run with external loads on the bodies (see the type's doc).
    pub fn with_external_work(_scene: &Scene) -> DemRecord {
        DemRecord { external: true, ..DemRecord::default() }
    }
    /// The files a record appends rows to: series.csv, and tracks.csv when the case asks.
    pub fn appended_files(scene: &Scene) -> Vec<&'static str> {
        let mut v = vec![SERIES_FILE];
        if scene.output.tracks.is_some() {
            v.push(TRACKS_FILE);
        }
        v
    }
    /// The DEM's cadence: series every `output.series_every` steps from step 0, frames every
    /// `output.frame_every` steps (0: none).
    pub fn cadence(scene: &Scene) -> Cadence {
        Cadence {
            series_every: scene.output.series_every.max(1),
            series_at_start: true,
            frames: match scene.output.frame_every {
                0 => Frames::Off,
                n => Frames::Steps(n),
            },
        }
    }
    /// series.csv in `dir` (header written; `append`: a resumed run's, opened to append), and
    /// `frames/` when `frames`.
    pub fn open(&mut self, scene: &Scene, dir: Option<&Path>, frames: bool, append: bool) -> Result<()> {
        self.concrete_material = scene.concrete.as_ref().map(|c| c.material as u32);
        if let Some(dir) = dir {
            let path = dir.join(SERIES_FILE);
            self.series = Some(if append {
                SeriesWriter::append(&path)?
            } else {
                SeriesWriter::create(&path, &extra_columns(scene, self.external))?
            });
            if let Some(every) = scene.output.tracks {
                self.tracks = Some(TracksWriter::open(&dir.join(TRACKS_FILE), scene, every, append)?);
            }
            if frames {
                let fd = dir.join(FRAMES_DIR);
                std::fs::create_dir_all(&fd).map_err(|e| Error::io(&fd, e))?;
                self.frames_dir = Some(fd);
            }
        }
        Ok(())
    }
    /// Take the snapshot of step `step`: non-finite state is an error (nothing of it is
    /// kept); else its sums become the stop's (the first snapshot, step 0, also sets
    /// E_total(0), the energy scale and the initial bed).
    pub fn observe(&mut self, scene: &Scene, snap: Snapshot, step: u64) -> Result<()> {
        self.observe_with_work(scene, snap, step, step as f64 * scene.time.dt, 0.0)
    }
    /// [`Self::observe`] for a run with external loads, at simulated time `t` (s; a coupled
    /// run's steps are not DEM steps): `work` is their work on the bodies since t = 0, J
    /// (ignored by a record made with [`Self::new`]).
    pub fn observe_with_work(&mut self, scene: &Scene, snap: Snapshot, step: u64, t: f64, work: f64) -> Result<()> {
        check_finite(&snap, step)?;
        if !work.is_finite() {
            return Err(Error::BlowUp {
                step,
                sphere: fastest_sphere(&snap),
                what: format!("non-finite work of the external (hydrodynamic) loads: {work}"),
            });
        }
        let work = if self.external { work } else { 0.0 };
        if !self.started {
            self.started = true;
            self.e0 = totals(scene, &snap);
            self.scale = energy_scale(scene, &snap);
            self.snap0 = scene.concrete.as_ref().map(|_| snap.clone());
            self.dissipated_peak = (self.e0.dissipated, step);
        }
        let e = totals(scene, &snap);
        if e.dissipated > self.dissipated_peak.0 {
            self.dissipated_peak = (e.dissipated, step);
        }
        self.balance = e.total() - self.e0.total() - work;
        self.work = self.external.then_some(work);
        self.step = step;
        self.e = e;
        self.contacts_max = self.contacts_max.max(e.contacts);
        self.snap_counts = (snap.rebuilds, snap.max_contacts, snap.max_neighbors);
        // Gravel flow and concrete wear of this snapshot, once, for the series, frames and summary.
        self.flow = flow::counts_anything(scene).then(|| flow::flow(scene, &snap));
        let worn = wear::state(scene, &snap);
        self.wear = worn.as_ref().map(|w| AbrasionSummary {
            volume_m3: w.abraded_volume_m3,
            energy_j: w.energy_j,
            bonds_broken: w.bonds_broken,
            spheres_plucked: w.spheres_plucked,
            max_depth_m: self.wear.as_ref().map_or(0.0, |a| a.max_depth_m),
            mean_depth_m: self.wear.as_ref().map_or(0.0, |a| a.mean_depth_m),
        });
        self.rate = match (&worn, &self.snap0) {
            (Some(w), Some(s0)) if has_rate(scene) => {
                let map = abrasion::depth_map(scene, s0, &snap, &w.gamma, &w.plucked);
                rate_profile(scene, &map, self.flow.as_ref(), t)
            }
            _ => None,
        };
        self.worn = worn;
        self.snap = snap;
        Ok(())
    }
    /// A series.csv row of the stop at simulated time `t` (s).
    pub fn series_row(&mut self, t: f64) -> Result<()> {
        if let Some(w) = &mut self.series {
            let extra = extra_values(self.flow.as_ref(), self.worn.as_ref(), self.rate.as_ref(), self.work);
            w.row(t, self.step, &self.e, self.balance, &extra)?;
        }
        if let Some(w) = &mut self.tracks {
            w.stop(t, self.step, &self.snap)?;
        }
        Ok(())
    }
    /// Frame `index` (`frames/frame_NNNNN.vtp`) at time `t`, and frames.pvd rewritten; the
    /// frame's path relative to `dir` (`None`: frames are off).
    pub fn frame(&mut self, dir: &Path, index: usize, t: f64) -> Result<Option<String>> {
        let Some(fd) = &self.frames_dir else { return Ok(None) };
        let name = vtk::frame_name(index);
        let concrete = self.worn.as_ref().zip(self.concrete_material).map(|(w, material)| vtk::ConcreteArrays {
            gamma: w.gamma.as_slice(),
            material,
        });
        vtk::write_frame_with(&fd.join(&name), &self.snap, t, concrete)?;
        let file = format!("{FRAMES_DIR}/{name}");
        self.pvd.push((t, file.clone()));
        vtk::write_pvd(&dir.join(PVD_FILE), &self.pvd)?;
        Ok(Some(file))
    }
    /// breaks.csv and the depth map (scenes with concrete).
    pub fn state_files(&mut self, scene: &Scene, dir: &Path) -> Result<()> {
        if scene.concrete.is_none() {
            return Ok(());
        }
        write_breaks(&dir.join(BREAKS_FILE), scene, &self.snap)?;
        if let (Some(w), Some(s0)) = (&self.worn, &self.snap0) {
            let map = abrasion::depth_map(scene, s0, &self.snap, &w.gamma, &w.plucked);
            map.write_csv(&dir.join(DEPTH_CSV))?;
            map.write_svg(&dir.join(DEPTH_SVG))?;
            if let Some(a) = &mut self.wear {
                a.max_depth_m = map.max;
                a.mean_depth_m = map.mean;
            }
        }
        if let Some(p) = &self.rate {
            abrasion_rate::write_csv(&dir.join(abrasion_rate::RATE_CSV), std::slice::from_ref(p))?;
            if self.rate_history.last().is_none_or(|q| q.t != p.t) {
                self.rate_history.push(p.clone());
            }
            abrasion_rate::write_csv(&dir.join(abrasion_rate::RATE_HISTORY_CSV), &self.rate_history)?;
        }
        Ok(())
    }
    /// Into a checkpoint: what the run accumulated (step 0's energies, scale and bed, the
    /// largest contact count, the depth map's figures, the frame list); the stop's own sums
    /// come back when the resumed run observes the restored state.
    pub fn save(&self, e: &mut Enc) {
        e.tag("record.dem");
        e.bool(self.started);
        let z = &self.e0;
        e.f64s(&[
            z.kinetic,
            z.potential,
            z.elastic,
            z.dissipated,
            z.contact_work,
            z.walls,
            z.bonds,
            z.inflow,
            z.outflow,
        ]);
        e.u64(z.contacts);
        e.f64(self.scale);
        e.f64(self.dissipated_peak.0);
        e.u64(self.dissipated_peak.1);
        e.bool(self.snap0.is_some());
        if let Some(s0) = &self.snap0 {
            s0.save(e);
        }
        e.u64(self.contacts_max);
        e.bool(self.wear.is_some());
        if let Some(a) = &self.wear {
            e.f64s(&[a.volume_m3, a.energy_j, a.max_depth_m, a.mean_depth_m]);
            e.u64(a.bonds_broken);
            e.u64(a.spheres_plucked);
        }
        crate::checkpoint::save_frames(e, &self.pvd);
        // the Fig. 7 history rows written so far (abrasion_rate_history.csv is rewritten whole)
        e.tag("record.dem.rate_history");
        e.u64(self.rate_history.len() as u64);
        for p in &self.rate_history {
            e.f64s(&[p.t, p.y, p.volume_beta_m3]);
            let cells: Vec<f64> = p.cells.iter().flat_map(|c| [c.0, c.1, c.2]).collect();
            e.f64s(&cells);
        }
        e.bool(self.tracks.is_some());
        if let Some(w) = &self.tracks {
            w.save(e);
        }
    }
    /// Back from [`Self::save`].
    pub fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("record.dem")?;
        self.started = d.bool()?;
        let f = d.f64s()?;
        let [kinetic, potential, elastic, dissipated, contact_work, walls, bonds, inflow, outflow] = f[..] else {
            return Err(d.corrupt("9 energies expected"));
        };
        self.e0 = Energies {
            kinetic,
            potential,
            elastic,
            dissipated,
            contact_work,
            walls,
            bonds,
            contacts: d.u64()?,
            inflow,
            outflow,
        };
        self.scale = d.f64()?;
        self.dissipated_peak = (d.f64()?, d.u64()?);
        self.snap0 = if d.bool()? { Some(Snapshot::load(d)?) } else { None };
        self.contacts_max = d.u64()?;
        self.wear = if d.bool()? {
            let f = d.f64s()?;
            let [volume_m3, energy_j, max_depth_m, mean_depth_m] = f[..] else {
                return Err(d.corrupt("4 abrasion figures expected"));
            };
            Some(AbrasionSummary {
                volume_m3,
                energy_j,
                max_depth_m,
                mean_depth_m,
                bonds_broken: d.u64()?,
                spheres_plucked: d.u64()?,
            })
        } else {
            None
        };
        self.pvd = crate::checkpoint::load_frames(d)?;
        d.tag("record.dem.rate_history")?;
        let n = d.u64()?;
        self.rate_history.clear();
        for _ in 0..n {
            let h = d.f64s()?;
            let [t, y, volume_beta_m3] = h[..] else {
                return Err(d.corrupt("3 rate-profile figures expected"));
            };
            let c = d.f64s()?;
            if c.len() % 3 != 0 {
                return Err(d.corrupt("rate-profile cells come in triples"));
            }
            let cells = c.chunks_exact(3).map(|x| (x[0], x[1], x[2])).collect();
            self.rate_history.push(RateProfile { t, y, volume_beta_m3, cells });
        }
        match (d.bool()?, &mut self.tracks) {
            (true, Some(w)) => w.load(d)?,
            (false, None) => {}
            _ => return Err(d.corrupt("tracks.csv on in one of the checkpoint and the resumed run only")),
        }
        Ok(())
    }
    /// The energy balance of the stop against `blowup.energy_growth` × scale, the scale the
    /// larger of the energy scale at step 0 and |W| of the external loads: a body the water
    /// drives from rest without gravity (cases/validation/stokes_array.json) starts with no
    /// energy at all, and its balance is the rounding of W.
    pub fn check(&self, scene: &Scene) -> Result<()> {
        let scale = self.scale.max(self.work.map_or(0.0, f64::abs));
        let limit = scene.blowup.energy_growth * scale;
        if self.balance > limit {
            return Err(Error::BlowUp {
                step: self.step,
                sphere: fastest_sphere(&self.snap),
                what: format!(
                    "energy grew by {:.3e} J since step 0, {:.3} of the energy scale \
                     {:.3e} J (limit blowup.energy_growth = {}); try a smaller time step",
                    self.balance,
                    self.balance / scale,
                    scale,
                    scene.blowup.energy_growth
                ),
            });
        }
        let (peak, at) = self.dissipated_peak;
        let fall = peak - self.e.dissipated;
        if fall > scene.blowup.dissipation_drop * scale {
            return Err(Error::BlowUp {
                step: self.step,
                sphere: fastest_sphere(&self.snap),
                what: format!(
                    "the contacts' dissipated energy fell by {fall:.3e} J since step {at}, {:.3} of the \
                     energy scale {scale:.3e} J (limit blowup.dissipation_drop = {}): energy was made at a \
                     contact, by a body placed or moved onto another, a wall driven into spheres, or a \
                     time step too large for the contact stiffness (use time.dt = \"auto\")",
                    fall / scale,
                    scene.blowup.dissipation_drop
                ),
            });
        }
        Ok(())
    }
    /// The DEM section of summary.json: the last stop's energies and counts, the backend's
    /// per-pass timings; `steps_per_s`, `series_rows` and `frames` from the driver's header.
    pub fn summary(
        &self,
        scene: &Scene,
        backend: &dyn Backend,
        steps_per_s: f64,
        series_rows: u64,
        frames: u64,
    ) -> DemSummary {
        let mut timings = BTreeMap::new();
        for (name, s) in backend.timings() {
            *timings.entry(name).or_insert(0.0) += s;
        }
        let balance = self.e.total() - self.e0.total() - self.work.unwrap_or(0.0);
        // `+ 0.0` turns the −0 of empty sums into 0.
        let z = |x: f64| x + 0.0;
        let e = &self.e;
        DemSummary {
            dt_s: scene.time.dt,
            sphere_steps_per_s: steps_per_s * scene.spheres.len() as f64,
            energy_j: EnergySummary {
                kinetic: z(e.kinetic),
                potential: z(e.potential),
                elastic: z(e.elastic),
                dissipated: z(e.dissipated),
                contact_work: z(e.contact_work),
                walls: z(e.walls),
                initial_total: self.e0.total(),
                balance_error: balance,
                balance_relative: if self.scale > 0.0 { balance / self.scale } else { 0.0 },
                scale: self.scale,
                external_work: self.work.map(z),
            },
            counts: Counts {
                spheres: scene.spheres.len() as u64,
                bodies: scene.bodies.len() as u64,
                walls: scene.walls.len() as u64,
                contacts_final: e.contacts,
                contacts_max: self.contacts_max,
                contacts_max_per_sphere: self.snap_counts.1,
                rebuilds: self.snap_counts.0,
                max_neighbors: self.snap_counts.2,
                series_rows,
                frames,
            },
            timings_s: timings,
            gravel: self.flow.clone(),
            abrasion: self.wear.clone(),
            abrasion_rate: self.rate.as_ref().map(|p| p.summary(&scene.passages[0].name)),
            time_step: TimeStepSummary {
                dt_s: scene.time.dt,
                auto: scene.time.auto,
                contact_time_min_s: scene.time.contact_time_min,
                dt_stable_s: scene.time.dt_stable,
                steps_per_contact: scene.time.steps_per_contact,
            },
        }
    }
}

fn finite4(v: &[f32; 4], n: usize) -> bool {
    v[..n].iter().all(|x| x.is_finite())
}

/// Whether `x` is ±∞ or NaN (all exponent bits set), without a branch.
#[inline(always)]
fn nonfinite(x: f32) -> bool {
    x.to_bits() & 0x7f80_0000 == 0x7f80_0000
}

/// Whether any value [`check_finite`] looks at is non-finite: one branch-free pass per array
/// (issue 11: the per-field checks were ~2 % of a 2-thread `cdema run` of the 10k bed, on the
/// calling thread alone); the diagnostic pass runs only when this finds something.
fn any_nonfinite(snap: &Snapshot) -> bool {
    let v = |a: &[f32; 4], n: usize| a[..n].iter().fold(false, |b, &x| b | nonfinite(x));
    let spheres = snap.spheres.iter().fold(false, |b, s| b | v(&s.pos_r, 4) | v(&s.vel_m, 3) | v(&s.omega, 3));
    let energy = snap.energy.iter().fold(false, |b, e| b | nonfinite(e.acc[0]) | nonfinite(e.acc[1]) | nonfinite(e.elastic));
    let bodies = snap.bodies.iter().fold(false, |b, x| b | v(&x.pos_mass, 3) | v(&x.quat, 4) | v(&x.vel, 3) | v(&x.omega, 3));
    spheres | energy | bodies
}

/// `Err(BlowUp)` naming the first sphere with a non-finite value (its own state, its energy
/// account, or its body's state).
pub fn check_finite(snap: &Snapshot, step: u64) -> Result<()> {
    if !any_nonfinite(snap) {
        return Ok(());
    }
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim::{drive, RunOptions};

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

    pub(crate) fn scene() -> Scene {
        crate::case::parse_str(CASE, Path::new("sim_unit.json")).unwrap()
    }

    #[test]
    fn run_without_output_dir_reports() {
        let scene = scene();
        let b = Box::new(CpuBackend::new(&scene, 1).unwrap());
        let mut st = DemStepper::new(&scene, b, Length::Steps(300));
        let opts = RunOptions {
            out_dir: None,
            length: Length::Steps(300),
            progress: false,
            write_frames: true,
            ..Default::default()
        };
        let r = drive(&scene, &mut st, &opts).unwrap();
        let s = &r.summary;
        assert_eq!(s.status, "ok");
        assert_eq!(s.steps, 300);
        // Rows at 0, 7, …, 294 and the last step.
        assert_eq!(s.series_rows, 300 / 7 + 2);
        let d = s.dem.as_ref().unwrap();
        assert_eq!(d.counts.series_rows, s.series_rows);
        assert_eq!(d.counts.frames, 0);
        assert!(d.counts.contacts_max > 0);
        assert!(d.energy_j.balance_relative.abs() < scene.blowup.energy_growth);
    }

    /// `--until T` is ceil(T / Δt) steps, exactly T / Δt when that is whole.
    #[test]
    fn until_is_whole_steps() {
        let scene = scene();
        let dt = scene.time.dt;
        assert_eq!(steps_of(&scene, Length::Until(100.0 * dt)), 100);
        assert_eq!(steps_of(&scene, Length::Until(100.5 * dt)), 101);
        assert_eq!(steps_of(&scene, Length::Case), 300);
    }

    /// The branch-free pre-check sees every field the diagnostic pass checks, and only those.
    #[test]
    fn fast_finite_check_covers_the_checked_fields() {
        let scene = scene();
        let mut b = CpuBackend::new(&scene, 1).unwrap();
        b.advance(5).unwrap();
        let s0 = b.snapshot().unwrap();
        type Poke = fn(&mut Snapshot, f32);
        let checked: [(&str, Poke); 7] = [
            ("pos_r", |s, x| s.spheres[3].pos_r[3] = x),
            ("vel", |s, x| s.spheres[3].vel_m[2] = x),
            ("omega", |s, x| s.spheres[3].omega[0] = x),
            ("acc", |s, x| s.energy[2].acc[1] = x),
            ("elastic", |s, x| s.energy[2].elastic = x),
            ("quat", |s, x| s.bodies[1].quat[3] = x),
            ("body omega", |s, x| s.bodies[1].omega[2] = x),
        ];
        let ignored: [(&str, Poke); 3] = [
            ("pos_lo", |s, x| s.spheres[3].pos_lo[0] = x),
            ("mass lane", |s, x| s.spheres[3].vel_m[3] = x),
            ("omega lane 3", |s, x| s.spheres[3].omega[3] = x),
        ];
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for (name, poke) in checked {
                let mut s = s0.clone();
                poke(&mut s, x);
                assert!(any_nonfinite(&s) && check_finite(&s, 5).is_err(), "{name} = {x}");
            }
            for (name, poke) in ignored {
                let mut s = s0.clone();
                poke(&mut s, x);
                assert!(!any_nonfinite(&s) && check_finite(&s, 5).is_ok(), "{name} = {x}");
            }
        }
        let mut s = s0.clone();
        s.spheres[0].vel_m[0] = f32::MAX;
        assert!(!any_nonfinite(&s), "large but finite");
    }

    /// `blowup.dissipation_drop`: energy made at a contact (spring energy with no work done for
    /// it, as a contact listed already overlapping books it; here added to one sphere's
    /// account) lowers the dissipated energy while the balance stays closed. Half the limit
    /// passes, twice the limit stops the run naming the field.
    #[test]
    fn a_fall_of_the_dissipated_energy_past_the_limit_stops_the_run() {
        let scene = scene();
        let mut b = CpuBackend::new(&scene, 1).unwrap();
        let mut rec = DemRecord::new(&scene);
        rec.observe(&scene, b.snapshot().unwrap(), 0).unwrap();
        b.advance(300).unwrap();
        let s = b.snapshot().unwrap();
        rec.observe(&scene, s.clone(), 300).unwrap();
        rec.check(&scene).unwrap();
        assert!(totals(&scene, &s).dissipated > 0.0, "the spheres' bounces dissipate");
        let limit = scene.blowup.dissipation_drop * rec.scale;
        for (made, stops) in [(0.5 * limit, false), (2.0 * limit, true)] {
            let mut s2 = s.clone();
            s2.energy[0].elastic += made as f32;
            rec.observe(&scene, s2, 301).unwrap();
            assert!(rec.balance.abs() < 0.01 * made, "the balance cannot see it: {} J", rec.balance);
            match (rec.check(&scene), stops) {
                (Ok(()), false) => {}
                (Err(Error::BlowUp { step: 301, what, .. }), true) => {
                    assert!(what.contains("since step 300") && what.contains("blowup.dissipation_drop"), "{what}")
                }
                (other, _) => panic!("{made:e} J made: {other:?}"),
            }
        }
    }

    #[test]
    fn non_finite_names_first_sphere() {
        let scene = scene();
        let mut b = CpuBackend::new(&scene, 1).unwrap();
        b.advance(10).unwrap();
        let mut s = b.snapshot().unwrap();
        assert!(check_finite(&s, 10).is_ok());
        s.spheres[6].omega[1] = f32::INFINITY;
        s.energy[4].elastic = f32::NAN;
        match check_finite(&s, 10) {
            Err(Error::BlowUp { step: 10, sphere: Some(4), what }) => assert!(what.contains("energy")),
            other => panic!("{other:?}"),
        }
    }
}
