//! DEM validation benchmarks (see the module docs of [`crate::validate`]).
//!
//! Each benchmark loads its case (`cases/validation/<case>`), runs it on the requested
//! backend and compares what it measures with a reference computed here from the case's own
//! inputs (materials, contact laws, initial velocities): Hertz theory, the spring–dashpot
//! restitution, the gross-sliding impulse relations, the energy lost in an impact. Several
//! independent impacts share one case (spheres far apart, a shared floor), so a benchmark is
//! a few hundred to a thousand steps of a few dozen spheres.
//!
//! `--quick` runs the same impacts with a time step twice as coarse (100 steps per contact
//! instead of 200) and the same tolerances: the discretisation error stays well below them
//! (each benchmark's tolerance comment gives what was measured). Ishibashi keeps its step
//! (about 110 per gravel contact). Every DEM benchmark is cheap (a few dozen spheres, at most
//! about 1300 steps), so quick and full differ little in wall time.

mod chung_ooi;
mod impacts;
mod ishibashi;

use crate::backend::{Backend, Snapshot};
use crate::dem::cpu::CpuBackend;
use crate::dem::gpu::GpuBackend;
use crate::error::{Error, Result};
use crate::scene::{Scene, WallShape};

use super::{Benchmark, Ctx, OnGpu, Target};

/// The DEM benchmarks, in table order.
pub fn benchmarks() -> Vec<Benchmark> {
    vec![
        Benchmark {
            name: "chung_ooi_1",
            title: "Chung & Ooi (2011) test 1: head-on Hertz impact of two spheres (glass, limestone) vs Hertz theory",
            case: "chung_ooi_1.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: chung_ooi::test1,
        },
        Benchmark {
            name: "chung_ooi_2",
            title: "Chung & Ooi (2011) test 2: Hertz impact on a rigid wall (Al, Mg alloy) vs Hertz theory",
            case: "chung_ooi_2.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: chung_ooi::test2,
        },
        Benchmark {
            name: "chung_ooi_3",
            title: "Chung & Ooi (2011) test 3: rebound ratio of a linear spring-dashpot vs e (clipped: closed form)",
            case: "chung_ooi_3.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: chung_ooi::test3,
        },
        Benchmark {
            name: "chung_ooi_4",
            title: "Chung & Ooi (2011) test 4: oblique Hertz impacts vs the gross-sliding impulse relations",
            case: "chung_ooi_4.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: chung_ooi::test4,
        },
        Benchmark {
            name: "impact_spin",
            title: "Spinning sphere on a wall: rebound velocity and spin vs the gross-sliding impulse relations",
            case: "impact_spin.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: impacts::spin,
        },
        Benchmark {
            name: "hertz_damping",
            title: "Hertz contact with restitution damping: rebound ratio vs the requested e at 0.5-5 m/s",
            case: "hertz_damping.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: impacts::hertz_damping,
        },
        Benchmark {
            name: "ishibashi_impact",
            title: "Ishibashi: abraded volume of a bonded block = beta C_w x the concrete's half of the closed-form impact energy loss",
            case: "ishibashi_impact.json",
            in_quick: true,
            gpu: OnGpu::Always,
            run: ishibashi::run,
        },
    ]
}

/// The benchmark's scene. In `--quick`, the time step is `coarsen` times the case's and the
/// step count shrinks to keep the simulated time.
fn load(ctx: &Ctx, coarsen: f64) -> Result<Scene> {
    let mut sc = crate::case::load(&ctx.case)?;
    if ctx.quick && coarsen > 1.0 {
        let end = sc.steps as f64 * sc.time.dt;
        sc.time.dt *= coarsen;
        sc.steps = (end / sc.time.dt).ceil() as u64;
    }
    Ok(sc)
}

/// The backend the context asks for.
fn backend(ctx: &Ctx, scene: &Scene) -> Result<Box<dyn Backend>> {
    Ok(match ctx.target {
        Target::Cpu { threads } => Box::new(CpuBackend::new(scene, threads)?),
        Target::Gpu(g) => {
            crate::dem::gpu::check_limits(scene, &g.device.limits())?;
            Box::new(GpuBackend::new(g, scene)?)
        }
    })
}

/// A benchmark case that does not have the shape its benchmark needs.
fn shape_error(scene: &Scene, what: impl std::fmt::Display) -> Error {
    Error::Other(format!("{}: {what}", scene.source.display()))
}

pub(crate) type V = [f64; 3];

fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V, s: f64) -> V {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn cross(a: V, b: V) -> V {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn norm(a: V) -> f64 {
    dot(a, a).sqrt()
}
fn f64x3(a: [f32; 4]) -> V {
    [a[0] as f64, a[1] as f64, a[2] as f64]
}

/// What a sphere touches in an impact benchmark.
#[derive(Clone, Copy)]
enum Partner {
    /// Another sphere (index).
    Sphere(usize),
    /// A plane wall: a point and the unit normal to the free side.
    Plane(V, V),
}

/// One impact: sphere `a` (a one-sphere body) against its partner.
#[derive(Clone, Copy)]
struct Impact {
    a: usize,
    partner: Partner,
}

impl Impact {
    /// Overlap r_a + r_b − d (or r − distance to the plane) in this snapshot, m; > 0 in contact.
    fn overlap(&self, scene: &Scene, s: &Snapshot) -> f64 {
        let xa = s.spheres[self.a].position();
        let ra = scene.spheres[self.a].radius;
        match self.partner {
            Partner::Sphere(b) => ra + scene.spheres[b].radius - norm(sub(s.spheres[b].position(), xa)),
            Partner::Plane(p, n) => ra - dot(sub(xa, p), n),
        }
    }

    /// Unit normal from the partner to sphere `a` at t = 0.
    fn normal(&self, scene: &Scene) -> V {
        let xa = body_of(scene, self.a).position;
        match self.partner {
            Partner::Sphere(b) => {
                let d = sub(xa, body_of(scene, b).position);
                scale(d, 1.0 / norm(d))
            }
            Partner::Plane(_, n) => n,
        }
    }

    /// Initial relative velocity of `a` with respect to its partner (walls are at rest), m/s.
    fn v0(&self, scene: &Scene) -> V {
        let va = body_of(scene, self.a).velocity;
        match self.partner {
            Partner::Sphere(b) => sub(va, body_of(scene, b).velocity),
            Partner::Plane(..) => va,
        }
    }
}

fn body_of(scene: &Scene, sphere: usize) -> &crate::scene::BodyInit {
    &scene.bodies[scene.spheres[sphere].body]
}

/// Every sphere against wall 0, which must be a resting plane; the spheres must be one-sphere
/// bodies.
fn wall_impacts(scene: &Scene) -> Result<Vec<Impact>> {
    let (p, n) = match scene.walls.first().map(|w| (&w.shape, w.velocity)) {
        Some((WallShape::Plane { point, normal }, v)) if v == [0.0; 3] => (*point, *normal),
        _ => return Err(shape_error(scene, "walls[0] must be a resting plane (the benchmark's floor)")),
    };
    single_sphere_bodies(scene)?;
    Ok((0..scene.spheres.len()).map(|a| Impact { a, partner: Partner::Plane(p, n) }).collect())
}

fn single_sphere_bodies(scene: &Scene) -> Result<()> {
    if scene.bodies.iter().any(|b| b.sphere_count != 1) {
        return Err(shape_error(scene, "every body must be a single sphere (no clumps)"));
    }
    Ok(())
}

/// Run the case's steps and return the final snapshot; every impact must have ended.
fn run_to_end(ctx: &Ctx, scene: &Scene, impacts: &[Impact]) -> Result<Snapshot> {
    let mut b = backend(ctx, scene)?;
    b.advance(scene.steps)?;
    let s = b.snapshot()?;
    for imp in impacts {
        if imp.overlap(scene, &s) > 0.0 {
            return Err(shape_error(
                scene,
                format!("sphere {} is still in contact at the end (raise time.end)", imp.a),
            ));
        }
    }
    Ok(s)
}

/// The restitution e the case file asks for between materials `a` and `b`: the `contacts` entry
/// of that pair, else `default_contact`, each defaulting to 0.5 (docs/CASE_FORMAT.md). Read from
/// the JSON itself, so a reference built on it does not depend on how the loader turns e into
/// damping parameters. A `gamma_n` law has no requested e: an error.
fn requested_restitution(scene: &Scene, a: usize, b: usize) -> Result<f64> {
    let path = &scene.source;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| shape_error(scene, e))?;
    let (na, nb) = (&scene.materials[a].name, &scene.materials[b].name);
    let is_pair = |c: &&serde_json::Value| {
        let m: Vec<&str> =
            c["materials"].as_array().map_or(Vec::new(), |m| m.iter().filter_map(|x| x.as_str()).collect());
        m.len() == 2 && ((m[0] == na && m[1] == nb) || (m[0] == nb && m[1] == na))
    };
    let law = v["contacts"].as_array().and_then(|cs| cs.iter().find(is_pair)).or(v.get("default_contact"));
    let Some(law) = law else {
        return Err(shape_error(scene, format!("no contact law for `{na}`–`{nb}`")));
    };
    if law.get("gamma_n").is_some() {
        return Err(shape_error(scene, format!("`{na}`–`{nb}`: the benchmark needs a `restitution` law, not gamma_n")));
    }
    Ok(law.get("restitution").and_then(|e| e.as_f64()).unwrap_or(0.5))
}

pub(crate) use crate::case::timestep::zeta_from_restitution as zeta_of;
pub(crate) use crate::dem::restitution::linear_clipped_restitution as clipped_restitution;

#[cfg(test)]
mod tests {
    use super::*;

    /// Restitution of the linear spring–dashpot with damping ratio ζ (MODEL.md §5):
    /// e = exp(−ζπ/√(1−ζ²)); 0 for ζ ≥ 1.
    fn dashpot_restitution(zeta: f64) -> f64 {
        if zeta >= 1.0 {
            0.0
        } else {
            (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp()
        }
    }

    #[test]
    fn restitution_closed_forms() {
        // ζ(e) = −ln e/√(π² + ln² e) inverts e(ζ).
        for e in [0.1f64, 0.5, 0.9] {
            let z = zeta_of(e);
            assert!((dashpot_restitution(z) - e).abs() < 1e-12);
            // Clipping only removes the dashpot's pull: the rebound is higher.
            assert!(clipped_restitution(z) > e);
        }
        assert!((clipped_restitution(0.0) - 1.0).abs() < 1e-12);
    }
}
