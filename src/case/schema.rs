//! The case-file schema: what the JSON may say, exactly. Every struct denies unknown fields.
//! Units are SI (or the case's consistent units when `units` = "consistent"); defaults and
//! allowed ranges are listed on each field and in `docs/CASE_FORMAT.md`.

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};

/// A 3-vector, m, m/s, rad/s or m/s² depending on the field.
pub type V3 = [f64; 3];

/// The whole case file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Case name used in reports. Default: the file name without extension.
    pub name: Option<String>,
    /// "SI" (default: SI sanity ranges are enforced) or "consistent" (no range checks).
    #[serde(default)]
    pub units: Units,
    /// Axis-aligned bounding box of the contact grid, m. Required; min < max on every axis.
    pub domain: DomainSpec,
    /// Gravitational acceleration, m/s². Default [0, 0, −9.81].
    pub gravity: Option<V3>,
    /// Time stepping. Default: auto dt, 20 steps per contact, end = 1 s.
    #[serde(default)]
    pub time: TimeSpec,
    /// Materials, at most `MAX_MATERIALS` (8), names unique. Required, non-empty.
    pub materials: Vec<MaterialSpec>,
    /// Contact laws of listed material pairs. Default: none (all pairs use `default_contact`).
    #[serde(default)]
    pub contacts: Vec<ContactSpec>,
    /// Contact law of every pair not listed in `contacts` (same fields, without `materials`).
    pub default_contact: Option<ContactSpec>,
    /// Explicit spheres. Default: none.
    #[serde(default)]
    pub spheres: Vec<SphereSpec>,
    /// CSV files of spheres. Default: none.
    #[serde(default)]
    pub sphere_files: Vec<SphereFileSpec>,
    /// Sphere generators, run in order after `spheres` and `sphere_files`. Default: none.
    #[serde(default)]
    pub generators: Vec<GeneratorSpec>,
    /// Walls, at most `MAX_WALLS` (16). Default: none.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Output cadence. Default: 50 frames over the run, series.csv every max(1, steps/1000).
    #[serde(default)]
    pub output: OutputIn,
    /// Verlet neighbour lists. Default: skin 0.2 × smallest radius, 24 slots.
    #[serde(default)]
    pub neighbor: NeighborIn,
    /// Blow-up detection. Default: overlap ratio 0.5, energy growth 0.05, check every 100.
    #[serde(default)]
    pub blowup: BlowupIn,
    /// Clump templates (shapes), referenced by name from `clump_pack` generators and `feeds`.
    /// Default: none. Names unique.
    #[serde(default)]
    pub templates: Vec<TemplateSpec>,
    /// Grading curves, referenced by name. Default: none. Names unique.
    #[serde(default)]
    pub gradings: Vec<GradingSpec>,
    /// Sediment feeds. Default: none.
    #[serde(default)]
    pub feeds: Vec<FeedSpec>,
    /// Outflow planes, at most `MAX_PLANES` (4). Default: none.
    #[serde(default)]
    pub outflows: Vec<CountPlaneSpec>,
    /// Passage-counting planes, at most `MAX_PLANES` (4). Default: none.
    #[serde(default)]
    pub passages: Vec<CountPlaneSpec>,
    /// Acceleration factor β (MODEL.md §2), > 0. Default 1.
    pub beta: Option<f64>,
    /// Bonded concrete (MODEL.md §2–3): simple-cubic lattices of bonded spheres. Default: none.
    pub concrete: Option<ConcreteSpec>,
}

/// Unit system of the case.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
pub enum Units {
    /// SI; values are checked against physical sanity ranges.
    #[default]
    #[serde(rename = "SI")]
    Si,
    /// Any consistent unit system (e.g. the shared bed: diameter 1, mass 1, g 1); no range checks.
    #[serde(rename = "consistent")]
    Consistent,
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner, m. Required.
    pub min: V3,
    /// Upper corner, m. Required; > min on every axis.
    pub max: V3,
}

/// `time.dt`: a fixed step in seconds or the string "auto".
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum DtSpec {
    /// Chosen from the contact time: dt = t_c,min / steps_per_contact.
    #[default]
    Auto,
    /// Fixed step, s, > 0 and ≤ the stability limit unless `allow_unstable`.
    Fixed(f64),
}

impl<'de> Deserialize<'de> for DtSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = DtSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a time step in seconds or the string \"auto\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v as f64))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<DtSpec, E> {
                Ok(DtSpec::Fixed(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<DtSpec, E> {
                if v == "auto" {
                    Ok(DtSpec::Auto)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Time stepping.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// s, or "auto" (default).
    #[serde(default)]
    pub dt: DtSpec,
    /// Auto rule: dt = t_c,min / steps_per_contact. Default 20; ≥ 1.
    pub steps_per_contact: Option<f64>,
    /// Number of steps, ≥ 1. Exclusive with `end`.
    pub steps: Option<u64>,
    /// s, simulated time, > 0; steps = ceil(end / dt). Default 1 s when `steps` is absent.
    pub end: Option<f64>,
    /// m/s, impact speed assumed by the Hertz estimates, > 0. Default
    /// 2·max|v0| + √(2|g|H) (H = domain extent along gravity), at least 1e-3.
    pub impact_speed: Option<f64>,
    /// Accept a fixed dt above the stability limit. Default false.
    #[serde(default)]
    pub allow_unstable: bool,
}

/// A material.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Unique name, referenced by spheres, walls and contacts. Required.
    pub name: String,
    /// kg/m³, > 0 (SI: ≤ 1e5). Required for materials of spheres unless every sphere gives its
    /// own density; may be left out for wall materials.
    pub density: Option<f64>,
    /// Young's modulus E, Pa, > 0 (SI: ≤ 1e13). Required for Hertz pairs unless `rigid`.
    pub youngs_modulus: Option<f64>,
    /// Poisson ratio ν in [−1, 0.5). Default 0.25 when `youngs_modulus` is given.
    pub poisson: Option<f64>,
    /// Rigid (wall) material: its term is left out of E* and G*. Default false.
    #[serde(default)]
    pub rigid: bool,
}

/// Contact-law model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelSpec {
    /// Linear spring–dashpot with spring constants k_n, k_t.
    #[default]
    Linear,
    /// Hertz–Mindlin from the materials' E and ν.
    Hertz,
}

/// Contact law of a material pair (`contacts[i]`) or of all other pairs (`default_contact`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// The two material names (required in `contacts`, not allowed in `default_contact`).
    pub materials: Option<[String; 2]>,
    /// "linear" (default) or "hertz".
    #[serde(default)]
    pub model: ModelSpec,
    /// N/m, normal stiffness, > 0. Linear: required. Hertz: not allowed.
    pub k_n: Option<f64>,
    /// N/m, tangential stiffness, ≥ 0. Linear only; exclusive with `k_t_ratio`.
    pub k_t: Option<f64>,
    /// k_t / k_n, ≥ 0. Linear only. Default 2/7.
    pub k_t_ratio: Option<f64>,
    /// Coefficient of restitution e in (0, 1] (Hertz: [0.001, 1]). Exclusive with `gamma_n`. Default 0.5 when
    /// neither is given. Linear: sets ζ = −ln e/√(π² + ln² e), the rebound of an unclipped
    /// impact (with `clip_tensile` the rebound is higher: e = 0.2 rebounds at 0.325). Hertz:
    /// the rebound ratio of a binary impact at any speed, for either `clip_tensile` setting
    /// (`dem::restitution`).
    pub restitution: Option<f64>,
    /// 1/s, LAMMPS-style normal damping: c_n = γ_n m*. ≥ 0. Exclusive with `restitution`.
    pub gamma_n: Option<f64>,
    /// Tangential damping c_t as a fraction of c_n, ≥ 0. Default 0.
    pub tangential_damping_ratio: Option<f64>,
    /// Coulomb friction coefficient μ ≥ 0. Default 0.5.
    pub friction: Option<f64>,
    /// Clip the total normal force at ≥ 0 (the dashpot may not pull). Default true.
    pub clip_tensile: Option<bool>,
}

/// One explicit sphere.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Centre, m. Required; inside the domain.
    pub position: V3,
    /// m, > 0 (SI: ≤ 100). Required.
    pub radius: f64,
    /// Material name. Required.
    pub material: String,
    /// m/s. Default 0.
    #[serde(default)]
    pub velocity: V3,
    /// rad/s. Default 0.
    #[serde(default)]
    pub angular_velocity: V3,
    /// kg/m³, overrides the material's density for this sphere, > 0.
    pub density: Option<f64>,
}

/// A CSV file of spheres.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereFileSpec {
    /// Path relative to the case file's folder. Required.
    pub path: String,
    /// Material name of every sphere in the file. Required.
    pub material: String,
    /// Length scale applied to positions, diameters and velocities, > 0. Default 1.
    pub scale: Option<f64>,
}

/// A radius: a number (m) or a distribution.
#[derive(Clone, Debug, PartialEq)]
pub enum RadiusSpec {
    /// m, > 0.
    Fixed(f64),
    Dist(Distribution),
}

/// A radius distribution (one key: `uniform`, `normal`, `lognormal` or `discrete`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    /// [min, max], m, 0 < min ≤ max: uniform in radius.
    Uniform([f64; 2]),
    /// m: normal, truncated at mean ± 3 std and at > 0.
    Normal { mean: f64, std: f64 },
    /// m: median e^μ and log-space σ ≥ 0, truncated at median·e^(±3σ).
    Lognormal { median: f64, sigma: f64 },
    /// [[radius m, weight ≥ 0], …]: weights need not sum to 1 but must be > 0 in total.
    Discrete(Vec<[f64; 2]>),
}

impl<'de> Deserialize<'de> for RadiusSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RadiusSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a radius in m or one of {\"uniform\": [min, max]}, {\"normal\": {\"mean\", \
                     \"std\"}}, {\"lognormal\": {\"median\", \"sigma\"}}, {\"discrete\": [[r, w], …]}",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RadiusSpec, E> {
                Ok(RadiusSpec::Fixed(v))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RadiusSpec, E> {
                Ok(RadiusSpec::Fixed(v as f64))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RadiusSpec, E> {
                Ok(RadiusSpec::Fixed(v as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RadiusSpec, A::Error> {
                Distribution::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(RadiusSpec::Dist)
            }
        }
        d.deserialize_any(V)
    }
}

/// An axis-aligned region.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionSpec {
    /// Lower corner, m.
    pub min: V3,
    /// Upper corner, m, > min.
    pub max: V3,
}

/// A sphere generator, chosen by `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GeneratorSpec {
    Lattice(LatticeSpec),
    RandomPack(RandomPackSpec),
    ClumpPack(ClumpPackSpec),
}

/// `kind: "lattice"`: spheres on a simple cubic lattice min + (i, j, k)·spacing ≤ max.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeSpec {
    /// First lattice point, m. Required.
    pub min: V3,
    /// Last lattice point bound (inclusive), m, ≥ min. Required.
    pub max: V3,
    /// m, lattice spacing, > 0. Required.
    pub spacing: f64,
    /// m, a number or a distribution. Required.
    pub radius: RadiusSpec,
    /// Material name. Required.
    pub material: String,
    /// m/s. Default 0.
    #[serde(default)]
    pub velocity: V3,
    /// m, each centre moves by a uniform offset in [−jitter, jitter] per axis, ≥ 0. Default 0.
    #[serde(default)]
    pub jitter: f64,
    /// Seed of the jitter and radius draws. Default 1.
    pub seed: Option<u64>,
}

/// `kind: "random_pack"`: random sequential addition without overlaps.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomPackSpec {
    /// Region the spheres lie entirely inside, m. Required.
    pub region: RegionSpec,
    /// Number of spheres, ≥ 1. Exclusive with `volume_fraction`; one is required.
    pub count: Option<u64>,
    /// Solid volume / region volume in (0, 0.6]; radii are drawn until it is reached.
    pub volume_fraction: Option<f64>,
    /// m, a number or a distribution. Required.
    pub radius: RadiusSpec,
    /// Material name. Required.
    pub material: String,
    /// m/s. Default 0.
    #[serde(default)]
    pub velocity: V3,
    /// Seed of the PRNG. Default 1.
    pub seed: Option<u64>,
    /// Random positions tried per sphere before giving up, ≥ 1. Default 1000.
    pub max_attempts: Option<u64>,
}

/// Library shapes of a clump template (`kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TemplateKindSpec {
    /// One ball.
    Sphere,
    /// Two balls, centre distance = radius.
    Two,
    /// Three balls on an equilateral triangle of side = radius.
    Three,
    /// Four balls on a regular tetrahedron of edge = radius.
    Four,
    /// A line of balls, length/width = `aspect`.
    Elongated,
    /// A disc of balls, width/thickness = `aspect`.
    Flat,
}

/// A clump template: a library `kind` or custom `spheres`. Scaled per body to the drawn
/// volume-equivalent diameter.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemplateSpec {
    /// Unique name. Required.
    pub name: String,
    /// Library shape. Exclusive with `spheres`; one is required.
    pub kind: Option<TemplateKindSpec>,
    /// Shape factor of `elongated` (length/width) and `flat` (width/thickness), in [1, 20].
    /// Required for those kinds, not allowed for the others.
    pub aspect: Option<f64>,
    /// Custom members [[x, y, z, r], …] in any length unit (only the shape matters: the union
    /// is scaled to volume-equivalent diameter 1); 1 ..= 100 members, r > 0.
    pub spheres: Option<Vec<[f64; 4]>>,
}

/// A cumulative grading curve.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradingSpec {
    /// Unique name. Required.
    pub name: String,
    /// [[diameter m, percent finer by volume], …]: ≥ 2 points, diameters > 0 strictly
    /// increasing, percents non-decreasing from exactly 0 to exactly 100. Required.
    pub points: Vec<[f64; 2]>,
}

/// `kind: "clump_pack"`: random sequential addition of whole clumps without overlaps.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpPackSpec {
    /// Region every member sphere lies entirely inside, m. Required.
    pub region: RegionSpec,
    /// Number of clumps, ≥ 1. Exclusive with `volume_fraction`; one is required.
    pub count: Option<u64>,
    /// Solid volume / region volume in (0, 0.6]; clumps are drawn until it is reached.
    pub volume_fraction: Option<f64>,
    /// [[template name, weight ≥ 0], …], Σ weight > 0: the probability (by number and, since
    /// sizes are drawn independently, by volume) of each template. Required.
    pub templates: Vec<(String, f64)>,
    /// Grading curve name. Exclusive with `size`; one is required.
    pub grading: Option<String>,
    /// m, fixed volume-equivalent diameter, > 0. Exclusive with `grading`.
    pub size: Option<f64>,
    /// Material name. Required; needs a density.
    pub material: String,
    /// m/s. Default 0.
    #[serde(default)]
    pub velocity: V3,
    /// rad/s. Default 0.
    #[serde(default)]
    pub angular_velocity: V3,
    /// Uniformly random orientations. Default true; false: the template's construction frame.
    pub random_orientation: Option<bool>,
    /// Seed of the PRNG. Default 1.
    pub seed: Option<u64>,
    /// Random poses tried per clump before giving up, ≥ 1. Default 1000.
    pub max_attempts: Option<u64>,
}

/// A sediment feed: bodies appear in `region` at a steady volumetric rate.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedSpec {
    /// Name in reports. Default "feed<index>".
    pub name: Option<String>,
    /// Region the bodies appear in (every member entirely inside), m; inside the domain.
    /// Required.
    pub region: RegionSpec,
    /// m³/s of solid volume, > 0. Required.
    pub rate: f64,
    /// s, ≥ 0. Default 0.
    #[serde(default)]
    pub start: f64,
    /// s, > start. Required.
    pub end: f64,
    /// m/s, initial velocity of every fed body. Default 0.
    #[serde(default)]
    pub velocity: V3,
    /// The schedule's overlap check assumes the earlier bodies move on at `velocity` without
    /// gravity (carried by a stream at that velocity: a feed inside flowing water) instead of
    /// in free flight. Default false (free flight).
    #[serde(default)]
    pub carried: bool,
    /// [[template name, weight], …] as in `clump_pack`. Required.
    pub templates: Vec<(String, f64)>,
    /// Grading curve name. Exclusive with `size`; one is required.
    pub grading: Option<String>,
    /// m, fixed volume-equivalent diameter, > 0. Exclusive with `grading`.
    pub size: Option<f64>,
    /// Material name. Required; needs a density.
    pub material: String,
    /// Uniformly random orientations. Default true.
    pub random_orientation: Option<bool>,
    /// Seed of the PRNG. Default 1.
    pub seed: Option<u64>,
    /// Random poses tried per body before giving up, ≥ 1. Default 1000.
    pub max_attempts: Option<u64>,
}

/// An outflow or passage plane.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountPlaneSpec {
    /// Name in reports. Default "outflow<index>" / "passage<index>".
    pub name: Option<String>,
    /// A point of the plane, m. Required.
    pub point: V3,
    /// Normal, any non-zero length (normalised). Outflow: bodies whose centre reaches the
    /// positive side are removed. Passage: crossings towards +normal count as forward.
    /// Required.
    pub normal: V3,
}

/// A wall, chosen by `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum WallSpec {
    Plane(PlaneSpec),
    Rectangle(RectangleSpec),
    Box(BoxSpec),
}

/// `kind: "plane"`: half-space, solid behind the plane ((x − point)·normal < 0).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    /// Name in reports. Default "wall<index>".
    pub name: Option<String>,
    /// A point on the plane, m. Required.
    pub point: V3,
    /// Normal pointing into the free side; any non-zero length (normalised). Required.
    pub normal: V3,
    /// Material name. Required.
    pub material: String,
    /// m/s, constant translation. Default 0.
    #[serde(default)]
    pub velocity: V3,
}

/// `kind: "rectangle"`: two-sided finite rectangle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectangleSpec {
    /// Name in reports. Default "wall<index>".
    pub name: Option<String>,
    /// Centre, m. Required.
    pub center: V3,
    /// Half-edge vector, m, non-zero. Required.
    pub half_u: V3,
    /// Half-edge vector, m, non-zero, orthogonal to `half_u` (|û·v̂| ≤ 1e-6). Required.
    pub half_v: V3,
    /// Material name. Required.
    pub material: String,
    /// m/s, constant translation. Default 0.
    #[serde(default)]
    pub velocity: V3,
}

/// `kind: "box"`: solid axis-aligned box obstacle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Name in reports. Default "wall<index>".
    pub name: Option<String>,
    /// Lower corner, m. Required.
    pub min: V3,
    /// Upper corner, m, > min. Required.
    pub max: V3,
    /// Material name. Required.
    pub material: String,
    /// m/s, constant translation. Default 0.
    #[serde(default)]
    pub velocity: V3,
}

/// Output cadence.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputIn {
    /// Steps between VTK frames; 0 = none. Exclusive with `frame_interval`.
    /// Default: max(1, steps / 50).
    pub frame_every: Option<u64>,
    /// s between VTK frames (rounded to whole steps, ≥ 1 step); 0 = none.
    pub frame_interval: Option<f64>,
    /// Steps between series.csv rows, ≥ 1. Default max(1, steps / 1000).
    pub series_every: Option<u64>,
    /// When `cdema run` writes the figures (`figures/`): "end" (default), "frames" (every
    /// frame and the end) or "off".
    pub figures: Option<FiguresIn>,
    /// s of simulated time between checkpoints, > 0; default none (read and checked by
    /// `case::checkpoint_every` for every kind of case).
    pub checkpoint_every: Option<f64>,
    /// Gravel trajectories (`tracks.csv`): s between samples (a number > 0) or "step" (every
    /// series stop); default none (read and checked by `case::tracks`).
    pub tracks: Option<serde_json::Value>,
}

/// `output.figures`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FiguresIn {
    Off,
    End,
    Frames,
}

/// Neighbour lists.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeighborIn {
    /// m, Verlet skin, > 0. Default 0.2 × smallest radius.
    pub skin: Option<f64>,
    /// Slots per sphere, 1 ..= 1024. Default 24.
    pub capacity: Option<u32>,
}

/// Blow-up detection.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlowupIn {
    /// δ / min(r_i, r_j) that stops the run, in (0, 1]. Default 0.5.
    pub max_overlap_ratio: Option<f64>,
    /// Allowed growth of total energy as a fraction of the energy scale, > 0. Default 0.05.
    pub energy_growth: Option<f64>,
    /// Allowed fall of the contacts' dissipated energy below its largest value so far, as a
    /// fraction of the energy scale, > 0. Default 0.02.
    pub dissipation_drop: Option<f64>,
    /// Steps between status checks on the GPU path, ≥ 1. Default 100.
    pub check_every: Option<u64>,
}

/// Bonded concrete: regions filled with a simple-cubic lattice of spheres of radius `radius`,
/// bonded to their face neighbours (and, on `anchor_faces`, to the fixed foundation).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConcreteSpec {
    /// Material name of the concrete spheres (needs a density; no other sphere may use it).
    /// Required.
    pub material: String,
    /// Sphere radius r_c, m, > 0; lattice spacing 2 r_c. Required.
    pub radius: f64,
    /// Young's modulus E of the bonds, Pa, > 0. Default 30e9. With SI units a value below the
    /// default (a softened concrete) needs `softening_note`.
    pub youngs_modulus: Option<f64>,
    /// Why E is softened (free text, reported nowhere else; required in SI cases with
    /// E < 30e9 Pa).
    pub softening_note: Option<String>,
    /// k_s / k_n, ≥ 0. Default 0.2. Exclusive with `poisson`.
    pub shear_ratio: Option<f64>,
    /// Poisson ratio ν in (−1, 0.25]; gives shear_ratio = (1 − 4ν)/(1 + ν). Exclusive with
    /// `shear_ratio`.
    pub poisson: Option<f64>,
    /// σ_t,max⁽⁰⁾, Pa, ≥ 0. Default 2.7e6.
    pub tensile_strength: Option<f64>,
    /// Mohr–Coulomb shear failure of the bonds. Default: none (tensile failure only).
    pub shear_failure: Option<ShearFailureSpec>,
    /// Abrasion coefficient C_w, m³/J, ≥ 0. Default 1.11e-7.
    pub cw: Option<f64>,
    /// Concrete–concrete contacts (after bonds broke) also feed Σ ΔE_nm. Default false.
    #[serde(default)]
    pub concrete_contacts_feed: bool,
    /// Lattice regions, at least one. Required.
    pub regions: Vec<ConcreteRegionSpec>,
    /// Abrasion-depth map cell, m, > 0. Default 0.01.
    pub map_cell: Option<f64>,
    /// Bond slots per sphere, 1 ..= 64, at least what the lattice needs. Default 7.
    pub bond_capacity: Option<u32>,
}

/// Mohr–Coulomb shear failure of a bond.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearFailureSpec {
    /// Cohesion c, Pa, ≥ 0. Required.
    pub cohesion: f64,
    /// Friction coefficient tan φ, ≥ 0. Required.
    pub friction: f64,
}

/// One concrete region: an axis-aligned box filled with the lattice.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConcreteRegionSpec {
    /// Lower corner, m; inside the domain. Required.
    pub min: V3,
    /// Upper corner, m; > min, inside the domain, at least 2 r_c from min on every axis.
    /// Required.
    pub max: V3,
    /// Faces whose spheres are bonded to the fixed foundation: any of "x-", "x+", "y-", "y+",
    /// "z-", "z+". Default: none.
    #[serde(default)]
    pub anchor_faces: Vec<String>,
}
