//! Case files (JSON) → validated [`crate::scene::Scene`].
//!
//! The format is documented field by field in `docs/CASE_FORMAT.md` and in [`schema`]. Parsing
//! is strict (`deny_unknown_fields` everywhere); every problem becomes an
//! [`Error::Case`](crate::Error::Case) naming the file and the JSON path of the offending value
//! (`spheres[3].radius`, `generators[0].radius.uniform`, …). Spheres come from `spheres`, then
//! `sphere_files` (CSV, [`csv`]), then `generators` ([`generate`]), in that order; the time step
//! follows [`timestep`].

pub mod concrete;
pub mod csv;
pub mod generate;
pub mod gravel;
mod jsonpath;
pub mod rng;
pub mod schema;
pub mod timestep;

use std::collections::BTreeSet;
use std::f64::consts::PI;
use std::path::Path;

use crate::dem::types::{
    PairParams, DAMP_GAMMA, DAMP_RESTITUTION, MAX_MATERIALS, MAX_WALLS, MODEL_HERTZ, MODEL_LINEAR,
};
use crate::dem::restitution;
use crate::error::{Error, Result};
use crate::scene::{
    BlowupSpec, BodyInit, Concrete, FeedInfo, FiguresWhen, Material, NeighborSpec, OutputSpec, Scene, SphereInit,
    TimeStepInfo, TrackEvery, Wall, WallShape,
};
use generate::{Grid, Placed};
use schema::{CaseFile, ContactSpec, DtSpec, FiguresIn, GeneratorSpec, ModelSpec, Units, WallSpec, V3};
use timestep::LawEstimate;

/// Default steps per shortest contact of the auto time step.
pub const DEFAULT_STEPS_PER_CONTACT: f64 = 20.0;
/// Default number of VTK frames over a run.
pub const DEFAULT_FRAMES: u64 = 50;
/// Initial overlaps up to this fraction of the smaller radius are accepted.
pub const MAX_INITIAL_OVERLAP: f64 = 0.01;

/// SI sanity ranges (only with `units` = "SI").
pub mod si {
    /// m, largest sphere radius.
    pub const MAX_RADIUS: f64 = 100.0;
    /// kg/m³, largest density.
    pub const MAX_DENSITY: f64 = 1e5;
    /// Pa, largest Young's modulus.
    pub const MAX_YOUNGS: f64 = 1e13;
    /// N/m, largest spring constant.
    pub const MAX_STIFFNESS: f64 = 1e13;
    /// m/s, largest speed (spheres, walls, impact speed).
    pub const MAX_SPEED: f64 = 1e4;
    /// rad/s, largest angular speed.
    pub const MAX_SPIN: f64 = 1e7;
    /// m/s², largest |g|.
    pub const MAX_GRAVITY: f64 = 1e4;
    /// m, largest domain extent.
    pub const MAX_EXTENT: f64 = 1e5;
}

/// Load, validate and resolve a case file.
pub fn load(path: &Path) -> Result<Scene> {
    // An unreadable case is bad input like an invalid one (CLI exit 2).
    let text = std::fs::read_to_string(path).map_err(|e| {
        crate::Error::case(path, "$", format!("cannot read the case file: {e} (expected a readable JSON file)"))
    })?;
    parse_str(&text, path)
}

/// Parse case JSON; `path` names the file in errors and anchors relative paths. Every kind of
/// case may have `output.checkpoint_every` ([`checkpoint_every`]); the scene gets the text's
/// identity ([`crate::checkpoint::case_identity`]).
pub fn parse_str(text: &str, path: &Path) -> Result<Scene> {
    let mut scene = parse_kind(text, path)?;
    scene.output.checkpoint_every = checkpoint_every(text, path)?;
    scene.output.tracks = tracks(text, path)?;
    scene.case_hash = crate::checkpoint::case_identity(text);
    Ok(scene)
}

fn parse_kind(text: &str, path: &Path) -> Result<Scene> {
    if let Some(scene) = water_only(text, path)? {
        return Ok(scene);
    }
    if let Some(scene) = coupled(text, path)? {
        return Ok(scene);
    }
    let case: CaseFile = serde_json::from_str(text).map_err(|e| serde_error(text, path, e))?;
    Resolver {
        file: path,
        si: case.units == Units::Si,
    }
    .resolve(case)
}

/// `output.checkpoint_every`: simulated seconds between checkpoints, a number > 0 (absent:
/// none). A water-only case's `output` holds only this key (its frames are `fluid.output`'s).
fn checkpoint_every(text: &str, path: &Path) -> Result<Option<f64>> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else { return Ok(None) };
    let Some(o) = v.get("output") else { return Ok(None) };
    if v.get("fluid").is_some() && v.get("domain").is_none() && v.get("materials").is_none() {
        let obj = o.as_object().ok_or_else(|| Error::case(path, "output", "must be an object"))?;
        if let Some(k) = obj.keys().find(|k| k.as_str() != "checkpoint_every") {
            return Err(Error::case(
                path,
                format!("output.{k}"),
                "a water-only case's `output` holds only `checkpoint_every` (frames and series are set in \
                 `fluid.output`)",
            ));
        }
    }
    match o.get("checkpoint_every") {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(x) => match x.as_f64() {
            Some(t) if t.is_finite() && t > 0.0 => Ok(Some(t)),
            _ => Err(Error::case(
                path,
                "output.checkpoint_every",
                format!(
                    "{x} is not a time: expected simulated seconds between checkpoints, a number > 0 (or no key: \
                     no checkpoints)"
                ),
            )),
        },
    }
}

/// `output.tracks`: gravel trajectories into `tracks.csv` ([`crate::output::tracks`]): a
/// number > 0 (simulated seconds between samples) or `"step"` (every series stop); absent or
/// `null`: none. A water-only case has no gravel and refuses the key ([`checkpoint_every`]).
fn tracks(text: &str, path: &Path) -> Result<Option<TrackEvery>> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else { return Ok(None) };
    let Some(x) = v.get("output").and_then(|o| o.get("tracks")) else { return Ok(None) };
    match x {
        serde_json::Value::Null => Ok(None),
        serde_json::Value::String(s) if s == "step" => Ok(Some(TrackEvery::Step)),
        _ => match x.as_f64() {
            Some(t) if t.is_finite() && t > 0.0 => Ok(Some(TrackEvery::Seconds(t))),
            _ => Err(Error::case(
                path,
                "output.tracks",
                format!(
                    "{x} is not a sampling interval: expected simulated seconds between samples of the gravel \
                     trajectories, a number > 0, or \"step\" (every series stop; a coupled run: every coupled \
                     step), or no key (no tracks.csv)"
                ),
            )),
        },
    }
}

/// A case with a top-level `fluid` section is a water-only case: `name`, `units`, an optional
/// `description` (free text, e.g. what a validation case's run function does with it) and `fluid`
/// ([`crate::fluid::FluidSpec`], documented in docs/FLUID.md) and nothing else. Returns `None`
/// for DEM cases and for coupled ones (`fluid` with DEM parts: [`coupled`]).
fn water_only(text: &str, path: &Path) -> Result<Option<Scene>> {
    let v: serde_json::Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(_) => return Ok(None), // the DEM parser reports the syntax error with its position
    };
    let Some(obj) = v.as_object() else { return Ok(None) };
    let Some(fluid) = obj.get("fluid") else { return Ok(None) };
    if obj.keys().any(|k| !["name", "units", "description", "fluid", "output"].contains(&k.as_str())) {
        // Water and DEM parts: a coupled case.
        return Ok(None);
    }
    if obj.get("description").is_some_and(|d| !d.is_string()) {
        return Err(Error::case(path, "description", "must be a string (free text)"));
    }
    let spec = crate::fluid::FluidSpec::from_json(path, &fluid.to_string())?;
    let name = obj.get("name").and_then(|n| n.as_str()).map(String::from).unwrap_or_else(|| {
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into())
    });
    let lo = spec.origin;
    let hi = [0, 1, 2].map(|k| lo[k] + spec.cells[k] as f64 * spec.cell_size);
    let mut scene = Scene::empty(&name, lo, hi);
    scene.source = path.to_path_buf();
    scene.gravity = spec.gravity;
    scene.steps = 0;
    scene.fluid = Some(spec);
    Ok(Some(scene))
}

/// A case with `fluid` and DEM parts (`domain`, `materials`, bodies, ...) is a coupled case:
/// the DEM part resolves as any DEM case, `fluid` as a water-only case's, and `coupling`
/// ([`crate::coupling::CouplingSpec`], default when absent) says how the water sees the
/// bodies; [`crate::coupling::case::check_scene`] then checks the two together. A `coupling`
/// section without `fluid` is an error. Returns `None` for other cases.
fn coupled(text: &str, path: &Path) -> Result<Option<Scene>> {
    let mut v: serde_json::Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(_) => return Ok(None),
    };
    let Some(obj) = v.as_object_mut() else { return Ok(None) };
    let fluid = obj.remove("fluid");
    let coupling = obj.remove("coupling");
    if fluid.is_some() {
        if obj.get("description").is_some_and(|d| !d.is_string()) {
            return Err(Error::case(path, "description", "must be a string (free text)"));
        }
        obj.remove("description");
    }
    let Some(fluid) = fluid else {
        if coupling.is_some() {
            return Err(Error::case(path, "coupling", "a `coupling` section needs a `fluid` section (the water grid): add `fluid` or remove `coupling`"));
        }
        return Ok(None);
    };
    let spec = crate::fluid::FluidSpec::from_json(path, &fluid.to_string())?;
    let coupling = match &coupling {
        Some(c) => crate::coupling::case::parse(path, c)?,
        None => crate::coupling::CouplingSpec::default(),
    };
    let rest = serde_json::to_string_pretty(&v).map_err(|e| Error::Other(e.to_string()))?;
    let case: CaseFile = serde_json::from_str(&rest).map_err(|e| serde_error(&rest, path, e))?;
    let mut scene = Resolver { file: path, si: case.units == Units::Si }.resolve(case)?;
    scene.fluid = Some(spec);
    scene.coupling = Some(coupling);
    crate::coupling::case::check_scene(&scene)?;
    Ok(Some(scene))
}

/// Turn a serde_json error into `Error::Case` with the JSON path at its position.
fn serde_error(text: &str, file: &Path, e: serde_json::Error) -> Error {
    let msg = e.to_string();
    let mut path = if e.line() == 0 {
        "$".to_string()
    } else {
        jsonpath::path_at(text, e.line(), e.column())
    };
    match e.classify() {
        serde_json::error::Category::Syntax | serde_json::error::Category::Eof => {
            return Error::case(file, path, format!("invalid JSON: {msg}"));
        }
        _ => {}
    }
    // Walls and generators are internally tagged: serde buffers each element, and serde_json
    // then reports the error at the end of the whole array. Find the element by deserializing
    // the elements one by one.
    if path == "walls" || path == "generators" {
        if let Ok(doc) = serde_json::from_str::<serde_json::Value>(text) {
            if let Some(items) = doc.get(&path).and_then(|v| v.as_array()) {
                let bad = items.iter().position(|it| {
                    if path == "walls" {
                        serde_json::from_value::<WallSpec>(it.clone()).is_err()
                    } else {
                        serde_json::from_value::<GeneratorSpec>(it.clone()).is_err()
                    }
                });
                if let Some(i) = bad {
                    path = format!("{path}[{i}]");
                    if msg.starts_with("unknown variant") && msg.contains("`uniform`") {
                        path.push_str(".radius");
                    } else if let Some(rest) = msg.strip_prefix("unknown field `") {
                        if let Some(name) = rest.split('`').next() {
                            path = jsonpath::join(&path, name);
                        }
                    }
                }
            }
        }
    }
    if let Some(rest) = msg.strip_prefix("missing field `") {
        if let Some(name) = rest.split('`').next() {
            path = jsonpath::join(&path, name);
        }
    }
    Error::case(file, path, msg)
}

/// "spheres[3]" or "sphere_files[0], line 12 of bed.csv".
fn describe(s: &Placed) -> String {
    if s.label.is_empty() {
        s.source.clone()
    } else {
        format!("{}, {}", s.source, s.label)
    }
}

fn vlen(v: V3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A material while resolving (keeps what the scene drops: optional values, rigidity).
struct Mat {
    name: String,
    density: Option<f64>,
    youngs: Option<f64>,
    poisson: f64,
    rigid: bool,
}

struct Resolver<'a> {
    file: &'a Path,
    si: bool,
}

impl<'a> Resolver<'a> {
    fn err(&self, path: impl Into<String>, msg: impl Into<String>) -> Error {
        Error::case(self.file, path, msg)
    }

    /// Check an SI upper bound (only with units = "SI").
    fn si_max(&self, path: &str, what: &str, v: f64, max: f64, unit: &str) -> Result<()> {
        if self.si && v > max {
            return Err(self.err(
                path,
                format!(
                    "{what} {v} {unit} is outside the SI sanity range (expected at most {max} {unit}; \
                     set \"units\": \"consistent\" for other unit systems)"
                ),
            ));
        }
        Ok(())
    }

    fn positive(&self, path: &str, what: &str, v: f64, unit: &str) -> Result<()> {
        if !(v > 0.0 && v.is_finite()) {
            return Err(self.err(path, format!("{what} {v} {unit} (expected > 0)")));
        }
        Ok(())
    }

    fn non_negative(&self, path: &str, what: &str, v: f64) -> Result<()> {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(self.err(path, format!("{what} {v} (expected ≥ 0)")));
        }
        Ok(())
    }

    fn material_index(&self, mats: &[Mat], name: &str, path: &str) -> Result<usize> {
        mats.iter().position(|m| m.name == name).ok_or_else(|| {
            let names: Vec<&str> = mats.iter().map(|m| m.name.as_str()).collect();
            self.err(
                path,
                format!("unknown material `{name}` (expected one of {names:?})"),
            )
        })
    }

    fn sphere_density(&self, m: &Mat, over: Option<f64>, path: &str) -> Result<f64> {
        match over.or(m.density) {
            Some(d) => Ok(d),
            None => Err(self.err(
                path,
                format!(
                    "material `{}` has no density (expected a density on the material or on the \
                     sphere)",
                    m.name
                ),
            )),
        }
    }

    fn resolve(&self, case: CaseFile) -> Result<Scene> {
        let file = self.file;

        // Domain and gravity.
        let (dmin, dmax) = (case.domain.min, case.domain.max);
        for k in 0..3 {
            if !(dmin[k] < dmax[k]) {
                return Err(self.err(
                    "domain.max",
                    format!(
                        "max[{k}] = {} is not above min[{k}] = {} (expected min < max)",
                        dmax[k], dmin[k]
                    ),
                ));
            }
            self.si_max(
                "domain.max",
                "domain extent",
                dmax[k] - dmin[k],
                si::MAX_EXTENT,
                "m",
            )?;
        }
        let gravity = case.gravity.unwrap_or([0.0, 0.0, -9.81]);
        self.si_max(
            "gravity",
            "|gravity|",
            vlen(gravity),
            si::MAX_GRAVITY,
            "m/s²",
        )?;

        // Materials.
        if case.materials.is_empty() {
            return Err(self.err("materials", "no materials (expected 1 to 8)"));
        }
        if case.materials.len() > MAX_MATERIALS {
            return Err(self.err(
                "materials",
                format!(
                    "{} materials (expected at most {MAX_MATERIALS})",
                    case.materials.len()
                ),
            ));
        }
        let mut mats: Vec<Mat> = Vec::new();
        for (i, m) in case.materials.iter().enumerate() {
            let p = format!("materials[{i}]");
            if m.name.is_empty() {
                return Err(self.err(
                    format!("{p}.name"),
                    "empty name (expected a non-empty string)",
                ));
            }
            if mats.iter().any(|o| o.name == m.name) {
                return Err(self.err(
                    format!("{p}.name"),
                    format!(
                        "material `{}` is defined twice (expected unique names)",
                        m.name
                    ),
                ));
            }
            if let Some(d) = m.density {
                self.positive(&format!("{p}.density"), "density", d, "kg/m³")?;
                self.si_max(
                    &format!("{p}.density"),
                    "density",
                    d,
                    si::MAX_DENSITY,
                    "kg/m³",
                )?;
            }
            if let Some(e) = m.youngs_modulus {
                self.positive(&format!("{p}.youngs_modulus"), "Young's modulus", e, "Pa")?;
                self.si_max(
                    &format!("{p}.youngs_modulus"),
                    "Young's modulus",
                    e,
                    si::MAX_YOUNGS,
                    "Pa",
                )?;
            }
            let nu = match (m.poisson, m.youngs_modulus) {
                (Some(nu), _) => nu,
                (None, Some(_)) => 0.25,
                (None, None) => 0.0,
            };
            if !(-1.0..0.5).contains(&nu) {
                return Err(self.err(
                    format!("{p}.poisson"),
                    format!("Poisson ratio {nu} (expected −1 ≤ ν < 0.5)"),
                ));
            }
            mats.push(Mat {
                name: m.name.clone(),
                density: m.density,
                youngs: m.youngs_modulus,
                poisson: nu,
                rigid: m.rigid,
            });
        }

        // Walls.
        if case.walls.len() > MAX_WALLS {
            return Err(self.err(
                "walls",
                format!("{} walls (expected at most {MAX_WALLS})", case.walls.len()),
            ));
        }
        let mut walls = Vec::new();
        for (i, w) in case.walls.iter().enumerate() {
            walls.push(self.wall(w, i, &mats)?);
        }

        // Gravel templates and grading curves (checked; templates are built on first use).
        let lib = gravel::Library::new(&case.templates, &case.gradings, file, self.si)?;

        // Spheres: explicit, files, generators. Clumps put their members into `placed` too
        // (contiguous, world centres) and are listed in `clumps` with their first member.
        let mut placed: Vec<Placed> = Vec::new();
        let mut clumps: Vec<(usize, gravel::Clump)> = Vec::new();
        for (i, s) in case.spheres.iter().enumerate() {
            let p = format!("spheres[{i}]");
            let mi = self.material_index(&mats, &s.material, &format!("{p}.material"))?;
            self.positive(&format!("{p}.radius"), "radius", s.radius, "m")?;
            if let Some(d) = s.density {
                self.positive(&format!("{p}.density"), "density", d, "kg/m³")?;
            }
            let density = self.sphere_density(&mats[mi], s.density, &format!("{p}.density"))?;
            placed.push(Placed {
                position: s.position,
                radius: s.radius,
                velocity: s.velocity,
                angular_velocity: s.angular_velocity,
                density,
                material: mi,
                source: p,
                label: String::new(),
            });
        }
        for (i, f) in case.sphere_files.iter().enumerate() {
            let p = format!("sphere_files[{i}]");
            let mi = self.material_index(&mats, &f.material, &format!("{p}.material"))?;
            let scale = f.scale.unwrap_or(1.0);
            self.positive(&format!("{p}.scale"), "scale", scale, "")?;
            let csv_path = match file.parent() {
                Some(dir) => dir.join(&f.path),
                None => Path::new(&f.path).to_path_buf(),
            };
            let text = std::fs::read_to_string(&csv_path).map_err(|e| {
                self.err(
                    format!("{p}.path"),
                    format!(
                        "cannot read sphere file {} ({e}; expected a CSV path relative to the case file)",
                        csv_path.display()
                    ),
                )
            })?;
            let rows = csv::parse(&text, &csv_path).map_err(|m| self.err(p.clone(), m))?;
            let shown = csv_path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            for r in rows {
                let label = format!("line {} of {shown}", r.line);
                let density = match r.density {
                    Some(d) => d,
                    None => self
                        .sphere_density(&mats[mi], None, &p)
                        .map_err(|e| match e {
                            Error::Case { file, path, msg } => Error::Case {
                                file,
                                path,
                                msg: format!("{label}: {msg}"),
                            },
                            other => other,
                        })?,
                };
                let sc = |v: V3| [v[0] * scale, v[1] * scale, v[2] * scale];
                placed.push(Placed {
                    position: sc(r.position),
                    radius: r.radius * scale,
                    velocity: sc(r.velocity),
                    angular_velocity: [0.0; 3],
                    density,
                    material: mi,
                    source: p.clone(),
                    label,
                });
            }
        }
        for (i, g) in case.generators.iter().enumerate() {
            let p = format!("generators[{i}]");
            let new = match g {
                GeneratorSpec::Lattice(l) => {
                    let mi = self.material_index(&mats, &l.material, &format!("{p}.material"))?;
                    let d = self.sphere_density(&mats[mi], None, &format!("{p}.material"))?;
                    generate::lattice(l, file, &p, mi, d)?
                }
                GeneratorSpec::RandomPack(r) => {
                    let mi = self.material_index(&mats, &r.material, &format!("{p}.material"))?;
                    let d = self.sphere_density(&mats[mi], None, &format!("{p}.material"))?;
                    generate::random_pack(r, file, &p, mi, d, &placed, &walls)?
                }
                GeneratorSpec::ClumpPack(c) => {
                    let mi = self.material_index(&mats, &c.material, &format!("{p}.material"))?;
                    let d = self.sphere_density(&mats[mi], None, &format!("{p}.material"))?;
                    let made = gravel::clump_pack(c, &lib, file, &p, mi, d, &placed, &walls)?;
                    let mut new = Vec::new();
                    for (k, cl) in made.into_iter().enumerate() {
                        let start = placed.len() + new.len();
                        for (m, (w, (_, r))) in cl.world.iter().zip(&cl.members).enumerate() {
                            new.push(Placed {
                                position: *w,
                                radius: *r,
                                velocity: cl.velocity,
                                angular_velocity: cl.angular_velocity,
                                density: d,
                                material: mi,
                                source: p.clone(),
                                label: format!("generated clump {k}, member {m}"),
                            });
                        }
                        clumps.push((start, cl));
                    }
                    new
                }
            };
            placed.extend(new);
        }
        // Bonded concrete: its one-sphere bodies follow every other initial body.
        let concrete_built = match &case.concrete {
            None => None,
            Some(c) => {
                let mi = self.material_index(&mats, &c.material, "concrete.material")?;
                let d = self.sphere_density(&mats[mi], None, "concrete.material")?;
                if let Some(o) = placed.iter().find(|s| s.material == mi) {
                    return Err(self.err(
                        "concrete.material",
                        format!(
                            "material `{}` is also used by {} (expected a material of its own for \
                             the concrete)",
                            c.material,
                            describe(o)
                        ),
                    ));
                }
                let first = placed.len();
                let b = concrete::build(c, file, mi, d, first, dmin, dmax, self.si)?;
                placed.extend(b.placed.iter().cloned());
                Some((mi, first, b))
            }
        };
        if placed.is_empty() && case.feeds.is_empty() {
            return Err(self.err(
                "spheres",
                "the case has no spheres (expected at least one from spheres, sphere_files, generators or feeds)",
            ));
        }
        // Owning body (in scene order) and body mass of every placed sphere.
        let mut owner = Vec::with_capacity(placed.len());
        let mut body_mass = Vec::with_capacity(placed.len());
        {
            let (mut i, mut ci, mut body) = (0usize, 0usize, 0usize);
            while i < placed.len() {
                if ci < clumps.len() && clumps[ci].0 == i {
                    let c = &clumps[ci].1;
                    for _ in 0..c.members.len() {
                        owner.push(body);
                        body_mass.push(c.mass);
                    }
                    i += c.members.len();
                    ci += 1;
                } else {
                    let s = &placed[i];
                    owner.push(body);
                    body_mass.push(s.density * 4.0 / 3.0 * PI * s.radius.powi(3));
                    i += 1;
                }
                body += 1;
            }
        }
        self.check_spheres(&placed, &owner, dmin, dmax, &walls)?;

        // Sediment feeds: whole schedules, after the initial bodies.
        let mut fed: Vec<(usize, gravel::Clump)> = Vec::new();
        let mut feed_names = Vec::new();
        for (i, f) in case.feeds.iter().enumerate() {
            let p = format!("feeds[{i}]");
            let mi = self.material_index(&mats, &f.material, &format!("{p}.material"))?;
            let d = self.sphere_density(&mats[mi], None, &format!("{p}.material"))?;
            self.si_max(&format!("{p}.velocity"), "feed speed", vlen(f.velocity), si::MAX_SPEED, "m/s")?;
            let made = gravel::feed(f, &lib, file, &p, mi, d, &walls, (dmin, dmax), gravity)?;
            if made.is_empty() {
                return Err(self.err(
                    format!("{p}.rate"),
                    format!(
                        "the feed inserts no body: rate × (end − start) = {:e} m³ is less than one body                          (expected a higher rate or a longer feed)",
                        f.rate * (f.end - f.start)
                    ),
                ));
            }
            for c in &made {
                for (_, r) in &c.members {
                    self.si_max(&format!("{p}.grading"), "member radius", *r, si::MAX_RADIUS, "m")?;
                }
            }
            if let Some((cm, _, b)) = &concrete_built {
                if mi == *cm {
                    return Err(self.err(
                        format!("{p}.material"),
                        format!(
                            "material `{}` is the concrete's (expected a material of its own for the \
                             feed)",
                            f.material
                        ),
                    ));
                }
                for (ri, (lo, hi)) in b.boxes.iter().enumerate() {
                    if (0..3).all(|k| f.region.min[k] < hi[k] && lo[k] < f.region.max[k]) {
                        return Err(self.err(
                            format!("{p}.region"),
                            format!(
                                "the feed region overlaps the concrete of concrete.regions[{ri}] \
                                 ({lo:?} to {hi:?}) (expected fed bodies to appear outside the concrete)"
                            ),
                        ));
                    }
                }
            }
            feed_names.push(f.name.clone().unwrap_or_else(|| format!("feed{i}")));
            fed.extend(made.into_iter().map(|c| (i, c)));
        }
        let outflows = gravel::count_planes(&case.outflows, file, "outflows", "outflow")?;
        let passages = gravel::count_planes(&case.passages, file, "passages", "passage")?;
        let beta = case.beta.unwrap_or(1.0);
        self.positive("beta", "beta", beta, "")?;

        // Which material pairs occur.
        let n = mats.len();
        let sphere_mats: BTreeSet<usize> = placed
            .iter()
            .map(|s| s.material)
            .chain(fed.iter().map(|(_, c)| c.material))
            .collect();
        let wall_mats: BTreeSet<usize> = walls.iter().map(|w| w.material).collect();
        let occurs = |a: usize, b: usize| {
            (sphere_mats.contains(&a) && sphere_mats.contains(&b))
                || (sphere_mats.contains(&a) && wall_mats.contains(&b))
                || (sphere_mats.contains(&b) && wall_mats.contains(&a))
        };

        // Contact laws.
        let mut listed: Vec<Option<usize>> = vec![None; n * n];
        for (i, c) in case.contacts.iter().enumerate() {
            let p = format!("contacts[{i}]");
            let [a, b] = match &c.materials {
                Some(ab) => ab,
                None => {
                    return Err(self.err(
                        format!("{p}.materials"),
                        "missing field `materials` (expected two material names)",
                    ))
                }
            };
            let ia = self.material_index(&mats, a, &format!("{p}.materials[0]"))?;
            let ib = self.material_index(&mats, b, &format!("{p}.materials[1]"))?;
            if let Some(prev) = listed[ia * n + ib] {
                return Err(self.err(
                    format!("{p}.materials"),
                    format!("pair `{a}`–`{b}` is already given by contacts[{prev}] (expected each pair once)"),
                ));
            }
            self.check_contact(c, &p)?;
            listed[ia * n + ib] = Some(i);
            listed[ib * n + ia] = Some(i);
        }
        if let Some(d) = &case.default_contact {
            if d.materials.is_some() {
                return Err(self.err(
                    "default_contact.materials",
                    "default_contact applies to all unlisted pairs (expected no `materials` here)",
                ));
            }
            self.check_contact(d, "default_contact")?;
        }
        let mut pairs = vec![PairParams::default(); n * n];
        let mut laws: Vec<Option<LawEstimate>> = vec![None; n * n];
        for a in 0..n {
            for b in a..n {
                let (spec, p) = match (listed[a * n + b], &case.default_contact) {
                    (Some(i), _) => (&case.contacts[i], format!("contacts[{i}]")),
                    (None, Some(d)) => (d, "default_contact".to_string()),
                    (None, None) => {
                        if occurs(a, b) {
                            return Err(self.err(
                                "contacts",
                                format!(
                                    "no contact law for materials `{}`–`{}` (expected a contacts \
                                     entry for this pair or a default_contact)",
                                    mats[a].name, mats[b].name
                                ),
                            ));
                        }
                        continue;
                    }
                };
                let res = self.law(spec, &p, &mats, a, b);
                let (pp, est) = match res {
                    Ok(v) => v,
                    Err(e) if occurs(a, b) || listed[a * n + b].is_some() => return Err(e),
                    Err(_) => continue, // default law that cannot apply to a pair that never meets
                };
                pairs[a * n + b] = pp;
                pairs[b * n + a] = pp;
                laws[a * n + b] = Some(est);
                laws[b * n + a] = Some(est);
            }
        }

        // Smallest mass and radius of each sphere material.
        let mut min_mass = vec![f64::INFINITY; n];
        let mut min_rad = vec![f64::INFINITY; n];
        let mut max_speed: f64 = 0.0;
        // (A clump counts with its body mass and its smallest member radius.)
        for (s, &m) in placed.iter().zip(&body_mass) {
            min_mass[s.material] = min_mass[s.material].min(m);
            min_rad[s.material] = min_rad[s.material].min(s.radius);
            max_speed = max_speed.max(vlen(s.velocity));
        }
        for (_, c) in &fed {
            min_mass[c.material] = min_mass[c.material].min(c.mass);
            for (_, r) in &c.members {
                min_rad[c.material] = min_rad[c.material].min(*r);
            }
            max_speed = max_speed.max(vlen(c.velocity));
        }
        for w in &walls {
            max_speed = max_speed.max(vlen(w.velocity));
        }

        // Time step.
        let impact_speed = match case.time.impact_speed {
            Some(v) => {
                self.positive("time.impact_speed", "impact_speed", v, "m/s")?;
                self.si_max("time.impact_speed", "impact_speed", v, si::MAX_SPEED, "m/s")?;
                v
            }
            None => {
                let g = vlen(gravity);
                let h = if g > 0.0 {
                    (0..3)
                        .map(|k| (gravity[k] / g).abs() * (dmax[k] - dmin[k]))
                        .sum::<f64>()
                } else {
                    0.0
                };
                (2.0 * max_speed + (2.0 * g * h).sqrt()).max(1e-3)
            }
        };
        let mut t_c_min = f64::INFINITY;
        let mut omega_max: f64 = 0.0;
        let mut consider = |law: &LawEstimate, m: f64, r: f64| {
            let e = timestep::estimate(law, m, r, impact_speed);
            t_c_min = t_c_min.min(e.contact_time);
            omega_max = omega_max.max(e.omega_max);
        };
        for &a in &sphere_mats {
            for &b in &sphere_mats {
                if b < a {
                    continue;
                }
                if let Some(law) = &laws[a * n + b] {
                    let m = min_mass[a] * min_mass[b] / (min_mass[a] + min_mass[b]);
                    let r = min_rad[a] * min_rad[b] / (min_rad[a] + min_rad[b]);
                    consider(law, m, r);
                }
            }
            for &w in &wall_mats {
                if let Some(law) = &laws[a * n + w] {
                    consider(law, min_mass[a], min_rad[a]);
                }
            }
        }
        // Concrete bonds: k_n = E A / (2 r_c), A = 4 r_c², between two spheres (m* = m/2); the
        // bond's half period π/ω counts as a contact duration.
        if let Some((cm, _, b)) = &concrete_built {
            let e = timestep::bond_estimate(b.youngs_modulus, b.placed[0].radius, min_mass[*cm], b.shear_ratio);
            t_c_min = t_c_min.min(e.contact_time);
            omega_max = omega_max.max(e.omega_max);
        }
        if !(t_c_min.is_finite() && t_c_min > 0.0 && omega_max > 0.0) {
            return Err(self.err(
                "contacts",
                format!(
                    "cannot estimate a contact time (t_c = {t_c_min} s, ω_max = {omega_max} rad/s; \
                     expected positive stiffnesses and masses)"
                ),
            ));
        }
        let dt_stable = timestep::stable_dt(omega_max);
        let spc = case
            .time
            .steps_per_contact
            .unwrap_or(DEFAULT_STEPS_PER_CONTACT);
        if !(spc >= 1.0 && spc.is_finite()) {
            return Err(self.err(
                "time.steps_per_contact",
                format!("steps_per_contact {spc} (expected ≥ 1)"),
            ));
        }
        let (dt, auto) = match case.time.dt {
            DtSpec::Auto => {
                let dt = t_c_min / spc;
                if dt > dt_stable && !case.time.allow_unstable {
                    return Err(self.err(
                        "time.steps_per_contact",
                        format!(
                            "auto dt {dt:.3e} s (t_c {t_c_min:.3e} s / {spc}) exceeds the stability \
                             limit {dt_stable:.3e} s (2/(ω_max√12)); use at least {:.1} steps per contact",
                            t_c_min / dt_stable
                        ),
                    ));
                }
                (dt, true)
            }
            DtSpec::Fixed(dt) => {
                if !(dt > 0.0 && dt.is_finite()) {
                    return Err(
                        self.err("time.dt", format!("dt {dt} s (expected > 0 or \"auto\")"))
                    );
                }
                if dt > dt_stable && !case.time.allow_unstable {
                    return Err(self.err(
                        "time.dt",
                        format!(
                            "{dt:e} s exceeds the stability limit {dt_stable:.3e} s (2/(ω_max√12)); \
                             use \"auto\" or at most {dt_stable:.3e} s (or allow_unstable: true)"
                        ),
                    ));
                }
                (dt, false)
            }
        };
        let steps = match (case.time.steps, case.time.end) {
            (Some(_), Some(_)) => {
                return Err(self.err("time", "both steps and end given (expected one of them)"))
            }
            (Some(s), None) => {
                if s == 0 {
                    return Err(self.err("time.steps", "steps 0 (expected ≥ 1)"));
                }
                s
            }
            (None, end) => {
                let end = end.unwrap_or(1.0);
                self.positive("time.end", "end", end, "s")?;
                let s = (end / dt * (1.0 - 1e-12)).ceil();
                if s > 1e15 {
                    return Err(self.err(
                        "time.end",
                        format!(
                            "end {end} s needs {s:e} steps of {dt:e} s (expected at most 1e15)"
                        ),
                    ));
                }
                (s as u64).max(1)
            }
        };
        let time = TimeStepInfo {
            dt,
            auto,
            contact_time_min: t_c_min,
            dt_stable,
            steps_per_contact: t_c_min / dt,
            impact_speed,
        };

        // Output, neighbours, blow-up.
        let o = &case.output;
        let frame_every = match (o.frame_every, o.frame_interval) {
            (Some(_), Some(_)) => {
                return Err(self.err(
                    "output",
                    "both frame_every and frame_interval given (expected one of them)",
                ))
            }
            (Some(f), None) => f,
            (None, Some(t)) => {
                self.non_negative("output.frame_interval", "frame_interval", t)?;
                if t == 0.0 {
                    0
                } else {
                    ((t / dt).round() as u64).max(1)
                }
            }
            (None, None) => (steps / DEFAULT_FRAMES).max(1),
        };
        let series_every = match o.series_every {
            Some(0) => return Err(self.err("output.series_every", "series_every 0 (expected ≥ 1)")),
            Some(s) => s,
            None => (steps / 1000).max(1),
        };
        let rmin = placed
            .iter()
            .map(|s| s.radius)
            .chain(fed.iter().flat_map(|(_, c)| c.members.iter().map(|m| m.1)))
            .fold(f64::INFINITY, f64::min);
        let skin = case.neighbor.skin.unwrap_or(0.2 * rmin);
        self.positive("neighbor.skin", "skin", skin, "m")?;
        // A lattice sphere has its lattice neighbours within 2 r_c + skin (6 with the default
        // skin); the default capacity leaves 18 slots beside them.
        let lattice_nb = concrete_built
            .as_ref()
            .map(|(_, _, b)| concrete::lattice_neighbors(b.placed[0].radius, skin))
            .unwrap_or(0);
        let capacity = case.neighbor.capacity.unwrap_or(24.max(lattice_nb + 18));
        if !(1..=1024).contains(&capacity) {
            return Err(self.err(
                "neighbor.capacity",
                format!("capacity {capacity} (expected 1 ..= 1024)"),
            ));
        }
        if capacity <= lattice_nb {
            return Err(self.err(
                "neighbor.capacity",
                format!(
                    "capacity {capacity} is too small for the concrete lattice: each sphere has \
                     {lattice_nb} lattice neighbours within 2 r_c + skin (expected at least {})",
                    lattice_nb + 1
                ),
            ));
        }
        let b = &case.blowup;
        let max_overlap_ratio = b.max_overlap_ratio.unwrap_or(0.5);
        if !(max_overlap_ratio > 0.0 && max_overlap_ratio <= 1.0) {
            return Err(self.err(
                "blowup.max_overlap_ratio",
                format!("max_overlap_ratio {max_overlap_ratio} (expected 0 < ratio ≤ 1)"),
            ));
        }
        let energy_growth = b.energy_growth.unwrap_or(0.05);
        self.positive("blowup.energy_growth", "energy_growth", energy_growth, "")?;
        let dissipation_drop = b.dissipation_drop.unwrap_or(0.02);
        self.positive("blowup.dissipation_drop", "dissipation_drop", dissipation_drop, "")?;
        let check_every = b.check_every.unwrap_or(100);
        if check_every == 0 {
            return Err(self.err("blowup.check_every", "check_every 0 (expected ≥ 1)"));
        }

        // Bodies and member spheres.
        // Order: the initial bodies as placed (members of a body contiguous), then the feed
        // bodies, feed by feed, in entry order.
        let mut bodies: Vec<BodyInit> = Vec::with_capacity(placed.len() + fed.len());
        let mut spheres: Vec<SphereInit> = Vec::with_capacity(placed.len());
        let push_clump = |bodies: &mut Vec<BodyInit>,
                          spheres: &mut Vec<SphereInit>,
                          c: &gravel::Clump,
                          insert_step: u64| {
            let body = bodies.len();
            bodies.push(BodyInit {
                position: c.position,
                orientation: c.orientation,
                velocity: c.velocity,
                angular_velocity: c.angular_velocity,
                mass: c.mass,
                inertia: c.inertia,
                first_sphere: spheres.len(),
                sphere_count: c.members.len(),
                volume: c.volume,
                insert_step,
            });
            for &(offset, radius) in &c.members {
                spheres.push(SphereInit { body, offset, radius, material: c.material });
            }
        };
        {
            let (mut i, mut ci) = (0usize, 0usize);
            while i < placed.len() {
                if ci < clumps.len() && clumps[ci].0 == i {
                    let c = &clumps[ci].1;
                    push_clump(&mut bodies, &mut spheres, c, 0);
                    i += c.members.len();
                    ci += 1;
                    continue;
                }
                let s = &placed[i];
                let mass = s.density * 4.0 / 3.0 * PI * s.radius.powi(3);
                let inertia = 0.4 * mass * s.radius * s.radius;
                let body = bodies.len();
                bodies.push(BodyInit {
                    position: s.position,
                    orientation: [0.0, 0.0, 0.0, 1.0],
                    velocity: s.velocity,
                    angular_velocity: s.angular_velocity,
                    mass,
                    inertia: [inertia; 3],
                    first_sphere: spheres.len(),
                    sphere_count: 1,
                    volume: 4.0 / 3.0 * PI * s.radius.powi(3),
                    insert_step: 0,
                });
                spheres.push(SphereInit {
                    body,
                    offset: [0.0; 3],
                    radius: s.radius,
                    material: s.material,
                });
                i += 1;
            }
        }
        let mut feeds: Vec<FeedInfo> = case
            .feeds
            .iter()
            .zip(&feed_names)
            .map(|(f, name)| FeedInfo { name: name.clone(), rate: f.rate, bodies: 0, volume: 0.0 })
            .collect();
        for (fi, c) in &fed {
            let step = (c.insert_time / dt).ceil().max(1.0);
            if step > u32::MAX as f64 {
                return Err(self.err(
                    format!("feeds[{fi}].end"),
                    format!(
                        "a feed body enters at t = {:e} s, step {step:e} (expected at most {} steps of {dt:e} s)",
                        c.insert_time,
                        u32::MAX
                    ),
                ));
            }
            push_clump(&mut bodies, &mut spheres, c, step as u64);
            feeds[*fi].bodies += 1;
            feeds[*fi].volume += c.volume;
        }

        let name = case.name.clone().unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "case".into())
        });
        Ok(Scene {
            name,
            source: file.to_path_buf(),
            case_hash: 0,
            domain_min: dmin,
            domain_max: dmax,
            gravity,
            time,
            steps,
            materials: mats
                .iter()
                .map(|m| Material {
                    name: m.name.clone(),
                    density: m.density.unwrap_or(0.0),
                    youngs_modulus: m.youngs.unwrap_or(0.0),
                    poisson: m.poisson,
                })
                .collect(),
            pairs,
            bodies,
            spheres,
            walls,
            output: OutputSpec {
                frame_every,
                series_every,
                figures: match case.output.figures {
                    Some(FiguresIn::Off) => FiguresWhen::Off,
                    Some(FiguresIn::Frames) => FiguresWhen::Frames,
                    Some(FiguresIn::End) | None => FiguresWhen::End,
                },
                checkpoint_every: None,
                tracks: None,
            },
            neighbor: NeighborSpec { skin, capacity },
            blowup: BlowupSpec {
                max_overlap_ratio,
                energy_growth,
                dissipation_drop,
                check_every,
            },
            outflows,
            passages,
            feeds,
            beta,
            concrete: concrete_built.map(|(mi, _, b)| Concrete {
                material: mi,
                radius: b.placed[0].radius,
                youngs_modulus: b.youngs_modulus,
                shear_ratio: b.shear_ratio,
                tensile_strength: b.tensile_strength,
                shear_failure: b.shear_failure,
                cw: b.cw,
                concrete_contacts_feed: case.concrete.as_ref().is_some_and(|c| c.concrete_contacts_feed),
                bonds: b.bonds,
                map_cell: b.map_cell,
                map_min: b.map_min,
                map_max: b.map_max,
                bond_capacity: b.bond_capacity,
            }),
            fluid: None,
            coupling: None,
        })
    }

    fn wall(&self, w: &WallSpec, i: usize, mats: &[Mat]) -> Result<Wall> {
        let p = format!("walls[{i}]");
        let (name, material, velocity, shape) = match w {
            WallSpec::Plane(s) => {
                let l = vlen(s.normal);
                if !(l > 0.0) {
                    return Err(self.err(
                        format!("{p}.normal"),
                        "zero normal (expected a non-zero vector)",
                    ));
                }
                let normal = [s.normal[0] / l, s.normal[1] / l, s.normal[2] / l];
                (
                    &s.name,
                    &s.material,
                    s.velocity,
                    WallShape::Plane {
                        point: s.point,
                        normal,
                    },
                )
            }
            WallSpec::Rectangle(s) => {
                let (lu, lv) = (vlen(s.half_u), vlen(s.half_v));
                if !(lu > 0.0) {
                    return Err(self.err(
                        format!("{p}.half_u"),
                        "zero half_u (expected a non-zero vector)",
                    ));
                }
                if !(lv > 0.0) {
                    return Err(self.err(
                        format!("{p}.half_v"),
                        "zero half_v (expected a non-zero vector)",
                    ));
                }
                let c = (s.half_u[0] * s.half_v[0]
                    + s.half_u[1] * s.half_v[1]
                    + s.half_u[2] * s.half_v[2])
                    / (lu * lv);
                if c.abs() > 1e-6 {
                    return Err(self.err(
                        format!("{p}.half_v"),
                        format!("half_u and half_v are not orthogonal (cos = {c:e}; expected |cos| ≤ 1e-6)"),
                    ));
                }
                (
                    &s.name,
                    &s.material,
                    s.velocity,
                    WallShape::Rectangle {
                        center: s.center,
                        half_u: s.half_u,
                        half_v: s.half_v,
                    },
                )
            }
            WallSpec::Box(s) => {
                for k in 0..3 {
                    if !(s.min[k] < s.max[k]) {
                        return Err(self.err(
                            format!("{p}.max"),
                            format!(
                                "max[{k}] = {} is not above min[{k}] = {} (expected min < max)",
                                s.max[k], s.min[k]
                            ),
                        ));
                    }
                }
                (
                    &s.name,
                    &s.material,
                    s.velocity,
                    WallShape::Box {
                        min: s.min,
                        max: s.max,
                    },
                )
            }
        };
        let material = self.material_index(mats, material, &format!("{p}.material"))?;
        self.si_max(
            &format!("{p}.velocity"),
            "wall speed",
            vlen(velocity),
            si::MAX_SPEED,
            "m/s",
        )?;
        Ok(Wall {
            name: name.clone().unwrap_or_else(|| format!("wall{i}")),
            shape,
            material,
            velocity,
        })
    }

    /// Ranges of the spheres, centres inside the domain, initial overlaps.
    /// `owner[i]`: the body of sphere i (members of one clump may overlap each other).
    fn check_spheres(
        &self,
        placed: &[Placed],
        owner: &[usize],
        dmin: V3,
        dmax: V3,
        walls: &[Wall],
    ) -> Result<()> {
        let explicit = |s: &Placed, field: &str| {
            if s.source.starts_with("spheres[") {
                format!("{}.{field}", s.source)
            } else {
                s.source.clone()
            }
        };
        let mut rmax: f64 = 0.0;
        for (i, s) in placed.iter().enumerate() {
            let what = format!("sphere {i} ({})", describe(s));
            if !(s.radius > 0.0 && s.radius.is_finite()) {
                return Err(self.err(
                    explicit(s, "radius"),
                    format!("{what}: radius {} m (expected > 0)", s.radius),
                ));
            }
            if self.si && s.radius > si::MAX_RADIUS {
                return Err(self.err(
                    explicit(s, "radius"),
                    format!(
                        "{what}: radius {} m is outside the SI sanity range (expected at most {} m; \
                         set \"units\": \"consistent\" for other unit systems)",
                        s.radius,
                        si::MAX_RADIUS
                    ),
                ));
            }
            if !(s.density > 0.0 && s.density.is_finite()) {
                return Err(self.err(
                    explicit(s, "density"),
                    format!("{what}: density {} kg/m³ (expected > 0)", s.density),
                ));
            }
            if self.si && s.density > si::MAX_DENSITY {
                return Err(self.err(
                    explicit(s, "density"),
                    format!(
                        "{what}: density {} kg/m³ is outside the SI sanity range (expected at most {} kg/m³)",
                        s.density,
                        si::MAX_DENSITY
                    ),
                ));
            }
            if self.si && vlen(s.velocity) > si::MAX_SPEED {
                return Err(self.err(
                    explicit(s, "velocity"),
                    format!("{what}: speed {} m/s is outside the SI sanity range (expected at most {} m/s)", vlen(s.velocity), si::MAX_SPEED),
                ));
            }
            if self.si && vlen(s.angular_velocity) > si::MAX_SPIN {
                return Err(self.err(
                    explicit(s, "angular_velocity"),
                    format!("{what}: angular speed {} rad/s is outside the SI sanity range (expected at most {} rad/s)", vlen(s.angular_velocity), si::MAX_SPIN),
                ));
            }
            for k in 0..3 {
                let x = s.position[k];
                if !(x >= dmin[k] && x <= dmax[k]) {
                    return Err(self.err(
                        explicit(s, "position"),
                        format!(
                            "{what}: centre {:?} lies outside the domain (expected {} ≤ {} ≤ {} on axis {k})",
                            s.position, dmin[k], x, dmax[k]
                        ),
                    ));
                }
            }
            for (wi, w) in walls.iter().enumerate() {
                let ov = generate::wall_overlap(w, s.position, s.radius);
                if ov > MAX_INITIAL_OVERLAP * s.radius {
                    return Err(self.err(
                        explicit(s, "position"),
                        format!(
                            "{what} overlaps wall {wi} (`{}`) by {ov:.3e} m (expected at most {} × radius = {:.3e} m)",
                            w.name,
                            MAX_INITIAL_OVERLAP,
                            MAX_INITIAL_OVERLAP * s.radius
                        ),
                    ));
                }
            }
            rmax = rmax.max(s.radius);
        }
        let mut grid = Grid::new(2.0 * rmax);
        for (i, s) in placed.iter().enumerate() {
            for (j, ov) in grid.overlaps(&s.position, s.radius) {
                if owner[j] == owner[i] {
                    continue;
                }
                let o = &placed[j];
                let limit = MAX_INITIAL_OVERLAP * s.radius.min(o.radius);
                if ov > limit {
                    return Err(self.err(
                        explicit(s, "position"),
                        format!(
                            "sphere {i} ({}) overlaps sphere {j} ({}) by {ov:.3e} m (expected at most \
                             {MAX_INITIAL_OVERLAP} × the smaller radius = {limit:.3e} m)",
                            describe(s),
                            describe(o)
                        ),
                    ));
                }
            }
            grid.insert(s.position, s.radius);
        }
        Ok(())
    }

    /// Checks of a contact law that need no materials.
    fn check_contact(&self, c: &ContactSpec, p: &str) -> Result<()> {
        let f = |name: &str| format!("{p}.{name}");
        if let Some(e) = c.restitution {
            if !(e > 0.0 && e <= 1.0) {
                return Err(self.err(
                    f("restitution"),
                    format!("restitution {e} (expected 0 < e ≤ 1)"),
                ));
            }
            if c.model == ModelSpec::Hertz && e < restitution::HERTZ_MIN_RESTITUTION {
                return Err(self.err(
                    f("restitution"),
                    format!(
                        "restitution {e} for a hertz contact (expected {} ≤ e ≤ 1: a smaller e needs a dashpot \
                         beyond the resolved range; use gamma_n for a stronger damping)",
                        restitution::HERTZ_MIN_RESTITUTION
                    ),
                ));
            }
        }
        if c.restitution.is_some() && c.gamma_n.is_some() {
            return Err(self.err(
                p,
                "both restitution and gamma_n given (expected one of them)",
            ));
        }
        if let Some(g) = c.gamma_n {
            self.non_negative(&f("gamma_n"), "gamma_n", g)?;
        }
        if let Some(t) = c.tangential_damping_ratio {
            self.non_negative(
                &f("tangential_damping_ratio"),
                "tangential_damping_ratio",
                t,
            )?;
        }
        if let Some(mu) = c.friction {
            self.non_negative(&f("friction"), "friction", mu)?;
        }
        match c.model {
            ModelSpec::Linear => {
                let kn = c.k_n.ok_or_else(|| {
                    self.err(f("k_n"), "missing field `k_n` (expected the normal stiffness in N/m for a linear contact)")
                })?;
                self.positive(&f("k_n"), "k_n", kn, "N/m")?;
                self.si_max(&f("k_n"), "k_n", kn, si::MAX_STIFFNESS, "N/m")?;
                if c.k_t.is_some() && c.k_t_ratio.is_some() {
                    return Err(self.err(p, "both k_t and k_t_ratio given (expected one of them)"));
                }
                if let Some(kt) = c.k_t {
                    self.non_negative(&f("k_t"), "k_t", kt)?;
                    self.si_max(&f("k_t"), "k_t", kt, si::MAX_STIFFNESS, "N/m")?;
                }
                if let Some(r) = c.k_t_ratio {
                    self.non_negative(&f("k_t_ratio"), "k_t_ratio", r)?;
                }
            }
            ModelSpec::Hertz => {
                for (name, given) in [
                    ("k_n", c.k_n.is_some()),
                    ("k_t", c.k_t.is_some()),
                    ("k_t_ratio", c.k_t_ratio.is_some()),
                ] {
                    if given {
                        return Err(self.err(
                            f(name),
                            format!("{name} is for linear contacts (expected no {name}: hertz takes E and ν from the materials)"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Resolve the law of materials (a, b) from a checked spec.
    fn law(
        &self,
        c: &ContactSpec,
        p: &str,
        mats: &[Mat],
        a: usize,
        b: usize,
    ) -> Result<(PairParams, LawEstimate)> {
        let clip = c.clip_tensile.unwrap_or(true);
        let hertz = c.model == ModelSpec::Hertz;
        let (damping, damp, gamma) = match (c.restitution, c.gamma_n) {
            (_, Some(g)) => (DAMP_GAMMA, g, true),
            // Hertz: the Tsuji coefficient whose binary impact rebounds at e (`dem::restitution`).
            (e, None) if hertz => (DAMP_RESTITUTION, restitution::hertz_alpha(e.unwrap_or(0.5), clip), false),
            (e, None) => (
                DAMP_RESTITUTION,
                timestep::zeta_from_restitution(e.unwrap_or(0.5)),
                false,
            ),
        };
        let tau_c = if hertz && !gamma {
            restitution::impact_until(damp, clip, timestep::HERTZ_UNDAMPED_TAU).duration
        } else {
            timestep::HERTZ_UNDAMPED_TAU
        };
        let (model, kn, kt) = match c.model {
            ModelSpec::Linear => {
                let kn = c.k_n.unwrap_or(0.0);
                let kt = c.k_t.unwrap_or(kn * c.k_t_ratio.unwrap_or(2.0 / 7.0));
                (MODEL_LINEAR, kn, kt)
            }
            ModelSpec::Hertz => {
                let mut se = 0.0;
                let mut sg = 0.0;
                for &k in &[a, b] {
                    let m = &mats[k];
                    if m.rigid {
                        continue;
                    }
                    let e = m.youngs.ok_or_else(|| {
                        self.err(
                            format!("materials[{k}].youngs_modulus"),
                            format!(
                                "material `{}` has no youngs_modulus but meets `{}` through the hertz \
                                 contact {p} (expected E in Pa, or rigid: true)",
                                m.name,
                                mats[a + b - k].name
                            ),
                        )
                    })?;
                    let nu = m.poisson;
                    se += (1.0 - nu * nu) / e;
                    sg += 2.0 * (2.0 - nu) * (1.0 + nu) / e;
                }
                if se <= 0.0 {
                    return Err(self.err(
                        p,
                        format!(
                            "materials `{}` and `{}` are both rigid (expected at least one elastic material for hertz)",
                            mats[a].name, mats[b].name
                        ),
                    ));
                }
                (MODEL_HERTZ, 1.0 / se, 1.0 / sg)
            }
        };
        let pp = PairParams {
            model,
            damping,
            clip: u32::from(clip),
            _pad0: 0,
            kn: kn as f32,
            kt: kt as f32,
            damp: damp as f32,
            tdamp: c.tangential_damping_ratio.unwrap_or(0.0) as f32,
            friction: c.friction.unwrap_or(0.5) as f32,
            _pad1: [0.0; 3],
        };
        Ok((
            pp,
            LawEstimate {
                hertz: model == MODEL_HERTZ,
                kn,
                kt,
                gamma,
                damp,
                tau_c,
            },
        ))
    }
}
