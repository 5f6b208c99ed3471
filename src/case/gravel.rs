//! Gravel in case files: clump templates and grading curves by name, the `clump_pack`
//! generator (random sequential addition of whole clumps) and the sediment-feed schedule
//! (MODEL.md §3, docs/CASE_FORMAT.md "Gravel").
//!
//! * [`Library`] checks the `templates` and `gradings` of a case and builds each template's
//!   union mass properties **once**, on first use (a flat template costs about a second), at
//!   volume-equivalent diameter 1; bodies are made by [`Template::with_size`].
//! * A body is a [`Clump`]: centre of mass, orientation = random (seeded) ⊗ template rotation
//!   ([`Template::body_pose`]), mass ρV and principal inertia ρJ from the scaled union
//!   properties (V ∝ d³, J ∝ d⁵), members in the principal frame.
//! * [`clump_pack`]: draws (template, size) for every clump first, places them largest first at
//!   uniformly random poses with every member sphere inside the region, rejecting poses whose
//!   members overlap anything placed so far (a hash grid over member spheres) or a wall.
//! * [`feed`]: the whole schedule of a feed, pre-generated. Body k (volume V_k, cumulative
//!   C_k = V_0 + … + V_k) enters at t_k = start + C_k / rate, for every k with t_k ≤ end, so the
//!   fed volume never runs ahead of rate·(t − start) and falls short of rate·(end − start) by
//!   less than one body. Bodies appear with the feed velocity v at uniformly random poses inside
//!   the region. **Assumption:** between entry and leaving the region a fed body flies freely,
//!   x_j(t) = x_j + v τ + ½ g τ² (τ = t − t_j), so body k must not overlap the earlier feed
//!   bodies at those positions at t_k; a body whose bounding sphere has left the region in free
//!   flight is dropped from the check for good. With v = 0 and g = 0 no two bodies of a feed
//!   may overlap at all. (Checking only against the entry positions of the bodies that entered
//!   within L/|v|, L the region's extent along v, ignores that those bodies have moved on: new
//!   bodies then land on them, which blew up `cases/gravel_box.json` at insertion.) Where a
//!   run breaks the assumption (water or a collision holds a body back), the body due finds its
//!   spot taken: it waits for it at entry ([`crate::dem::entry`]), so the feed runs late.

use std::cell::OnceCell;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;

use super::generate::{wall_overlap, Placed, MAX_GENERATED};
use super::rng::Rng;
use super::schema::{
    ClumpPackSpec, FeedSpec, GradingSpec, RegionSpec, TemplateKindSpec, TemplateSpec, V3,
};
use crate::dem::clump::{recentre, unit_template, Template, TemplateKind, DEFAULT_ACCURACY};
use crate::dem::grading::GradingCurve;
use crate::error::{Error, Result};
use crate::scene::Wall;

/// Most member spheres a custom template may have.
pub const MAX_TEMPLATE_SPHERES: usize = 100;
/// Default random poses tried per body.
pub const DEFAULT_ATTEMPTS: u64 = 1000;

/// A template as declared: its construction, checked; the union is built on first use.
struct Entry {
    name: String,
    kind: Option<TemplateKind>,
    custom: Vec<([f64; 3], f64)>,
    built: OnceCell<Template>,
}

/// The case's templates and grading curves, by name.
pub struct Library {
    templates: Vec<Entry>,
    gradings: Vec<(String, GradingCurve)>,
}

impl Library {
    /// Check `templates` and `gradings` (errors at `templates[i]…`, `gradings[i]…`). No template
    /// is built here.
    pub fn new(
        templates: &[TemplateSpec],
        gradings: &[GradingSpec],
        file: &Path,
        si: bool,
    ) -> Result<Library> {
        let err = |p: String, m: String| Error::case(file, p, m);
        let mut out = Vec::new();
        for (i, t) in templates.iter().enumerate() {
            let p = format!("templates[{i}]");
            if t.name.is_empty() {
                return Err(err(format!("{p}.name"), "empty name (expected a non-empty string)".into()));
            }
            if out.iter().any(|e: &Entry| e.name == t.name) {
                return Err(err(
                    format!("{p}.name"),
                    format!("template `{}` is defined twice (expected unique names)", t.name),
                ));
            }
            let (kind, custom) = match (&t.kind, &t.spheres) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        p,
                        "both kind and spheres given (expected a library kind or custom spheres)"
                            .into(),
                    ))
                }
                (None, None) => {
                    return Err(err(
                        p,
                        "neither kind nor spheres given (expected a library kind or custom spheres)"
                            .into(),
                    ))
                }
                (Some(k), None) => {
                    let needs_aspect =
                        matches!(k, TemplateKindSpec::Elongated | TemplateKindSpec::Flat);
                    let kind = match (k, t.aspect) {
                        (_, Some(_)) if !needs_aspect => {
                            return Err(err(
                                format!("{p}.aspect"),
                                format!(
                                    "aspect is for kinds elongated and flat (expected no aspect for kind {k:?})"
                                ),
                            ))
                        }
                        (_, None) if needs_aspect => {
                            return Err(err(
                                format!("{p}.aspect"),
                                format!("missing field `aspect` (expected the shape factor in [1, 20] for kind {k:?})"),
                            ))
                        }
                        (TemplateKindSpec::Sphere, _) => TemplateKind::Sphere,
                        (TemplateKindSpec::Two, _) => TemplateKind::Two,
                        (TemplateKindSpec::Three, _) => TemplateKind::Three,
                        (TemplateKindSpec::Four, _) => TemplateKind::Four,
                        (TemplateKindSpec::Elongated, a) => TemplateKind::Elongated { aspect: a.unwrap_or(1.0) },
                        (TemplateKindSpec::Flat, a) => TemplateKind::Flat { aspect: a.unwrap_or(1.0) },
                    };
                    kind.validate().map_err(|m| err(format!("{p}.aspect"), m))?;
                    (Some(kind), Vec::new())
                }
                (None, Some(list)) => {
                    if t.aspect.is_some() {
                        return Err(err(
                            format!("{p}.aspect"),
                            "aspect is for library kinds (expected no aspect with custom spheres)".into(),
                        ));
                    }
                    if list.is_empty() {
                        return Err(err(
                            format!("{p}.spheres"),
                            "template has no spheres (expected 1 or more [x, y, z, r])".into(),
                        ));
                    }
                    if list.len() > MAX_TEMPLATE_SPHERES {
                        return Err(err(
                            format!("{p}.spheres"),
                            format!(
                                "{} spheres (expected at most {MAX_TEMPLATE_SPHERES})",
                                list.len()
                            ),
                        ));
                    }
                    let mut m = Vec::new();
                    for (k, &[x, y, z, r]) in list.iter().enumerate() {
                        if ![x, y, z].iter().all(|v| v.is_finite()) {
                            return Err(err(
                                format!("{p}.spheres[{k}]"),
                                format!("centre [{x}, {y}, {z}] (expected finite numbers)"),
                            ));
                        }
                        if !(r > 0.0 && r.is_finite()) {
                            return Err(err(
                                format!("{p}.spheres[{k}]"),
                                format!("radius {r} (expected > 0)"),
                            ));
                        }
                        m.push(([x, y, z], r));
                    }
                    (None, m)
                }
            };
            out.push(Entry { name: t.name.clone(), kind, custom, built: OnceCell::new() });
        }
        let mut gr: Vec<(String, GradingCurve)> = Vec::new();
        for (i, g) in gradings.iter().enumerate() {
            let p = format!("gradings[{i}]");
            if g.name.is_empty() {
                return Err(err(format!("{p}.name"), "empty name (expected a non-empty string)".into()));
            }
            if gr.iter().any(|(n, _)| *n == g.name) {
                return Err(err(
                    format!("{p}.name"),
                    format!("grading `{}` is defined twice (expected unique names)", g.name),
                ));
            }
            let curve = GradingCurve::new(g.points.iter().map(|&[d, pc]| (d, pc)).collect())
                .map_err(|m| {
                    err(
                        format!("{p}.points"),
                        format!("{m} (expected [[diameter m, percent finer], …], diameters increasing, percents non-decreasing from 0 to 100)"),
                    )
                })?;
            let dmax = g.points[g.points.len() - 1][0];
            if si && dmax > 2.0 * super::si::MAX_RADIUS {
                return Err(err(
                    format!("{p}.points"),
                    format!(
                        "largest diameter {dmax} m is outside the SI sanity range (expected at most {} m)",
                        2.0 * super::si::MAX_RADIUS
                    ),
                ));
            }
            gr.push((g.name.clone(), curve));
        }
        Ok(Library { templates: out, gradings: gr })
    }

    /// The template at index `i`, recentred, volume-equivalent diameter 1 (built on first use).
    pub fn template(&self, i: usize) -> &Template {
        let e = &self.templates[i];
        e.built.get_or_init(|| {
            let t = match &e.kind {
                Some(k) => unit_template(k),
                None => recentre(&Template::new(e.custom.clone(), DEFAULT_ACCURACY)),
            };
            t.with_size(1.0)
        })
    }

    /// Index of the template called `name` (error at `path` otherwise).
    pub fn template_index(&self, name: &str, file: &Path, path: &str) -> Result<usize> {
        self.templates.iter().position(|e| e.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.templates.iter().map(|e| e.name.as_str()).collect();
            Error::case(
                file,
                path,
                format!("unknown template `{name}` (expected one of {names:?} from `templates`)"),
            )
        })
    }

    /// The grading curve called `name` (error at `path` otherwise).
    pub fn grading(&self, name: &str, file: &Path, path: &str) -> Result<&GradingCurve> {
        self.gradings.iter().find(|(n, _)| n == name).map(|(_, c)| c).ok_or_else(|| {
            let names: Vec<&str> = self.gradings.iter().map(|(n, _)| n.as_str()).collect();
            Error::case(
                file,
                path,
                format!("unknown grading `{name}` (expected one of {names:?} from `gradings`)"),
            )
        })
    }
}

/// A rigid body before it becomes a `BodyInit`.
#[derive(Clone, Debug)]
pub struct Clump {
    /// Centre of mass, m.
    pub position: V3,
    /// Unit quaternion [x, y, z, w], body (principal) frame → world.
    pub orientation: [f64; 4],
    pub velocity: V3,
    pub angular_velocity: V3,
    /// kg.
    pub mass: f64,
    /// Principal moments, kg m².
    pub inertia: [f64; 3],
    /// Union volume, m³.
    pub volume: f64,
    /// Volume-equivalent diameter, m.
    pub size: f64,
    /// Index of the template (in `templates`).
    pub template: usize,
    /// Members: offset in the body frame about the centre of mass, radius (m).
    pub members: Vec<(V3, f64)>,
    /// World centres of the members at the pose, m.
    pub world: Vec<V3>,
    pub material: usize,
    /// s, entry time (feeds); 0 for bodies present from the start.
    pub insert_time: f64,
}

/// R(q) x for a unit quaternion [x, y, z, w].
pub fn rotate(q: [f64; 4], x: V3) -> V3 {
    let v = [q[0], q[1], q[2]];
    let w = q[3];
    let t = cross(v, x).map(|c| 2.0 * c);
    let u = cross(v, t);
    [x[0] + w * t[0] + u[0], x[1] + w * t[1] + u[1], x[2] + w * t[2] + u[2]]
}

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// A uniformly random unit quaternion (Shoemake's method).
pub fn random_quat(rng: &mut Rng) -> [f64; 4] {
    let u1 = rng.next_f64();
    let u2 = 2.0 * PI * rng.next_f64();
    let u3 = 2.0 * PI * rng.next_f64();
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    [a * u2.sin(), a * u2.cos(), b * u3.sin(), b * u3.cos()]
}

/// How sizes are drawn.
enum Sizes<'a> {
    Fixed(f64),
    Curve(&'a GradingCurve),
}

impl Sizes<'_> {
    fn draw(&self, rng: &mut Rng) -> f64 {
        match self {
            Sizes::Fixed(d) => *d,
            Sizes::Curve(c) => c.sample(rng.next_f64()),
        }
    }
    fn min(&self) -> f64 {
        match self {
            Sizes::Fixed(d) => *d,
            Sizes::Curve(c) => c.points[0].0,
        }
    }
}

/// Templates with cumulative weights.
struct Mix {
    ids: Vec<usize>,
    cum: Vec<f64>,
}

impl Mix {
    fn draw(&self, rng: &mut Rng) -> usize {
        if self.ids.len() == 1 {
            return self.ids[0];
        }
        let total = self.cum[self.cum.len() - 1];
        let u = rng.next_f64() * total;
        for (id, c) in self.ids.iter().zip(&self.cum) {
            if u < *c {
                return *id;
            }
        }
        self.ids[self.ids.len() - 1]
    }
}

/// Common parts of `clump_pack` and `feeds`, checked.
struct Draw<'a> {
    mix: Mix,
    sizes: Sizes<'a>,
    random_orientation: bool,
    attempts: u64,
}

#[allow(clippy::too_many_arguments)]
fn draw_spec<'a>(
    lib: &'a Library,
    file: &Path,
    path: &str,
    templates: &[(String, f64)],
    grading: &Option<String>,
    size: Option<f64>,
    random_orientation: Option<bool>,
    max_attempts: Option<u64>,
) -> Result<Draw<'a>> {
    if templates.is_empty() {
        return Err(Error::case(
            file,
            format!("{path}.templates"),
            "no templates (expected [[template name, weight], …])",
        ));
    }
    let mut ids = Vec::new();
    let mut cum = Vec::new();
    let mut total = 0.0;
    for (j, (name, w)) in templates.iter().enumerate() {
        let p = format!("{path}.templates[{j}]");
        let id = lib.template_index(name, file, &p)?;
        if !(*w >= 0.0 && w.is_finite()) {
            return Err(Error::case(file, p, format!("weight {w} (expected ≥ 0)")));
        }
        if *w > 0.0 {
            total += w;
            ids.push(id);
            cum.push(total);
        }
    }
    if ids.is_empty() {
        return Err(Error::case(
            file,
            format!("{path}.templates"),
            "weights sum to 0 (expected at least one template with weight > 0)",
        ));
    }
    let sizes = match (grading, size) {
        (Some(_), Some(_)) => {
            return Err(Error::case(
                file,
                path,
                "both grading and size given (expected exactly one)",
            ))
        }
        (None, None) => {
            return Err(Error::case(
                file,
                path,
                "neither grading nor size given (expected a grading curve name or a fixed size in m)",
            ))
        }
        (Some(g), None) => Sizes::Curve(lib.grading(g, file, &format!("{path}.grading"))?),
        (None, Some(d)) => {
            if !(d > 0.0 && d.is_finite()) {
                return Err(Error::case(
                    file,
                    format!("{path}.size"),
                    format!("size {d} m (expected > 0)"),
                ));
            }
            Sizes::Fixed(d)
        }
    };
    let attempts = max_attempts.unwrap_or(DEFAULT_ATTEMPTS);
    if attempts == 0 {
        return Err(Error::case(
            file,
            format!("{path}.max_attempts"),
            "max_attempts 0 (expected ≥ 1)",
        ));
    }
    Ok(Draw { mix: Mix { ids, cum }, sizes, random_orientation: random_orientation.unwrap_or(true), attempts })
}

fn check_region(rg: &RegionSpec, file: &Path, path: &str) -> Result<()> {
    for k in 0..3 {
        if !(rg.max[k] > rg.min[k]) {
            return Err(Error::case(
                file,
                format!("{path}.region.max"),
                format!(
                    "max[{k}] = {} is not above min[{k}] = {} (expected min < max)",
                    rg.max[k], rg.min[k]
                ),
            ));
        }
    }
    Ok(())
}

/// Hash grid over member spheres (centre, radius).
struct MemberGrid {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<(V3, f64)>>,
}

impl MemberGrid {
    /// `cell` ≥ 2 × the largest radius inserted or queried.
    fn new(cell: f64) -> Self {
        MemberGrid { cell: cell.max(f64::MIN_POSITIVE), map: HashMap::new() }
    }
    fn key(&self, p: &V3) -> (i64, i64, i64) {
        let f = |x: f64| (x / self.cell).floor() as i64;
        (f(p[0]), f(p[1]), f(p[2]))
    }
    fn insert(&mut self, p: V3, r: f64) {
        let k = self.key(&p);
        self.map.entry(k).or_default().push((p, r));
    }
    /// No inserted sphere closer than r + r_j (touching is free).
    fn is_free(&self, p: &V3, r: f64) -> bool {
        let (kx, ky, kz) = self.key(p);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = self.map.get(&(kx + dx, ky + dy, kz + dz)) {
                        for (q, rj) in list {
                            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                            let s = r + rj;
                            if d2 < s * s {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }
}

/// Centre of mass, orientation, world member centres.
type Pose = (V3, [f64; 4], Vec<V3>);

/// Draw a pose for a body of template `t` (already at its size) inside `rg`: orientation
/// (random or the construction frame), then a centre of mass uniform over the positions that
/// keep every member inside the region. None when this orientation does not fit.
fn pose(
    t: &Template,
    rg: &RegionSpec,
    random_orientation: bool,
    rng: &mut Rng,
) -> Option<Pose> {
    let q = if random_orientation { random_quat(rng) } else { [0.0, 0.0, 0.0, 1.0] };
    let (_, orient) = t.body_pose([0.0; 3], q);
    let rel: Vec<V3> = t.spheres.iter().map(|(o, _)| rotate(orient, *o)).collect();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (c, (_, r)) in rel.iter().zip(&t.spheres) {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k] - r);
            hi[k] = hi[k].max(c[k] + r);
        }
    }
    let mut x = [0.0; 3];
    for k in 0..3 {
        let (a, b) = (rg.min[k] - lo[k], rg.max[k] - hi[k]);
        if !(b >= a) {
            return None;
        }
        x[k] = rng.uniform(a, b);
    }
    let world = rel.iter().map(|c| [x[0] + c[0], x[1] + c[1], x[2] + c[2]]).collect();
    Some((x, orient, world))
}

fn make_clump(
    t: &Template,
    template: usize,
    size: f64,
    density: f64,
    material: usize,
    (x, orient, world): Pose,
) -> Clump {
    Clump {
        position: x,
        orientation: orient,
        velocity: [0.0; 3],
        angular_velocity: [0.0; 3],
        mass: t.mass(density),
        inertia: t.principal_inertia(density),
        volume: t.props.volume,
        size,
        template,
        members: t.spheres.clone(),
        world,
        material,
        insert_time: 0.0,
    }
}

/// Largest member radius of a template at volume-equivalent diameter 1.
fn unit_max_radius(t: &Template) -> f64 {
    t.spheres.iter().map(|s| s.1).fold(0.0, f64::max)
}

/// Clumps of a `clump_pack` generator: random sequential addition inside the region,
/// overlapping neither `existing` spheres nor `walls` nor each other. (template, size) pairs are
/// drawn first, then placed largest first (a stable sort keeps the draw order among equals).
#[allow(clippy::too_many_arguments)]
pub fn clump_pack(
    spec: &ClumpPackSpec,
    lib: &Library,
    file: &Path,
    path: &str,
    material: usize,
    density: f64,
    existing: &[Placed],
    walls: &[Wall],
) -> Result<Vec<Clump>> {
    let rg = &spec.region;
    check_region(rg, file, path)?;
    let draw = draw_spec(
        lib,
        file,
        path,
        &spec.templates,
        &spec.grading,
        spec.size,
        spec.random_orientation,
        spec.max_attempts,
    )?;
    let mut rng = Rng::new(spec.seed.unwrap_or(1));
    let mut items: Vec<(usize, f64)> = Vec::new();
    match (spec.count, spec.volume_fraction) {
        (Some(_), Some(_)) => {
            return Err(Error::case(file, path, "both count and volume_fraction given (expected exactly one)"))
        }
        (None, None) => {
            return Err(Error::case(
                file,
                path,
                "neither count nor volume_fraction given (expected exactly one)",
            ))
        }
        (Some(c), None) => {
            if c == 0 || c > MAX_GENERATED {
                return Err(Error::case(
                    file,
                    format!("{path}.count"),
                    format!("count {c} (expected 1 ..= {MAX_GENERATED})"),
                ));
            }
            for _ in 0..c {
                let t = draw.mix.draw(&mut rng);
                items.push((t, draw.sizes.draw(&mut rng)));
            }
        }
        (None, Some(vf)) => {
            if !(vf > 0.0 && vf <= 0.6) {
                return Err(Error::case(
                    file,
                    format!("{path}.volume_fraction"),
                    format!("volume_fraction {vf} (expected 0 < φ ≤ 0.6)"),
                ));
            }
            let target = vf * (0..3).map(|k| rg.max[k] - rg.min[k]).product::<f64>();
            let dmin = draw.sizes.min();
            if target / (PI / 6.0 * dmin.powi(3)) > MAX_GENERATED as f64 * 10.0 {
                return Err(Error::case(
                    file,
                    format!("{path}.volume_fraction"),
                    format!("volume_fraction {vf} would need too many clumps (expected at most {MAX_GENERATED})"),
                ));
            }
            let mut acc = 0.0;
            while acc < target {
                if items.len() as u64 >= MAX_GENERATED {
                    return Err(Error::case(
                        file,
                        format!("{path}.volume_fraction"),
                        format!("volume_fraction {vf} needs more than {MAX_GENERATED} clumps"),
                    ));
                }
                let t = draw.mix.draw(&mut rng);
                let d = draw.sizes.draw(&mut rng);
                acc += PI / 6.0 * d * d * d;
                items.push((t, d));
            }
        }
    }
    items.sort_by(|a, b| b.1.total_cmp(&a.1));
    let rmax_new = items
        .iter()
        .map(|&(t, d)| unit_max_radius(lib.template(t)) * d)
        .fold(0.0, f64::max);
    let rmax = existing.iter().map(|p| p.radius).fold(rmax_new, f64::max);
    let mut grid = MemberGrid::new(2.0 * rmax);
    for p in existing {
        grid.insert(p.position, p.radius);
    }
    let mut out: Vec<Clump> = Vec::with_capacity(items.len());
    for (i, &(tid, d)) in items.iter().enumerate() {
        let t = lib.template(tid).with_size(d);
        let mut done = None;
        for _ in 0..draw.attempts {
            let Some(p) = pose(&t, rg, draw.random_orientation, &mut rng) else { continue };
            let free = p.2.iter().zip(&t.spheres).all(|(c, (_, r))| {
                grid.is_free(c, *r) && walls.iter().all(|w| wall_overlap(w, *c, *r) <= 0.0)
            });
            if free {
                done = Some(p);
                break;
            }
        }
        let Some(p) = done else {
            return Err(Error::case(
                file,
                path,
                format!(
                    "placed only {i} of {} clumps: no free spot for a clump of template `{}`, size {d} m \
                     after {} attempts (expected a larger region, a lower count/volume_fraction or \
                     more max_attempts)",
                    items.len(),
                    lib.templates[tid].name,
                    draw.attempts
                ),
            ));
        };
        let mut c = make_clump(&t, tid, d, density, material, p);
        for (w, (_, r)) in c.world.iter().zip(&c.members) {
            grid.insert(*w, *r);
        }
        c.velocity = spec.velocity;
        c.angular_velocity = spec.angular_velocity;
        out.push(c);
    }
    Ok(out)
}

/// The schedule of one feed (module doc): bodies in entry order with `insert_time` set.
/// `domain` = (min, max) of the case; the region must lie inside it.
#[allow(clippy::too_many_arguments)]
pub fn feed(
    spec: &FeedSpec,
    lib: &Library,
    file: &Path,
    path: &str,
    material: usize,
    density: f64,
    walls: &[Wall],
    domain: (V3, V3),
    gravity: V3,
) -> Result<Vec<Clump>> {
    let rg = &spec.region;
    check_region(rg, file, path)?;
    for k in 0..3 {
        if rg.min[k] < domain.0[k] || rg.max[k] > domain.1[k] {
            return Err(Error::case(
                file,
                format!("{path}.region"),
                format!(
                    "feed region [{:?}, {:?}] is not inside the domain [{:?}, {:?}] on axis {k} \
                     (expected domain.min ≤ region.min < region.max ≤ domain.max)",
                    rg.min, rg.max, domain.0, domain.1
                ),
            ));
        }
    }
    if !(spec.rate > 0.0 && spec.rate.is_finite()) {
        return Err(Error::case(
            file,
            format!("{path}.rate"),
            format!("rate {} m³/s (expected > 0)", spec.rate),
        ));
    }
    if !(spec.start >= 0.0 && spec.start.is_finite()) {
        return Err(Error::case(
            file,
            format!("{path}.start"),
            format!("start {} s (expected ≥ 0)", spec.start),
        ));
    }
    if !(spec.end > spec.start && spec.end.is_finite()) {
        return Err(Error::case(
            file,
            format!("{path}.end"),
            format!("end {} s (expected > start = {} s)", spec.end, spec.start),
        ));
    }
    if !spec.velocity.iter().all(|v| v.is_finite()) {
        return Err(Error::case(file, format!("{path}.velocity"), "non-finite velocity"));
    }
    let draw = draw_spec(
        lib,
        file,
        path,
        &spec.templates,
        &spec.grading,
        spec.size,
        spec.random_orientation,
        spec.max_attempts,
    )?;
    let total = spec.rate * (spec.end - spec.start);
    let dmin = draw.sizes.min();
    if total / (PI / 6.0 * dmin.powi(3)) > MAX_GENERATED as f64 {
        return Err(Error::case(
            file,
            format!("{path}.rate"),
            format!(
                "rate × (end − start) = {total:e} m³ would need more than {MAX_GENERATED} bodies"
            ),
        ));
    }
    let v = spec.velocity;
    // A carried stream moves at the feed velocity: no gravity in the assumed motion.
    let g = if spec.carried { [0.0; 3] } else { gravity };
    let moving = v.iter().chain(g.iter()).any(|x| *x != 0.0);
    // Free-flight displacement τ after entry (the schedule's assumption, module doc).
    let disp = |tau: f64| -> V3 { [0, 1, 2].map(|k| v[k] * tau + 0.5 * g[k] * tau * tau) };
    // Largest member radius of any template in the mix at the largest size.
    let dmax = match &draw.sizes {
        Sizes::Fixed(d) => *d,
        Sizes::Curve(c) => c.points[c.points.len() - 1].0,
    };
    let rmax = draw.mix.ids.iter().map(|&t| unit_max_radius(lib.template(t)) * dmax).fold(0.0, f64::max);
    let region_volume: f64 = (0..3).map(|k| rg.max[k] - rg.min[k]).product();
    let mut grid = MemberGrid::new(2.0 * rmax);
    let mut rng = Rng::new(spec.seed.unwrap_or(1));
    let mut out: Vec<Clump> = Vec::new();
    // Bounding radius (about the centre of mass) of each body.
    let mut bound: Vec<f64> = Vec::new();
    // Bodies that may still reach into the region.
    let mut active: Vec<usize> = Vec::new();
    let mut cum = 0.0;
    loop {
        let tid = draw.mix.draw(&mut rng);
        let d = draw.sizes.draw(&mut rng);
        let t = lib.template(tid).with_size(d);
        cum += t.props.volume;
        let time = spec.start + cum / spec.rate;
        if time > spec.end {
            break;
        }
        if moving {
            // Where the earlier bodies are now; those clear of the region are dropped for good.
            active.retain(|&j| {
                let c = add(out[j].position, disp(time - out[j].insert_time));
                let d2: f64 = (0..3)
                    .map(|k| (rg.min[k] - c[k]).max(c[k] - rg.max[k]).max(0.0).powi(2))
                    .sum();
                d2 < bound[j] * bound[j]
            });
            grid = MemberGrid::new(2.0 * rmax);
            for &j in &active {
                let dx = disp(time - out[j].insert_time);
                for (w, (_, r)) in out[j].world.iter().zip(&out[j].members) {
                    grid.insert(add(*w, dx), *r);
                }
            }
        }
        let mut done = None;
        for _ in 0..draw.attempts {
            let Some(p) = pose(&t, rg, draw.random_orientation, &mut rng) else { continue };
            let free = p.2.iter().zip(&t.spheres).all(|(c, (_, r))| {
                grid.is_free(c, *r) && walls.iter().all(|w| wall_overlap(w, *c, *r) <= 0.0)
            });
            if free {
                done = Some(p);
                break;
            }
        }
        let k = out.len();
        let Some(p) = done else {
            let held: f64 = active.iter().map(|&j| out[j].volume).sum();
            return Err(Error::case(
                file,
                path,
                format!(
                    "the feed region is too small for the rate: no free spot for feed body {k} \
                     (template `{}`, size {d} m, t = {time:.4e} s) after {} attempts; the {} bodies fed \
                     before it that are still in the region (free flight at the feed velocity and \
                     gravity, or at the feed velocity alone with `carried`) fill {:.3} of it (expected a larger region, a higher feed speed or a \
                     lower rate)",
                    lib.templates[tid].name,
                    draw.attempts,
                    active.len(),
                    held / region_volume
                ),
            ));
        };
        let mut c = make_clump(&t, tid, d, density, material, p);
        if !moving {
            for (w, (_, r)) in c.world.iter().zip(&c.members) {
                grid.insert(*w, *r);
            }
        }
        c.velocity = spec.velocity;
        c.insert_time = time;
        bound.push(c.members.iter().map(|(o, r)| norm(*o) + r).fold(0.0, f64::max));
        active.push(k);
        out.push(c);
    }
    Ok(out)
}

/// Outflow or passage planes (`key` = "outflows" / "passages", default names `prefix<i>`):
/// at most `MAX_PLANES`, normals non-zero, normalised.
pub fn count_planes(
    list: &[super::schema::CountPlaneSpec],
    file: &Path,
    key: &str,
    prefix: &str,
) -> Result<Vec<crate::scene::CountPlane>> {
    use crate::dem::types::MAX_PLANES;
    if list.len() > MAX_PLANES {
        return Err(Error::case(
            file,
            key,
            format!("{} {key} planes (expected at most {MAX_PLANES})", list.len()),
        ));
    }
    let mut out = Vec::new();
    for (i, p) in list.iter().enumerate() {
        let path = format!("{key}[{i}]");
        if !p.point.iter().all(|x| x.is_finite()) {
            return Err(Error::case(file, format!("{path}.point"), "non-finite point"));
        }
        let l = (p.normal.iter().map(|x| x * x).sum::<f64>()).sqrt();
        if !(l > 0.0 && l.is_finite()) {
            return Err(Error::case(
                file,
                format!("{path}.normal"),
                "zero normal (expected a non-zero vector)",
            ));
        }
        out.push(crate::scene::CountPlane {
            name: p.name.clone().unwrap_or_else(|| format!("{prefix}{i}")),
            point: p.point,
            normal: p.normal.map(|x| x / l),
        });
    }
    Ok(out)
}
