//! A water run: what the driver's calls do for a [`fluid::Solver`] ([`WaterStepper`]), and the
//! water's outputs apart from the solver ([`WaterRecord`], for any stepper that steps water).
//!
//! Outputs in the run's directory: `fluid_series.csv`, one row per step (t, Δt, PCG iterations
//! and final relative residuals of both stages, water volume, max face speed, max |∇·u| after
//! the step, the step's CFL number Δt Σ_c max|u_c| / h with the speeds at its start); frames
//! `fluid_NNNNN.vti` (listed with their times in `fluid.pvd`) and `surface_NNNNN.csv` as the
//! case's `fluid.output` asks, at the stops the driver's time cadence picks (t = 0, the first
//! step at or past every `output.every` s, the end). On the GPU, fields are read back only
//! for frames; the series comes from the step's own statistics.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use super::{Backends, Cadence, Clock, End, Frames, Length, Stepper, FLUID_PVD_FILE, FLUID_SERIES_FILE};
use crate::checkpoint::{Dec, Enc};
use crate::error::{Error, Result};
use crate::fluid::case::FluidOutput;
use crate::fluid::cpu::StepStats;
use crate::fluid::{self, vti, CpuFluid, FluidBackend, FluidSpec, Solver};
use crate::output::summary::{Parts, PressureSolverSummary, Summary, WaterSummary, WaterVolume};
use crate::scene::Scene;

/// Header of `fluid_series.csv`.
pub const FLUID_SERIES_HEADER: &str = "t_s,dt_s,iter1,res1,iter2,res2,volume_m3,max_speed_m_s,max_div_1_s,cfl";

/// A water-only run on the CPU reference or the GPU step.
pub struct WaterStepper<'a> {
    scene: &'a Scene,
    /// The case's spec with the run's end time (`f64::MAX` for a run of `--steps`).
    spec: FluidSpec,
    solver: Solver<'a>,
    end: End,
    rec: WaterRecord,
}

impl<'a> WaterStepper<'a> {
    /// `spec` (the scene's water) for `length` on `backends`: the case's end time, `Until(T)`
    /// (T s exactly) or `Steps(N)` (N steps, whatever the case's end time).
    pub fn new(scene: &'a Scene, spec: &FluidSpec, backends: Backends<'a>, length: Length) -> Result<WaterStepper<'a>> {
        spec.validate(&scene.source)?;
        let mut spec = spec.clone();
        let end = match length {
            Length::Case => End { steps: None, time: Some(spec.time.end) },
            Length::Until(t) => {
                if !(t.is_finite() && t > 0.0) {
                    return Err(Error::case(&scene.source, "--until", format!("must be > 0 s, got {t}")));
                }
                spec.time.end = t;
                End { steps: None, time: Some(t) }
            }
            Length::Steps(n) => {
                // No end time caps the last Δt (the largest finite time: the spec's validation
                // wants a finite one, and `cap_to_end` leaves Δt alone that far from it).
                spec.time.end = f64::MAX;
                End { steps: Some(n), time: None }
            }
        };
        let backend = match backends.gpu {
            Some(ctx) => {
                crate::fluid::gpu::check_supported(&spec, &scene.source)?;
                FluidBackend::Gpu(ctx)
            }
            None => FluidBackend::Cpu { threads: backends.threads },
        };
        let solver = Solver::new(&spec, backend, |_| {})?;
        let rec = WaterRecord::new(&spec, &solver);
        Ok(WaterStepper { scene, spec, solver, end, rec })
    }
}

impl Stepper for WaterStepper<'_> {
    fn parts(&self) -> Parts {
        Parts { dem: false, fluid: true }
    }
    fn backend(&self) -> &'static str {
        match self.solver {
            Solver::Cpu(_) => "cpu",
            Solver::Gpu(..) => "gpu",
        }
    }
    fn adapter(&self) -> String {
        match &self.solver {
            Solver::Cpu(_) => "CPU reference path".to_string(),
            Solver::Gpu(ctx, _) => ctx.adapter_info(),
        }
    }
    fn describe(&self) -> String {
        let s = &self.spec;
        let length = match self.end {
            End { steps: Some(n), .. } => format!("{n} steps"),
            End { time: Some(t), .. } => format!("until t = {t:.3e} s"),
            _ => "no end".into(),
        };
        format!(
            "{} (water only: {}×{}×{} cells of {:.3e} m, {length}) on {}; dem: off",
            self.scene.name,
            s.cells[0],
            s.cells[1],
            s.cells[2],
            s.cell_size,
            self.backend()
        )
    }
    fn cadence(&self) -> Cadence {
        WaterRecord::cadence(&self.spec)
    }
    fn end(&self) -> End {
        self.end
    }
    fn clock(&self) -> Clock {
        let (time, step) = self.solver.time();
        Clock { step, time }
    }
    fn kind(&self) -> &'static str {
        "water"
    }
    fn open(&mut self, dir: Option<&Path>, _frames: bool, append: bool) -> Result<()> {
        self.rec.open(dir, append)
    }
    fn appended_files(&self) -> Vec<&'static str> {
        vec![FLUID_SERIES_FILE]
    }
    fn save(&mut self, e: &mut Enc) -> Result<()> {
        e.tag("stepper.water");
        match &self.solver {
            Solver::Cpu(f) => f.save_state(e),
            Solver::Gpu(ctx, g) => g.save_state(ctx, e)?,
        }
        self.rec.save(e);
        Ok(())
    }
    fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("stepper.water")?;
        match &mut self.solver {
            Solver::Cpu(f) => f.load_state(d)?,
            Solver::Gpu(ctx, g) => g.load_state(ctx, d)?,
        }
        self.rec.load(d)
    }
    fn advance(&mut self, steps: u64) -> Result<()> {
        for _ in 0..steps {
            let st = self.solver.step()?;
            let t = self.solver.time().0;
            self.rec.after_step(&st, t, self.solver.stats());
        }
        Ok(())
    }
    fn observe(&mut self) -> Result<()> {
        // The solver stops on its own bounds inside the step; what the series needs came with it.
        Ok(())
    }
    fn series_row(&mut self) -> Result<()> {
        self.rec.series_row()
    }
    fn frame(&mut self, dir: &Path, index: usize) -> Result<()> {
        self.rec.frame(self.solver.fields()?, dir, index).map(|_| ())
    }
    fn finish(&mut self) -> Result<()> {
        self.rec.finish()
    }
    fn summary(&self, s: &mut Summary) {
        let end_time = self.end.time;
        s.water = Some(self.rec.summary(&self.spec, self.solver.stats().0, end_time, s.wall_time_s));
    }
}

/// The values of one `fluid_series.csv` row: the step's Δt and solves, the statistics after
/// it, its CFL number.
#[derive(Clone, Copy, Debug, Default)]
struct Row {
    t: f64,
    st: StepStats,
    volume: f64,
    max_speed: f64,
    max_div: f64,
    cfl: f64,
}

/// The water's outputs, fed the statistics of every step ([`Self::after_step`]) and the
/// fields at frames: the series file, the frames and their collection, and the run's
/// extremes for the `water` section of summary.json.
pub struct WaterRecord {
    /// Cell edge, m.
    h: f64,
    output: FluidOutput,
    series: Option<(PathBuf, BufWriter<File>)>,
    /// (time, file) of each `.vti` frame, for fluid.pvd.
    pvd: Vec<(f64, String)>,
    /// max |u_c| of the state the next step starts from, m/s (its CFL number).
    speed: [f64; 3],
    /// The last step's row.
    row: Option<Row>,
    steps: u64,
    volume_start: f64,
    iterations: u64,
    solver: PressureSolverSummary,
    max_divergence: f64,
    max_cfl: f64,
}

impl WaterRecord {
    /// A record starting from `solver`'s current state (volume and speeds).
    pub fn new(spec: &FluidSpec, solver: &Solver) -> WaterRecord {
        let (volume, speed, _) = solver.stats();
        WaterRecord::starting(spec, volume, speed)
    }
    /// A record starting from water volume `volume` (m³) and max face speeds `speed` (m/s).
    pub fn starting(spec: &FluidSpec, volume: f64, speed: [f64; 3]) -> WaterRecord {
        WaterRecord {
            h: spec.cell_size,
            output: spec.output,
            series: None,
            pvd: Vec::new(),
            speed,
            row: None,
            steps: 0,
            volume_start: volume,
            iterations: 0,
            solver: PressureSolverSummary::default(),
            max_divergence: 0.0,
            max_cfl: 0.0,
        }
    }
    /// The water's cadence: a row per step, frames every `output.every` s (none: the first and
    /// last only).
    pub fn cadence(spec: &FluidSpec) -> Cadence {
        Cadence {
            series_every: 1,
            series_at_start: false,
            frames: Frames::Seconds(spec.output.every.unwrap_or(f64::INFINITY)),
        }
    }
    /// `fluid_series.csv` in `dir`, its header written (`append`: a resumed run's, opened to
    /// append).
    pub fn open(&mut self, dir: Option<&Path>, append: bool) -> Result<()> {
        if let Some(dir) = dir {
            let path = dir.join(FLUID_SERIES_FILE);
            let w = if append {
                BufWriter::new(OpenOptions::new().append(true).open(&path).map_err(|e| Error::io(&path, e))?)
            } else {
                let mut w = BufWriter::new(File::create(&path).map_err(|e| Error::io(&path, e))?);
                writeln!(w, "{FLUID_SERIES_HEADER}").map_err(|e| Error::io(&path, e))?;
                w
            };
            self.series = Some((path, w));
        }
        Ok(())
    }
    /// Into a checkpoint: the speeds the next step's CFL number starts from, the running
    /// sums and extremes, the frame list.
    pub fn save(&self, e: &mut Enc) {
        e.tag("record.water");
        e.f64s(&self.speed);
        e.u64(self.steps);
        e.f64(self.volume_start);
        e.u64(self.iterations);
        e.f64(self.solver.mean_iterations);
        e.u32(self.solver.max_iterations);
        e.f64(self.solver.max_residual);
        e.u64(self.solver.unconverged_solves);
        e.f64(self.max_divergence);
        e.f64(self.max_cfl);
        crate::checkpoint::save_frames(e, &self.pvd);
    }
    /// Back from [`Self::save`].
    pub fn load(&mut self, d: &mut Dec) -> Result<()> {
        d.tag("record.water")?;
        let s = d.f64s()?;
        self.speed = s.as_slice().try_into().map_err(|_| d.corrupt("3 speeds expected"))?;
        self.steps = d.u64()?;
        self.volume_start = d.f64()?;
        self.iterations = d.u64()?;
        self.solver.mean_iterations = d.f64()?;
        self.solver.max_iterations = d.u32()?;
        self.solver.max_residual = d.f64()?;
        self.solver.unconverged_solves = d.u64()?;
        self.max_divergence = d.f64()?;
        self.max_cfl = d.f64()?;
        self.pvd = crate::checkpoint::load_frames(d)?;
        Ok(())
    }
    /// Book a step that reached time `t` (s) with statistics `st`, and the state's (water
    /// volume m³, max |u_c| m/s, max |∇·u| 1/s) after it.
    pub fn after_step(&mut self, st: &StepStats, t: f64, (volume, speed, div): (f64, [f64; 3], f64)) {
        for s in &st.solves {
            self.iterations += s.iterations as u64;
            self.solver.max_iterations = self.solver.max_iterations.max(s.iterations);
            self.solver.max_residual = self.solver.max_residual.max(s.residual);
            if !s.converged {
                self.solver.unconverged_solves += 1;
            }
        }
        let cfl = st.dt * self.speed.iter().sum::<f64>() / self.h;
        self.speed = speed;
        self.max_cfl = self.max_cfl.max(cfl);
        self.max_divergence = self.max_divergence.max(div);
        let max_speed = speed.iter().fold(0.0f64, |a, &b| a.max(b));
        self.row = Some(Row { t, st: *st, volume, max_speed, max_div: div, cfl });
        self.steps += 1;
    }
    /// The last step's row of `fluid_series.csv`.
    pub fn series_row(&mut self) -> Result<()> {
        let (Some((path, w)), Some(r)) = (&mut self.series, &self.row) else { return Ok(()) };
        let s = &r.st.solves;
        writeln!(
            w,
            "{:.9e},{:.6e},{},{:.3e},{},{:.3e},{:.9e},{:.6e},{:.3e},{:.4}",
            r.t,
            r.st.dt,
            s[0].iterations,
            s[0].residual,
            s[1].iterations,
            s[1].residual,
            r.volume,
            r.max_speed,
            r.max_div,
            r.cfl
        )
        .map_err(|e| Error::io(&*path, e))
    }
    /// Frame `index` of the fields `f`: `fluid_NNNNN.vti` (and fluid.pvd rewritten) and
    /// `surface_NNNNN.csv`, as `fluid.output` asks; the `.vti` file's name (`None`: no `.vti`).
    pub fn frame(&mut self, f: &CpuFluid, dir: &Path, index: usize) -> Result<Option<String>> {
        let mut vti_file = None;
        if self.output.vti {
            let name = format!("fluid_{index:05}.vti");
            write_vti(f, &dir.join(&name))?;
            self.pvd.push((f.t, name.clone()));
            crate::output::vtk::write_pvd(&dir.join(FLUID_PVD_FILE), &self.pvd)?;
            vti_file = Some(name);
        }
        if self.output.surface {
            let path = dir.join(format!("surface_{index:05}.csv"));
            let mut s = String::from("x_m,y_m,elevation_m\n");
            for (xy, e) in fluid::surface_elevation(f) {
                s.push_str(&format!("{:.6e},{:.6e},{:.6e}\n", xy[0], xy[1], e));
            }
            std::fs::write(&path, s).map_err(|e| Error::io(&path, e))?;
        }
        Ok(vti_file)
    }
    /// Flush the series.
    pub fn finish(&mut self) -> Result<()> {
        match &mut self.series {
            Some((path, w)) => w.flush().map_err(|e| Error::io(&*path, e)),
            None => Ok(()),
        }
    }
    /// The `water` section: volume now `volume_end` (m³), the end time asked for, cell-steps
    /// per second of `wall_s`.
    pub fn summary(&self, spec: &FluidSpec, volume_end: f64, end_time_s: Option<f64>, wall_s: f64) -> WaterSummary {
        let cells = spec.cells[0] * spec.cells[1] * spec.cells[2];
        let mut solver = self.solver;
        solver.mean_iterations = if self.steps > 0 { self.iterations as f64 / (2 * self.steps) as f64 } else { 0.0 };
        WaterSummary {
            cells: spec.cells,
            cell_size_m: spec.cell_size,
            end_time_s,
            cell_steps_per_s: if wall_s > 0.0 { (cells as u64 * self.steps) as f64 / wall_s } else { 0.0 },
            volume_m3: WaterVolume {
                start: self.volume_start,
                end: volume_end,
                relative_error: if self.volume_start > 0.0 {
                    (volume_end - self.volume_start).abs() / self.volume_start
                } else {
                    0.0
                },
            },
            pressure_solver: solver,
            max_divergence_1_s: self.max_divergence,
            max_cfl: self.max_cfl,
        }
    }
}

/// `f` as a `.vti` frame at `path`: cell-centred velocity, pressure, φ, α_s.
fn write_vti(f: &CpuFluid, path: &Path) -> Result<()> {
    let g = &f.grid;
    let n = g.n;
    let mut vel = Vec::with_capacity(g.cells());
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                vel.push(f.cell_velocity(i, j, k));
            }
        }
    }
    let phi = f.phi.interior();
    let frame = vti::VtiFrame {
        n,
        h: g.h,
        origin: g.origin,
        time: f.t,
        velocity: &vel,
        pressure: &f.p,
        phi: &phi,
        solid: &g.solid,
    };
    vti::write_vti(path, &frame)
}
