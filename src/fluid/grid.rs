//! The MAC (staggered) grid: uniform cubic cells of edge `h`, pressure, water fraction φ and
//! solid fraction α_s at cell centres, velocity component `c` on the faces normal to axis `c`.
//!
//! Every field is stored with [`G`] ghost layers on each side of each axis, so stencils of the
//! interior need no branches; [`fill_velocity`] and [`fill_scalar`] write the ghosts from the
//! boundary kinds ([`Side`]). Index triples are signed: cell `(i, j, k)` is `0..n` per axis,
//! faces of component `c` are `0..=n[c]` along axis `c` (face `i` sits at `x = i h`, between
//! cells `i − 1` and `i`). On a periodic axis face `n` is the copy of face `0`.
//!
//! Solids: `solid` holds α_s per cell (0 fluid … 1 solid). The step treats a cell with
//! α_s ≥ 0.5 as blocked (its faces carry no flow); the fraction itself is kept so that
//! sub-cell solids and the rigid projection (MODEL.md §4 step 5) fit without reshaping.

use serde::{Deserialize, Serialize};

/// Ghost layers per side (the MUSCL stencil reaches two cells upwind).
pub const G: usize = 2;

/// What sits beyond one side of the box (one of the six faces).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SideJson", into = "SideJson")]
pub enum Side {
    /// Wall: velocity 0 on the wall.
    NoSlip,
    /// Wall: normal velocity 0, no shear stress.
    FreeSlip,
    /// Moving wall (e.g. a cavity lid): tangential velocity `velocity` (m/s; the normal
    /// component is ignored), normal velocity 0.
    Moving { velocity: [f64; 3] },
    /// Velocity inflow with a water depth: below `depth` (m above the grid's lower z) the face
    /// velocity is `velocity` (m/s) and the incoming fraction φ = 1; above it a no-slip wall with
    /// φ = 0. Only on x or y sides.
    Inflow { velocity: [f64; 3], depth: f64 },
    /// Open outflow: zero-gradient velocity, pressure 0 on the face (gauge: atmosphere).
    Outflow,
    /// Periodic: must be set on both sides of an axis.
    Periodic,
}

/// JSON form of a [`Side`]: `{"kind": "no_slip"}`, `{"kind": "moving", "velocity": [1, 0, 0]}`,
/// `{"kind": "inflow", "velocity": [0.5, 0, 0], "depth": 0.1}`; a field the kind does not take
/// is an error.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideJson {
    pub kind: SideKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<f64>,
}

/// The `kind` of a side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SideKind {
    NoSlip,
    FreeSlip,
    Moving,
    Inflow,
    Outflow,
    Periodic,
}

impl TryFrom<SideJson> for Side {
    type Error = String;
    fn try_from(j: SideJson) -> std::result::Result<Side, String> {
        let no = |what: &str, kind: &str| Err(format!("`{what}` is not a field of kind `{kind}`"));
        let need = |what: &str, kind: &str| format!("kind `{kind}` needs `{what}`");
        match j.kind {
            SideKind::Moving => {
                if j.depth.is_some() {
                    return no("depth", "moving");
                }
                Ok(Side::Moving { velocity: j.velocity.ok_or_else(|| need("velocity", "moving"))? })
            }
            SideKind::Inflow => Ok(Side::Inflow {
                velocity: j.velocity.ok_or_else(|| need("velocity", "inflow"))?,
                depth: j.depth.ok_or_else(|| need("depth", "inflow"))?,
            }),
            k => {
                let (side, name) = match k {
                    SideKind::NoSlip => (Side::NoSlip, "no_slip"),
                    SideKind::FreeSlip => (Side::FreeSlip, "free_slip"),
                    SideKind::Outflow => (Side::Outflow, "outflow"),
                    _ => (Side::Periodic, "periodic"),
                };
                if j.velocity.is_some() {
                    return no("velocity", name);
                }
                if j.depth.is_some() {
                    return no("depth", name);
                }
                Ok(side)
            }
        }
    }
}

impl From<Side> for SideJson {
    fn from(s: Side) -> SideJson {
        let (kind, velocity, depth) = match s {
            Side::NoSlip => (SideKind::NoSlip, None, None),
            Side::FreeSlip => (SideKind::FreeSlip, None, None),
            Side::Moving { velocity } => (SideKind::Moving, Some(velocity), None),
            Side::Inflow { velocity, depth } => (SideKind::Inflow, Some(velocity), Some(depth)),
            Side::Outflow => (SideKind::Outflow, None, None),
            Side::Periodic => (SideKind::Periodic, None, None),
        };
        SideJson { kind, velocity, depth }
    }
}

impl Side {
    pub fn is_wall(&self) -> bool {
        matches!(self, Side::NoSlip | Side::FreeSlip | Side::Moving { .. })
    }
    pub fn name(&self) -> &'static str {
        match self {
            Side::NoSlip => "no_slip",
            Side::FreeSlip => "free_slip",
            Side::Moving { .. } => "moving",
            Side::Inflow { .. } => "inflow",
            Side::Outflow => "outflow",
            Side::Periodic => "periodic",
        }
    }
}

/// A field with [`G`] ghost layers per side; `n` interior points per axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub n: [usize; 3],
    /// Padded extents n + 2G.
    pub np: [usize; 3],
    pub data: Vec<f64>,
}

impl Field {
    pub fn new(n: [usize; 3]) -> Field {
        let np = [n[0] + 2 * G, n[1] + 2 * G, n[2] + 2 * G];
        Field { n, np, data: vec![0.0; np[0] * np[1] * np[2]] }
    }
    /// Padded index of interior triple (i, j, k) (ghosts: −G..0 and n..n+G).
    #[inline(always)]
    pub fn id(&self, i: isize, j: isize, k: isize) -> usize {
        let g = G as isize;
        (((k + g) * self.np[1] as isize + (j + g)) * self.np[0] as isize + (i + g)) as usize
    }
    /// Index step along `axis`.
    #[inline(always)]
    pub fn stride(&self, axis: usize) -> usize {
        match axis {
            0 => 1,
            1 => self.np[0],
            _ => self.np[0] * self.np[1],
        }
    }
    #[inline(always)]
    pub fn at(&self, i: isize, j: isize, k: isize) -> f64 {
        self.data[self.id(i, j, k)]
    }
    /// Interior values only, x fastest.
    pub fn interior(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(self.n[0] * self.n[1] * self.n[2]);
        for k in 0..self.n[2] as isize {
            for j in 0..self.n[1] as isize {
                for i in 0..self.n[0] as isize {
                    v.push(self.at(i, j, k));
                }
            }
        }
        v
    }
    /// Set the interior values from `v` (x fastest, as [`Field::interior`] gives them); ghosts
    /// untouched.
    pub fn set_interior(&mut self, v: &[f64]) {
        assert_eq!(v.len(), self.n[0] * self.n[1] * self.n[2], "one value per interior cell");
        let mut c = 0;
        for k in 0..self.n[2] as isize {
            for j in 0..self.n[1] as isize {
                for i in 0..self.n[0] as isize {
                    let id = self.id(i, j, k);
                    self.data[id] = v[c];
                    c += 1;
                }
            }
        }
    }
}

/// The grid: extents, spacing, boundary kinds and the static solid fraction.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Cells per axis.
    pub n: [usize; 3],
    /// Cell edge, m.
    pub h: f64,
    /// Lower corner, m.
    pub origin: [f64; 3],
    /// `sides[axis][0]` low side, `[1]` high side.
    pub sides: [[Side; 2]; 3],
    /// Solid fraction α_s per cell (x fastest, no ghosts).
    pub solid: Vec<f32>,
}

impl Grid {
    pub fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    pub fn periodic(&self, axis: usize) -> bool {
        self.sides[axis][0] == Side::Periodic
    }
    /// Extents of the face array of component `c`.
    pub fn face_dims(&self, c: usize) -> [usize; 3] {
        let mut d = self.n;
        d[c] += 1;
        d
    }
    #[inline]
    pub fn cell_index(&self, i: usize, j: usize, k: usize) -> usize {
        (k * self.n[1] + j) * self.n[0] + i
    }
    /// Centre of cell (i, j, k), m.
    pub fn center(&self, i: isize, j: isize, k: isize) -> [f64; 3] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.h,
            self.origin[1] + (j as f64 + 0.5) * self.h,
            self.origin[2] + (k as f64 + 0.5) * self.h,
        ]
    }
    /// Cell blocked by a solid (α_s ≥ 0.5). Periodic axes wrap; outside a non-periodic side a
    /// cell is not solid (the side's kind decides).
    pub fn blocked(&self, t: [isize; 3]) -> bool {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let n = self.n[a] as isize;
            let mut x = t[a];
            if x < 0 || x >= n {
                if !self.periodic(a) {
                    return false;
                }
                x = x.rem_euclid(n);
            }
            c[a] = x as usize;
        }
        self.solid[self.cell_index(c[0], c[1], c[2])] >= 0.5
    }
    /// Face of component `c` at triple `t` carries flow computed by the momentum step
    /// (interior, not periodic copy, not next to a blocked cell).
    pub fn face_updated(&self, c: usize, t: [isize; 3]) -> bool {
        let n = self.n[c] as isize;
        let lo = if self.periodic(c) { 0 } else { 1 };
        if t[c] < lo || t[c] > n - 1 {
            return false;
        }
        let mut m = t;
        m[c] -= 1;
        !self.blocked(t) && !self.blocked(m)
    }

    /// [`Grid::face_updated`] of every face of component `c`, compact x fastest, as 0/1 (the
    /// mask the GPU kernels read; at least one entry).
    pub fn updated_mask(&self, c: usize) -> Vec<u32> {
        self.face_values(c, |t| u32::from(self.face_updated(c, t)))
    }

    /// `value(t)` of every face triple t of component `c`, compact x fastest (at least one
    /// entry): the layout of the GPU's per-face masks.
    pub fn face_values(&self, c: usize, value: impl Fn([isize; 3]) -> u32) -> Vec<u32> {
        let d = self.face_dims(c);
        let mut mask = vec![0u32; (d[0] * d[1] * d[2]).max(1)];
        for k in 0..d[2] {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    mask[(k * d[1] + j) * d[0] + i] = value([i as isize, j as isize, k as isize]);
                }
            }
        }
        mask
    }
}

/// Does an inflow of depth `depth` cover height `z` (m above the grid's lower z)?
#[inline]
fn wet(z: f64, depth: f64) -> bool {
    z < depth
}

/// Whole padded z-planes of a field (`data[0]` is the field's entry `base`): what one piece of
/// a ghost fill reads and writes.
struct Planes<'a> {
    data: &'a mut [f64],
    base: usize,
    np: [usize; 3],
}

impl Planes<'_> {
    #[inline]
    fn at(&self, t: [isize; 3]) -> usize {
        let g = G as isize;
        (((t[2] + g) * self.np[1] as isize + (t[1] + g)) * self.np[0] as isize + (t[0] + g)) as usize - self.base
    }
    #[inline]
    fn get(&self, t: [isize; 3]) -> f64 {
        self.data[self.at(t)]
    }
    #[inline]
    fn set(&mut self, t: [isize; 3], v: f64) {
        let i = self.at(t);
        self.data[i] = v;
    }
}

/// Call `body(planes, t)` for every padded line of `f` along `axis` (`t[axis]` = 0, the caller
/// overwrites it). Lines along x and y lie in one z-plane and write only their own entries, so
/// those run in z-slabs of padded planes on up to `threads` threads of the pool; lines along z
/// run on the calling thread. Every entry gets the serial loop's value for any thread count.
fn for_lines(f: &mut Field, axis: usize, threads: usize, body: impl Fn(&mut Planes, [isize; 3]) + Sync) {
    let g = G as isize;
    let (n, np) = (f.n, f.np);
    let lines = |planes: &mut Planes, k0: isize, k1: isize| {
        let (a1, a2) = if axis == 0 { (1, 2) } else { (0, 2) };
        for y in k0..k1 {
            for x in -g..(n[a1] as isize + g) {
                let mut t = [0isize; 3];
                t[a1] = x;
                t[a2] = y;
                body(planes, t);
            }
        }
    };
    if axis == 2 {
        let mut planes = Planes { data: &mut f.data, base: 0, np };
        for y in -g..(n[1] as isize + g) {
            for x in -g..(n[0] as isize + g) {
                body(&mut planes, [x, y, 0]);
            }
        }
        return;
    }
    let plane = np[0] * np[1];
    let t = if np[2] * plane < super::par::PAR_MIN { 1 } else { threads };
    super::par::for_units(&mut f.data, plane, t, |pk0, piece| {
        let pk1 = pk0 + piece.len() / plane;
        let mut planes = Planes { data: piece, base: pk0 * plane, np };
        lines(&mut planes, pk0 as isize - g, pk1 as isize - g);
    });
}

/// Write the ghost layers (and the boundary faces of walls and inflows) of velocity
/// component `c` along every axis, x then y then z (corners follow from the order).
/// Outflow boundary faces are left alone: the momentum step extrapolates them and the
/// projection corrects them.
pub fn fill_velocity_component(grid: &Grid, f: &mut Field, c: usize) {
    fill_velocity_component_on(grid, f, c, 1);
}

/// [`fill_velocity_component`] on up to `threads` threads of the pool (the same values).
pub fn fill_velocity_component_on(grid: &Grid, f: &mut Field, c: usize, threads: usize) {
    let g = G as isize;
    for axis in 0..3 {
        let na = grid.n[axis] as isize;
        let sides = grid.sides[axis];
        let h = grid.h;
        for_lines(f, axis, threads, |f, mut t| {
            // height of this line above the grid's bottom (for inflow depth)
            let z = if axis == 2 {
                0.0
            } else if c == 2 {
                t[2] as f64 * h
            } else {
                (t[2] as f64 + 0.5) * h
            };
            let get = |f: &Planes, t: &mut [isize; 3], x: isize| {
                t[axis] = x;
                f.get(*t)
            };
            if axis == c {
                // normal component, faces 0..=na
                if sides[0] == Side::Periodic {
                    for s in 0..=g {
                        let v = get(f, &mut t, s);
                        t[axis] = na + s;
                        f.set(t, v);
                    }
                    for s in 1..=g {
                        let v = get(f, &mut t, na - s);
                        t[axis] = -s;
                        f.set(t, v);
                    }
                    return;
                }
                for (side, bnd, dir) in [(sides[0], 0isize, -1isize), (sides[1], na, 1)] {
                    let vb = match side {
                        Side::Inflow { velocity, depth } if wet(z, depth) => Some(velocity[c]),
                        Side::Outflow => None,
                        _ => Some(0.0),
                    };
                    match vb {
                        Some(vb) => {
                            t[axis] = bnd;
                            f.set(t, vb);
                            for s in 1..=g {
                                let v = get(f, &mut t, bnd - dir * s);
                                t[axis] = bnd + dir * s;
                                f.set(t, 2.0 * vb - v);
                            }
                        }
                        None => {
                            let v = get(f, &mut t, bnd);
                            for s in 1..=g {
                                t[axis] = bnd + dir * s;
                                f.set(t, v);
                            }
                        }
                    }
                }
            } else {
                // tangential component: cell-centred along `axis`, cells 0..na
                if sides[0] == Side::Periodic {
                    for s in 0..g {
                        let v = get(f, &mut t, s);
                        t[axis] = na + s;
                        f.set(t, v);
                        let v = get(f, &mut t, na - 1 - s);
                        t[axis] = -1 - s;
                        f.set(t, v);
                    }
                    return;
                }
                for (side, first, dir) in [(sides[0], 0isize, -1isize), (sides[1], na - 1, 1)] {
                    for s in 0..g {
                        let inner = get(f, &mut t, first - dir * s);
                        let edge = get(f, &mut t, first);
                        let v = match side {
                            Side::NoSlip => -inner,
                            Side::Moving { velocity } => 2.0 * velocity[c] - inner,
                            Side::Inflow { velocity, depth } => {
                                if wet(z, depth) {
                                    2.0 * velocity[c] - inner
                                } else {
                                    -inner
                                }
                            }
                            Side::FreeSlip => inner,
                            Side::Outflow => edge,
                            Side::Periodic => unreachable!(),
                        };
                        t[axis] = first + dir * (s + 1);
                        f.set(t, v);
                    }
                }
            }
        });
    }
}

/// Ghosts of all three velocity components.
pub fn fill_velocity(grid: &Grid, u: &mut [Field; 3]) {
    fill_velocity_on(grid, u, 1);
}

/// [`fill_velocity`] on up to `threads` threads of the pool (the same values).
pub fn fill_velocity_on(grid: &Grid, u: &mut [Field; 3], threads: usize) {
    for (c, f) in u.iter_mut().enumerate() {
        fill_velocity_component_on(grid, f, c, threads);
    }
}

/// Ghosts of a cell-centred scalar: walls and outflow copy the neighbour (zero gradient),
/// periodic wraps, an inflow gives `inflow_value(wet)` (φ: 1 below the depth, 0 above).
pub fn fill_scalar(grid: &Grid, f: &mut Field, inflow_value: impl Fn(bool) -> f64 + Sync) {
    fill_scalar_on(grid, f, 1, inflow_value);
}

/// [`fill_scalar`] on up to `threads` threads of the pool (the same values).
pub fn fill_scalar_on(grid: &Grid, f: &mut Field, threads: usize, inflow_value: impl Fn(bool) -> f64 + Sync) {
    let g = G as isize;
    for axis in 0..3 {
        let na = grid.n[axis] as isize;
        let sides = grid.sides[axis];
        let h = grid.h;
        for_lines(f, axis, threads, |f, mut t| {
            let z = (t[2] as f64 + 0.5) * h;
            if sides[0] == Side::Periodic {
                for s in 0..g {
                    t[axis] = s;
                    let v = f.get(t);
                    t[axis] = na + s;
                    f.set(t, v);
                    t[axis] = na - 1 - s;
                    let v = f.get(t);
                    t[axis] = -1 - s;
                    f.set(t, v);
                }
                return;
            }
            for (side, first, dir) in [(sides[0], 0isize, -1isize), (sides[1], na - 1, 1)] {
                for s in 0..g {
                    t[axis] = first - dir * s;
                    let mirror = f.get(t);
                    let v = match side {
                        Side::Inflow { depth, .. } => inflow_value(wet(z, depth)),
                        _ => mirror,
                    };
                    t[axis] = first + dir * (s + 1);
                    f.set(t, v);
                }
            }
        });
    }
}
