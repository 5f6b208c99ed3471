//! Rigid projection of the bodies on the water's face velocities (docs/COUPLING.md §2, §4):
//! `impose` writes the DEM bodies' rigid motion into the faces they cover, `reduce` measures
//! the momentum and angular momentum the field holds on those faces, [`rigid_velocity`] turns
//! them into the rigid motion with the same momenta, and [`hydro_force`] into the load the DEM
//! holds over its sub-steps; [`switch_momentum`] books the field momentum a change of the
//! fractions makes and [`free_velocity`] replays the DEM's kicks without contacts, for the
//! momentum-keeping exchange (`CpuCoupled::exchange`, docs/COUPLING.md, momentum).
//!
//! Face weights: a face of component c between cells L = t − e_c and R = t gets for body b
//! a_b = ½ α_p(L)[owner(L) = b] + ½ α_p(R)[owner(R) = b]; only faces the fluid step updates
//! ([`Grid::face_updated`]) take part (walls and blocked faces keep their boundary values).
//! Loops run over faces in index order per component, serially (the faces with weights listed
//! once per step, [`BodyFaces`], in that order): the sums are deterministic.

use glam::{DQuat, DVec3};

use super::fraction::{image, Fraction, NO_OWNER};
use crate::dem::types::{Body, ForceTorque, Sphere, BODY_ACTIVE};
use crate::fluid::cpu::CpuFluid;
use crate::fluid::grid::{fill_velocity_on, Grid, Side};
use crate::scene::Scene;

/// The rigid motion of one body as the water sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidMotion {
    /// Centre of mass X, m.
    pub position: [f64; 3],
    /// Velocity U, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity ω (world frame), rad/s.
    pub omega: [f64; 3],
}

impl RigidMotion {
    /// The motion of a DEM body (split position summed in f64).
    pub fn of(b: &Body) -> RigidMotion {
        RigidMotion {
            position: b.position(),
            velocity: [0, 1, 2].map(|k| b.vel[k] as f64),
            omega: [0, 1, 2].map(|k| b.omega[k] as f64),
        }
    }
}

/// Field moments of one body (docs/COUPLING.md AMENDMENT 1 §3): the 6×6 matrix K of the rigid
/// motions on the body's faces and the right-hand side [Σ w u_c e_c; Σ w u_c (r × e_c)], with
/// w = a_b ρ_f h³ (kg).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyMoments {
    /// K, row-major; K[0..3][0..3] = diag(M_c), kg.
    pub k: [[f64; 6]; 6],
    /// Momentum (kg m/s) and angular momentum about X (kg m²/s) of the field.
    pub rhs: [f64; 6],
    /// Faces with a_b > 0.
    pub faces: u32,
}

impl BodyMoments {
    /// Add one face of component `c` with weight `wt` (kg), arm cross product r × e_c `rxe` (m)
    /// and velocity `uc` (m/s) to K and the right-hand side (not to `faces`).
    #[inline]
    pub fn add_face(&mut self, c: usize, wt: f64, rxe: [f64; 3], uc: f64) {
        self.k[c][c] += wt;
        for j in 0..3 {
            self.k[c][3 + j] += wt * rxe[j];
            self.k[3 + j][c] += wt * rxe[j];
            for l in 0..3 {
                self.k[3 + j][3 + l] += wt * rxe[j] * rxe[l];
            }
            self.rhs[3 + j] += wt * uc * rxe[j];
        }
        self.rhs[c] += wt * uc;
    }
}

/// Position of face `t` of component `c` (m).
#[inline]
fn face_pos(grid: &Grid, c: usize, t: [isize; 3]) -> [f64; 3] {
    let mut x = grid.center(t[0], t[1], t[2]);
    x[c] -= 0.5 * grid.h;
    x
}

/// Compact index of cell `t` (periodic axes wrap; None outside a non-periodic side).
#[inline]
pub(crate) fn cell(grid: &Grid, t: [isize; 3]) -> Option<usize> {
    let mut c = [0usize; 3];
    for a in 0..3 {
        let n = grid.n[a] as isize;
        let x = if grid.periodic(a) { t[a].rem_euclid(n) } else { t[a] };
        if x < 0 || x >= n {
            return None;
        }
        c[a] = x as usize;
    }
    Some(grid.cell_index(c[0], c[1], c[2]))
}

/// The mixture density ρ_f = (ρ_L + ρ_R)/2 of face `t` of component `c` (the last fluid step's
/// properties), kg/m³.
#[inline]
fn face_density(fl: &CpuFluid, c: usize, t: [isize; 3]) -> f64 {
    let rc = fl.rho.id(t[0], t[1], t[2]);
    0.5 * (fl.rho.data[rc] + fl.rho.data[rc - fl.rho.stride(c)])
}

/// The (body, a_b) pairs of face `t` of component `c`: at most two, the low cell's owner
/// first; one entry with both halves when both cells belong to the same body.
#[inline]
pub fn face_weights(grid: &Grid, frac: &Fraction, c: usize, t: [isize; 3]) -> [(u32, f64); 2] {
    let mut tl = t;
    tl[c] -= 1;
    let side = |x: Option<usize>| match x {
        Some(i) if frac.owner[i] != NO_OWNER => (frac.owner[i], 0.5 * frac.alpha[i]),
        _ => (NO_OWNER, 0.0),
    };
    let (l, r) = (side(cell(grid, tl)), side(cell(grid, t)));
    if l.0 == r.0 {
        [(l.0, l.1 + r.1), (NO_OWNER, 0.0)]
    } else {
        [l, r]
    }
}

/// r = x_f − X (nearest image on periodic axes), m.
#[inline]
fn arm(grid: &Grid, x: [f64; 3], centre: [f64; 3]) -> DVec3 {
    let d = [0, 1, 2].map(|a| image(x[a] - centre[a], grid.periodic(a), grid.n[a] as f64 * grid.h));
    DVec3::from_array(d)
}

/// Component `c` of the rigid velocity U + ω × r of `m` at `x`.
#[inline]
fn rigid_at(grid: &Grid, m: &RigidMotion, x: [f64; 3], c: usize) -> f64 {
    let r = arm(grid, x, m.position);
    let v = DVec3::from_array(m.velocity) + DVec3::from_array(m.omega).cross(r);
    v.to_array()[c]
}

/// An updated face with body weights: component, triple, padded id in `u[c]`, and the
/// (body, a_b) pairs of [`face_weights`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyFace {
    pub c: usize,
    pub t: [isize; 3],
    pub id: usize,
    pub w: [(u32, f64); 2],
}

/// The updated faces with a body weight for one set of fractions, in the serial scan's order
/// (component, then z, y, x): what `impose` and both `reduce`s of a coupled step visit, found
/// once per step ([`BodyFaces::new`]) instead of by a scan of every face in each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BodyFaces(pub Vec<BodyFace>);

impl BodyFaces {
    /// Scan every face of `fl`'s grid against `frac`, in z-slabs on `threads` threads of the
    /// CPU pool (each slab's list in scan order, the slabs' lists joined in slab order: the
    /// serial list for any thread count).
    pub fn new(fl: &CpuFluid, frac: &Fraction, threads: usize) -> BodyFaces {
        let g = &fl.grid;
        let mut out = Vec::new();
        for c in 0..3 {
            // an inner face between two cells no body owns has no weight (the common case)
            let skip = |l: usize, r: usize| frac.owner[l] == NO_OWNER && frac.owner[r] == NO_OWNER;
            out.extend(scan_faces(g, c, threads, skip, |t, v: &mut Vec<BodyFace>| {
                let w = face_weights(g, frac, c, t);
                if (w[0].1 > 0.0 || w[1].1 > 0.0) && g.face_updated(c, t) {
                    v.push(BodyFace { c, t, id: fl.u[c].id(t[0], t[1], t[2]), w });
                }
            }));
        }
        BodyFaces(out)
    }
}

/// The faces of component `c` of `g` in scan order (z, y, x), in z-slabs on `threads` threads
/// of the CPU pool: `visit(t, list)` for each face but the inner ones whose two cells (compact
/// indices, low then high) `skip` rejects, the slabs' lists joined in slab order (the serial
/// list for any thread count).
fn scan_faces<T: Send>(
    g: &Grid,
    c: usize,
    threads: usize,
    skip: impl Fn(usize, usize) -> bool + Sync,
    visit: impl Fn([isize; 3], &mut Vec<T>) + Sync,
) -> Vec<T> {
    use crate::fluid::par;
    let d = g.face_dims(c);
    let stride = [1, g.n[0], g.n[0] * g.n[1]][c];
    let slab = |k0: usize, k1: usize| {
        let mut v = Vec::new();
        for k in k0 as isize..k1 as isize {
            for j in 0..d[1] as isize {
                for i in 0..d[0] as isize {
                    let t = [i, j, k];
                    if t[c] >= 1 && t[c] < g.n[c] as isize {
                        let r = g.cell_index(i as usize, j as usize, k as usize);
                        if skip(r - stride, r) {
                            continue;
                        }
                    }
                    visit(t, &mut v);
                }
            }
        }
        v
    };
    let slab = &slab;
    let t = par::threads_for(d[0] * d[1] * d[2], threads);
    let jobs: Vec<_> = par::ranges(d[2], t).into_iter().map(|(k0, k1)| move || slab(k0, k1)).collect();
    par::run_jobs(jobs).into_iter().flatten().collect()
}

/// `impose`: on every updated face with body weights,
/// u ← (1 − a_L − a_R) u + a_L (U_L + ω_L × r_L)_c + a_R (U_R + ω_R × r_R)_c; ghosts refilled.
/// `bodies` indexed by body (the owners in `faces`).
pub fn impose(fl: &mut CpuFluid, faces: &BodyFaces, bodies: &[RigidMotion]) {
    impose_with(fl, faces, bodies, |_, u| u);
}

/// `impose` with the fluid's own value of the k-th listed face `own(k, u)` (u: the face's
/// present value) in place of u: u ← max(0, 1 − Σ a_b) own + Σ a_b (U_b + ω_b × r)_c, ghosts
/// refilled; returns the imposed values (list order).
fn impose_with(
    fl: &mut CpuFluid,
    faces: &BodyFaces,
    bodies: &[RigidMotion],
    own: impl Fn(usize, f64) -> f64,
) -> Vec<f64> {
    let mut vals = Vec::with_capacity(faces.0.len());
    {
        let g = &fl.grid;
        let u = &fl.u;
        for (k, &BodyFace { c, t, id, w }) in faces.0.iter().enumerate() {
            let x = face_pos(g, c, t);
            let mut keep = 1.0;
            let mut add = 0.0;
            for &(b, a) in &w {
                if b == NO_OWNER || a <= 0.0 {
                    continue;
                }
                if let Some(m) = bodies.get(b as usize) {
                    keep -= a;
                    add += a * rigid_at(g, m, x, c);
                }
            }
            vals.push(f64::max(keep, 0.0) * own(k, u[c].data[id]) + add);
        }
    }
    for (f, &v) in faces.0.iter().zip(&vals) {
        fl.u[f.c].data[f.id] = v;
    }
    let threads = fl.threads();
    fill_velocity_on(&fl.grid, &mut fl.u, threads);
    vals
}

/// `reduce`: the field moments of every body (index = body) over its updated faces, with the
/// face mixture density ρ_f = (ρ_L + ρ_R)/2 of the last fluid step's properties.
pub fn reduce(fl: &CpuFluid, faces: &BodyFaces, bodies: &[RigidMotion]) -> Vec<BodyMoments> {
    reduce_faces(fl, faces, bodies, |_, f| Some(fl.u[f.c].data[f.id]))
}

/// The moments of `reduce` with the velocity `face_u(k, face)` for the k-th listed face (`None`:
/// the face is skipped).
fn reduce_faces(
    fl: &CpuFluid,
    faces: &BodyFaces,
    bodies: &[RigidMotion],
    face_u: impl Fn(usize, &BodyFace) -> Option<f64>,
) -> Vec<BodyMoments> {
    let g = &fl.grid;
    let h3 = g.h.powi(3);
    let mut out = vec![BodyMoments::default(); bodies.len()];
    for (k, f) in faces.0.iter().enumerate() {
        let &BodyFace { c, t, w, .. } = f;
        let Some(uc) = face_u(k, f) else { continue };
        let x = face_pos(g, c, t);
        let rho_f = face_density(fl, c, t);
        let mut e = DVec3::ZERO;
        e[c] = 1.0;
        for &(b, a) in &w {
            if b == NO_OWNER || a <= 0.0 {
                continue;
            }
            let Some((m, o)) = bodies.get(b as usize).zip(out.get_mut(b as usize)) else { continue };
            let wt = a * rho_f * h3;
            let rxe = arm(g, x, m.position).cross(e).to_array();
            o.add_face(c, wt, rxe, uc);
            o.faces += 1;
        }
    }
    out
}

/// The fluid part u_f of every face of `now` (list order): the value `prev_uf` held for the
/// same face (component and id) in the previous list `prev`, else the face's present velocity
/// (a face new to the bodies is all fluid). Both lists are in (component, id) order.
pub fn map_fluid_part(fl: &CpuFluid, prev: &BodyFaces, prev_uf: &[f64], now: &BodyFaces) -> Vec<f64> {
    let mut k = 0;
    now.0
        .iter()
        .map(|f| {
            while k < prev.0.len() && (prev.0[k].c, prev.0[k].id) < (f.c, f.id) {
                k += 1;
            }
            if k < prev.0.len() && (prev.0[k].c, prev.0[k].id) == (f.c, f.id) {
                prev_uf[k]
            } else {
                fl.u[f.c].data[f.id]
            }
        })
        .collect()
}

/// Total body weight A = Σ a_b of a face over the bodies of `bodies`.
#[inline]
fn weight_sum(w: &[(u32, f64); 2], bodies: usize) -> f64 {
    w.iter().filter(|&&(b, a)| b != NO_OWNER && a > 0.0 && (b as usize) < bodies).map(|x| x.1).sum()
}

/// `impose` with a separate fluid part: u ← Σ a_b (U_b + ω_b × r)_c + (1 − A) u_f on every
/// listed face (u_f from `uf`, list order); returns the imposed values (list order).
pub fn impose_parts(fl: &mut CpuFluid, faces: &BodyFaces, bodies: &[RigidMotion], uf: &[f64]) -> Vec<f64> {
    impose_with(fl, faces, bodies, |k, _| uf[k])
}

/// The sub-cell skin friction of the fluid parts (`coupling.skin_friction`): coefficient `k`,
/// the water's kinematic viscosity `nu` (m²/s), the cell `h` (m), the step `dt` (s).
#[derive(Clone, Copy, Debug)]
pub struct SkinFriction {
    pub k: f64,
    pub nu: f64,
    pub h: f64,
    pub dt: f64,
}

/// After the fluid step: each listed face's fluid part u_f takes the step's increment of the
/// face, Δu = u* − u_imposed, with the face's weight ρ_f g (ρ_f the face mixture density of the
/// step) replaced by the water's, ρ_w g: u_f += Δu + (ρ_w/ρ_f − 1) g_c Δt. The surface forces
/// (pressure, viscous, advective) act on both parts by volume, the weight by each part's own
/// density, so the body's part ρ_f h³ (Δu − (1 − A) Δu_f) is A h³ (ρ_s g + F) with ρ_f =
/// A ρ_s + (1 − A) ρ_w, and in still water (∇p = ρ_w g) u_f does not move whatever ρ_f is
/// (the bodies' φ hole may make ρ_f too light or too heavy in cut cells). The part then relaxes
/// towards the body part's velocity u_b = (u* − (1 − A) u_f)/A at the rate
/// r/Δt = k ν/h² (1/(1 − A)² − 1) with the face value u* held: the slip u_f − u_b = (u_f − u*)/A
/// then decays at r/(A Δt), backward Euler: u_f ← u* + (u_f − u*)/(1 + r/A) (monotone for any
/// Δt). A face next
/// to a free surface ([`SurfaceMask`]) holds air, not water, in its fluid part: there the
/// part is the face value, u_f = u*, as the blend has it. The face value u* is untouched (the
/// parts of one face trade momentum between them), so the field momentum Σ ρ_f u h³ is too;
/// the body takes its part at the next reduce.
pub fn advance_fluid_part(
    fl: &CpuFluid,
    frac: &Fraction,
    faces: &BodyFaces,
    bodies: usize,
    imposed: &[f64],
    uf: &mut [f64],
    s: SkinFriction,
) {
    let rate = s.dt * s.k * s.nu / (s.h * s.h);
    let wd = fl.spec.water.density;
    let surface = SurfaceMask::new(fl, frac);
    for ((f, uf), imp) in faces.0.iter().zip(uf.iter_mut()).zip(imposed) {
        let u = fl.u[f.c].data[f.id];
        if surface.at(&fl.grid, f) {
            *uf = u;
            continue;
        }
        let gdt = fl.spec.gravity[f.c] * s.dt;
        *uf += (u - imp) + (wd / face_density(fl, f.c, f.t) - 1.0) * gdt;
        let a = weight_sum(&f.w, bodies);
        if rate > 0.0 && a > 0.0 && a < 1.0 {
            let r = rate * (1.0 / ((1.0 - a) * (1.0 - a)) - 1.0);
            *uf = u + (*uf - u) / (1.0 + r / a);
        }
    }
}

/// Cells next to a free surface, for [`advance_fluid_part`]: `near[i]` when a cell of real air
/// lies within 3 cells of cell i (a 7 × 7 × 7 box). Real air is a cell with less than half
/// water (φ < ½) and no body within 2 cells of it (a 5 × 5 × 5 box). The margin keeps out the
/// φ ≈ 0 the bodies carry: it lags their α_p, and a settling sphere leaves a few cells of it
/// behind its top for some steps (φ = 0.04–0.32 one cell above the sphere in ten Cate E1 at
/// d/h = 4). With a 1-cell margin those cells were taken for a free surface on 4 of 110 steps
/// and the switch to the blend there cost 4–7 % of the settling speed at t = 0.3 s (measured with
/// the skin friction's first, frozen form; docs/COUPLING.md, "A partial face with a fluid part
/// of its own"). A case whose air is its water ([`crate::fluid::case::FluidSpec::free_surface`]
/// false) has no free surface and the mask is empty: there φ is not advected, and the φ ≈ 0 set
/// in a body at t = 0 stays at its release point, outside every margin once the body has moved
/// 2 cells (docs/COUPLING.md, "The φ hole a body leaves behind").
pub struct SurfaceMask {
    near: Vec<bool>,
}

impl SurfaceMask {
    pub fn new(fl: &CpuFluid, frac: &Fraction) -> SurfaceMask {
        let g = &fl.grid;
        let n = g.cells();
        if !fl.spec.free_surface() {
            return SurfaceMask { near: vec![false; n] };
        }
        let phi = |i: usize, j: usize, k: usize| fl.phi.data[fl.phi.id(i as isize, j as isize, k as isize)];
        let mut lean = vec![false; n];
        let mut any = false;
        for k in 0..g.n[2] {
            for j in 0..g.n[1] {
                for i in 0..g.n[0] {
                    let c = g.cell_index(i, j, k);
                    lean[c] = phi(i, j, k) < 0.5;
                    any |= lean[c] && frac.alpha[c] <= 0.0;
                }
            }
        }
        if !any {
            // No air outside the bodies (a closed box of water): nothing to dilate.
            return SurfaceMask { near: vec![false; n] };
        }
        let body = dilate(g, frac.alpha.iter().map(|&a| a > 0.0).collect(), 2);
        let air = lean.iter().zip(&body).map(|(&l, &b)| l && !b).collect();
        SurfaceMask { near: dilate(g, air, 3) }
    }

    /// Whether either cell of face `f` is next to a free surface.
    pub fn at(&self, g: &Grid, f: &BodyFace) -> bool {
        let mut tl = f.t;
        tl[f.c] -= 1;
        [f.t, tl].iter().any(|&t| cell(g, t).is_some_and(|i| self.near[i]))
    }
}

/// `m` dilated by `r` cells along each axis in turn (a (2r + 1)³ box; periodic axes wrap):
/// per line, a count of the set cells in the window sliding along it.
pub(crate) fn dilate(g: &Grid, mut m: Vec<bool>, r: usize) -> Vec<bool> {
    for a in 0..3 {
        let len = g.n[a];
        let stride = [1, g.n[0], g.n[0] * g.n[1]][a];
        let periodic = g.periodic(a);
        let mut out = vec![false; m.len()];
        let mut line = vec![false; len];
        for start in (0..m.len()).filter(|&c| (c / stride).is_multiple_of(len)) {
            for (x, v) in line.iter_mut().enumerate() {
                *v = m[start + x * stride];
            }
            let at = |x: isize| -> bool {
                if periodic {
                    line[x.rem_euclid(len as isize) as usize]
                } else {
                    x >= 0 && (x as usize) < len && line[x as usize]
                }
            };
            let r = r as isize;
            let mut count = (-r..r).filter(|&x| at(x)).count();
            for x in 0..len as isize {
                count += at(x + r) as usize;
                out[start + x as usize * stride] = count > 0;
                count -= at(x - r) as usize;
            }
        }
        m = out;
    }
    m
}

/// `reduce` of the bodies' parts of the faces: the right-hand side takes the face momentum
/// less its fluid part, ρ_f h³ (u − (1 − A) u_f), shared between the face's bodies by a_b / A.
pub fn reduce_parts(fl: &CpuFluid, faces: &BodyFaces, bodies: &[RigidMotion], uf: &[f64]) -> Vec<BodyMoments> {
    reduce_faces(fl, faces, bodies, |k, f| {
        let total = weight_sum(&f.w, bodies.len());
        (total > 0.0).then(|| (fl.u[f.c].data[f.id] - (1.0 - total).max(0.0) * uf[k]) / total)
    })
}

/// The rigid motion (U, ω) with the field's momenta: K [U; ω] = rhs, by Gaussian elimination
/// with partial pivoting. `None` when a pivot falls below 1e-12 of the trace (a body with no
/// or too few faces).
pub fn rigid_velocity(m: &BodyMoments) -> Option<([f64; 3], [f64; 3])> {
    let mut a = m.k;
    let mut b = m.rhs;
    let trace: f64 = (0..6).map(|i| a[i][i].abs()).sum();
    if !(trace > 0.0) {
        return None;
    }
    for col in 0..6 {
        let piv = (col..6).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[piv][col].abs() <= 1e-12 * trace {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..6 {
            let f = a[row][col] / a[col][col];
            if f != 0.0 {
                let pivot_row = a[col];
                for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
                b[row] -= f * b[col];
            }
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(([x[0], x[1], x[2]], [x[3], x[4], x[5]]))
}

/// The hydrodynamic load per DEM body (docs/COUPLING.md §4 step 4 with AMENDMENT 1 §3):
/// F_h = M (Ũ − Uⁿ)/Δt − M g, T_h = I_w (ω̃ − ωⁿ)/Δt, where (Ũ, ω̃) is the rigid motion of
/// the field after the fluid step ([`rigid_velocity`] of `moments`), Uⁿ, ωⁿ the DEM body's
/// (the motion `impose` used) and I_w = R diag(I) Rᵀ. Inactive bodies and bodies without
/// a rigid motion get no load. `gravity` m/s², `dt` s.
pub fn hydro_force(bodies: &[Body], moments: &[BodyMoments], dt: f64, gravity: [f64; 3]) -> Vec<ForceTorque> {
    bodies
        .iter()
        .zip(moments)
        .map(|(b, m)| {
            if b.members[2] != BODY_ACTIVE {
                return ForceTorque::default();
            }
            let Some((uu, ww)) = rigid_velocity(m) else { return ForceTorque::default() };
            let mass = b.pos_mass[3] as f64;
            let v0 = DVec3::new(b.vel[0] as f64, b.vel[1] as f64, b.vel[2] as f64);
            let w0 = DVec3::new(b.omega[0] as f64, b.omega[1] as f64, b.omega[2] as f64);
            let f = mass * (DVec3::from_array(uu) - v0) / dt - mass * DVec3::from_array(gravity);
            let q = DQuat::from_xyzw(b.quat[0] as f64, b.quat[1] as f64, b.quat[2] as f64, b.quat[3] as f64);
            let inertia = DVec3::new(b.inertia[0] as f64, b.inertia[1] as f64, b.inertia[2] as f64);
            let dw = (DVec3::from_array(ww) - w0) / dt;
            let t = q * (inertia * (q.inverse() * dw));
            ForceTorque {
                force: [f.x as f32, f.y as f32, f.z as f32, 0.0],
                torque: [t.x as f32, t.y as f32, t.z as f32, 0.0],
            }
        })
        .collect()
}

/// Whether [`switch_momentum`] books face `t` of component `c`: the faces the fluid step
/// updates and the boundary faces of the inflow and outflow sides (next to an open cell), which
/// carry flow through the side. There a cell's change must be booked on both its faces, as
/// everywhere else, or a body entering the side's cells is booked half its relabelled mass
/// and gains speed (a wall's boundary face carries no normal flow, so booking it adds 0).
pub fn switch_face(g: &Grid, c: usize, t: [isize; 3]) -> bool {
    if g.face_updated(c, t) {
        return true;
    }
    let n = g.n[c] as isize;
    let side = match t[c] {
        0 => 0,
        x if x == n => 1,
        _ => return false,
    };
    let mut tc = t;
    if side == 1 {
        tc[c] = n - 1;
    }
    open_side(g, c, side) && !g.blocked(tc)
}

/// Whether side `s` (0 low, 1 high) of axis `a` is open: an inflow or an outflow side, where
/// flow, and bodies, may cross the grid's boundary.
pub fn open_side(g: &Grid, a: usize, s: usize) -> bool {
    matches!(g.sides[a][s], Side::Inflow { .. } | Side::Outflow)
}

/// Value of a face in the GPU's coupling `face_mask`: updated by the fluid step (every coupling
/// kernel visits it).
pub const FACE_UPDATED: u32 = 1;
/// Value of a face in the GPU's coupling `face_mask`: an open side's boundary face, which only
/// `switch_momentum` books ([`switch_face`]).
pub const FACE_OPEN: u32 = 2;

/// The GPU's coupling `face_mask` of component `c` (compact, x fastest, at least one entry):
/// [`FACE_UPDATED`] where [`Grid::face_updated`], [`FACE_OPEN`] where [`switch_face`] alone, else 0.
pub fn coupling_mask(g: &Grid, c: usize) -> Vec<u32> {
    g.face_values(c, |t| {
        if g.face_updated(c, t) {
            FACE_UPDATED
        } else if switch_face(g, c, t) {
            FACE_OPEN
        } else {
            0
        }
    })
}

/// The field momentum the change of the fractions makes, per body (kg m/s; index = body):
/// Σ over updated faces of Δe_f u_c h³ with e = α_p (ρ_p − ρ_w) per cell, the body's mass in
/// excess of the water it displaces, Δe its change from the fractions `old` to `new`; each
/// face's change ½Δe_L + ½Δe_R is booked half to the owner of cell L and half to that of R
/// (the new owner, or the old one where the cell is empty now). The relabelled volume is
/// taken as water: a body entering a cell displaces water, one leaving it is followed by
/// water. The cells' own fluid (φ) is not used: the φ ≈ 0 the bodies carry lags their α_p by
/// a fraction of a cell, so the mixture densities would book air in a body's wake and water
/// hidden ahead of it, a momentum that pushed gravel to 2× the water's speed
/// (docs/COUPLING.md, "the fill of a relabelled cell").
pub fn switch_momentum(fl: &CpuFluid, new: &Fraction, old: &Fraction, bodies: usize) -> Vec<[f64; 3]> {
    use crate::fluid::par;
    let g = &fl.grid;
    let h3 = g.h.powi(3);
    let rho_w = fl.spec.water.density;
    let threads = fl.threads();
    let owner = |i: usize| {
        let b = if new.owner[i] != NO_OWNER { new.owner[i] } else { old.owner.get(i).copied().unwrap_or(NO_OWNER) };
        (b != NO_OWNER).then_some(b as usize)
    };
    let excess = |f: &Fraction, i: usize| match (f.alpha.get(i), f.rho_p.get(i)) {
        (Some(&a), Some(&r)) if a > 0.0 => a * (r - rho_w),
        _ => 0.0,
    };
    // Δe per cell, once (the GPU's `switch_cells`); the faces read it for both their cells.
    let mut de = vec![0.0; new.alpha.len()];
    par::for_units(&mut de, 1, threads, |a, v| {
        for (q, x) in v.iter_mut().enumerate() {
            *x = excess(new, a + q) - excess(old, a + q);
        }
    });
    let de = &de;
    let change = |t: [isize; 3]| cell(g, t).map(|i| (i, de[i]));
    // Each face's bookings (body, ½ Δe u_c h³) in scan order, found in z-slabs, then added in
    // that order: the serial sums for any thread count. An inner face between two cells of no
    // change books nothing (the common case).
    let mut out = vec![[0.0; 3]; bodies];
    for c in 0..3 {
        let skip = |l: usize, r: usize| de[l] == 0.0 && de[r] == 0.0;
        let booked = scan_faces(g, c, threads, skip, |t, v: &mut Vec<(usize, f64)>| {
            if !switch_face(g, c, t) {
                return;
            }
            let mut tl = t;
            tl[c] -= 1;
            let (l, r) = (change(tl), change(t));
            if l.is_none_or(|x| x.1 == 0.0) && r.is_none_or(|x| x.1 == 0.0) {
                return;
            }
            let uc = fl.u[c].at(t[0], t[1], t[2]) * h3;
            for (ci, de) in [l, r].into_iter().flatten() {
                if de != 0.0 {
                    if let Some(b) = owner(ci) {
                        v.push((b, 0.5 * de * uc));
                    }
                }
            }
        });
        for (b, x) in booked {
            if let Some(o) = out.get_mut(b) {
                o[c] += x;
            }
        }
    }
    out
}

/// Volume of the part of a sphere of radius `r` (m) beyond a plane at signed distance `d` (m)
/// from its centre (d > 0: the centre on the near side), m³: the cap π c² (3r − c)/3 of
/// height c = clamp(r − d, 0, 2r).
pub fn cap_volume(r: f64, d: f64) -> f64 {
    let c = (r - d).clamp(0.0, 2.0 * r);
    std::f64::consts::PI * c * c * (3.0 * r - c) / 3.0
}

/// Per body and axis a, its mass in excess of water beyond the grid's open sides on a
/// ([`open_side`]: inflow, outflow; walls and periodic sides count nothing), kg
/// (docs/COUPLING.md, "A body crossing an open side"):
/// (M − ρ_w V) Σ caps_a / Σ (4/3)π r³ over the body's member spheres, the members' caps
/// ([`cap_volume`], full radii) scaled to the union volume V (`Body::ang_mom[3]`): exact for
/// one sphere, a clump's overlap taken as spread evenly. Inactive bodies: 0. `rho_w` kg/m³;
/// `spheres` carry their body in `ids[0]`; sums in sphere order (the GPU's `prepare` sums
/// each body's members, which are contiguous, in the same order).
pub fn outside_excess(grid: &Grid, bodies: &[Body], spheres: &[Sphere], rho_w: f64) -> Vec<[f64; 3]> {
    let mut caps = vec![[0.0; 3]; bodies.len()];
    let mut vols = vec![0.0; bodies.len()];
    for s in spheres {
        let b = s.ids[0] as usize;
        if b >= bodies.len() || bodies[b].members[2] != BODY_ACTIVE {
            continue;
        }
        let r = s.pos_r[3] as f64;
        vols[b] += 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        for (a, cap) in caps[b].iter_mut().enumerate() {
            let x = s.pos_r[a] as f64 + s.pos_lo[a] as f64;
            let lo = grid.origin[a];
            let hi = lo + grid.n[a] as f64 * grid.h;
            let low = if open_side(grid, a, 0) { cap_volume(r, x - lo) } else { 0.0 };
            let high = if open_side(grid, a, 1) { cap_volume(r, hi - x) } else { 0.0 };
            *cap += low + high;
        }
    }
    bodies
        .iter()
        .zip(caps.iter().zip(&vols))
        .map(|(body, (cap, &v))| {
            if v <= 0.0 {
                return [0.0; 3];
            }
            let excess = body.pos_mass[3] as f64 - rho_w * body.ang_mom[3] as f64;
            cap.map(|c| excess * c / v)
        })
        .collect()
}

/// The field momentum [`switch_momentum`] books for the mass that crossed the grid's open
/// sides between two steps, kg m/s: (E_now − E_last)_c v_c per component (E: [`outside_excess`],
/// v: the body's field velocity, the DEM's free velocity). A cell next to an open side loses
/// (or gains) that mass with no cell in the grid to take (or give) it, so its booking, on its
/// inner face and on the side's boundary face ([`switch_face`]), is a momentum that left (or
/// came) with the body, not one a relabelling made; [`CpuCoupled::exchange`] takes it back
/// out. Without it, and without the boundary faces' booking, a sphere riding a stream out
/// through an outflow side left at 1.22× the stream's speed (docs/COUPLING.md, "A body
/// crossing an open side").
///
/// [`CpuCoupled::exchange`]: crate::coupling::CpuCoupled::exchange
pub fn crossed_momentum(last: [f64; 3], now: [f64; 3], v: [f32; 3]) -> [f64; 3] {
    [0, 1, 2].map(|c| (now[c] - last[c]) * v[c] as f64)
}

/// The velocity a DEM body reaches after `n_sub` steps of `dt` (s) under the held load `load`
/// and gravity `gravity` (m/s²) alone, in the DEM's own f32 arithmetic: two half-kicks
/// v ← v + (F/m + g) dt/2 per step, as `dem::cpu` and `shaders/dem/integrate.wgsl` do when
/// no contact or bond acts. The DEM's velocity minus this is exactly the velocity its contacts
/// and bonds gave in the sub-steps (0 without any), without the f32 rounding of the kicks.
pub fn free_velocity(b: &Body, load: &ForceTorque, dt: f32, gravity: [f32; 3], n_sub: u64) -> [f32; 3] {
    let half = 0.5 * dt;
    let m = b.pos_mass[3];
    let mut v = [b.vel[0], b.vel[1], b.vel[2]];
    for _ in 0..2 * n_sub {
        for c in 0..3 {
            v[c] += (load.force[c] / m + gravity[c]) * half;
        }
    }
    v
}

/// The material whose bodies get no hydrodynamic load: the concrete's unless the case's
/// `coupling.concrete_loads` is true (`CouplingSpec::concrete_loads`); `None`: every body is loaded.
pub fn unloaded_material(scene: &Scene) -> Option<usize> {
    let c = scene.concrete.as_ref()?;
    let loads = scene.coupling.as_ref().is_some_and(|s| s.concrete_loads);
    (!loads).then_some(c.material)
}

/// Whether body `b` of `scene` is of the [`unloaded_material`] (its first member sphere's).
pub fn is_unloaded(scene: &Scene, b: usize) -> bool {
    let Some(m) = unloaded_material(scene) else { return false };
    scene.bodies.get(b).and_then(|b| scene.spheres.get(b.first_sphere)).is_some_and(|s| s.material == m)
}

/// Zero the loads of the bodies of `scene` whose first member sphere is of the
/// [`unloaded_material`] (the GPU's `prepare` marks the same bodies, `hydro_force` skips them).
pub fn drop_unloaded(scene: &Scene, loads: &mut [ForceTorque]) {
    let Some(m) = unloaded_material(scene) else { return };
    for (b, l) in scene.bodies.iter().zip(loads.iter_mut()) {
        if scene.spheres.get(b.first_sphere).is_some_and(|s| s.material == m) {
            *l = ForceTorque::default();
        }
    }
}

/// Field momentum Σ ρ_f u_c h³ per component over the updated faces (kg m/s): with the bodies
/// inside it, the one-fluid momentum the coupling conserves (docs/COUPLING.md, momentum).
pub fn field_momentum(fl: &CpuFluid) -> [f64; 3] {
    let g = &fl.grid;
    let h3 = g.h.powi(3);
    let mut p = [0.0; 3];
    for (c, pc) in p.iter_mut().enumerate() {
        let d = g.face_dims(c);
        for k in 0..d[2] as isize {
            for j in 0..d[1] as isize {
                for i in 0..d[0] as isize {
                    if !g.face_updated(c, [i, j, k]) {
                        continue;
                    }
                    *pc += face_density(fl, c, [i, j, k]) * fl.u[c].at(i, j, k) * h3;
                }
            }
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::grid::Side;

    /// A body's sphere at `x` (m) of radius `r`, body `b`.
    fn sphere_at(x: [f64; 3], r: f64, b: u32) -> Sphere {
        Sphere {
            pos_r: [x[0] as f32, x[1] as f32, x[2] as f32, r as f32],
            ids: [b, 0, 1, 0],
            ..Default::default()
        }
    }

    fn body_of(mass: f64, volume: f64, first: u32, count: u32) -> Body {
        Body { pos_mass: [0.0, 0.0, 0.0, mass as f32], ang_mom: [0.0, 0.0, 0.0, volume as f32], members: [first, count, BODY_ACTIVE, 0], ..Default::default() }
    }

    /// `cap_volume` against the closed forms: nothing beyond a plane a radius or more ahead,
    /// half the sphere at the plane, all of it a radius or more behind, and the cap formula
    /// against a midpoint sum of the slices π (r² − s²) beyond the plane.
    #[test]
    fn cap_volume_is_the_part_beyond_the_plane() {
        let r: f64 = 0.005;
        let v = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert_eq!(cap_volume(r, r), 0.0);
        assert_eq!(cap_volume(r, 2.0 * r), 0.0);
        assert!((cap_volume(r, 0.0) - 0.5 * v).abs() < 1e-15 * v);
        assert!((cap_volume(r, -r) - v).abs() < 1e-15 * v);
        assert!((cap_volume(r, -3.0 * r) - v).abs() < 1e-15 * v);
        for d in [-0.7 * r, -0.2 * r, 0.3 * r, 0.9 * r] {
            let n = 200_000;
            let ds = (r - d) / n as f64;
            let slices: f64 = (0..n).map(|k| {
                let s = d + (k as f64 + 0.5) * ds;
                std::f64::consts::PI * (r * r - s * s)
            }).sum::<f64>() * ds;
            assert!((cap_volume(r, d) - slices).abs() < 1e-8 * v, "d = {d}: {} vs {slices}", cap_volume(r, d));
        }
    }

    /// `outside_excess` on a 10 × 4 × 4 grid of 1 cm cells, outflow sides in x, periodic in y,
    /// walls in z: a sphere half beyond x = 0.1 books half its excess mass on x; one cut by the
    /// periodic y side books nothing; one in a corner beyond both x = 0 and the z = 0 wall
    /// books on x only; an inactive body books nothing; a two-sphere clump books its caps
    /// scaled to its union volume.
    #[test]
    fn outside_excess_counts_the_mass_beyond_the_non_periodic_sides() {
        let sides = [[Side::Outflow; 2], [Side::Periodic; 2], [Side::NoSlip; 2]];
        let g = Grid { n: [10, 4, 4], h: 0.01, origin: [0.0; 3], sides, solid: vec![0.0; 160] };
        let (r, rho_w) = (0.005, 1000.0);
        let v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let (m, vu) = (2650.0 * v, v);
        let spheres = vec![
            sphere_at([0.1, 0.02, 0.02], r, 0),
            sphere_at([0.05, 0.0, 0.02], r, 1),
            sphere_at([0.002, 0.02, 0.003], r, 2),
            sphere_at([0.1, 0.02, 0.02], r, 3),
            sphere_at([0.099, 0.02, 0.02], r, 4),
            sphere_at([0.103, 0.02, 0.02], r, 4),
        ];
        let mut inactive = body_of(m, vu, 3, 1);
        inactive.members[2] = crate::dem::types::BODY_REMOVED;
        // The clump: union volume of two spheres 4 mm apart (lens 2 π (r − 2)² (4r + 4) / 12 with
        // the half distance 2 mm) and its mass at 2650 kg/m³.
        let lens = std::f64::consts::PI * (2.0 * r - 0.004).powi(2) * (0.004 * 0.004 + 4.0 * 0.004 * r) / (12.0 * 0.004);
        let vc = 2.0 * v - lens;
        let bodies = vec![body_of(m, vu, 0, 1), body_of(m, vu, 1, 1), body_of(m, vu, 2, 1), inactive, body_of(2650.0 * vc, vc, 4, 2)];
        let e = outside_excess(&g, &bodies, &spheres, rho_w);
        let excess = 1650.0 * v;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * excess.max(b.abs());
        assert!(close(e[0][0], 0.5 * excess) && e[0][1] == 0.0 && e[0][2] == 0.0, "half out: {:?}", e[0]);
        assert_eq!(e[1], [0.0; 3], "a periodic side keeps the mass in the grid");
        assert!(close(e[2][0], excess * cap_volume(r, 0.002) / v) && e[2][2] == 0.0, "corner: {:?}", e[2]);
        assert_eq!(e[3], [0.0; 3], "an inactive body");
        let caps = cap_volume(r, 0.001) + cap_volume(r, -0.003);
        assert!(close(e[4][0], 1650.0 * vc * caps / (2.0 * v)), "clump: {:?}", e[4]);
    }

    /// `switch_face` books the open sides' boundary faces (not next to a blocked cell) besides
    /// the updated faces, and no wall or periodic boundary face.
    #[test]
    fn switch_face_books_the_open_sides_boundary_faces() {
        let inflow = Side::Inflow { velocity: [1.0, 0.0, 0.0], depth: 1.0 };
        let sides = [[inflow, Side::Outflow], [Side::Periodic; 2], [Side::NoSlip, Side::FreeSlip]];
        let mut solid = vec![0.0f32; 4 * 3 * 3];
        solid[(2 * 3 + 1) * 4 + 3] = 1.0; // cell (3, 1, 2), next to the outflow side
        let g = Grid { n: [4, 3, 3], h: 1.0, origin: [0.0; 3], sides, solid };
        assert!(switch_face(&g, 0, [0, 1, 1]) && switch_face(&g, 0, [4, 1, 1]), "inflow and outflow faces");
        assert!(!switch_face(&g, 0, [4, 1, 2]), "an outflow face next to a blocked cell");
        assert!(switch_face(&g, 0, [2, 1, 1]) && g.face_updated(0, [2, 1, 1]), "an inner face");
        assert!(!switch_face(&g, 2, [1, 1, 0]) && !switch_face(&g, 2, [1, 1, 3]), "wall faces");
        let mask = |c: usize, t: [usize; 3]| {
            let d = g.face_dims(c);
            coupling_mask(&g, c)[(t[2] * d[1] + t[1]) * d[0] + t[0]]
        };
        assert_eq!(mask(0, [4, 1, 1]), FACE_OPEN);
        assert_eq!(mask(0, [2, 1, 1]), FACE_UPDATED);
        assert_eq!(mask(2, [1, 1, 0]), 0);
    }

    /// `dilate` against the box it stands for: one set cell, radius 2, on a 9 × 7 × 6 grid
    /// periodic in x only (the cell at x = 1 reaches x = 8 by wrapping, and z is cut by the
    /// side), compared cell by cell with the brute-force (2r + 1)³ test.
    #[test]
    fn dilate_is_the_box_around_each_set_cell() {
        let mut sides = [[Side::NoSlip; 2]; 3];
        sides[0] = [Side::Periodic; 2];
        let g = Grid { n: [9, 7, 6], h: 1.0, origin: [0.0; 3], sides, solid: vec![0.0; 9 * 7 * 6] };
        let mut m = vec![false; g.cells()];
        m[g.cell_index(1, 3, 1)] = true;
        let d = dilate(&g, m, 2);
        let mut set = 0;
        for k in 0..6isize {
            for j in 0..7isize {
                for i in 0..9isize {
                    let dx = (i - 1).rem_euclid(9).min((1 - i).rem_euclid(9));
                    let want = dx <= 2 && (j - 3).abs() <= 2 && (k - 1).abs() <= 2;
                    assert_eq!(d[g.cell_index(i as usize, j as usize, k as usize)], want, "cell {i} {j} {k}");
                    set += want as usize;
                }
            }
        }
        assert_eq!(set, 5 * 5 * 4);
    }

    /// K of a rigid motion applied to its own field returns that motion: build K and rhs from
    /// faces of a synthetic body (random weights, arms) with u = (U + ω × r)_c, solve.
    #[test]
    fn rigid_velocity_inverts_the_moments_of_a_rigid_field() {
        let (uu, ww) = (DVec3::new(0.3, -0.1, 0.2), DVec3::new(1.5, -2.0, 0.7));
        let mut m = BodyMoments::default();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in 0..600 {
            let c = n % 3;
            let r = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.02;
            let wt = rnd();
            let mut e = DVec3::ZERO;
            e[c] = 1.0;
            let rxe = r.cross(e).to_array();
            let uc = (uu + ww.cross(r))[c];
            m.add_face(c, wt, rxe, uc);
        }
        let (u, w) = rigid_velocity(&m).unwrap();
        for k in 0..3 {
            assert!((u[k] - uu[k]).abs() < 1e-12 && (w[k] - ww[k]).abs() < 1e-9, "{u:?} {w:?}");
        }
        assert!(rigid_velocity(&BodyMoments::default()).is_none());
    }
}
