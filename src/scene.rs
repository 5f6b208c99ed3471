//! The resolved scene: what a case file becomes after parsing, validation and generation.
//!
//! `case::load` turns JSON into a [`Scene`]; every backend is built from a `Scene` and nothing
//! else. All quantities are SI (or the case's consistent units), stored in `f64` here; the
//! backends convert to their `f32` device layout once (see [`crate::dem::types`]).

use std::path::PathBuf;

use crate::dem::types::PairParams;

/// A material: bulk properties of one kind of sphere or wall.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// kg/m³. Used by generators; CSV rows may override per sphere.
    pub density: f64,
    /// Young's modulus E, Pa (0 when the case gives only spring constants).
    pub youngs_modulus: f64,
    /// Poisson ratio ν, dimensionless (0 when not given).
    pub poisson: f64,
}

/// Geometry of a wall. Walls are infinitely heavy partners moving at a constant velocity.
#[derive(Clone, Debug, PartialEq)]
pub enum WallShape {
    /// Half-space behind a plane: solid where (x − point)·normal < 0. `normal` is unit length.
    Plane { point: [f64; 3], normal: [f64; 3] },
    /// Two-sided finite rectangle: centre, and half-edge vectors `half_u`, `half_v` (orthogonal).
    Rectangle { center: [f64; 3], half_u: [f64; 3], half_v: [f64; 3] },
    /// Solid axis-aligned box obstacle; spheres touch it from outside.
    Box { min: [f64; 3], max: [f64; 3] },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Wall {
    pub name: String,
    pub shape: WallShape,
    /// Index into `Scene::materials`.
    pub material: usize,
    /// m/s, constant translation of the whole wall (default 0).
    pub velocity: [f64; 3],
}

/// A rigid body at t = 0. In the foundation every body has exactly one member sphere.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyInit {
    /// Centre of mass, m.
    pub position: [f64; 3],
    /// Orientation, unit quaternion [x, y, z, w] (body frame → world frame).
    pub orientation: [f64; 4],
    /// m/s.
    pub velocity: [f64; 3],
    /// rad/s, world frame.
    pub angular_velocity: [f64; 3],
    /// kg.
    pub mass: f64,
    /// Principal moments of inertia in the body frame, kg m².
    pub inertia: [f64; 3],
    /// First member sphere in `Scene::spheres`; members of one body are contiguous.
    pub first_sphere: usize,
    pub sphere_count: usize,
    /// Volume of the union of the member spheres, m³ (passage and outflow volumes).
    pub volume: f64,
    /// Step at which the body enters (sediment feed); 0 = present from the start. A body waits
    /// inactive (no forces, no contacts, no energy) until then.
    pub insert_step: u64,
}

/// A member sphere of a body.
#[derive(Clone, Debug, PartialEq)]
pub struct SphereInit {
    /// Owning body index.
    pub body: usize,
    /// Centre in the body frame relative to the body's centre of mass, m.
    pub offset: [f64; 3],
    /// m, > 0.
    pub radius: f64,
    /// Index into `Scene::materials`.
    pub material: usize,
}

/// How the time step was chosen, for reports and `cdema check`.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepInfo {
    /// s, the step used.
    pub dt: f64,
    /// true when chosen automatically.
    pub auto: bool,
    /// s, shortest binary contact duration over all material pairs present (at the estimated
    /// impact speed for Hertz pairs).
    pub contact_time_min: f64,
    /// s, stability limit: 2 / (ω_max √12), ω_max the stiffest contact's natural frequency,
    /// √12 for up to twelve simultaneous contacts per sphere.
    pub dt_stable: f64,
    /// contact_time_min / dt.
    pub steps_per_contact: f64,
    /// m/s, impact speed the Hertz estimates assumed.
    pub impact_speed: f64,
}

/// Output cadence.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    /// Steps between VTK frames (0 = no frames).
    pub frame_every: u64,
    /// Steps between rows of series.csv (≥ 1).
    pub series_every: u64,
    /// When `cdema run` writes the figures into `figures/` (default: at the end).
    pub figures: FiguresWhen,
    /// Simulated seconds between checkpoints (`output.checkpoint_every`, > 0; `None`, the
    /// default: no checkpoints except when a run is interrupted). Any kind of case.
    pub checkpoint_every: Option<f64>,
    /// Gravel trajectories written to `tracks.csv` (`output.tracks`; `None`, the default: no
    /// tracks). See [`crate::output::tracks`].
    pub tracks: Option<TrackEvery>,
}

/// How often `tracks.csv` gets a row per gravel body (`output.tracks`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrackEvery {
    /// At every series stop (a coupled run: every coupled step; a DEM run: every
    /// `output.series_every` steps). Case value `"step"`.
    Step,
    /// At the first series stop at or past each multiple of this many simulated seconds (> 0).
    Seconds(f64),
}

/// When a run writes the figures (`output.figures`; [`crate::output::plot`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FiguresWhen {
    /// None (`cdema plot DIR` still makes them).
    Off,
    /// Once, after the last step.
    #[default]
    End,
    /// At every frame (Fig. 5 of frame N as `fig5_scene_NNNNN.png`, the others rewritten) and
    /// at the end.
    Frames,
}

/// Neighbour-list settings (Verlet lists with a skin, rebuilt when any sphere moved skin/2).
#[derive(Clone, Debug, PartialEq)]
pub struct NeighborSpec {
    /// m, skin distance added to r_i + r_j (default 0.2 × smallest radius).
    pub skin: f64,
    /// Neighbour slots per sphere (default 24). Overflow stops the run naming the sphere.
    pub capacity: u32,
}

/// Blow-up detection thresholds.
#[derive(Clone, Debug, PartialEq)]
pub struct BlowupSpec {
    /// Overlap δ / min(r_i, r_j) above which the run stops (default 0.5).
    pub max_overlap_ratio: f64,
    /// Stop when total energy (mechanical + dissipated) exceeds the initial by this fraction of
    /// the energy scale (default 0.05).
    pub energy_growth: f64,
    /// Stop when the contacts' dissipated energy (contact work − elastic energy) falls below its
    /// largest value so far by this fraction of the energy scale (default 0.02). Dashpots and
    /// friction only ever add to it; a fall is energy made at a contact: a body placed, fed or
    /// moved onto another, a wall driven into spheres, or a step too large for the stiffness.
    /// The energy balance cannot see it (the account books it).
    pub dissipation_drop: f64,
    /// Steps between status checks on the GPU path (default 100; the CPU path checks every step).
    pub check_every: u64,
}

/// A plane for outflow or passage counting: point and unit normal, m.
#[derive(Clone, Debug, PartialEq)]
pub struct CountPlane {
    pub name: String,
    pub point: [f64; 3],
    /// Unit normal. Outflow: a body whose centre reaches the positive side is removed.
    /// Passage: crossings towards +normal count as "forward", the others as "backward".
    pub normal: [f64; 3],
}

/// A sediment feed, for reports (its bodies are in `Scene::bodies` with `insert_step` > 0).
#[derive(Clone, Debug, PartialEq)]
pub struct FeedInfo {
    pub name: String,
    /// m³/s of solid volume.
    pub rate: f64,
    /// Bodies it inserts over the run.
    pub bodies: usize,
    /// Solid volume it inserts over the run, m³.
    pub volume: f64,
}

/// A bond between two concrete spheres, or between a sphere and the fixed foundation.
#[derive(Clone, Debug, PartialEq)]
pub struct BondInit {
    /// Sphere index (the lower one for sphere–sphere bonds).
    pub a: usize,
    /// Partner sphere index, or `None` for the fixed foundation (anchored at the sphere's
    /// initial position).
    pub b: Option<usize>,
}

/// Bonded-concrete parameters (MODEL.md §2–3) and the bed's spheres and bonds.
#[derive(Clone, Debug, PartialEq)]
pub struct Concrete {
    /// Material of the concrete spheres (index into `Scene::materials`).
    pub material: usize,
    /// Sphere radius r_c, m (simple-cubic lattice of spacing 2 r_c).
    pub radius: f64,
    /// Young's modulus E of the bonds, Pa: k_n = E A / (2 r_c), A = 4 r_c².
    pub youngs_modulus: f64,
    /// k_s / k_n (default 0.2).
    pub shear_ratio: f64,
    /// σ_t,max⁽⁰⁾, Pa (default 2.7e6).
    pub tensile_strength: f64,
    /// Mohr–Coulomb shear failure: cohesion c (Pa) and friction coefficient (tan φ); `None`
    /// = tensile failure only.
    pub shear_failure: Option<(f64, f64)>,
    /// Abrasion coefficient C_w, m³/J (default 1.11e-7).
    pub cw: f64,
    /// Whether concrete–concrete contacts (after bonds broke) also feed Σ ΔE_nm (default false:
    /// only contacts with other materials, i.e. gravel).
    pub concrete_contacts_feed: bool,
    /// Bonds, sphere–sphere ones with `a < b`.
    pub bonds: Vec<BondInit>,
    /// Abrasion-depth map cell, m (default 0.01), over the concrete regions' x–y extent.
    pub map_cell: f64,
    /// x–y extent of the map: [x_min, y_min], [x_max, y_max], m.
    pub map_min: [f64; 2],
    pub map_max: [f64; 2],
    /// Bond slots per sphere (case `concrete.bond_capacity`, default 7 = 6 face bonds + 1
    /// foundation bond); at least the most bonds any sphere of `bonds` has.
    pub bond_capacity: u32,
}

/// A fully resolved, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    /// The case file this came from (for error messages and summary.json).
    pub source: PathBuf,
    /// The case text's identity ([`crate::checkpoint::case_identity`]; 0 for a scene built
    /// in code): checkpoints of another case are refused.
    pub case_hash: u64,
    /// m, axis-aligned bounding box for the contact grid; spheres outside are still handled.
    pub domain_min: [f64; 3],
    pub domain_max: [f64; 3],
    /// m/s².
    pub gravity: [f64; 3],
    pub time: TimeStepInfo,
    /// Steps the case asks for (from `time.end` or `time.steps`); the CLI may override.
    pub steps: u64,
    pub materials: Vec<Material>,
    /// Contact law per material pair, row-major `n × n`, symmetric.
    pub pairs: Vec<PairParams>,
    pub bodies: Vec<BodyInit>,
    pub spheres: Vec<SphereInit>,
    pub walls: Vec<Wall>,
    pub output: OutputSpec,
    pub neighbor: NeighborSpec,
    pub blowup: BlowupSpec,
    /// Outflow planes (at most `dem::types::MAX_PLANES`).
    pub outflows: Vec<CountPlane>,
    /// Passage-counting planes (at most `dem::types::MAX_PLANES`).
    pub passages: Vec<CountPlane>,
    /// Sediment feeds (reporting; their bodies are in `bodies`).
    pub feeds: Vec<FeedInfo>,
    /// Acceleration factor β (MODEL.md §2): multiplies abrasion (γ_f) and passage volumes
    /// are also reported × β (default 1).
    pub beta: f64,
    /// Bonded concrete, when the case has any.
    pub concrete: Option<Concrete>,
    /// Water: alone in a water-only case (the DEM parts are empty and run no pass), or with
    /// the bodies in a coupled case (`coupling` is then `Some`).
    pub fluid: Option<crate::fluid::FluidSpec>,
    /// How the water sees the bodies when the case has both `fluid` and DEM parts (a coupled
    /// case, [`crate::coupling`]); `None` otherwise.
    pub coupling: Option<crate::coupling::CouplingSpec>,
}

impl Scene {
    pub fn pair(&self, a: usize, b: usize) -> &PairParams {
        &self.pairs[a * self.materials.len() + b]
    }
    pub fn max_radius(&self) -> f64 {
        self.spheres.iter().map(|s| s.radius).fold(0.0, f64::max)
    }
    pub fn min_radius(&self) -> f64 {
        self.spheres.iter().map(|s| s.radius).fold(f64::INFINITY, f64::min)
    }
}

/// Programmatic scenes for tests and benches (case files go through [`crate::case`]).
impl Scene {
    /// An empty scene: no gravity, dt = 1e-6 s, 1 step, default cadence and thresholds.
    pub fn empty(name: &str, domain_min: [f64; 3], domain_max: [f64; 3]) -> Scene {
        Scene {
            name: name.into(),
            source: PathBuf::from(format!("<{name}>")),
            case_hash: 0,
            domain_min,
            domain_max,
            gravity: [0.0; 3],
            time: TimeStepInfo {
                dt: 1e-6,
                auto: false,
                contact_time_min: f64::INFINITY,
                dt_stable: f64::INFINITY,
                steps_per_contact: f64::INFINITY,
                impact_speed: 0.0,
            },
            steps: 1,
            materials: Vec::new(),
            pairs: Vec::new(),
            bodies: Vec::new(),
            spheres: Vec::new(),
            walls: Vec::new(),
            output: OutputSpec { frame_every: 0, series_every: 1, figures: FiguresWhen::End, checkpoint_every: None, tracks: None },
            neighbor: NeighborSpec { skin: 0.0, capacity: 24 },
            blowup: BlowupSpec { max_overlap_ratio: 0.5, energy_growth: 0.05, dissipation_drop: 0.02, check_every: 100 },
            outflows: Vec::new(),
            passages: Vec::new(),
            feeds: Vec::new(),
            beta: 1.0,
            concrete: None,
            fluid: None,
            coupling: None,
        }
    }

    /// Add a material; every pair involving it gets `law` until [`Scene::set_pair`] says otherwise.
    pub fn add_material(&mut self, m: Material, law: PairParams) -> usize {
        let old = self.materials.len();
        let n = old + 1;
        let mut pairs = vec![law; n * n];
        for a in 0..old {
            for b in 0..old {
                pairs[a * n + b] = self.pairs[a * old + b];
            }
        }
        self.pairs = pairs;
        self.materials.push(m);
        old
    }

    pub fn set_pair(&mut self, a: usize, b: usize, law: PairParams) {
        let n = self.materials.len();
        self.pairs[a * n + b] = law;
        self.pairs[b * n + a] = law;
    }

    /// Add a one-sphere body of the material's density; returns the body index.
    pub fn add_sphere(
        &mut self,
        position: [f64; 3],
        radius: f64,
        material: usize,
        velocity: [f64; 3],
        angular_velocity: [f64; 3],
    ) -> usize {
        let rho = self.materials[material].density;
        let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let i = 0.4 * mass * radius * radius;
        let body = self.bodies.len();
        self.bodies.push(BodyInit {
            position,
            orientation: [0.0, 0.0, 0.0, 1.0],
            velocity,
            angular_velocity,
            mass,
            inertia: [i; 3],
            first_sphere: self.spheres.len(),
            sphere_count: 1,
            volume: 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            insert_step: 0,
        });
        self.spheres.push(SphereInit { body, offset: [0.0; 3], radius, material });
        body
    }

    /// Add a rigid body made of `members` (offset in the body frame about the centre of mass,
    /// radius), with the given mass properties (e.g. from [`crate::dem::clump`]); returns the
    /// body index.
    #[allow(clippy::too_many_arguments)]
    pub fn add_body(
        &mut self,
        position: [f64; 3],
        orientation: [f64; 4],
        velocity: [f64; 3],
        angular_velocity: [f64; 3],
        mass: f64,
        inertia: [f64; 3],
        volume: f64,
        members: &[([f64; 3], f64)],
        material: usize,
    ) -> usize {
        let body = self.bodies.len();
        self.bodies.push(BodyInit {
            position,
            orientation,
            velocity,
            angular_velocity,
            mass,
            inertia,
            first_sphere: self.spheres.len(),
            sphere_count: members.len(),
            volume,
            insert_step: 0,
        });
        for &(offset, radius) in members {
            self.spheres.push(SphereInit { body, offset, radius, material });
        }
        body
    }

    pub fn add_wall(&mut self, shape: WallShape, material: usize) -> usize {
        let k = self.walls.len();
        self.walls.push(Wall { name: format!("wall{k}"), shape, material, velocity: [0.0; 3] });
        k
    }
}
