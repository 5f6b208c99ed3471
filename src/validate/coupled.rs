//! Coupled water–DEM validation benchmarks (see the module docs of [`crate::validate`]).
//!
//! | benchmark | case | full | `--quick` |
//! |---|---|---|---|
//! | `stokes_array` | one held sphere, d = 4 mm, in a 16 mm periodic box (c = 0.0082), Re = 0.004, d/h = 4 | K against Hasimoto (1959) at d/h = 4, 6, 8 and the order 6 → 8, both partial-face updates (GPU: d/h = 4, 6 and the order 4 → 6) | d/h = 4, 6 and the order 4 → 6 (CPU only) |
//! | `outflow_crossing` | a sphere (d/h = 4) carried by a uniform 1 m/s stream out through an outflow side | the largest departure of its speed from the stream's until removed, both partial-face updates, CPU and GPU | the same |
//!
//! `stokes_array` holds the sphere and drives the flux from the host after every fluid step
//! ([`held_array_drag`]; on the GPU through `GpuCoupled::held_step` and a read-back of one
//! velocity component), on either backend; its GPU form runs in the full suite only
//! ([`OnGpu::FullOnly`]: thousands of steps to the steady state are minutes on lavapipe).
//! `outflow_crossing` steps the coupled run of either backend ([`outflow_crossing`]).

use crate::coupling::case::PartialFaces;
use crate::coupling::rigid::RigidMotion;
use crate::coupling::gpu::GpuCoupled;
use crate::coupling::CpuCoupled;
use crate::error::{Error, Result};
use crate::fluid::grid::Side;
use crate::fluid::CpuFluid;
use crate::gpu::{util, GpuContext};
use crate::scene::Scene;

use super::{Benchmark, Ctx, Metric, OnGpu, Target, Tolerance};

/// The coupled benchmarks, in table order.
pub fn benchmarks() -> Vec<Benchmark> {
    vec![
        Benchmark {
            name: "stokes_array",
            title: "Stokes drag of a periodic simple cubic array of held spheres against Hasimoto (1959), under refinement",
            case: "stokes_array.json",
            in_quick: true,
            gpu: OnGpu::FullOnly,
            run: stokes_array,
        },
        Benchmark {
            name: "outflow_crossing",
            title: "A sphere riding a uniform stream out through an outflow side keeps the stream's speed (exact solution)",
            case: "coupled_outflow.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: outflow_run,
        },
    ]
}

/// What [`outflow_crossing`] measured of body 0.
#[derive(Clone, Copy, Debug)]
pub struct Crossing {
    /// The stream's speed U (the case's `fluid.initial_velocity` x, which its inflow keeps), m/s.
    pub stream: f64,
    /// The largest |u_x/U − 1| of the body at the end of a step while it was active.
    pub departure: f64,
    /// The largest (|u_y| + |u_z|)/U over the same steps.
    pub transverse: f64,
    /// The body's centre x at its last active step, m.
    pub last_x: f64,
    /// Whether the outflow removed it before the end time.
    pub removed: bool,
    /// Coupled steps run.
    pub steps: u64,
}

/// Body 0 of `scene` (a stream along +x of speed U = `fluid.initial_velocity[0]` with an
/// outflow side, the body released at U) stepped on the GPU of `gpu` when given, else on the
/// CPU with `threads`, until the outflow removes it or the end time: uniform flow with the body
/// at U is an exact solution of the coupled equations, so any departure is the step's error
/// where the body enters the last cells and crosses the side (docs/COUPLING.md, "A body
/// crossing an open side"). Before that was fixed the sphere of `coupled_outflow.json` left at
/// 1.21 U.
pub fn outflow_crossing(scene: &Scene, gpu: Option<&crate::gpu::GpuContext>, threads: usize) -> Result<Crossing> {
    use crate::dem::types::BODY_ACTIVE;
    let f = scene.fluid.as_ref().ok_or_else(|| Error::case(&scene.source, "fluid", "the crossing benchmark needs a `fluid` section"))?;
    let stream = f.initial_velocity[0];
    if !(stream > 0.0) || scene.bodies.is_empty() {
        return Err(Error::case(&scene.source, "fluid.initial_velocity", "the crossing benchmark needs a stream along +x and a body"));
    }
    let mut sim = crate::sim::coupled::CoupledSim::new(scene, gpu, threads)?;
    let end = f.time.end;
    let mut m = Crossing { stream, departure: 0.0, transverse: 0.0, last_x: f64::NAN, removed: false, steps: 0 };
    while sim.time() < end - 1e-12 {
        sim.step()?;
        let b = sim.snapshot()?.bodies[0];
        if b.members[2] != BODY_ACTIVE {
            m.removed = true;
            break;
        }
        let v = b.vel.map(|x| x as f64);
        m.departure = m.departure.max((v[0] / stream - 1.0).abs());
        m.transverse = m.transverse.max((v[1].abs() + v[2].abs()) / stream);
        m.last_x = b.position()[0];
    }
    m.steps = sim.steps();
    Ok(m)
}

/// The bound on [`Crossing::departure`] (measured: see docs/COUPLING.md, "A body crossing an
/// open side"; 0.216 before the fix).
pub const CROSSING_BOUND: f64 = 5e-3;
/// The bound on [`Crossing::transverse`] (the sphere is released off the box's axes, so a
/// one-sided step shows here).
pub const CROSSING_TRANSVERSE_BOUND: f64 = 1e-3;

fn outflow_run(ctx: &Ctx) -> Result<Vec<Metric>> {
    let base = crate::case::load(&ctx.case)?;
    let (gpu, threads) = match ctx.target {
        Target::Cpu { threads } => (None, threads),
        Target::Gpu(g) => (Some(g), 1),
    };
    let mut out = Vec::new();
    for mode in [PartialFaces::Blend, PartialFaces::FluidPart] {
        let mut sc = base.clone();
        sc.coupling
            .as_mut()
            .ok_or_else(|| Error::case(&ctx.case, "coupling", "the crossing benchmark needs a `coupling` section"))?
            .partial_faces = mode;
        let c = outflow_crossing(&sc, gpu, threads)?;
        if !c.removed {
            return Err(Error::Other(format!(
                "{}: body 0 was not removed by the outflow before t = {} s (last at x = {} m)",
                ctx.case.display(),
                sc.fluid.as_ref().map_or(0.0, |f| f.time.end),
                c.last_x
            )));
        }
        let name = mode_name(mode);
        out.push(Metric::new(format!("max |u_x/U − 1| until removed, {name} [-]"), c.departure, CROSSING_BOUND, Tolerance::AtMost));
        out.push(Metric::new(
            format!("max (|u_y| + |u_z|)/U, {name} [-]"),
            c.transverse,
            CROSSING_TRANSVERSE_BOUND,
            Tolerance::AtMost,
        ));
    }
    Ok(out)
}

/// The steady drag of [`held_array_drag`].
#[derive(Clone, Copy, Debug)]
pub struct ArrayDrag {
    /// Sphere diameter over the cell size.
    pub d_over_h: f64,
    /// Solid volume fraction of the box, sphere volume / box volume.
    pub concentration: f64,
    /// Measured drag factor K = F / (6π μ a U).
    pub k: f64,
    /// Hasimoto's K at this concentration ([`crate::reference::hasimoto_drag_factor`]).
    pub k_ref: f64,
    /// Sphere Reynolds number U d / ν.
    pub reynolds: f64,
    /// Fluid steps taken to the steady state.
    pub steps: u64,
}

impl ArrayDrag {
    /// K / K_Hasimoto − 1.
    pub fn error(&self) -> f64 {
        self.k / self.k_ref - 1.0
    }
}

/// Relative change of the mean drag between two windows below which the drag is steady.
const STEADY: f64 = 1e-5;
/// Windows of steps before [`held_array_drag`] gives up.
const MAX_WINDOWS: u64 = 60;

/// Stokes drag of one sphere held at rest in a box periodic on all sides: the flow through the
/// array of its images is driven at the mean velocity U of `fluid.initial_velocity` (one
/// non-zero component, along axis a), held each step by a uniform velocity change δ of every
/// face of that component and of their fluid parts (a uniform body force: it keeps the field divergence-free), δ the
/// difference between U and the flux per unit area through the plane at index 0 of axis a.
/// In the steady state the held sphere takes all the drive gives, ρ V_box δ / Δt per unit
/// time: the share on the water through the water (the sphere's force from the water's
/// stresses, ρ (V_box − V_s) δ / Δt) and the share on its own volume directly, as a mean
/// pressure gradient G = ρ δ / Δt would act on it. Hasimoto's F is that whole force, the
/// cell's balance F = G V_box, and K = F / (6π μ a U) is compared with his. The scene must
/// have one sphere, no gravity, and the coupling's partial-face update set by the caller.
/// Steps at the fluid's automatic Δt (capped by `fluid.time.max_dt`: the steady drag depends
/// on Δt, docs/COUPLING.md "The array's drag against Δt") in windows of max(100, 0.4 n²) steps
/// (n the largest cell count: the slowest viscous mode decays as (L/h)² steps) until the
/// window-mean drag changes by under [`STEADY`] of itself.
pub fn held_array_drag(scene: &Scene, gpu: Option<&GpuContext>, threads: usize) -> Result<ArrayDrag> {
    let mut c = HeldArray::new(scene, gpu, threads)?;
    let n = scene.fluid.as_ref().expect("checked").cells;
    let window = (0.4 * (*n.iter().max().unwrap() as f64).powi(2)).ceil().max(100.0) as u64;
    let mut last: Option<f64> = None;
    for w in 1..=MAX_WINDOWS {
        let f = c.mean_force(window)?;
        if last.is_some_and(|l| (f - l).abs() <= STEADY * f.abs()) {
            return Ok(c.drag(f, w * window));
        }
        last = Some(f);
    }
    Err(Error::Other(format!(
        "{}: the held sphere's drag did not become steady (window means within {STEADY:e}) in {} steps",
        scene.source.display(),
        MAX_WINDOWS * window
    )))
}

/// The held array's coupled run ([`held_array_drag`]) on either backend: the body held at its
/// DEM motion (at rest) over the fractions of t = 0, the flux driven after every fluid step.
pub struct HeldArray {
    run: Held,
    /// Drive axis and mean velocity U along it, m/s.
    axis: usize,
    u0: f64,
    rho: f64,
    mu: f64,
    h: f64,
    radius: f64,
    v_box: f64,
}

enum Held {
    Cpu { c: Box<CpuCoupled>, held: Vec<RigidMotion>, snap: Box<crate::backend::Snapshot> },
    Gpu(Box<GpuCoupled>),
}

impl HeldArray {
    /// The run of `scene` (checked as [`held_array_drag`] says) on the GPU of `gpu` when
    /// given, else on the CPU with `threads`.
    pub fn new(scene: &Scene, gpu: Option<&GpuContext>, threads: usize) -> Result<HeldArray> {
        let (axis, u0) = check_array(scene)?;
        let spec = scene.fluid.as_ref().expect("checked");
        let (h, n) = (spec.cell_size, spec.cells);
        let run = match gpu {
            Some(ctx) => {
                let c = GpuCoupled::new(ctx.clone(), scene)?;
                c.fraction();
                Held::Gpu(Box::new(c))
            }
            None => {
                let mut c = CpuCoupled::new(scene, threads)?;
                let snap = c.snapshot()?;
                let held = snap.bodies.iter().map(RigidMotion::of).collect();
                c.fraction(&snap);
                Held::Cpu { c: Box::new(c), held, snap: Box::new(snap) }
            }
        };
        Ok(HeldArray {
            run,
            axis,
            u0,
            rho: spec.water.density,
            mu: spec.water.viscosity,
            h,
            radius: scene.spheres[0].radius,
            v_box: (n[0] * n[1] * n[2]) as f64 * h.powi(3),
        })
    }

    /// The mean force of the drive over the next `steps` fluid steps, ρ V_box Σδ / ΣΔt (N).
    pub fn mean_force(&mut self, steps: u64) -> Result<f64> {
        let (mut impulse, mut time) = (0.0, 0.0);
        for _ in 0..steps {
            time += self.run.step()?;
            impulse += self.rho * self.v_box * self.run.drive(self.axis, self.u0)?;
        }
        Ok(impulse / time)
    }

    /// The drag factor of a steady mean force `f` (N) reached after `steps` steps.
    pub fn drag(&self, f: f64, steps: u64) -> ArrayDrag {
        let v_s = 4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3);
        let concentration = v_s / self.v_box;
        ArrayDrag {
            d_over_h: 2.0 * self.radius / self.h,
            concentration,
            k: f / (6.0 * std::f64::consts::PI * self.mu * self.radius * self.u0),
            k_ref: crate::reference::hasimoto_drag_factor(concentration),
            reynolds: self.u0.abs() * 2.0 * self.radius * self.rho / self.mu,
            steps,
        }
    }
}

impl Held {
    /// One fluid step with the bodies held; its Δt (s).
    fn step(&mut self) -> Result<f64> {
        match self {
            Held::Cpu { c, held, snap } => {
                let (dt, _, speed) = c.time_step(snap);
                c.refill();
                c.fluid_step(held, dt, speed)?;
                Ok(dt)
            }
            Held::Gpu(g) => g.held_step(),
        }
    }

    /// The drive after a step: δ = U − (the flux per unit area through the plane at index 0
    /// of `axis`) added to every updated face of that component and to the fluid parts of
    /// those faces (a uniform body force acts on all the water); returns δ (m/s). The GPU's
    /// component goes through the host mirror and back (f32 both ways, exact; its fluid parts
    /// are excesses over the face value and move with it).
    fn drive(&mut self, axis: usize, u0: f64) -> Result<f64> {
        match self {
            Held::Cpu { c, .. } => {
                let du = u0 - plane_flux(&c.fluid, axis);
                add_uniform(&mut c.fluid, axis, du);
                c.shift_fluid_parts(axis, du);
                Ok(du)
            }
            Held::Gpu(g) => {
                let g = &mut **g;
                let (d, q) = (&g.ctx.device, &g.ctx.queue);
                let buf = &g.fluid.buffers.u[axis];
                let field = &mut g.fluid.host.u[axis];
                let read = util::read_pod::<f32>(d, q, buf, field.data.len())?;
                for (o, x) in field.data.iter_mut().zip(read) {
                    *o = x as f64;
                }
                let du = u0 - plane_flux(&g.fluid.host, axis);
                add_uniform(&mut g.fluid.host, axis, du);
                let back: Vec<f32> = g.fluid.host.u[axis].data.iter().map(|&x| x as f32).collect();
                q.write_buffer(buf, 0, bytemuck::cast_slice(&back));
                Ok(du)
            }
        }
    }
}

/// The set-up [`held_array_drag`] needs; (axis, U) of the drive.
fn check_array(scene: &Scene) -> Result<(usize, f64)> {
    let file = &scene.source;
    let spec = scene.fluid.as_ref().ok_or_else(|| Error::case(file, "fluid", "the array benchmark needs a `fluid` section"))?;
    if scene.coupling.is_none() {
        return Err(Error::case(file, "coupling", "the array benchmark needs a `coupling` section"));
    }
    if scene.spheres.len() != 1 {
        return Err(Error::case(file, "spheres", format!("the array benchmark holds one sphere, not {}", scene.spheres.len())));
    }
    if spec.boundaries.sides().iter().flatten().any(|s| *s != Side::Periodic) {
        return Err(Error::case(file, "fluid.boundaries", "every side must be periodic (the sphere's images make the array)"));
    }
    if scene.gravity.iter().chain(&spec.gravity).any(|g| *g != 0.0) {
        return Err(Error::case(file, "gravity", "the array benchmark drives the flow itself: set gravity and fluid.gravity to [0, 0, 0]"));
    }
    let axes: Vec<usize> = (0..3).filter(|&a| spec.initial_velocity[a] != 0.0).collect();
    match axes[..] {
        [a] => Ok((a, spec.initial_velocity[a])),
        _ => Err(Error::case(
            file,
            "fluid.initial_velocity",
            "give the mean velocity of the drive along one axis, e.g. [0, 0, 0.001]",
        )),
    }
}

/// Face index along `axis` = 0 with the other two axes at (p, q).
fn plane_face(axis: usize, p: isize, q: isize) -> [isize; 3] {
    match axis {
        0 => [0, p, q],
        1 => [p, 0, q],
        _ => [p, q, 0],
    }
}

/// Mean velocity through the plane at index 0 of `axis` (m/s): the flux per unit area, the
/// same through every plane of a divergence-free periodic field.
fn plane_flux(fl: &CpuFluid, axis: usize) -> f64 {
    let n = fl.grid.n;
    let (np, nq) = match axis {
        0 => (n[1], n[2]),
        1 => (n[0], n[2]),
        _ => (n[0], n[1]),
    };
    let mut sum = 0.0;
    for q in 0..nq as isize {
        for p in 0..np as isize {
            let t = plane_face(axis, p, q);
            sum += fl.u[axis].at(t[0], t[1], t[2]);
        }
    }
    sum / (np * nq) as f64
}

/// `du` added to every updated face of component `axis`.
fn add_uniform(fl: &mut CpuFluid, axis: usize, du: f64) {
    let d = fl.grid.face_dims(axis);
    for k in 0..d[2] as isize {
        for j in 0..d[1] as isize {
            for i in 0..d[0] as isize {
                if fl.grid.face_updated(axis, [i, j, k]) {
                    let id = fl.u[axis].id(i, j, k);
                    fl.u[axis].data[id] += du;
                }
            }
        }
    }
}

/// `scene` with its water grid `factor` times finer over the same box (cells × factor,
/// h / factor: [`super::fluid::refined`]), everything else the same.
pub fn refined(scene: &Scene, factor: f64) -> Result<Scene> {
    let spec = scene.fluid.as_ref().ok_or_else(|| Error::case(&scene.source, "fluid", "nothing to refine"))?;
    let mut s = scene.clone();
    s.fluid = Some(super::fluid::refined(spec, factor)?);
    Ok(s)
}

/// The bound on |K/K_H − 1| at `d_over_h` for `mode`: the measured error and a margin
/// (measured on the CPU path at the automatic Δt, docs/COUPLING.md "Stokes drag of a periodic
/// array"):
/// blend −22.7 / −13.1 / −7.8 % at d/h = 4 / 6 / 8, fluid part −29.5 / −18.1 / −12.2 %.
pub fn drag_bound(mode: PartialFaces, d_over_h: f64) -> f64 {
    let blend = mode == PartialFaces::Blend;
    match d_over_h.round() as u32 {
        0..=4 => if blend { 0.25 } else { 0.31 },
        5..=6 => if blend { 0.15 } else { 0.20 },
        _ => if blend { 0.11 } else { 0.15 },
    }
}

/// Least order of |K/K_H − 1| between two grids (measured 1.36 and 1.78 for the blend, 1.21 and
/// 1.36 for the fluid part, d/h 4 → 6 → 8: the partial faces' error is at least first order
/// in h).
pub const DRAG_ORDER: f64 = 1.0;

fn mode_name(mode: PartialFaces) -> &'static str {
    match mode {
        PartialFaces::Blend => "blend",
        PartialFaces::FluidPart => "fluid_part",
    }
}

fn stokes_array(ctx: &Ctx) -> Result<Vec<Metric>> {
    let (gpu, threads) = match ctx.target {
        Target::Cpu { threads } => (None, threads),
        Target::Gpu(g) => (Some(g), 1),
    };
    let base = crate::case::load(&ctx.case)?;
    // The GPU runs the quick grids in the full form too: d/h = 8 takes thousands of held steps
    // of ~1 s each on lavapipe.
    let factors: &[f64] = if ctx.quick || gpu.is_some() { &[1.0, 1.5] } else { &[1.0, 1.5, 2.0] };
    let mut out = Vec::new();
    for mode in [PartialFaces::Blend, PartialFaces::FluidPart] {
        let mut runs = Vec::new();
        for &f in factors {
            let mut sc = refined(&base, f)?;
            sc.coupling
                .as_mut()
                .ok_or_else(|| Error::case(&ctx.case, "coupling", "the array benchmark needs a `coupling` section"))?
                .partial_faces = mode;
            let d = held_array_drag(&sc, gpu, threads)?;
            out.push(Metric::new(
                format!("K, d/h = {}, {} [-]", d.d_over_h.round(), mode_name(mode)),
                d.k,
                d.k_ref,
                Tolerance::Relative(drag_bound(mode, d.d_over_h)),
            ));
            runs.push(d);
        }
        let (a, b) = (runs[runs.len() - 2], runs[runs.len() - 1]);
        out.push(Metric::new(
            format!("order of |K/K_H − 1|, d/h {} → {}, {} [-]", a.d_over_h.round(), b.d_over_h.round(), mode_name(mode)),
            (a.error().abs() / b.error().abs()).ln() / (b.d_over_h / a.d_over_h).ln(),
            DRAG_ORDER,
            Tolerance::AtLeast,
        ));
    }
    Ok(out)
}
