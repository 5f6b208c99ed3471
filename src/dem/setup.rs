//! Initial device-layout state from a [`Scene`]: the one conversion from `f64` scene values to
//! the `f32` arrays both backends start from, so both start from the same bits.

use super::types::*;
use crate::scene::{Scene, WallShape};

/// Contact grid: origin, cell edge and dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub origin: [f32; 3],
    pub cell: f32,
    pub dims: [u32; 3],
}

impl Grid {
    pub fn n_cells(&self) -> u32 {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    /// Integer cell coordinates of a point, clamped into the grid (clamping keeps every pair
    /// closer than one cell edge in the same or adjacent cells).
    #[inline]
    pub fn coords(&self, p: [f32; 3]) -> [i32; 3] {
        let mut c = [0i32; 3];
        for k in 0..3 {
            let f = ((p[k] - self.origin[k]) / self.cell).floor();
            let f = if f.is_finite() { f } else { 0.0 };
            c[k] = (f.max(0.0) as i64).min(self.dims[k] as i64 - 1) as i32;
        }
        c
    }
    #[inline]
    pub fn index(&self, c: [i32; 3]) -> u32 {
        (c[2] as u32 * self.dims[1] + c[1] as u32) * self.dims[0] + c[0] as u32
    }
}

/// Largest number of grid cells a case may use (memory for the counting sort).
pub const MAX_CELLS: u64 = 1 << 26;

/// Everything a backend needs to start.
#[derive(Clone, Debug)]
pub struct InitialState {
    pub params: Params,
    pub scene_uniform: SceneUniform,
    pub concrete: ConcreteParams,
    pub grid: Grid,
    pub bodies: Vec<Body>,
    pub offsets: Vec<[f32; 4]>,
    pub spheres: Vec<Sphere>,
    pub bonds: Vec<Bond>,
    /// Incident bonds per sphere: counts `[0, N)`, then `N × bond_cap` entries
    /// `2·bond + (0 when the sphere is the bond's a, 1 when its b)`, ascending.
    pub bond_inc: Vec<u32>,
}

/// Bonds, their incidence lists and the concrete constants.
fn concrete_state(scene: &Scene, spheres: &[Sphere]) -> (ConcreteParams, Vec<Bond>, Vec<u32>) {
    let n = spheres.len();
    let Some(c) = &scene.concrete else {
        let cp = ConcreteParams { material: u32::MAX, bond_cap: 1, ..Default::default() };
        return (cp, Vec::new(), vec![0; n + n]);
    };
    let area = 4.0 * c.radius * c.radius;
    let kn = c.youngs_modulus * area / (2.0 * c.radius);
    let vol = 4.0 / 3.0 * std::f64::consts::PI * c.radius.powi(3);
    let mut count = vec![0usize; n];
    for b in &c.bonds {
        count[b.a] += 1;
        if let Some(j) = b.b {
            count[j] += 1;
        }
    }
    let cap = count.iter().copied().max().unwrap_or(0).max(1);
    let cp = ConcreteParams {
        kn: kn as f32,
        ks: (c.shear_ratio * kn) as f32,
        sigma0: c.tensile_strength as f32,
        area: area as f32,
        cohesion: c.shear_failure.map_or(0.0, |s| s.0) as f32,
        shear_mu: c.shear_failure.map_or(0.0, |s| s.1) as f32,
        gamma_factor: (scene.beta * c.cw / vol) as f32,
        shear_on: c.shear_failure.is_some() as u32,
        material: c.material as u32,
        concrete_feed: c.concrete_contacts_feed as u32,
        n_bonds: c.bonds.len() as u32,
        bond_cap: cap as u32,
    };
    let pos = |i: usize| -> [f64; 3] { spheres[i].position() };
    let mut bonds = Vec::with_capacity(c.bonds.len());
    let mut inc = vec![0u32; n + n * cap];
    for (k, b) in c.bonds.iter().enumerate() {
        let xa = pos(b.a);
        let (partner, l0, anchor, anchor_lo) = match b.b {
            Some(j) => {
                // Rest separation d₀ (f64 → f32) and length L0 = |d₀|.
                let xb = pos(j);
                let d0 = [0, 1, 2].map(|q| (xb[q] - xa[q]) as f32);
                let l0 = (d0.iter().map(|x| (*x as f64).powi(2)).sum::<f64>()).sqrt();
                (j as u32, l0, d0, [0.0; 3])
            }
            None => {
                let hi = xa.map(|x| x as f32);
                let lo = [0, 1, 2].map(|q| (xa[q] - hi[q] as f64) as f32);
                (NO_PARTNER, 0.0, hi, lo)
            }
        };
        bonds.push(Bond {
            ids: [b.a as u32, partner, BOND_INTACT, BREAK_NONE],
            anchor: [anchor[0], anchor[1], anchor[2], l0 as f32],
            anchor_lo: [anchor_lo[0], anchor_lo[1], anchor_lo[2], 0.0],
            ..Default::default()
        });
        let mut push = |i: usize, side: u32| {
            let c = inc[i] as usize;
            inc[n + i * cap + c] = 2 * k as u32 + side;
            inc[i] += 1;
        };
        push(b.a, 0);
        if let Some(j) = b.b {
            push(j, 1);
        }
    }
    (cp, bonds, inc)
}

fn f4(v: [f64; 3], w: f32) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, w]
}

/// The contact grid for a scene: cell edge 2 r_max + skin, covering the domain box.
pub fn grid_for(scene: &Scene) -> Grid {
    let cell = (2.0 * scene.max_radius() + scene.neighbor.skin) as f32;
    let mut dims = [1u32; 3];
    let mut cell_eff = cell;
    // Grow the cell until the grid fits MAX_CELLS (coarser cells stay correct, only slower).
    #[allow(clippy::needless_range_loop)] // three axes indexed together
    loop {
        let mut total: u64 = 1;
        for k in 0..3 {
            let ext = (scene.domain_max[k] - scene.domain_min[k]) as f32;
            dims[k] = ((ext / cell_eff).ceil() as u32).max(1);
            total *= dims[k] as u64;
        }
        if total <= MAX_CELLS {
            break;
        }
        cell_eff *= 1.25;
    }
    Grid {
        origin: [scene.domain_min[0] as f32, scene.domain_min[1] as f32, scene.domain_min[2] as f32],
        cell: cell_eff,
        dims,
    }
}

/// Walls in device layout.
pub fn walls_gpu(scene: &Scene) -> Vec<WallGpu> {
    scene
        .walls
        .iter()
        .map(|w| {
            let (kind, a, b, c) = match &w.shape {
                WallShape::Plane { point, normal } => (WALL_PLANE, *point, *normal, [0.0; 3]),
                WallShape::Rectangle { center, half_u, half_v } => {
                    (WALL_RECT, *center, *half_u, *half_v)
                }
                WallShape::Box { min, max } => (WALL_BOX, *min, *max, [0.0; 3]),
            };
            WallGpu {
                a: f4(a, 0.0),
                b: f4(b, 0.0),
                c: f4(c, 0.0),
                vel: f4(w.velocity, 0.0),
                kind,
                material: w.material as u32,
                _pad: [0; 2],
            }
        })
        .collect()
}

/// World angular momentum L = R I Rᵀ ω (f64) of a body with orientation `q` (body → world,
/// [x, y, z, w]) and principal moments `inertia`.
pub fn angular_momentum(q: [f64; 4], omega: [f64; 3], inertia: [f64; 3]) -> [f64; 3] {
    let r = glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize();
    let wb = r.inverse() * glam::DVec3::from(omega);
    (r * (wb * glam::DVec3::from(inertia))).into()
}

/// Rotate a vector by a unit quaternion [x, y, z, w].
#[inline]
pub fn quat_rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let g = glam::Quat::from_xyzw(q[0], q[1], q[2], q[3]);
    g.mul_vec3(glam::Vec3::from(v)).into()
}

pub fn initial_state(scene: &Scene) -> InitialState {
    let grid = grid_for(scene);
    let walls = walls_gpu(scene);
    let mut su = SceneUniform::zeroed();
    let nm = scene.materials.len();
    for a in 0..nm {
        for b in 0..nm {
            su.pairs[a * MAX_MATERIALS + b] = *scene.pair(a, b);
        }
    }
    for (k, w) in walls.iter().enumerate() {
        su.walls[k] = *w;
    }
    let plane = |p: &crate::scene::CountPlane| PlaneGpu { point: f4(p.point, 0.0), normal: f4(p.normal, 0.0) };
    for (k, p) in scene.outflows.iter().take(MAX_PLANES).enumerate() {
        su.planes[k] = plane(p);
    }
    for (k, p) in scene.passages.iter().take(MAX_PLANES).enumerate() {
        su.planes[MAX_PLANES + k] = plane(p);
    }
    su.n_materials = nm as u32;
    su.n_walls = walls.len() as u32;
    su.n_outflow = scene.outflows.len().min(MAX_PLANES) as u32;
    su.n_passage = scene.passages.len().min(MAX_PLANES) as u32;

    let bodies: Vec<Body> = scene
        .bodies
        .iter()
        .map(|b| Body {
            pos_mass: f4(b.position, b.mass as f32),
            pos_lo: [0, 1, 2, 3].map(|k| {
                if k < 3 { (b.position[k] - b.position[k] as f32 as f64) as f32 } else { 0.0 }
            }),
            quat: [
                b.orientation[0] as f32,
                b.orientation[1] as f32,
                b.orientation[2] as f32,
                b.orientation[3] as f32,
            ],
            vel: f4(b.velocity, 0.0),
            omega: f4(b.angular_velocity, 0.0),
            ang_mom: f4(angular_momentum(b.orientation, b.angular_velocity, b.inertia), b.volume as f32),
            inertia: f4(b.inertia, 0.0),
            members: [
                b.first_sphere as u32,
                b.sphere_count as u32,
                if b.insert_step > 0 { BODY_PENDING } else { BODY_ACTIVE },
                b.insert_step.min(u32::MAX as u64) as u32,
            ],
        })
        .collect();
    let offsets: Vec<[f32; 4]> = scene.spheres.iter().map(|s| f4(s.offset, 0.0)).collect();
    let spheres: Vec<Sphere> = scene
        .spheres
        .iter()
        .zip(&offsets)
        .map(|(s, o)| {
            let b = &bodies[s.body];
            let r = quat_rotate(b.quat, [o[0], o[1], o[2]]);
            let mut hi = [0.0f32; 4];
            let mut lo = [0.0f32; 4];
            for k in 0..3 {
                let (h, l) = two_sum(b.pos_mass[k], r[k], 1.0);
                hi[k] = h;
                lo[k] = l + b.pos_lo[k];
            }
            hi[3] = s.radius as f32;
            let w = glam::Vec3::new(b.omega[0], b.omega[1], b.omega[2]);
            let v = glam::Vec3::new(b.vel[0], b.vel[1], b.vel[2]) + w.cross(glam::Vec3::from(r));
            Sphere {
                pos_r: hi,
                pos_lo: lo,
                vel_m: [v.x, v.y, v.z, b.pos_mass[3]],
                omega: b.omega,
                // ids.w: the insertion step while pending (`dem::entry`).
                ids: [
                    s.body as u32,
                    s.material as u32,
                    (b.members[2] == BODY_ACTIVE) as u32,
                    if b.members[2] == BODY_PENDING { b.members[3] } else { 0 },
                ],
            }
        })
        .collect();
    let params = Params {
        n_spheres: spheres.len() as u32,
        n_bodies: bodies.len() as u32,
        n_walls: walls.len() as u32,
        nbr_cap: scene.neighbor.capacity,
        grid_dims: [grid.dims[0], grid.dims[1], grid.dims[2], grid.n_cells()],
        grid_origin: [grid.origin[0], grid.origin[1], grid.origin[2], grid.cell],
        gravity: f4(scene.gravity, 0.0),
        dt: scene.time.dt as f32,
        one: 1.0,
        skin: scene.neighbor.skin as f32,
        max_overlap_ratio: scene.blowup.max_overlap_ratio as f32,
        prime: 0,
        _pad: [0; 3],
        _pad2: [0; 4],
    };
    let (concrete, bonds, bond_inc) = concrete_state(scene, &spheres);
    InitialState { params, scene_uniform: su, concrete, grid, bodies, offsets, spheres, bonds, bond_inc }
}

/// Bytes each state buffer needs (name, bytes), for `cdema check` and adapter-limit checks.
pub fn buffer_sizes(scene: &Scene) -> Vec<(&'static str, u64)> {
    let n = scene.spheres.len().max(1) as u64;
    let nb = scene.bodies.len().max(1) as u64;
    let cap = scene.neighbor.capacity as u64;
    let nw = scene.walls.len().max(1) as u64;
    let cells = grid_for(scene).n_cells() as u64;
    vec![
        ("bodies", nb * std::mem::size_of::<Body>() as u64),
        ("offsets", n * 16),
        ("spheres", n * std::mem::size_of::<Sphere>() as u64),
        ("body_ft", nb * std::mem::size_of::<ForceTorque>() as u64),
        ("body_ext", nb * std::mem::size_of::<ForceTorque>() as u64),
        ("ext_work", nb * 8),
        ("sphere_ft", n * std::mem::size_of::<ForceTorque>() as u64),
        ("sphere_old", n * std::mem::size_of::<SphereOld>() as u64),
        ("nbr", n * (1 + cap) * 4),
        ("hist", n * cap * std::mem::size_of::<ContactHist>() as u64),
        ("nbr_new", n * (1 + cap) * 4),
        ("hist_new", n * cap * std::mem::size_of::<ContactHist>() as u64),
        ("inc", n * (1 + cap) * 4),
        ("pair_out", n * cap * std::mem::size_of::<PairOut>() as u64),
        ("wear", n * std::mem::size_of::<Wear>() as u64),
        ("home", n * 32),
        ("bonds", scene.concrete.as_ref().map_or(0, |c| c.bonds.len()) as u64 * std::mem::size_of::<Bond>() as u64),
        ("bond_out", scene.concrete.as_ref().map_or(0, |c| c.bonds.len()) as u64 * std::mem::size_of::<BondOut>() as u64),
        ("wall_hist", n * nw * std::mem::size_of::<WallHist>() as u64),
        ("passage", nb * (scene.passages.len().max(1) as u64) * 8),
        ("energy", n * std::mem::size_of::<SphereEnergy>() as u64),
        ("pos_at_build", n * 16),
        ("cell_count", cells * 4),
        ("cell_start", (cells + 1) * 4),
        ("cell_sphere", n * 4),
        ("sorted", n * 4),
    ]
}

use bytemuck::Zeroable;
