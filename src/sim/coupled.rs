//! A coupled run: water and DEM bodies in one step ([`CoupledStepper`] over
//! [`CpuCoupled`], docs/COUPLING.md), with the DEM's outputs ([`DemRecord`]) and the water's
//! ([`WaterRecord`]) written at one cadence, and the coupling's own ([`CouplingRecord`]).
//!
//! ## What a coupled run writes (in the run's directory)
//! * `series.csv` (the DEM's: energies, contacts, gravel flow, wear, and `external_work_j`,
//!   the hydrodynamic work; `balance_error_j` = E_total(t) − E_total(0) − external_work_j),
//!   `fluid_series.csv` (the water's: the step's Δt, solves, volume, speeds, divergence, CFL)
//!   and `coupled_series.csv` (t, step, Δt, n_sub, water volume, hydrodynamic work, largest
//!   body speed, water in and out through the grid's sides since t = 0; each body's centre
//!   and velocity when the case has at most
//!   [`BODY_COLUMNS_MAX`] bodies): one row of each at every coupled step (series.csv and
//!   coupled_series.csv also at t = 0).
//! * Frames at t = 0, at the first step at or past each multiple of `fluid.output.every` s
//!   (none given: the first and last only) and at the end — the spheres as
//!   `frames/frame_NNNNN.vtp` (listed in frames.pvd), the water as `fluid_NNNNN.vti` (listed
//!   in fluid.pvd) and `surface_NNNNN.csv`, as `fluid.output` asks — and [`COUPLED_PVD_FILE`]
//!   listing both per time (parts 0 `spheres` and 1 `water`): open it in ParaView for the two
//!   as one time series. The DEM's `output.frame_every` is not used (coupled steps have
//!   varying Δt; the frame times are the water's).
//! * breaks.csv and the depth map (scenes with concrete), summary.json with the DEM section,
//!   `water` and `coupling`.
//!
//! The checks at each stop: non-finite DEM state, the DEM energy balance net of the
//! hydrodynamic work (`blowup.energy_growth`), the contacts' dissipated energy against its
//! largest value (`blowup.dissipation_drop`), and the fluid step's own bounds inside the step.
//!
//! On a GPU context the run steps [`GpuCoupled`] (the DEM, the coupling and the fluid with
//! particles on the device; the host reads back the bodies and the fluid's max speeds per step
//! and downloads the fields for frames); else [`CpuCoupled`].

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use super::dem::DemRecord;
use super::water::WaterRecord;
use super::{Backends, Cadence, Clock, End, Frames, Length, Stepper};
use super::{COUPLED_PVD_FILE, COUPLED_SERIES_FILE, FLUID_SERIES_FILE};
use crate::backend::{Backend, Snapshot};
use crate::checkpoint::{Dec, Enc};
use crate::coupling::gpu::GpuCoupled;
use crate::coupling::{CoupledStats, CouplingSpec, CpuCoupled};
use crate::dem::types::BODY_ACTIVE;
use crate::error::{Error, Result};
use crate::fluid::vof::BoundaryFlux;
use crate::fluid::FluidSpec;
use crate::output::summary::{CouplingSummary, Parts, SubstepSummary, Summary, WaterBalance, WaterVolume};
use crate::output::vtk::{self, PvdPart};
use crate::scene::Scene;

/// Bodies up to which `coupled_series.csv` has a centre and velocity column set per body.
pub const BODY_COLUMNS_MAX: usize = 16;

/// The coupled simulation a run steps: the CPU reference or the GPU twin.
pub enum CoupledSim {
    Cpu(Box<CpuCoupled>),
    Gpu(Box<GpuCoupled>),
}

impl CoupledSim {
    /// `scene` on the GPU of `gpu` when given, else on the CPU with `threads` threads.
    pub fn new(scene: &Scene, gpu: Option<&crate::gpu::GpuContext>, threads: usize) -> Result<CoupledSim> {
        Ok(match gpu {
            Some(ctx) => CoupledSim::Gpu(Box::new(GpuCoupled::new(ctx.clone(), scene)?)),
            None => CoupledSim::Cpu(Box::new(CpuCoupled::new(scene, threads)?)),
        })
    }
    /// One coupled step.
    pub fn step(&mut self) -> Result<CoupledStats> {
        Ok(match self {
            CoupledSim::Cpu(c) => c.step()?.clone(),
            CoupledSim::Gpu(g) => g.step()?.clone(),
        })
    }
    /// Coupled time, s.
    pub fn time(&self) -> f64 {
        match self {
            CoupledSim::Cpu(c) => c.time(),
            CoupledSim::Gpu(g) => g.time(),
        }
    }
    /// Coupled steps done.
    pub fn steps(&self) -> u64 {
        match self {
            CoupledSim::Cpu(c) => c.steps(),
            CoupledSim::Gpu(g) => g.steps(),
        }
    }
    /// Water volume Σ φ h³, m³.
    pub fn water_volume(&self) -> f64 {
        match self {
            CoupledSim::Cpu(c) => c.water_volume(),
            CoupledSim::Gpu(g) => g.water_volume(),
        }
    }
    /// (water volume m³, max face speeds m/s, max |∇·u| 1/s) after the last step.
    pub fn fluid_state(&self) -> (f64, [f64; 3], f64) {
        match self {
            CoupledSim::Cpu(c) => (c.fluid.water_volume(), c.fluid.max_speed(), c.fluid.max_divergence()),
            CoupledSim::Gpu(g) => (g.fluid.volume, g.fluid.max_speed, g.fluid.max_divergence),
        }
    }
    /// Water moved in and out through the grid's sides since t = 0 (the GPU's is summed from
    /// its per-step f32 counts in f64 on the host).
    pub fn boundary_flux(&self) -> BoundaryFlux {
        match self {
            CoupledSim::Cpu(c) => c.fluid.boundary_flux,
            CoupledSim::Gpu(g) => g.fluid.host.boundary_flux,
        }
    }
    /// DEM state.
    pub fn snapshot(&mut self) -> Result<Snapshot> {
        match self {
            CoupledSim::Cpu(c) => c.snapshot(),
            CoupledSim::Gpu(g) => g.snapshot(),
        }
    }
    /// Hydrodynamic work per body since t = 0, J.
    pub fn hydro_work(&mut self) -> Result<Vec<f64>> {
        match self {
            CoupledSim::Cpu(c) => c.hydro_work(),
            CoupledSim::Gpu(g) => g.hydro_work(),
        }
    }
    /// The DEM backend.
    pub fn dem(&self) -> &dyn Backend {
        match self {
            CoupledSim::Cpu(c) => &c.dem,
            CoupledSim::Gpu(g) => &g.dem,
        }
    }
    /// The coupling parameters.
    pub fn spec(&self) -> &CouplingSpec {
        match self {
            CoupledSim::Cpu(c) => c.spec(),
            CoupledSim::Gpu(g) => g.spec(),
        }
    }
    /// The fluid's fields on the host (the GPU's downloaded first).
    pub fn fluid_host(&mut self) -> Result<&crate::fluid::CpuFluid> {
        match self {
            CoupledSim::Cpu(c) => Ok(&c.fluid),
            CoupledSim::Gpu(g) => {
                g.download()?;
                Ok(&g.fluid.host)
            }
        }
    }
    /// "cpu" or "gpu".
    pub fn backend(&self) -> &'static str {
        match self {
            CoupledSim::Cpu(_) => "cpu",
            CoupledSim::Gpu(_) => "gpu",
        }
    }
}

/// The scene a coupled run of `length` steps: the case's own end (`fluid.time.end`), `--until
/// T` (the water's end time set to T) or `--steps N` (no end time: the largest finite one, so
/// no coupled step is shortened).
fn scene_for(scene: &Scene, length: Length) -> Result<(Scene, End)> {
    let mut sc = scene.clone();
    let f = sc
        .fluid
        .as_mut()
        .ok_or_else(|| Error::case(&scene.source, "fluid", "a coupled run needs a `fluid` section (the water grid)"))?;
    let end = match length {
        Length::Case => End { steps: None, time: Some(f.time.end) },
        Length::Until(t) => {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::case(&scene.source, "--until", format!("must be > 0 s, got {t}")));
            }
            f.time.end = t;
            End { steps: None, time: Some(t) }
        }
        Length::Steps(n) => {
            f.time.end = f64::MAX;
            End { steps: Some(n), time: None }
        }
    };
    Ok((sc, end))
}

/// A coupled run on the CPU reference path or the GPU.
pub struct CoupledStepper<'a> {
    scene: &'a Scene,
    /// The water part with the run's end time.
    spec: FluidSpec,
    sim: CoupledSim,
    end: End,
    dem: DemRecord,
    water: WaterRecord,
    coupling: CouplingRecord,
    /// (time, parts) of each frame, for coupled.pvd.
    pvd: Vec<(f64, Vec<PvdPart>)>,
}

impl<'a> CoupledStepper<'a> {
    /// `length` of the coupled `scene` on `backends` (the GPU when it has a context, else the
    /// CPU on its threads).
    pub fn new(scene: &'a Scene, backends: Backends<'a>, length: Length) -> Result<CoupledStepper<'a>> {
        let (sc, end) = scene_for(scene, length)?;
        let spec = sc.fluid.clone().expect("scene_for checked the water part");
        let sim = CoupledSim::new(&sc, backends.gpu, backends.threads)?;
        let water = WaterRecord::starting(&spec, sim.water_volume(), sim.fluid_state().1);
        let coupling = CouplingRecord::new(scene, &spec, sim.water_volume());
        Ok(CoupledStepper {
            scene,
            spec,
            sim,
            end,
            dem: DemRecord::with_external_work(scene),
            water,
            coupling,
            pvd: Vec::new(),
        })
    }
}

impl Stepper for CoupledStepper<'_> {
    fn parts(&self) -> Parts {
        Parts { dem: true, fluid: true }
    }
    fn backend(&self) -> &'static str {
        self.sim.backend()
    }
    fn adapter(&self) -> String {
        self.sim.dem().adapter()
    }
    fn describe(&self) -> String {
        let s = &self.spec;
        let length = match self.end {
            End { steps: Some(n), .. } => format!("{n} coupled steps"),
            End { time: Some(t), .. } => format!("until t = {t:.3e} s"),
            _ => "no end".into(),
        };
        format!(
            "{} (coupled: {} bodies of {} spheres, DEM dt {:.3e} s; water {}×{}×{} cells of {:.3e} m; {length}) on {}: {}",
            self.scene.name,
            self.scene.bodies.len(),
            self.scene.spheres.len(),
            self.scene.time.dt,
            s.cells[0],
            s.cells[1],
            s.cells[2],
            s.cell_size,
            self.sim.backend(),
            self.sim.dem().adapter()
        )
    }
    fn cadence(&self) -> Cadence {
        Cadence {
            series_every: 1,
            series_at_start: true,
            frames: Frames::Seconds(self.spec.output.every.unwrap_or(f64::INFINITY)),
        }
    }
    fn end(&self) -> End {
        self.end
    }
    fn clock(&self) -> Clock {
        Clock { step: self.sim.steps(), time: self.sim.time() }
    }
    fn kind(&self) -> &'static str {
        "coupled"
    }
    fn open(&mut self, dir: Option<&Path>, frames: bool, append: bool) -> Result<()> {
        self.dem.open(self.scene, dir, frames, append)?;
        self.water.open(dir, append)?;
        self.coupling.open(dir, append)
    }
    fn appended_files(&self) -> Vec<&'static str> {
        let mut v = DemRecord::appended_files(self.scene);
        v.extend([FLUID_SERIES_FILE, COUPLED_SERIES_FILE]);
        v
    }
    fn save(&mut self, e: &mut Enc) -> Result<()> {
        e.tag("stepper.coupled");
        match &self.sim {
            CoupledSim::Cpu(c) => c.save_state(e),
            CoupledSim::Gpu(g) => g.save_state(e)?,
        }
        self.dem.save(e);
        self.water.save(e);
        self.coupling.save(e);
        e.u64(self.pvd.len() as u64);
        for (t, parts) in &self.pvd {
            e.f64(*t);
            e.u64(parts.len() as u64);
            for p in parts {
                e.u32(p.part);
                e.str(&p.name);
                e.str(&p.file);
            }
        }
        Ok(())
    }
    fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("stepper.coupled")?;
        match &mut self.sim {
            CoupledSim::Cpu(c) => c.load_state(d)?,
            CoupledSim::Gpu(g) => g.load_state(d)?,
        }
        self.dem.load(d)?;
        self.water.load(d)?;
        self.coupling.load(d)?;
        let n = d.usize()?;
        self.pvd = Vec::with_capacity(n.min(1 << 20));
        for _ in 0..n {
            let t = d.f64()?;
            let k = d.usize()?;
            let mut parts = Vec::with_capacity(k.min(16));
            for _ in 0..k {
                parts.push(PvdPart { part: d.u32()?, name: d.str()?, file: d.str()? });
            }
            self.pvd.push((t, parts));
        }
        Ok(())
    }
    fn advance(&mut self, steps: u64) -> Result<()> {
        for _ in 0..steps {
            let st = self.sim.step()?;
            self.water.after_step(&st.fluid, self.sim.time(), self.sim.fluid_state());
            self.coupling.after_step(&st);
        }
        Ok(())
    }
    fn observe(&mut self) -> Result<()> {
        let snap = self.sim.snapshot()?;
        let work: f64 = self.sim.hydro_work()?.iter().sum();
        let clock = self.clock();
        self.coupling.observe(&snap, clock, work, self.sim.water_volume(), self.sim.boundary_flux());
        self.dem.observe_with_work(self.scene, snap, clock.step, clock.time, work)
    }
    fn series_row(&mut self) -> Result<()> {
        let t = self.sim.time();
        self.dem.series_row(t)?;
        self.water.series_row()?;
        self.coupling.series_row()
    }
    fn frame(&mut self, dir: &Path, index: usize) -> Result<()> {
        let t = self.sim.time();
        let mut parts = Vec::new();
        if let Some(file) = self.dem.frame(dir, index, t)? {
            parts.push(PvdPart { part: 0, name: "spheres".into(), file });
        }
        if let Some(file) = self.water.frame(self.sim.fluid_host()?, dir, index)? {
            parts.push(PvdPart { part: 1, name: "water".into(), file });
        }
        if !parts.is_empty() {
            self.pvd.push((t, parts));
            vtk::write_pvd_parts(&dir.join(COUPLED_PVD_FILE), &self.pvd)?;
        }
        Ok(())
    }
    fn state_files(&mut self, dir: &Path) -> Result<()> {
        self.dem.state_files(self.scene, dir)
    }
    fn check(&mut self) -> Result<()> {
        self.dem.check(self.scene)
    }
    fn finish(&mut self) -> Result<()> {
        self.water.finish()?;
        self.coupling.finish()
    }
    fn summary(&self, s: &mut Summary) {
        // The DEM's rate counts its own steps: n_sub per coupled step.
        let dem_steps_per_s = if s.wall_time_s > 0.0 { self.coupling.substeps as f64 / s.wall_time_s } else { 0.0 };
        s.dem = Some(self.dem.summary(self.scene, self.sim.dem(), dem_steps_per_s, s.series_rows, s.frames));
        let volume = self.sim.water_volume();
        s.water = Some(self.water.summary(&self.spec, volume, self.end.time, s.wall_time_s));
        s.coupling = Some(self.coupling.summary(self.sim.spec().subsamples));
    }
}

/// The coupling's outputs: `coupled_series.csv` and the `coupling` section of summary.json,
/// fed every coupled step's statistics and the state at each stop.
pub struct CouplingRecord {
    series: Option<(PathBuf, BufWriter<File>)>,
    /// Whether the series has per-body columns (at most [`BODY_COLUMNS_MAX`] bodies).
    body_columns: bool,
    bodies: u64,
    cells_per_diameter_min: f64,
    steps: u64,
    substeps: u64,
    substeps_min: u64,
    substeps_max: u64,
    dt_min: f64,
    dt_max: f64,
    /// The last step's (Δt, n_sub).
    last: (f64, u64),
    /// The stop observed last: clock, hydrodynamic work J, water volume m³, active bodies,
    /// largest body speed m/s, each body's centre and velocity (when `body_columns`).
    clock: Clock,
    work: f64,
    volume_start: f64,
    volume: f64,
    active: u64,
    speed: f64,
    max_speed: f64,
    body_state: Vec<[f64; 6]>,
    /// Water through the grid's sides since t = 0 at the stop.
    flux: BoundaryFlux,
}

impl CouplingRecord {
    /// A record of `scene` with water `spec`, the water volume after the bodies displaced it
    /// at t = 0 `volume_start` (m³).
    pub fn new(scene: &Scene, spec: &FluidSpec, volume_start: f64) -> CouplingRecord {
        CouplingRecord {
            series: None,
            body_columns: scene.bodies.len() <= BODY_COLUMNS_MAX,
            bodies: scene.bodies.len() as u64,
            cells_per_diameter_min: 2.0 * scene.min_radius() / spec.cell_size,
            steps: 0,
            substeps: 0,
            substeps_min: 0,
            substeps_max: 0,
            dt_min: 0.0,
            dt_max: 0.0,
            last: (0.0, 0),
            clock: Clock::default(),
            work: 0.0,
            volume_start,
            volume: volume_start,
            active: 0,
            speed: 0.0,
            max_speed: 0.0,
            body_state: Vec::new(),
            flux: BoundaryFlux::default(),
        }
    }
    /// `coupled_series.csv` in `dir`, its header written (`append`: a resumed run's, opened
    /// to append).
    pub fn open(&mut self, dir: Option<&Path>, append: bool) -> Result<()> {
        let Some(dir) = dir else { return Ok(()) };
        let path = dir.join(COUPLED_SERIES_FILE);
        if append {
            let f = OpenOptions::new().append(true).open(&path).map_err(|e| Error::io(&path, e))?;
            self.series = Some((path, BufWriter::new(f)));
            return Ok(());
        }
        let mut w = BufWriter::new(File::create(&path).map_err(|e| Error::io(&path, e))?);
        let mut h = String::from(
            "t_s,step,dt_s,n_sub,water_volume_m3,hydro_work_j,max_body_speed_m_s,water_in_m3,water_out_m3",
        );
        if self.body_columns {
            for b in 0..self.bodies {
                h.push_str(&format!(",b{b}_x_m,b{b}_y_m,b{b}_z_m,b{b}_vx_m_s,b{b}_vy_m_s,b{b}_vz_m_s"));
            }
        }
        writeln!(w, "{h}").map_err(|e| Error::io(&path, e))?;
        self.series = Some((path, w));
        Ok(())
    }
    /// Book one coupled step.
    pub fn after_step(&mut self, st: &CoupledStats) {
        if self.steps == 0 {
            self.substeps_min = st.n_sub;
            self.dt_min = st.dt;
        }
        self.steps += 1;
        self.substeps += st.n_sub;
        self.substeps_min = self.substeps_min.min(st.n_sub);
        self.substeps_max = self.substeps_max.max(st.n_sub);
        self.dt_min = self.dt_min.min(st.dt);
        self.dt_max = self.dt_max.max(st.dt);
        self.last = (st.dt, st.n_sub);
    }
    /// The state at a stop: DEM snapshot, clock, hydrodynamic work since t = 0 (J), water
    /// volume (m³), water through the grid's sides since t = 0.
    pub fn observe(&mut self, snap: &Snapshot, clock: Clock, work: f64, volume: f64, flux: BoundaryFlux) {
        self.flux = flux;
        self.clock = clock;
        self.work = work;
        self.volume = volume;
        let speed = |v: &[f32; 4]| (0..3).map(|k| (v[k] as f64).powi(2)).sum::<f64>().sqrt();
        let active = snap.bodies.iter().filter(|b| b.members[2] == BODY_ACTIVE);
        self.active = active.clone().count() as u64;
        self.speed = active.map(|b| speed(&b.vel)).fold(0.0, f64::max);
        self.max_speed = self.max_speed.max(self.speed);
        if self.body_columns {
            self.body_state = snap
                .bodies
                .iter()
                .map(|b| {
                    let x = b.position();
                    [x[0], x[1], x[2], b.vel[0] as f64, b.vel[1] as f64, b.vel[2] as f64]
                })
                .collect();
        }
    }
    /// A row of `coupled_series.csv` for the stop observed (Δt and n_sub: of the step that
    /// reached it; 0 at t = 0).
    pub fn series_row(&mut self) -> Result<()> {
        let Some((path, w)) = &mut self.series else { return Ok(()) };
        let (dt, n_sub) = if self.clock.step == 0 { (0.0, 0) } else { self.last };
        let (w_in, w_out) = (self.flux.inward, self.flux.outward);
        let mut row = format!(
            "{:e},{},{:e},{},{:e},{:e},{:e},{:e},{:e}",
            self.clock.time,
            self.clock.step,
            dt,
            n_sub,
            self.volume,
            self.work + 0.0,
            self.speed,
            w_in + 0.0,
            w_out + 0.0
        );
        for s in &self.body_state {
            for x in s {
                row.push_str(&format!(",{:e}", x + 0.0));
            }
        }
        writeln!(w, "{row}").map_err(|e| Error::io(&*path, e))
    }
    /// Flush the series.
    pub fn finish(&mut self) -> Result<()> {
        match &mut self.series {
            Some((path, w)) => w.flush().map_err(|e| Error::io(&*path, e)),
            None => Ok(()),
        }
    }
    /// Into a checkpoint: the running counts and extremes (the stop's own values come back
    /// when the resumed run observes the restored state).
    pub fn save(&self, e: &mut Enc) {
        e.tag("record.coupling");
        for x in [self.steps, self.substeps, self.substeps_min, self.substeps_max, self.last.1] {
            e.u64(x);
        }
        e.f64s(&[self.dt_min, self.dt_max, self.last.0, self.volume_start, self.max_speed]);
    }
    /// Back from [`Self::save`].
    pub fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("record.coupling")?;
        self.steps = d.u64()?;
        self.substeps = d.u64()?;
        self.substeps_min = d.u64()?;
        self.substeps_max = d.u64()?;
        let n_sub = d.u64()?;
        let f = d.f64s()?;
        let [dt_min, dt_max, dt, volume_start, max_speed] = f[..] else {
            return Err(d.corrupt("5 coupling figures expected"));
        };
        (self.dt_min, self.dt_max, self.last, self.volume_start, self.max_speed) =
            (dt_min, dt_max, (dt, n_sub), volume_start, max_speed);
        Ok(())
    }
    /// The `coupling` section (`subsamples` of the case's `coupling`).
    pub fn summary(&self, subsamples: u32) -> CouplingSummary {
        CouplingSummary {
            steps: self.steps,
            dem_substeps: SubstepSummary {
                total: self.substeps,
                mean: if self.steps > 0 { self.substeps as f64 / self.steps as f64 } else { 0.0 },
                min: self.substeps_min,
                max: self.substeps_max,
            },
            dt_min_s: self.dt_min,
            dt_max_s: self.dt_max,
            hydro_work_j: self.work + 0.0,
            water_volume_m3: WaterVolume {
                start: self.volume_start,
                end: self.volume,
                relative_error: if self.volume_start > 0.0 {
                    (self.volume - self.volume_start).abs() / self.volume_start
                } else {
                    0.0
                },
            },
            bodies_active: self.active,
            bodies: self.bodies,
            subsamples,
            cells_per_diameter_min: self.cells_per_diameter_min,
            max_body_speed_m_s: self.max_speed,
            water_balance: WaterBalance::new(self.flux.inward, self.flux.outward, self.volume_start, self.volume),
        }
    }
}
