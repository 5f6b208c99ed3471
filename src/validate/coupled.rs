//! Coupled water–DEM validation benchmarks (see the module docs of [`crate::validate`]).
//!
//! | benchmark | case | full | `--quick` |
//! |---|---|---|---|
//! | `stokes_array` | one held sphere, d = 4 mm, in a 16 mm periodic box (c = 0.0082), Re = 0.004, d/h = 4 | K against Hasimoto (1959) at d/h = 4, 6, 8 and the order 6 → 8, both partial-face updates | d/h = 4, 6 and the order 4 → 6 |
//! | `outflow_crossing` | a sphere (d/h = 4) carried by a uniform 1 m/s stream out through an outflow side | the largest departure of its speed from the stream's until removed, both partial-face updates, CPU and GPU | the same |
//!
//! `stokes_array`'s drive is a host loop over the CPU field ([`held_array_drag`]), so it runs
//! on the CPU path only ([`OnGpu::Never`]); the GPU's coupled step is compared with the CPU's
//! in tests/coupling_gpu.rs. `outflow_crossing` steps the coupled run of either backend
//! ([`outflow_crossing`]).

use crate::coupling::case::PartialFaces;
use crate::coupling::rigid::RigidMotion;
use crate::coupling::CpuCoupled;
use crate::error::{Error, Result};
use crate::fluid::grid::Side;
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
            gpu: OnGpu::Never,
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
/// face of that component (a uniform body force: it keeps the field divergence-free), δ the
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
pub fn held_array_drag(scene: &Scene, threads: usize) -> Result<ArrayDrag> {
    let (axis, u0) = check_array(scene)?;
    let spec = scene.fluid.as_ref().expect("checked");
    let mut c = CpuCoupled::new(scene, threads)?;
    let (rho, mu, h, n) = (spec.water.density, spec.water.viscosity, spec.cell_size, spec.cells);
    let r = scene.spheres[0].radius;
    let v_s = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let v_box = (n[0] * n[1] * n[2]) as f64 * h.powi(3);
    let snap = c.snapshot()?;
    let held: Vec<RigidMotion> = snap.bodies.iter().map(RigidMotion::of).collect();
    c.fraction(&snap);
    let window = (0.4 * (*n.iter().max().unwrap() as f64).powi(2)).ceil().max(100.0) as u64;
    let mut last: Option<f64> = None;
    for w in 1..=MAX_WINDOWS {
        let (mut impulse, mut time) = (0.0, 0.0);
        for _ in 0..window {
            let (dt, _, speed) = c.time_step(&snap);
            c.fluid_step(&held, dt, speed)?;
            let du = u0 - plane_flux(&c, axis);
            add_uniform(&mut c, axis, du);
            impulse += rho * v_box * du;
            time += dt;
        }
        let f = impulse / time;
        if last.is_some_and(|l| (f - l).abs() <= STEADY * f.abs()) {
            let concentration = v_s / v_box;
            return Ok(ArrayDrag {
                d_over_h: 2.0 * r / h,
                concentration,
                k: f / (6.0 * std::f64::consts::PI * mu * r * u0),
                k_ref: crate::reference::hasimoto_drag_factor(concentration),
                reynolds: u0.abs() * 2.0 * r * rho / mu,
                steps: w * window,
            });
        }
        last = Some(f);
    }
    Err(Error::Other(format!(
        "{}: the held sphere's drag did not become steady (window means within {STEADY:e}) in {} steps",
        scene.source.display(),
        MAX_WINDOWS * window
    )))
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
fn plane_flux(c: &CpuCoupled, axis: usize) -> f64 {
    let n = c.fluid.grid.n;
    let (np, nq) = match axis {
        0 => (n[1], n[2]),
        1 => (n[0], n[2]),
        _ => (n[0], n[1]),
    };
    let mut sum = 0.0;
    for q in 0..nq as isize {
        for p in 0..np as isize {
            let t = plane_face(axis, p, q);
            sum += c.fluid.u[axis].at(t[0], t[1], t[2]);
        }
    }
    sum / (np * nq) as f64
}

/// `du` added to every updated face of component `axis`.
fn add_uniform(c: &mut CpuCoupled, axis: usize, du: f64) {
    let fl = &mut c.fluid;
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
/// blend −22.7 / −13.1 / −7.8 % at d/h = 4 / 6 / 8, fluid part −29.0 / −17.8 / −12.1 %.
pub fn drag_bound(mode: PartialFaces, d_over_h: f64) -> f64 {
    let blend = mode == PartialFaces::Blend;
    match d_over_h.round() as u32 {
        0..=4 => if blend { 0.25 } else { 0.31 },
        5..=6 => if blend { 0.15 } else { 0.20 },
        _ => if blend { 0.11 } else { 0.15 },
    }
}

/// Least order of |K/K_H − 1| between two grids (measured 1.36 and 1.78 for the blend, 1.20 and
/// 1.35 for the fluid part, d/h 4 → 6 → 8: the partial faces' error is at least first order
/// in h).
pub const DRAG_ORDER: f64 = 1.0;

fn mode_name(mode: PartialFaces) -> &'static str {
    match mode {
        PartialFaces::Blend => "blend",
        PartialFaces::FluidPart => "fluid_part",
    }
}

fn stokes_array(ctx: &Ctx) -> Result<Vec<Metric>> {
    let Target::Cpu { threads } = ctx.target else {
        return Err(Error::Other("stokes_array runs on the CPU path only".into()));
    };
    let base = crate::case::load(&ctx.case)?;
    let factors: &[f64] = if ctx.quick { &[1.0, 1.5] } else { &[1.0, 1.5, 2.0] };
    let mut out = Vec::new();
    for mode in [PartialFaces::Blend, PartialFaces::FluidPart] {
        let mut runs = Vec::new();
        for &f in factors {
            let mut sc = refined(&base, f)?;
            sc.coupling
                .as_mut()
                .ok_or_else(|| Error::case(&ctx.case, "coupling", "the array benchmark needs a `coupling` section"))?
                .partial_faces = mode;
            let d = held_array_drag(&sc, threads)?;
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
