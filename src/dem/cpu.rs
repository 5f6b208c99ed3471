//! CPU reference backend: the algorithm of the crate docs ("One step") in Rust, f32 state in
//! the shared device layout, multi-threaded on the CPU path's persistent pool ([`crate::pool`]).
//!
//! Every pass writes only the entries its item owns (a body, a sphere, a sphere's own neighbour
//! slots), so results are bit-identical for any thread count: threads only split index ranges.
//! The CPU fuses passes 1–3 (kick–drift, members, displacement check) into one loop.

use std::time::Instant;

use bytemuck::{Pod, Zeroable};
use glam::{Quat, Vec3, Vec3A};

use super::clump::{kick_torque, rotate_free};
use super::order::{inverse, permute, permute_lists, unpermute_par, Order, SORT_EVERY};
use super::setup::{initial_state, Grid};
use super::types::*;
use super::walls::wall_gap;
use super::{lanes, law};
use crate::backend::{Backend, ContactState, ExternalForces, Snapshot};
use crate::error::{Error, Result};
/// The DEM passes of a step follow each other within tens of µs (a 10k bed's step is ~0.2 ms):
/// hot helpers ([`crate::pool::run_jobs_hot`]) poll for the next pass's piece instead of parking.
use crate::pool::run_jobs_hot as run_jobs;
use crate::scene::Scene;

/// Below this many items a pass runs on the calling thread (handing pieces to the pool's
/// workers costs more than the work). 512 since the passes hand over hot: channel_short's bed
/// (1200 spheres, ~3000 bonds, 140 DEM steps per coupled step) ran serial at 2048; its DEM
/// sub-steps on 2 threads took 1.39–1.51 s at 2048 and 0.92–0.96 s at 512 (30 coupled steps).
const PAR_MIN: usize = 512;

/// Owners per block of the pair pass: a block's pair results (~3.4 listed pairs per sphere in
/// a settled bed, ~2.2 evaluated, 48 B each) and its spheres' wall histories (5 × 64 B each
/// on the bed) stay in L1 until the owners' sums and the partner scatter have read them.
/// Callgrind, bed10k 50 steps (48 KiB D1): 16 / 32 / 64 / 256 owners give pair-pass D1 read
/// misses 3.62 / 3.70 / 4.30 / 8.37e6 and instructions 8.13 / 8.02 / 7.96 / 7.93e8 (each
/// block's last quad goes through the scalar code).
const PAIR_BLOCK: usize = 32;

#[inline(always)]
fn v3(a: [f32; 4]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}
#[inline(always)]
fn put3(a: &mut [f32; 4], v: Vec3) {
    a[0] = v.x;
    a[1] = v.y;
    a[2] = v.z;
}

/// Angular-velocity increment I_w⁻¹ T with I_w⁻¹ = R diag(1/I) Rᵀ (T / I when isotropic).
#[inline]
pub fn inv_inertia_world(q: Quat, inertia: Vec3, t: Vec3) -> Vec3 {
    if inertia.x == inertia.y && inertia.y == inertia.z {
        return if inertia.x > 0.0 { t / inertia.x } else { Vec3::ZERO };
    }
    let tb = q.inverse() * t;
    let inv = Vec3::new(
        if inertia.x > 0.0 { 1.0 / inertia.x } else { 0.0 },
        if inertia.y > 0.0 { 1.0 / inertia.y } else { 0.0 },
        if inertia.z > 0.0 { 1.0 / inertia.z } else { 0.0 },
    );
    q * (tb * inv)
}

/// Rotation quaternion of the rotation vector `r` (angle |r|): Taylor series to O(θ⁶) below
/// θ = 0.1 rad (no sin/cos per body and step), exact above. Mirrors `quat_exp` in WGSL.
#[inline]
pub fn quat_exp(r: Vec3) -> Quat {
    let t2 = r.length_squared();
    if t2 < 1e-2 {
        // sin(θ/2)/θ = ½ − θ²/48 + θ⁴/3840;  cos(θ/2) = 1 − θ²/8 + θ⁴/384
        let s = 0.5 - t2 * (1.0 / 48.0) + t2 * t2 * (1.0 / 3840.0);
        let c = 1.0 - t2 * 0.125 + t2 * t2 * (1.0 / 384.0);
        Quat::from_xyzw(r.x * s, r.y * s, r.z * s, c)
    } else {
        Quat::from_scaled_axis(r)
    }
}

#[inline(always)]
fn a3(a: [f32; 4]) -> Vec3A {
    Vec3A::new(a[0], a[1], a[2])
}

/// [`separation`] in [`Vec3A`] arithmetic (the same bits).
#[inline(always)]
fn separation_a(si: &Sphere, sj: &Sphere) -> Vec3A {
    (a3(sj.pos_r) - a3(si.pos_r)) + (a3(sj.pos_lo) - a3(si.pos_lo))
}

/// Separation x_j − x_i of two split positions: (hi_j − hi_i) + (lo_j − lo_i); the first
/// difference is exact for nearby spheres (Sterbenz).
#[inline(always)]
pub fn separation(si: &Sphere, sj: &Sphere) -> Vec3 {
    (v3(sj.pos_r) - v3(si.pos_r)) + (v3(sj.pos_lo) - v3(si.pos_lo))
}

/// An error flagged inside a pass: the lowest sphere index (case order) wins.
#[derive(Clone, Copy, Debug)]
struct Flag {
    kind: u32,
    sphere: u32,
}

fn merge(a: Option<Flag>, b: Option<Flag>) -> Option<Flag> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.sphere < x.sphere { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

/// Split `0..n` into at most `threads` contiguous ranges.
fn ranges(n: usize, threads: usize) -> Vec<(usize, usize)> {
    let t = if n < PAR_MIN { 1 } else { threads.max(1).min(n) };
    let chunk = n.div_ceil(t).max(1);
    (0..t).map(|k| (k * chunk, ((k + 1) * chunk).min(n))).filter(|(a, b)| a < b).collect()
}

/// Split `0..n` into at most `threads` contiguous ranges of near-equal work, sphere i's work
/// being the length of its row in the packed list `start` (own pairs, incoming entries) plus
/// `per_sphere` (its walls, sums, loads and stores): the pair pass's owners are not spread
/// evenly (a pair belongs to the partner with the lower case index), and equal sphere counts
/// left one piece ~20 % more pairs on the 10k bed. A function of the lists only, so the same
/// split for the same state (and any split gives the same bits).
fn ranges_by_list(start: &[u32], n: usize, threads: usize, per_sphere: u64) -> Vec<(usize, usize)> {
    let t = if n < PAR_MIN { 1 } else { threads.max(1).min(n) };
    if t == 1 {
        return ranges(n, 1);
    }
    let work = |i: usize| start[i] as u64 + per_sphere * i as u64;
    let total = work(n);
    let mut cuts = vec![0usize];
    for k in 1..t {
        let target = total * k as u64 / t as u64;
        // the first i with work(i) ≥ target (work is increasing)
        let (mut lo, mut hi) = (*cuts.last().unwrap(), n);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if work(mid) < target {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        cuts.push(lo);
    }
    cuts.push(n);
    cuts.windows(2).map(|w| (w[0], w[1])).filter(|(a, b)| a < b).collect()
}

/// Run `f` compiled for AVX where the CPU has it (VEX three-operand encodings of the same SSE
/// operations, so the same bits with fewer register copies), else as is.
#[inline(always)]
fn vex<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above).
            return unsafe { vex_avx(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn vex_avx<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Hands out consecutive disjoint pieces of a mutable slice (`stride` entries per item).
struct Pieces<'a, T> {
    rest: &'a mut [T],
    stride: usize,
}

impl<'a, T> Pieces<'a, T> {
    fn new(s: &'a mut [T], stride: usize) -> Self {
        Pieces { rest: s, stride }
    }
    fn take(&mut self, items: usize) -> &'a mut [T] {
        let rest = std::mem::take(&mut self.rest);
        let (a, b) = rest.split_at_mut(items * self.stride);
        self.rest = b;
        a
    }
}

pub struct CpuBackend {
    scene_uniform: SceneUniform,
    params: Params,
    cp: ConcreteParams,
    grid: Grid,
    threads: usize,
    step: u64,
    bodies: Vec<Body>,
    offsets: Vec<[f32; 4]>,
    spheres: Vec<Sphere>,
    body_ft: Vec<ForceTorque>,
    sphere_ft: Vec<ForceTorque>,
    sphere_old: Vec<SphereOld>,
    /// Own neighbour lists (partners with a higher case index), packed: sphere i's partners
    /// are `nbr[nbr_start[i]..nbr_start[i + 1]]` (at most `nbr_cap`), their histories at the
    /// same places (slots) of `hist`. Packed rather than the device's N × cap slots: a pass
    /// touches only live entries, contiguous (issue 11: the gather's read of a partner's slot
    /// through the incoming list was the hottest line).
    nbr_start: Vec<u32>,
    nbr: Vec<u32>,
    hist: Vec<ContactHist>,
    /// Pair results in incoming order, sphere j's at `pair_in[inc_start[j]..inc_start[j + 1]]`
    /// (written by the pair pass at `inc_pos[slot]`; the owners sum theirs in the pair pass).
    /// Only evaluated pairs are written, stamped with `pass`: an entry of another stamp is a
    /// zero result.
    pair_in: Vec<PartnerOut>,
    /// Number of the current pair pass (1, 2, … below 2²⁹; 0 never stamps an entry).
    pass: u32,
    /// Incoming lists, packed like the own lists: for each sphere, the slots of the pairs that
    /// name it as partner, owners in ascending case order; `inc_pos` is the inverse (slot →
    /// place in `inc`).
    inc_start: Vec<u32>,
    inc: Vec<u32>,
    inc_pos: Vec<u32>,
    wall_hist: Vec<WallHist>,
    /// Per sphere, bit w set when wall w's history is live (ξ_d[3] > 0 or NaN): the wall pass
    /// reads a sphere's N_walls × 64 B of `wall_hist` only for walls it touches or remembers.
    wall_live: Vec<u32>,
    /// Per sphere, bit w set when wall w may come within reach before the next rebuild
    /// ([`near_walls`] of `pos_at_build`): the wall pass tests only these walls and the live
    /// ones. A function of `pos_at_build`, so not checkpoint state.
    wall_near: Vec<u32>,
    energy: Vec<SphereEnergy>,
    wear: Vec<Wear>,
    bonds: Vec<Bond>,
    bond_out: Vec<BondOut>,
    bond_inc: Vec<u32>,
    /// Initial centres (hi xyz, lo xyz) of every sphere: bond strains come from displacements
    /// about them, which keep their low bits (a 10 mm bond stretched by 1 nm is below an f32
    /// position's grain).
    home: Vec<[f32; 8]>,
    pos_at_build: Vec<[f32; 4]>,
    /// Passage crossings, [forward, backward] per (body, passage plane).
    passage: Vec<u32>,
    /// A body entered or left: rebuild the lists at the next step.
    force_rebuild: bool,
    /// The earliest step a pending feed body is due at (`u64::MAX`: none; [`super::entry`]).
    next_due: u64,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    rebuilds: u64,
    max_contacts: u32,
    max_neighbors: u32,
    /// Memory order of bodies and spheres (cell order; every array above is in it) against
    /// the case order that snapshots, contact states, errors and inputs speak.
    order: Order,
    timings: Vec<(&'static str, f64)>,
    /// External force and torque per body ([`ExternalForces::set_external`]); empty until the
    /// first call, so a DEM-only run does the arithmetic it always did.
    ext: Vec<ForceTorque>,
    /// Work of `ext` per body, compensated f32 pair (J).
    ext_work: Vec<[f32; 2]>,
}

impl CpuBackend {
    /// `threads` = 0 means all available cores.
    pub fn new(scene: &Scene, threads: usize) -> Result<CpuBackend> {
        Self::with_order(scene, threads, Some(SORT_EVERY))
    }

    /// [`CpuBackend::new`] re-sorting into cell order every `sort_every` steps (`None`: keep
    /// the case order; the results are the same bits either way).
    pub(crate) fn with_order(scene: &Scene, threads: usize, sort_every: Option<u64>) -> Result<CpuBackend> {
        let init = initial_state(scene);
        let n = init.spheres.len();
        let nw = init.params.n_walls as usize;
        let threads = if threads == 0 {
            std::thread::available_parallelism().map(|x| x.get()).unwrap_or(1)
        } else {
            threads
        };
        let order = Order::identity(init.bodies.len(), n, sort_every);
        let mut b = CpuBackend {
            order,
            scene_uniform: init.scene_uniform,
            params: init.params,
            cp: init.concrete,
            grid: init.grid,
            threads,
            step: 0,
            body_ft: vec![ForceTorque::default(); init.bodies.len()],
            sphere_ft: vec![ForceTorque::default(); n],
            sphere_old: vec![SphereOld::default(); n],
            nbr_start: vec![0; n + 1],
            nbr: Vec::new(),
            hist: Vec::new(),
            pair_in: Vec::new(),
            pass: 0,
            inc_start: vec![0; n + 1],
            inc: Vec::new(),
            inc_pos: Vec::new(),
            wall_hist: vec![WallHist::default(); n * nw],
            wall_live: vec![0; n],
            wall_near: vec![0; n],
            energy: vec![SphereEnergy::default(); n],
            wear: vec![Wear::default(); n],
            bond_out: vec![BondOut::default(); init.bonds.len()],
            home: init.spheres.iter().map(|s| {
                [s.pos_r[0], s.pos_r[1], s.pos_r[2], s.pos_lo[0], s.pos_lo[1], s.pos_lo[2], 0.0, 0.0]
            }).collect(),
            bonds: init.bonds,
            bond_inc: init.bond_inc,
            pos_at_build: vec![[0.0; 4]; n],
            passage: vec![0; init.bodies.len() * 2 * init.scene_uniform.n_passage as usize],
            force_rebuild: false,
            next_due: super::entry::next_due(&init.bodies),
            cell_start: vec![0; init.grid.n_cells() as usize + 1],
            sorted: vec![0; n],
            bodies: init.bodies,
            offsets: init.offsets,
            spheres: init.spheres,
            rebuilds: 0,
            max_contacts: 0,
            max_neighbors: 0,
            timings: vec![
                ("integrate.kick_drift+update_members+neighbors.check", 0.0),
                ("neighbors.rebuild", 0.0),
                ("contact.pairs", 0.0),
                ("contact.gather", 0.0),
                ("bonds.forces+gather", 0.0),
                ("integrate.gather_kick", 0.0),
            ],
            ext: Vec::new(),
            ext_work: Vec::new(),
        };
        b.prime()?;
        Ok(b)
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The memory order against the case order.
    #[cfg(test)]
    pub(crate) fn order(&self) -> &Order {
        &self.order
    }

    /// Set a sphere's wear accounts (tests, restarts): e.g. a fracture ratio γ_f is an
    /// abrasion account of γ_f / (β C_w / V).
    pub fn set_wear(&mut self, sphere: usize, w: Wear) {
        self.wear[self.order.sphere_int[sphere] as usize] = w;
    }

    /// The concrete constants in device layout.
    pub fn concrete_params(&self) -> ConcreteParams {
        self.cp
    }

    /// t = 0: lists and forces; histories keep ξ, accounts get the springs' initial energy.
    fn prime(&mut self) -> Result<()> {
        self.rebuild()?;
        let f = self.pair_pass(true);
        self.gather_pass();
        self.bond_pass(true);
        self.gather_kick(true);
        match f {
            Some(f) => Err(self.flag_error(f)),
            None => Ok(()),
        }
    }

    /// The error of a flag (its sphere is a case index).
    fn flag_error(&self, f: Flag) -> Error {
        let s = &self.spheres[self.order.sphere_int[f.sphere as usize] as usize];
        let p = s.position();
        match f.kind {
            ERR_OVERLAP => Error::BlowUp {
                step: self.step,
                sphere: Some(f.sphere),
                what: format!(
                    "contact overlap beyond {} of the radius at ({:.4e}, {:.4e}, {:.4e}): the \
                     time step is too large for the contact stiffness (use time.dt = \"auto\")",
                    self.params.max_overlap_ratio, p[0], p[1], p[2]
                ),
            },
            ERR_NEIGHBOR_OVERFLOW | ERR_INCOMING_OVERFLOW => Error::Capacity {
                step: self.step,
                sphere: f.sphere,
                what: format!(
                    "more than neighbor.capacity = {} neighbours {} it; raise neighbor.capacity",
                    self.params.nbr_cap,
                    if f.kind == ERR_NEIGHBOR_OVERFLOW { "above" } else { "below" }
                ),
            },
            _ => Error::BlowUp {
                step: self.step,
                sphere: Some(f.sphere),
                what: "non-finite position or velocity".into(),
            },
        }
    }

    fn time_pass<T>(&mut self, k: usize, f: impl FnOnce(&mut Self) -> T) -> T {
        let t0 = Instant::now();
        let r = f(self);
        self.timings[k].1 += t0.elapsed().as_secs_f64();
        r
    }

    /// One KDK step.
    fn step_once(&mut self) -> Result<()> {
        self.step += 1;
        if self.step >= self.next_due {
            self.time_pass(0, |s| s.admit_due());
        }
        let need = self.time_pass(0, |s| s.kick_drift_members());
        if need || std::mem::take(&mut self.force_rebuild) {
            self.time_pass(1, |s| s.rebuild())?;
        }
        let f = self.time_pass(2, |s| s.pair_pass(false));
        self.time_pass(3, |s| s.gather_pass());
        if self.time_pass(4, |s| s.bond_pass(false)) {
            // Broken bonds: those pairs become ordinary contacts at the next rebuild.
            self.force_rebuild = true;
        }
        let g = self.time_pass(5, |s| s.gather_kick(false));
        if let Some(f) = merge(f, g) {
            return Err(self.flag_error(f));
        }
        Ok(())
    }

    /// Feed entry ([`super::entry`]): every pending body due at this step whose spot is free
    /// becomes active (its members join the lists at this step's rebuild); the others wait
    /// for the next step. All are decided on the state step − 1 left before any enters, as the
    /// GPU's `integrate.admit` threads decide. (Timed with pass 0, the fused kick–drift.)
    fn admit_due(&mut self) {
        let step = self.step;
        let mut next = u64::MAX;
        let mut enter = Vec::new();
        for (k, bd) in self.bodies.iter().enumerate() {
            if bd.members[2] != BODY_PENDING {
                continue;
            }
            let w = bd.members[3] as u64;
            if step < w {
                next = next.min(w);
            } else if super::entry::spot_free(bd, &self.spheres, &self.offsets) {
                enter.push(k);
            } else {
                next = next.min(step + 1);
            }
        }
        for k in enter {
            let bd = &mut self.bodies[k];
            bd.members[2] = BODY_ACTIVE;
            let f0 = bd.members[0] as usize;
            for s in &mut self.spheres[f0..f0 + bd.members[1] as usize] {
                s.ids[2] = 1;
                s.ids[3] = 0;
            }
            self.force_rebuild = true;
        }
        self.next_due = next;
    }

    /// Passes 1–3 fused: kick–drift each body, refresh its member spheres, and report whether
    /// some sphere moved more than skin/2 since the last rebuild. Body ranges map to contiguous
    /// sphere ranges (members of a body are contiguous, bodies in order).
    fn kick_drift_members(&mut self) -> bool {
        let p = self.params;
        let (dt, one) = (p.dt, p.one);
        let half = 0.5 * dt;
        let g = v3(p.gravity);
        let half_skin2 = (0.5 * p.skin) * (0.5 * p.skin);
        let su = &self.scene_uniform;
        let np = su.n_passage as usize;
        let body_ft = &self.body_ft;
        let ext = &self.ext;
        let offsets = &self.offsets;
        let pos_at_build = &self.pos_at_build;
        let rs = ranges(self.bodies.len(), self.threads);
        let first = |bi: usize| -> usize {
            self.bodies.get(bi).map_or(offsets.len(), |b| b.members[0] as usize)
        };
        let bounds: Vec<(usize, usize)> = rs.iter().map(|&(a, b)| (first(a), first(b))).collect();
        let mut bodies = Pieces::new(&mut self.bodies, 1);
        let mut spheres = Pieces::new(&mut self.spheres, 1);
        let mut olds = Pieces::new(&mut self.sphere_old, 1);
        let mut passage = Pieces::new(&mut self.passage, 2 * np);
        let jobs: Vec<_> = rs
            .iter()
            .zip(&bounds)
            .map(|(&(a, b), &(sa, sb))| {
                let bs = bodies.take(b - a);
                let ss = spheres.take(sb - sa);
                let so = olds.take(sb - sa);
                let pc = passage.take(b - a);
                move || {
                    let mut moved = false;
                    for (k, bd) in bs.iter_mut().enumerate() {
                        let f0 = bd.members[0] as usize;
                        let members = f0..f0 + bd.members[1] as usize;
                        // Pending bodies enter in `admit_due`, before this loop.
                        if bd.members[2] != BODY_ACTIVE {
                            continue;
                        }
                        let (force, torque) = with_external(&body_ft[a + k], ext.get(a + k));
                        let m = bd.pos_mass[3];
                        let v = v3(bd.vel) + (force / m + g) * half;
                        let q0 = Quat::from_array(bd.quat);
                        let l = kick_torque(v3(bd.ang_mom), torque, dt);
                        let x_old = (v3(bd.pos_mass), v3(bd.pos_lo));
                        let dx = v * dt;
                        for c in 0..3 {
                            let (h, lo) = split_add(bd.pos_mass[c], bd.pos_lo[c], dx[c], one);
                            bd.pos_mass[c] = h;
                            bd.pos_lo[c] = lo;
                        }
                        let w_old = omega_of(q0, l, v3(bd.inertia));
                        let (q, w) = rotate(q0, l, v3(bd.inertia), dt);
                        put3(&mut bd.vel, v);
                        put3(&mut bd.omega, w);
                        put3(&mut bd.ang_mom, l);
                        bd.quat = q.to_array();
                        // Passage planes: crossings of the centre, by direction.
                        for (pl, cnt) in su.planes[MAX_PLANES..MAX_PLANES + np].iter().zip(pc[2 * np * k..2 * np * (k + 1)].chunks_mut(2)) {
                            let side = |x: (Vec3, Vec3)| ((x.0 - v3(pl.point)) + x.1).dot(v3(pl.normal));
                            let (s0, s1) = (side(x_old), side((v3(bd.pos_mass), v3(bd.pos_lo))));
                            if s0 < 0.0 && s1 >= 0.0 {
                                cnt[0] += 1;
                            } else if s0 >= 0.0 && s1 < 0.0 {
                                cnt[1] += 1;
                            }
                        }
                        for i in members {
                            let s = &mut ss[i - sa];
                            let o = v3(offsets[i]);
                            let old = &mut so[i - sa];
                            put3(&mut old.omega, w_old);
                            if o == Vec3::ZERO {
                                // A centred member: the same bits as the general branch.
                                put3(&mut s.pos_r, v3(bd.pos_mass));
                                put3(&mut s.pos_lo, v3(bd.pos_lo));
                                put3(&mut s.vel_m, v);
                                put3(&mut old.vel, v);
                            } else {
                                put3(&mut old.vel, v + w_old.cross(q0 * o));
                                let r = q * o;
                                for c in 0..3 {
                                    let (h, lo) = two_sum(bd.pos_mass[c], r[c], one);
                                    s.pos_r[c] = h;
                                    s.pos_lo[c] = lo + bd.pos_lo[c];
                                }
                                put3(&mut s.vel_m, v + w.cross(r));
                            }
                            s.vel_m[3] = m;
                            put3(&mut s.omega, w);
                            // NaN never compares greater; gather_kick catches non-finite state.
                            if (v3(s.pos_r) - v3(pos_at_build[i])).length_squared() > half_skin2 {
                                moved = true;
                            }
                        }
                    }
                    moved
                }
            })
            .collect();
        run_jobs(jobs).into_iter().any(|m| m)
    }

    /// Move bodies and spheres into cell order ([`Order::sort`]): every per-body and
    /// per-sphere array follows, sphere indices inside the lists and bonds are renamed. Runs
    /// just before a rebuild (the incoming lists and cells are then made anew).
    fn reorder(&mut self) {
        let mv = self.order.sort(&self.bodies, &self.grid, self.step);
        let (sb, ss) = (&mv.bodies, &mv.spheres);
        let rename = |j: u32| if j == NO_PARTNER { j } else { mv.sphere_new[j as usize] };
        let mut bodies = permute(&self.bodies, 1, sb);
        let mut first = 0u32;
        for b in &mut bodies {
            b.members[0] = first;
            first += b.members[1];
        }
        self.bodies = bodies;
        self.body_ft = permute(&self.body_ft, 1, sb);
        if !self.ext.is_empty() {
            self.ext = permute(&self.ext, 1, sb);
            self.ext_work = permute(&self.ext_work, 1, sb);
        }
        let np = 2 * self.scene_uniform.n_passage as usize;
        self.passage = permute(&self.passage, np, sb);
        self.spheres = permute(&self.spheres, 1, ss);
        self.offsets = permute(&self.offsets, 1, ss);
        self.sphere_ft = permute(&self.sphere_ft, 1, ss);
        self.sphere_old = permute(&self.sphere_old, 1, ss);
        self.energy = permute(&self.energy, 1, ss);
        self.wear = permute(&self.wear, 1, ss);
        self.home = permute(&self.home, 1, ss);
        self.pos_at_build = permute(&self.pos_at_build, 1, ss);
        self.wall_hist = permute(&self.wall_hist, self.params.n_walls as usize, ss);
        self.wall_live = permute(&self.wall_live, 1, ss);
        let (start, nbr) = permute_lists(&self.nbr_start, &self.nbr, ss);
        self.nbr = nbr.into_iter().map(rename).collect();
        self.hist = permute_lists(&self.nbr_start, &self.hist, ss).1;
        self.nbr_start = start;
        let n = self.spheres.len();
        let bcap = self.cp.bond_cap as usize;
        let mut bond_inc = permute(&self.bond_inc[..n], 1, ss);
        bond_inc.extend(permute(&self.bond_inc[n..], bcap, ss));
        self.bond_inc = bond_inc;
        for b in &mut self.bonds {
            b.ids[0] = rename(b.ids[0]);
            b.ids[1] = rename(b.ids[1]);
        }
    }

    /// Re-sort into cell order when due ([`Order::due`]), counting sort of spheres into cells
    /// (within a cell in case order), own lists (partners of higher case index) with their
    /// histories carried over, then the incoming lists (owners in case order).
    fn rebuild(&mut self) -> Result<()> {
        if self.order.due(self.step) {
            self.reorder();
        }
        let n = self.spheres.len();
        let grid = self.grid;
        let nc = grid.n_cells() as usize;
        let mut cell_of = vec![0u32; n];
        let counts = &mut self.cell_start;
        counts.iter_mut().for_each(|c| *c = 0);
        for (i, s) in self.spheres.iter().enumerate() {
            let c = grid.index(grid.coords([s.pos_r[0], s.pos_r[1], s.pos_r[2]]));
            cell_of[i] = c;
            counts[c as usize + 1] += 1;
        }
        for c in 0..nc {
            counts[c + 1] += counts[c];
        }
        let mut cursor: Vec<u32> = counts[..nc].to_vec();
        for &i in &self.order.sphere_int {
            let c = cell_of[i as usize] as usize;
            self.sorted[cursor[c] as usize] = i;
            cursor[c] += 1;
        }
        let cap = self.params.nbr_cap as usize;
        let skin = self.params.skin;
        let case = &self.order.sphere_case;
        let (cell_start, sorted) = (&self.cell_start, &self.sorted);
        let spheres = &self.spheres;
        let (old_start, old_nbr, old_hist) = (&self.nbr_start, &self.nbr, &self.hist);
        let rs = ranges(n, self.threads);
        let (p, su) = (&self.params, &self.scene_uniform);
        let mut pab = Pieces::new(&mut self.pos_at_build, 1);
        let mut near = Pieces::new(&mut self.wall_near, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let (pab, near) = (pab.take(b - a), near.take(b - a));
                move || {
                    let mut out = Lists::default();
                    for (li, (at_build, near)) in pab.iter_mut().zip(near.iter_mut()).enumerate() {
                        let i = a + li;
                        let si = &spheres[i];
                        let ri = si.pos_r[3];
                        let old = old_start[i] as usize..old_start[i + 1] as usize;
                        let (old_p, old_h) = (&old_nbr[old.clone()], &old_hist[old]);
                        let active = si.ids[2] != 0;
                        let cc = grid.coords([si.pos_r[0], si.pos_r[1], si.pos_r[2]]);
                        let (mut count, mut total) = (0usize, 0u32);
                        for c in neighbour_cells(&grid, cc).filter(|_| active) {
                            for &j in &sorted[cell_start[c] as usize..cell_start[c + 1] as usize] {
                                let sj = &spheres[j as usize];
                                if case[j as usize] <= case[i] || sj.ids[0] == si.ids[0] || sj.ids[2] == 0 {
                                    continue;
                                }
                                let d2 = separation(si, sj).length_squared();
                                let cut = ri + sj.pos_r[3] + skin;
                                if d2 >= cut * cut {
                                    continue;
                                }
                                total += 1;
                                if count == cap {
                                    continue;
                                }
                                let h = match old_p.iter().position(|&p| p == j) {
                                    Some(k) => old_h[k],
                                    // δ > 0 only at t = 0 (initial overlaps); priming sets the
                                    // force and normal.
                                    None => ContactHist {
                                        xi_d: [0.0, 0.0, 0.0, (ri + sj.pos_r[3] - d2.sqrt()).max(0.0)],
                                        ..Default::default()
                                    },
                                };
                                out.nbr.push(j);
                                out.hist.push(h);
                                count += 1;
                            }
                        }
                        out.count.push(count as u32);
                        out.max_n = out.max_n.max(total);
                        if total as usize > cap {
                            out.flag = merge(out.flag, Some(Flag { kind: ERR_NEIGHBOR_OVERFLOW, sphere: case[i] }));
                        }
                        *at_build = si.pos_r;
                        *near = near_walls(p, su, *at_build);
                    }
                    out
                }
            })
            .collect();
        let mut flag = None;
        let parts = run_jobs(jobs);
        let total: usize = parts.iter().map(|l| l.nbr.len()).sum();
        let (mut nbr, mut hist) = (Vec::with_capacity(total), Vec::with_capacity(total));
        let mut k = 0u32;
        self.nbr_start[0] = 0;
        let mut i = 0;
        for l in parts {
            flag = merge(flag, l.flag);
            self.max_neighbors = self.max_neighbors.max(l.max_n);
            for c in l.count {
                k += c;
                i += 1;
                self.nbr_start[i] = k;
            }
            nbr.extend_from_slice(&l.nbr);
            hist.extend_from_slice(&l.hist);
        }
        self.nbr = nbr;
        self.hist = hist;
        self.pair_in.clear();
        self.pair_in.resize(total, PartnerOut::default());
        flag = merge(flag, self.incoming());
        self.rebuilds += 1;
        match flag {
            Some(f) => Err(self.flag_error(f)),
            None => Ok(()),
        }
    }

    /// Incoming lists from the own lists, owners in ascending case order (serial: two passes
    /// over the own lists); a sphere named by more than `nbr_cap` owners is flagged.
    fn incoming(&mut self) -> Option<Flag> {
        let n = self.spheres.len();
        let cap = self.params.nbr_cap;
        let start = &mut self.inc_start;
        start.iter_mut().for_each(|c| *c = 0);
        for &j in &self.nbr {
            start[j as usize + 1] += 1;
        }
        let mut flag = None;
        for j in 0..n {
            if start[j + 1] > cap {
                flag = merge(flag, Some(Flag { kind: ERR_INCOMING_OVERFLOW, sphere: self.order.sphere_case[j] }));
            }
            start[j + 1] += start[j];
        }
        let mut cursor: Vec<u32> = start[..n].to_vec();
        self.inc.resize(self.nbr.len(), 0);
        self.inc_pos.resize(self.nbr.len(), 0);
        for &i in &self.order.sphere_int {
            let i = i as usize;
            for k in self.nbr_start[i]..self.nbr_start[i + 1] {
                let j = self.nbr[k as usize] as usize;
                self.inc[cursor[j] as usize] = k;
                self.inc_pos[k as usize] = cursor[j];
                cursor[j] += 1;
            }
        }
        flag
    }

    /// Pair forces over own slots (each pair once), block by block of owners: the pairs, the
    /// owners' wall contacts into their `sphere_ft` and `energy`, then each owner's sum of its
    /// own pair results on top (while they are in cache), and the results for the partners into
    /// `pair_in` at their incoming places (issue 11: the gather then reads one contiguous run
    /// per sphere and only its incoming half).
    fn pair_pass(&mut self, prime: bool) -> Option<Flag> {
        let n = self.spheres.len();
        let p = self.params;
        let nw = p.n_walls as usize;
        let su = &self.scene_uniform;
        let spheres = &self.spheres;
        let olds = &self.sphere_old;
        let (start, nbr, inc_pos) = (&self.nbr_start, &self.nbr, &self.inc_pos);
        let cp = &self.cp;
        let bonded = Bonded { cp, bonds: &self.bonds, inc: &self.bond_inc, n };
        let t_wall = (self.step as f32) * p.dt;
        let case = &self.order.sphere_case;
        let rs = ranges_by_list(start, n, self.threads, 1);
        self.pass += 1;
        if self.pass == PASS_END {
            // No old stamp may match again.
            self.pair_in.fill(PartnerOut::default());
            self.pass = 1;
        }
        let stamp = self.pass;
        let to = &Scatter::new(&mut self.pair_in);
        let ctx = &PairCtx { p: &p, su, bonded, spheres, olds, prime, inc_pos, to };
        let mut hist = Pieces::new(&mut self.hist, 1);
        let mut wh = Pieces::new(&mut self.wall_hist, nw);
        let mut live = Pieces::new(&mut self.wall_live, 1);
        let near = &self.wall_near;
        let mut ft = Pieces::new(&mut self.sphere_ft, 1);
        let mut en = Pieces::new(&mut self.energy, 1);
        let mut wr = Pieces::new(&mut self.wear, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let len = b - a;
                let pairs = (start[b] - start[a]) as usize;
                let (hs, wh, live) = (hist.take(pairs), wh.take(len), live.take(len));
                let (ft, en, wr) = (ft.take(len), en.take(len), wr.take(len));
                move || {
                    vex(|| {
                        let mut flag = None;
                        let mut out = BlockOut::default();
                        let base = start[a] as usize;
                        for b0 in (a..b).step_by(PAIR_BLOCK) {
                            let b1 = (b0 + PAIR_BLOCK).min(b);
                            let slots = start[b0] as usize..start[b1] as usize;
                            let hb = &mut hs[slots.start - base..slots.end - base];
                            flag = merge(flag, pair_range(ctx, b0, b1 - b0, start, nbr, case, hb, &mut out));
                            for i in b0..b1 {
                                let li = i - a;
                                let g = wall_contacts(
                                    &spheres[i],
                                    &olds[i],
                                    i,
                                    &p,
                                    su,
                                    &mut wh[li * nw..(li + 1) * nw],
                                    &mut live[li],
                                    near[i],
                                    &mut ft[li],
                                    &mut en[li],
                                    t_wall,
                                    prime,
                                );
                                if let Some(x) = g {
                                    flag = merge(flag, Some(Flag { kind: x.kind, sphere: case[i] }));
                                }
                            }
                            let r = b0 - a..b1 - a;
                            own_sums(&out, &mut ft[r.clone()], &mut en[r.clone()], &mut wr[r], p.one);
                            out.scatter(inc_pos, stamp, to);
                        }
                        flag
                    })
                }
            })
            .collect();
        run_jobs(jobs).into_iter().fold(None, merge)
    }

    /// Each sphere adds its incoming pair results (owners ascending) to what the pair pass
    /// summed: its wall contacts, then its own pairs.
    fn gather_pass(&mut self) {
        let n = self.spheres.len();
        let one = self.params.one;
        let inc_start = &self.inc_start;
        let (pair_in, stamp) = (&self.pair_in, self.pass);
        let rs = ranges_by_list(inc_start, n, self.threads, 2);
        let mut ft = Pieces::new(&mut self.sphere_ft, 1);
        let mut en = Pieces::new(&mut self.energy, 1);
        let mut wr = Pieces::new(&mut self.wear, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let (ft, en, wr) = (ft.take(b - a), en.take(b - a), wr.take(b - a));
                move || {
                    vex(|| {
                        let mut maxc = 0u32;
                        for li in 0..(b - a) {
                            let i = a + li;
                            let e = &mut en[li];
                            let mut sum = PairSum::resume(&ft[li], e, &wr[li]);
                            for po in &pair_in[inc_start[i] as usize..inc_start[i + 1] as usize] {
                                // Entries of another pass are zero results: not evaluated this pass.
                                if po.tag >> 3 == stamp {
                                    sum.add_partner(po, one);
                                }
                            }
                            sum.store(&mut ft[li], e, &mut wr[li]);
                            maxc = maxc.max((e.contacts & 0xffff) + (e.contacts >> 16));
                        }
                        maxc
                    })
                }
            })
            .collect();
        for m in run_jobs(jobs) {
            self.max_contacts = self.max_contacts.max(m);
        }
    }

    /// Bond forces, each bond once by its owner (`bonds.forces`), then per sphere the sum of
    /// its incident bonds in bond order (`bonds.gather`). Returns whether a bond broke.
    fn bond_pass(&mut self, prime: bool) -> bool {
        if self.bonds.is_empty() {
            return false;
        }
        let p = self.params;
        let cp = self.cp;
        let step = self.step;
        let (spheres, olds, wear, home) = (&self.spheres, &self.sphere_old, &self.wear, &self.home);
        let rs = ranges(self.bonds.len(), self.threads);
        let mut bonds = Pieces::new(&mut self.bonds, 1);
        let mut outs = Pieces::new(&mut self.bond_out, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let (bs, os) = (bonds.take(b - a), outs.take(b - a));
                move || {
                    let mut broke = false;
                    for (bd, o) in bs.iter_mut().zip(os.iter_mut()) {
                        broke |= bond_force(bd, o, &p, &cp, spheres, olds, wear, home, step, prime);
                    }
                    broke
                }
            })
            .collect();
        let broke = run_jobs(jobs).into_iter().any(|x| x);
        // Gather.
        let n = self.spheres.len();
        let cap = cp.bond_cap as usize;
        let one = p.one;
        let (inc, bond_out) = (&self.bond_inc, &self.bond_out);
        let rs = ranges(n, self.threads);
        let mut ft = Pieces::new(&mut self.sphere_ft, 1);
        let mut en = Pieces::new(&mut self.energy, 1);
        let mut wr = Pieces::new(&mut self.wear, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let (ft, en, wr) = (ft.take(b - a), en.take(b - a), wr.take(b - a));
                move || {
                    for li in 0..(b - a) {
                        let i = a + li;
                        let k = inc[i] as usize;
                        if k == 0 {
                            continue;
                        }
                        let (mut f, mut t) = (v3(ft[li].force), v3(ft[li].torque));
                        let mut acc = wr[li].bond;
                        let mut elastic = en[li].elastic;
                        for &e in &inc[n + i * cap..n + i * cap + k] {
                            let o = &bond_out[(e / 2) as usize];
                            let foundation = o.tb[3] != 0.0;
                            let share = if foundation { 1.0 } else { 0.5 };
                            if e % 2 == 0 {
                                f += v3(o.f_de);
                                t += v3(o.ta_el);
                            } else {
                                f -= v3(o.f_de);
                                t += v3(o.tb);
                            }
                            kahan_add(&mut acc, share * o.f_de[3], one);
                            elastic += share * o.ta_el[3];
                        }
                        put3(&mut ft[li].force, f);
                        put3(&mut ft[li].torque, t);
                        wr[li].bond = acc;
                        en[li].elastic = elastic;
                    }
                }
            })
            .collect();
        run_jobs(jobs);
        broke
    }

    /// Sum member forces per body, second half-kick (none when priming); bodies whose centre
    /// passed an outflow plane leave.
    fn gather_kick(&mut self, prime: bool) -> Option<Flag> {
        let p = self.params;
        let half = 0.5 * p.dt;
        let g = v3(p.gravity);
        let su = &self.scene_uniform;
        let spheres = &self.spheres;
        let sphere_ft = &self.sphere_ft;
        let case = &self.order.sphere_case;
        let ext = &self.ext;
        let rs = ranges(self.bodies.len(), self.threads);
        let mut bodies = Pieces::new(&mut self.bodies, 1);
        let mut body_ft = Pieces::new(&mut self.body_ft, 1);
        let mut ext_work = Pieces::new(&mut self.ext_work, 1);
        let jobs: Vec<_> = rs
            .iter()
            .map(|&(a, b)| {
                let (bs, fs) = (bodies.take(b - a), body_ft.take(b - a));
                let ew = if ext.is_empty() { &mut [][..] } else { ext_work.take(b - a) };
                move || {
                    let mut flag: Option<Flag> = None;
                    let mut left = false;
                    for (k, bd) in bs.iter_mut().enumerate() {
                        if bd.members[2] != BODY_ACTIVE {
                            continue;
                        }
                        let x = v3(bd.pos_mass);
                        let xl = v3(bd.pos_lo);
                        let (mut f, mut t) = (Vec3::ZERO, Vec3::ZERO);
                        let first = bd.members[0] as usize;
                        for s in first..first + bd.members[1] as usize {
                            let fs = v3(sphere_ft[s].force);
                            let arm = (v3(spheres[s].pos_r) - x) + (v3(spheres[s].pos_lo) - xl);
                            f += fs;
                            t += v3(sphere_ft[s].torque) + arm.cross(fs);
                        }
                        put3(&mut fs[k].force, f);
                        put3(&mut fs[k].torque, t);
                        if prime {
                            continue;
                        }
                        if let Some(e) = ext.get(a + k) {
                            // v, ω are the half-step values here: F·x and T·θ of the step.
                            let w = (v3(e.force).dot(v3(bd.vel)) + v3(e.torque).dot(v3(bd.omega))) * p.dt;
                            kahan_add(&mut ew[k], w, p.one);
                        }
                        let (f, t) = with_external(&fs[k], ext.get(a + k));
                        let m = bd.pos_mass[3];
                        let v = v3(bd.vel) + (f / m + g) * half;
                        let l = kick_torque(v3(bd.ang_mom), t, p.dt);
                        let w = omega_of(Quat::from_array(bd.quat), l, v3(bd.inertia));
                        put3(&mut bd.vel, v);
                        put3(&mut bd.omega, w);
                        put3(&mut bd.ang_mom, l);
                        if !(x.is_finite() && v.is_finite() && w.is_finite()) {
                            flag = merge(flag, Some(Flag { kind: ERR_NONFINITE, sphere: case[first] }));
                        }
                        for pl in &su.planes[..su.n_outflow as usize] {
                            if ((x - v3(pl.point)) + xl).dot(v3(pl.normal)) > 0.0 {
                                bd.members[2] = BODY_REMOVED;
                                left = true;
                                break;
                            }
                        }
                    }
                    (flag, left)
                }
            })
            .collect();
        let mut flag = None;
        for (f, left) in run_jobs(jobs) {
            flag = merge(flag, f);
            self.force_rebuild |= left;
        }
        if self.force_rebuild {
            // Members of bodies that left drop out of the lists at the next rebuild.
            for bd in &self.bodies {
                if bd.members[2] == BODY_REMOVED {
                    let f0 = bd.members[0] as usize;
                    for s in &mut self.spheres[f0..f0 + bd.members[1] as usize] {
                        s.ids[2] = 0;
                    }
                }
            }
        }
        flag
    }
}

/// Force and torque of one half-kick: the contact and bond sums `ft` plus the external load
/// `ext` when one was set (none: `ft` itself, the same bits as without coupling).
#[inline(always)]
fn with_external(ft: &ForceTorque, ext: Option<&ForceTorque>) -> (Vec3, Vec3) {
    match ext {
        Some(e) => (v3(ft.force) + v3(e.force), v3(ft.torque) + v3(e.torque)),
        None => (v3(ft.force), v3(ft.torque)),
    }
}

/// Orientation and angular velocity after a free rotation of `dt` with angular momentum `l`:
/// exact for isotropic bodies (ω = L/I, rotation by ω dt), otherwise the symplectic splitting
/// [`crate::dem::clump::rotate_free`], which conserves L and keeps the energy bounded.
#[inline]
pub fn rotate(q: Quat, l: Vec3, inertia: Vec3, dt: f32) -> (Quat, Vec3) {
    if inertia.x == inertia.y && inertia.y == inertia.z {
        let w = if inertia.x > 0.0 { l / inertia.x } else { Vec3::ZERO };
        ((quat_exp(w * dt) * q).normalize(), w)
    } else {
        rotate_free(q, l, inertia, dt)
    }
}

/// ω = R I⁻¹ Rᵀ L (L / I when isotropic).
#[inline]
pub fn omega_of(q: Quat, l: Vec3, inertia: Vec3) -> Vec3 {
    inv_inertia_world(q, inertia, l)
}

/// A sphere's running sums in the gather, on top of its wall contacts.
struct PairSum {
    f: Vec3,
    t: Vec3,
    acc: [f32; 2],
    abr: [f32; 2],
    elastic: f32,
    n_pair: u32,
}

impl PairSum {
    /// [`PairSum::add`] as the partner, from the partner's half of the result.
    #[inline(always)]
    fn add_partner(&mut self, po: &PartnerOut, one: f32) {
        let flags = po.tag & 7;
        if flags != 0 || po.f_de[3] != 0.0 {
            self.f -= v3(po.f_de);
            self.t += Vec3::from_array(po.tj);
            kahan_add(&mut self.acc, 0.5 * po.f_de[3], one);
            if flags & 4 != 0 {
                kahan_add(&mut self.abr, 0.5 * po.f_de[3], one);
            }
            self.elastic += 0.5 * po.elastic;
            self.n_pair += flags & 1;
        }
    }

    /// The sums so far: force, torque and accounts as the sphere holds them, no pairs counted.
    #[inline(always)]
    fn resume(ft: &ForceTorque, e: &SphereEnergy, w: &Wear) -> PairSum {
        PairSum { f: v3(ft.force), t: v3(ft.torque), acc: e.acc, abr: w.abrasion, elastic: e.elastic, n_pair: 0 }
    }

    /// Back into the sphere's sums; the pairs counted add to the low 16 bits of `contacts`
    /// (wall contacts in the high 16).
    #[inline(always)]
    fn store(&self, ft: &mut ForceTorque, e: &mut SphereEnergy, w: &mut Wear) {
        put3(&mut ft.force, self.f);
        put3(&mut ft.torque, self.t);
        e.acc = self.acc;
        e.elastic = self.elastic;
        e.contacts = (e.contacts & !0xffff) | ((e.contacts & 0xffff) + self.n_pair);
        w.abrasion = self.abr;
    }

    /// Add one pair result: as its owner (`OWNER`: +force, the owner's torque, abrasion bit 2)
    /// or its partner (−force, the partner's torque, bit 4). Entries of pairs out of reach
    /// with nothing to book are skipped.
    #[inline(always)]
    fn add<const OWNER: bool>(&mut self, po: &PairOut, one: f32) {
        let flags = po.tj_on[3] as u32;
        if flags != 0 || po.f_de[3] != 0.0 {
            if OWNER {
                self.f += v3(po.f_de);
                self.t += v3(po.ti_el);
            } else {
                // f − x is f + (−x) in IEEE arithmetic: the bits of the former `f += −1 · x`.
                self.f -= v3(po.f_de);
                self.t += v3(po.tj_on);
            }
            kahan_add(&mut self.acc, 0.5 * po.f_de[3], one);
            if flags & (if OWNER { 2 } else { 4 }) != 0 {
                kahan_add(&mut self.abr, 0.5 * po.f_de[3], one);
            }
            self.elastic += 0.5 * po.ti_el[3];
            self.n_pair += flags & 1;
        }
    }
}

/// Each owner of a block adds its own pair results (slot order, from `out`) to its wall
/// contacts: the first half of the gather, on the owner's side.
#[inline(always)]
fn own_sums(out: &BlockOut, ft: &mut [ForceTorque], en: &mut [SphereEnergy], wr: &mut [Wear], one: f32) {
    let mut from = 0;
    for (li, &end) in out.end.iter().enumerate() {
        let mut sum = PairSum::resume(&ft[li], &en[li], &wr[li]);
        for po in &out.out[from..end as usize] {
            sum.add::<true>(po, one);
        }
        sum.store(&mut ft[li], &mut en[li], &mut wr[li]);
        from = end as usize;
    }
}

/// One range's share of a rebuild: own-list lengths, partners and histories of its spheres in
/// order, the first flag and the most neighbours of a sphere.
#[derive(Default)]
struct Lists {
    count: Vec<u32>,
    nbr: Vec<u32>,
    hist: Vec<ContactHist>,
    flag: Option<Flag>,
    max_n: u32,
}

/// Bond lookups for the pair pass.
#[derive(Clone, Copy)]
struct Bonded<'a> {
    cp: &'a ConcreteParams,
    bonds: &'a [Bond],
    inc: &'a [u32],
    n: usize,
}

impl Bonded<'_> {
    /// Whether spheres i and j share an intact bond.
    #[inline]
    fn intact(&self, i: usize, j: usize) -> bool {
        let cap = self.cp.bond_cap as usize;
        let k = self.inc[i] as usize;
        self.inc[self.n + i * cap..self.n + i * cap + k].iter().any(|&e| {
            let b = &self.bonds[(e / 2) as usize];
            b.ids[2] == BOND_INTACT && (b.ids[0] as usize == j || b.ids[1] as usize == j)
        })
    }
}

/// γ_f of a sphere from its abrasion account: min(1, β C_w Σ ΔE_nm / V).
#[inline]
pub fn fracture_ratio(cp: &ConcreteParams, w: &Wear) -> f32 {
    (cp.gamma_factor * (w.abrasion[0] - w.abrasion[1])).clamp(0.0, 1.0)
}

/// One bond: linear normal spring on the stretch d − L0 and an incremental shear spring, the
/// tensile (and optional Mohr–Coulomb shear) strength check with the weakened strengths
/// σ = (1 − γ_f) σ⁽⁰⁾, f_b = A (σ_a + σ_b)/2, and the trapezoid energy term like the
/// contacts'. Arms: half the distance. A foundation bond is an isotropic spring k_n from the
/// sphere to its initial position, breaking when k_n |d| > A σ_a. A bond with an end at
/// γ_f = 1 breaks whatever its load (`BREAK_ABRADED`, checked first; MODEL.md §2): the f32
/// γ_f of [`fracture_ratio`] reaching 1.0, the same arithmetic as the shader's. Returns whether
/// it broke now.
#[allow(clippy::too_many_arguments)]
#[inline]
fn bond_force(
    bd: &mut Bond,
    o: &mut BondOut,
    p: &Params,
    cp: &ConcreteParams,
    spheres: &[Sphere],
    olds: &[SphereOld],
    wear: &[Wear],
    home: &[[f32; 8]],
    step: u64,
    prime: bool,
) -> bool {
    let foundation = bd.ids[1] == NO_PARTNER;
    *o = BondOut { tb: [0.0, 0.0, 0.0, foundation as u32 as f32], ..Default::default() };
    if bd.ids[2] != BOND_INTACT {
        return false;
    }
    let a = bd.ids[0] as usize;
    let sa = &spheres[a];
    // Displacement from home: (hi − hi₀) + (lo − lo₀), exact for small motion.
    let disp = |i: usize, s: &Sphere| -> Vec3 {
        let h = &home[i];
        (v3(s.pos_r) - Vec3::new(h[0], h[1], h[2])) + (v3(s.pos_lo) - Vec3::new(h[3], h[4], h[5]))
    };
    let ua = disp(a, sa);
    // Separation d = d₀ + e, with d₀ the rest separation and e = u_b − u_a.
    let (d0, e, vb, wb, ob_vel, ob_omega) = if foundation {
        (Vec3::ZERO, -ua, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO)
    } else {
        let j = bd.ids[1] as usize;
        let sb = &spheres[j];
        let ob = &olds[j];
        (v3(bd.anchor), disp(j, sb) - ua, v3(sb.vel_m), v3(sb.omega), v3(ob.vel), v3(ob.omega))
    };
    let d_vec = d0 + e;
    let dist = d_vec.length();
    let n = if dist > 0.0 { d_vec / dist } else { Vec3::Z };
    let l0 = bd.anchor[3];
    // d − L0 without cancellation: (|d|² − L0²)/(|d| + L0) = (e·e + 2 d₀·e)/(|d| + L0).
    let stretch = if foundation { dist } else { (e.dot(e) + 2.0 * d0.dot(e)) / (dist + l0) };
    let arm_a = 0.5 * dist * n;
    let arm_b = -0.5 * dist * n;
    let vr = (v3(sa.vel_m) + v3(sa.omega).cross(arm_a)) - (vb + wb.cross(arm_b));
    let oa = &olds[a];
    let (n_old, d_old) = (v3(bd.normal), bd.normal[3]);
    let vr_old = (v3(oa.vel) + v3(oa.omega).cross(0.5 * d_old * n_old))
        - (ob_vel + ob_omega.cross(-0.5 * d_old * n_old));
    let f_old = v3(bd.force);
    // Shear spring in the current tangent plane, rotated like a contact's.
    let mut xi = v3(bd.xi);
    let l2 = xi.length_squared();
    if l2 > 0.0 {
        xi -= xi.dot(n) * n;
        let l2n = xi.length_squared();
        if l2n > 0.0 {
            xi *= (l2 / l2n).sqrt();
        }
    }
    if !prime {
        let vt = vr - vr.dot(n) * n;
        xi += vt * p.dt;
    }
    if foundation {
        // A foundation bond is an isotropic spring k_n to the anchor (rest length 0): its
        // direction is the displacement itself, so no shear spring.
        xi = Vec3::ZERO;
    }
    let fn_tension = cp.kn * stretch; // > 0 pulls a towards b
    let fs = -cp.ks * xi;
    // Strength with the fracture ratios of both ends.
    let ga = fracture_ratio(cp, &wear[a]);
    let gb = if foundation { ga } else { fracture_ratio(cp, &wear[bd.ids[1] as usize]) };
    let fb = cp.area * 0.5 * ((1.0 - ga) + (1.0 - gb)) * cp.sigma0;
    let shear_limit = cp.cohesion * cp.area + cp.shear_mu * (-fn_tension).max(0.0);
    let mode = if ga >= 1.0 || gb >= 1.0 {
        BREAK_ABRADED
    } else if fn_tension > fb {
        BREAK_TENSION
    } else if cp.shear_on != 0 && fs.length() > shear_limit {
        BREAK_SHEAR
    } else {
        BREAK_NONE
    };
    let (force, elastic) = if mode == BREAK_NONE {
        (fn_tension * n + fs, 0.5 * cp.kn * stretch * stretch + 0.5 * cp.ks * xi.length_squared())
    } else {
        (Vec3::ZERO, 0.0)
    };
    let de = if prime { elastic } else { -0.5 * (f_old.dot(vr_old) + force.dot(vr)) * p.dt };
    let ta = arm_a.cross(force);
    let tb = arm_b.cross(-force);
    *o = BondOut {
        f_de: [force.x, force.y, force.z, de],
        ta_el: [ta.x, ta.y, ta.z, elastic],
        tb: [tb.x, tb.y, tb.z, foundation as u32 as f32],
    };
    bd.xi = [xi.x, xi.y, xi.z, stretch];
    bd.force = [force.x, force.y, force.z, 0.0];
    bd.normal = [n.x, n.y, n.z, dist];
    if mode != BREAK_NONE {
        bd.ids[2] = 0;
        bd.ids[3] = mode;
        bd.broken = [sa.pos_r[0], sa.pos_r[1], sa.pos_r[2], step as f32];
        return true;
    }
    false
}

/// The 27 cells around `cc` inside the grid, z outermost, then y, then x.
#[inline]
pub fn neighbour_cells(grid: &Grid, cc: [i32; 3]) -> impl Iterator<Item = usize> + '_ {
    (-1..=1i32).flat_map(move |dz| {
        (-1..=1i32).flat_map(move |dy| {
            (-1..=1i32).filter_map(move |dx| {
                let c = [cc[0] + dx, cc[1] + dy, cc[2] + dz];
                let inside = (0..3).all(|k| c[k] >= 0 && c[k] < grid.dims[k] as i32);
                inside.then(|| grid.index(c) as usize)
            })
        })
    })
}

/// Inputs of the pair pass shared by every pair of a range.
struct PairCtx<'a> {
    p: &'a Params,
    su: &'a SceneUniform,
    bonded: Bonded<'a>,
    spheres: &'a [Sphere],
    olds: &'a [SphereOld],
    prime: bool,
    /// Where each slot's partner half goes in `to` (only prefetched here; written by
    /// `BlockOut::scatter`).
    inc_pos: &'a [u32],
    to: &'a Scatter,
}

/// The own pairs of spheres `a..a + len` (slots `start[a]..start[a + len]`, at 0 in `hist`),
/// each evaluated once, the results of those in reach or remembering a contact into `out`
/// (cleared first; the others' are zero). Linear-law pairs go four at a time through
/// [`lanes::pairs4`] (the bits of [`pair_one`]); Hertz pairs and pairs left over at the end one
/// by one; bonded concrete neighbours have no result. Returns the overlap flag (lowest case
/// index).
/// Compiled a second time for AVX (VEX encodings of the same SSE operations, three-operand
/// forms: the same bits in fewer register copies), taken where the CPU has it.
#[allow(clippy::too_many_arguments)]
fn pair_range(
    c: &PairCtx<'_>,
    a: usize,
    len: usize,
    start: &[u32],
    nbr: &[u32],
    case: &[u32],
    hist: &mut [ContactHist],
    out: &mut BlockOut,
) -> Option<Flag> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512vl") && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512 F and VL (checked just above).
            return unsafe { pair_range_avx512(c, a, len, start, nbr, case, hist, out) };
        }
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above).
            return unsafe { pair_range_avx(c, a, len, start, nbr, case, hist, out) };
        }
    }
    pair_range_body(c, a, len, start, nbr, case, hist, out)
}

/// [`pair_range`] with AVX-512 VL: 32 vector registers and mask-register selects for the
/// same 128-bit operations.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,avx512f,avx512vl")]
#[allow(clippy::too_many_arguments)]
unsafe fn pair_range_avx512(
    c: &PairCtx<'_>,
    a: usize,
    len: usize,
    start: &[u32],
    nbr: &[u32],
    case: &[u32],
    hist: &mut [ContactHist],
    out: &mut BlockOut,
) -> Option<Flag> {
    pair_range_body(c, a, len, start, nbr, case, hist, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
unsafe fn pair_range_avx(
    c: &PairCtx<'_>,
    a: usize,
    len: usize,
    start: &[u32],
    nbr: &[u32],
    case: &[u32],
    hist: &mut [ContactHist],
    out: &mut BlockOut,
) -> Option<Flag> {
    pair_range_body(c, a, len, start, nbr, case, hist, out)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_range_body(
    c: &PairCtx<'_>,
    a: usize,
    len: usize,
    start: &[u32],
    nbr: &[u32],
    case: &[u32],
    hist: &mut [ContactHist],
    out: &mut BlockOut,
) -> Option<Flag> {
    let base = start[a] as usize;
    out.select(c, a, len, start, nbr, hist, base);
    let mut flag = None;
    let over = |i: usize| Some(Flag { kind: ERR_OVERLAP, sphere: case[i] });
    let mut quad = lanes::Quad { k: [0; 4], o: [0; 4], i: [0; 4], j: [0; 4], flags: [0.0; 4], pp: [&c.su.pairs[0]; 4] };
    let mut n = 0;
    for o in 0..out.slot.len() {
        let (k, i, flags) = (out.slot[o] as usize, out.owner[o] as usize, out.flags[o]);
        let j = nbr[k] as usize;
        let pp = &c.su.pairs[c.spheres[i].ids[1] as usize * MAX_MATERIALS + c.spheres[j].ids[1] as usize];
        if pp.model == MODEL_HERTZ {
            if pair_one(c, i, j, flags, pp, &mut hist[k - base], &mut out.out[o]) {
                flag = merge(flag, over(i));
            }
            continue;
        }
        (quad.k[n], quad.o[n], quad.i[n], quad.j[n], quad.flags[n], quad.pp[n]) = (k - base, o, i, j, flags, pp);
        n += 1;
        if n == 4 {
            n = 0;
            let m = lanes::pairs4(&quad, c.spheres, c.olds, hist, &mut out.out, c.p.dt, c.p.max_overlap_ratio, c.prime);
            for (l, &i) in quad.i.iter().enumerate() {
                if m & (1 << l) != 0 {
                    flag = merge(flag, over(i));
                }
            }
        }
    }
    for l in 0..n {
        let (k, o, i, j) = (quad.k[l], quad.o[l], quad.i[l], quad.j[l]);
        if pair_one(c, i, j, quad.flags[l], quad.pp[l], &mut hist[k], &mut out.out[o]) {
            flag = merge(flag, over(i));
        }
    }
    flag
}

/// The results of one block of owners in slot order, of the slots the pair code evaluates
/// (in reach or remembering a contact); every other slot's result is zero.
#[derive(Default)]
struct BlockOut {
    /// Results.
    out: Vec<PairOut>,
    /// Their slots (places in `nbr`), owners and abrasion flags.
    slot: Vec<u32>,
    owner: Vec<u32>,
    flags: Vec<f32>,
    /// Per owner of the block, the end of its results in `out`.
    end: Vec<u32>,
}

impl BlockOut {
    /// The slots of owners `a..a + len` that the pair code evaluates (`hist` at `base`): out of
    /// reach with no history is the first test of `pair_one` (~40 % of a settled bed's list:
    /// a zero result), bonded neighbours interact through the bond only. Branch-free
    /// (issue 11: the test went either way at random, a mispredicted branch per pair).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn select(
        &mut self,
        c: &PairCtx<'_>,
        a: usize,
        len: usize,
        start: &[u32],
        nbr: &[u32],
        hist: &[ContactHist],
        base: usize,
    ) {
        let slots = (start[a + len] - start[a]) as usize;
        self.slot.resize(slots, 0);
        self.owner.resize(slots, 0);
        self.flags.resize(slots, 0.0);
        self.end.clear();
        let mut n = 0;
        let k_end = start[a + len] as usize;
        for i in a..a + len {
            let si = &c.spheres[i];
            for k in start[i] as usize..start[i + 1] as usize {
                if k + PREFETCH_AHEAD < k_end {
                    prefetch_sphere(c.spheres, c.olds, nbr[k + PREFETCH_AHEAD] as usize);
                }
                c.to.prefetch(c.inc_pos[k] as usize);
                let j = nbr[k] as usize;
                let sj = &c.spheres[j];
                let flags = abrasion_flags(&c.bonded, i, si, j, sj);
                let d2 = separation_a(si, sj).length_squared();
                let cut = si.pos_r[3] + sj.pos_r[3];
                let idle = (d2 >= cut * cut) & (hist[k - base].xi_d[3] <= 0.0);
                self.slot[n] = k as u32;
                self.owner[n] = i as u32;
                self.flags[n] = flags.unwrap_or(0.0);
                n += (flags.is_some() & !idle) as usize;
            }
            self.end.push(n as u32);
        }
        self.slot.truncate(n);
        self.owner.truncate(n);
        self.flags.truncate(n);
        self.out.clear();
        self.out.resize(n, PairOut::default());
    }

    /// The partners' halves of the results, stamped `stamp`, each to its slot's place
    /// `inc_pos[k]` in the incoming order of `to`.
    #[inline(always)]
    fn scatter(&self, inc_pos: &[u32], stamp: u32, to: &Scatter) {
        for (o, &k) in self.out.iter().zip(&self.slot) {
            let v = PartnerOut {
                f_de: o.f_de,
                tj: [o.tj_on[0], o.tj_on[1], o.tj_on[2]],
                elastic: o.ti_el[3],
                tag: stamp << 3 | o.tj_on[3] as u32,
            };
            // SAFETY: `inc_pos` is a bijection of the slots onto the incoming places
            // (`CpuBackend::incoming`) and each slot belongs to one block of one job, so every
            // place is written at most once per pass, by one thread.
            unsafe { to.put(inc_pos[k as usize] as usize, v) };
        }
    }
}

/// How many listed pairs ahead `BlockOut::select` prefetches the partner sphere (issue 11: on
/// the 100k bed, 30 % of the pair pass's samples were the first read of a partner's `Sphere`,
/// a cache miss once the spheres outgrow the caches; 16 and 32 gave the same gain, 8 less).
const PREFETCH_AHEAD: usize = 16;

/// Ask for the cache line holding `p` (x86-64; nothing elsewhere). A hint: it reads and writes
/// nothing, so no result depends on it.
#[inline(always)]
fn prefetch_line<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes no memory, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch(p.cast::<i8>(), std::arch::x86_64::_MM_HINT_T0)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Ask for the two cache lines of `spheres[j]` (80 bytes, so it may straddle them) and the line
/// of `olds[j]`, which the pair code reads next.
#[inline(always)]
fn prefetch_sphere(spheres: &[Sphere], olds: &[SphereOld], j: usize) {
    if let (Some(s), Some(o)) = (spheres.get(j), olds.get(j)) {
        let p: *const Sphere = s;
        prefetch_line(p);
        prefetch_line(p.cast::<u8>().wrapping_add(64));
        prefetch_line(o as *const SphereOld);
    }
}

/// Stamps are below this (the tag's top 29 bits); the pass count starts over at 1 there.
const PASS_END: u32 = 1 << 29;

/// The partner's half of a pair result (CPU only, 36 bytes: the owner's torque stays with the
/// owner, the pass stamp and the abrasion flags share a word).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
struct PartnerOut {
    /// Force on the owner (xyz), N; w = energy the pair lost this step ΔE (both halves), J.
    f_de: [f32; 4],
    /// Torque on the partner about its centre, N m.
    tj: [f32; 3],
    /// Elastic energy of the contact, J.
    elastic: f32,
    /// Pair pass that wrote it << 3 | the flags of `PairOut::tj_on[3]` (bit 0 touching, bits
    /// 1 and 2 the abrasion accounts fed).
    tag: u32,
}
const _: () = assert!(std::mem::size_of::<PartnerOut>() == 36);

/// The pair results in incoming order, written from the pair pass's jobs at disjoint places
/// (each slot has its own place, `inc_pos`).
struct Scatter {
    ptr: *mut PartnerOut,
    len: usize,
}

// SAFETY: `Scatter::put` writes disjoint places from each job (see `BlockOut::scatter`); the
// array outlives the pass that holds the pointer.
unsafe impl Send for Scatter {}
unsafe impl Sync for Scatter {}

impl Scatter {
    fn new(v: &mut [PartnerOut]) -> Scatter {
        Scatter { ptr: v.as_mut_ptr(), len: v.len() }
    }

    /// Ask for the cache line of place `at`, which `put` will write later in the block (a hint,
    /// [`prefetch_line`]).
    #[inline(always)]
    fn prefetch(&self, at: usize) {
        if at < self.len {
            prefetch_line(self.ptr.wrapping_add(at));
        }
    }

    /// # Safety
    /// No other thread reads or writes place `at` during the pass.
    #[inline(always)]
    unsafe fn put(&self, at: usize, v: PartnerOut) {
        assert!(at < self.len);
        // SAFETY: in bounds (checked), no other access to this place (caller).
        unsafe { self.ptr.add(at).write(v) };
    }
}

/// Which sides' abrasion accounts a contact of i (owner) and j feeds (bit 1: owner, bit 2:
/// partner), as the f32 of `PairOut::tj_on[3]`; `None` for bonded neighbours (no contact).
#[inline(always)]
fn abrasion_flags(bonded: &Bonded<'_>, i: usize, si: &Sphere, j: usize, sj: &Sphere) -> Option<f32> {
    let concrete_i = si.ids[1] == bonded.cp.material;
    let concrete_j = sj.ids[1] == bonded.cp.material;
    if concrete_i && concrete_j && bonded.intact(i, j) {
        return None;
    }
    let feed = bonded.cp.concrete_feed != 0;
    Some(
        2.0 * (concrete_i && (!concrete_j || feed)) as u32 as f32
            + 4.0 * (concrete_j && (!concrete_i || feed)) as u32 as f32,
    )
}

/// One pair (owner i, partner j) into its history `h` and result `o`, in [`Vec3A`]
/// arithmetic (the bits of the [`Vec3`] code, see [`law`]). Returns whether the overlap
/// exceeds `max_overlap_ratio` of the smaller radius.
#[inline]
fn pair_one(
    c: &PairCtx<'_>,
    i: usize,
    j: usize,
    flags: f32,
    pp: &PairParams,
    h: &mut ContactHist,
    o: &mut PairOut,
) -> bool {
    let (p, prime) = (c.p, c.prime);
    let (si, sj) = (&c.spheres[i], &c.spheres[j]);
    let ri = si.pos_r[3];
    let d = separation_a(si, sj);
    let rj = sj.pos_r[3];
    let cut = ri + rj;
    let d2 = d.length_squared();
    if d2 >= cut * cut && h.xi_d[3] <= 0.0 {
        *o = PairOut::default();
        return false;
    }
    let dist = d2.sqrt();
    if dist <= 0.0 {
        *o = PairOut::default();
        return false;
    }
    let nrm = d / dist;
    let delta = cut - dist;
    let ai = (ri - 0.5 * delta) * nrm;
    let aj = -(rj - 0.5 * delta) * nrm;
    let vr = (a3(si.vel_m) + a3(si.omega).cross(ai)) - (a3(sj.vel_m) + a3(sj.omega).cross(aj));
    let d_old = h.xi_d[3];
    let vr_old = if d_old > 0.0 {
        let n_old = a3(h.normal);
        let (oi, oj) = (&c.olds[i], &c.olds[j]);
        (a3(oi.vel) + a3(oi.omega).cross((ri - 0.5 * d_old) * n_old))
            - (a3(oj.vel) + a3(oj.omega).cross(-(rj - 0.5 * d_old) * n_old))
    } else {
        Vec3A::ZERO
    };
    let (mi, mj) = (si.vel_m[3], sj.vel_m[3]);
    let m_eff = mi * mj / (mi + mj);
    let r_eff = ri * rj / (ri + rj);
    let r = law::contact(pp, delta, nrm, vr, vr_old, m_eff, r_eff, h, p.dt, prime);
    // Priming books the springs' initial energy, so Σ accounts − elastic is what the
    // contacts dissipated since t = 0.
    let de = if prime { r.elastic } else { r.d_energy };
    if r.touching {
        let ti = ai.cross(r.force);
        let tj = aj.cross(-r.force);
        *o = PairOut {
            f_de: [r.force.x, r.force.y, r.force.z, de],
            ti_el: [ti.x, ti.y, ti.z, r.elastic],
            tj_on: [tj.x, tj.y, tj.z, 1.0 + flags],
        };
        delta > p.max_overlap_ratio * ri.min(rj)
    } else {
        *o = PairOut { f_de: [0.0, 0.0, 0.0, de], tj_on: [0.0, 0.0, 0.0, flags], ..Default::default() };
        false
    }
}

/// The walls a sphere whose centre was `at_build` (hi part; w: radius) at the last rebuild may
/// touch before the next one: bit w unless wall w is static and its gap at `at_build` is below
/// −(skin + tol). Until the next rebuild the centre stays within skin/2 of `at_build` (plus its
/// low part, under an ulp: the rebuild test of `kick_drift_members`), and a wall's gap is a
/// distance, 1-Lipschitz in the centre, so a wall left out stays apart (gap ≤ −skin/2 + tol);
/// tol = 1e-5 of the largest coordinate involved covers the f32 rounding of both gaps. A moving
/// wall is always tested.
fn near_walls(p: &Params, su: &SceneUniform, at_build: [f32; 4]) -> u32 {
    let (c, r) = (v3(at_build), at_build[3]);
    let mut mask = 0u32;
    for (w, wall) in su.walls[..p.n_walls as usize].iter().enumerate() {
        let scale = [c, v3(wall.a), v3(wall.b), v3(wall.c)].iter().map(|v| v.abs().max_element()).fold(r.abs(), f32::max);
        let reach = p.skin + 1e-5 * scale;
        let moving = v3(wall.vel) != Vec3::ZERO;
        // A NaN gap (non-finite state, caught by gather_kick) keeps the wall.
        if moving || !(wall_gap(wall, c, Vec3::ZERO, r, 0.0).delta <= -reach) {
            mask |= 1 << w;
        }
    }
    mask
}

/// Wall contacts of one sphere, walls in index order (those of `near` and the live ones): its
/// force, torque, account share (½), elastic energy (all of it: the wall keeps no record) and
/// wall-contact count; the wall's ½ share into `wall_hist.energy`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_contacts(
    si: &Sphere,
    old: &SphereOld,
    i: usize,
    p: &Params,
    su: &SceneUniform,
    wall_hist: &mut [WallHist],
    live: &mut u32,
    near: u32,
    ft: &mut ForceTorque,
    en: &mut SphereEnergy,
    t_wall: f32,
    prime: bool,
) -> Option<Flag> {
    let xi = v3(si.pos_r);
    let ri = si.pos_r[3];
    let vi = a3(si.vel_m);
    let mi = si.vel_m[3];
    let wi = a3(si.omega);
    let row = si.ids[1] as usize * MAX_MATERIALS;
    let (mut f, mut t) = (Vec3A::ZERO, Vec3A::ZERO);
    let mut acc = en.acc;
    let mut elastic = 0.0f32;
    let mut n_wall = 0u32;
    let mut flag = None;
    let walls = if si.ids[2] != 0 { p.n_walls } else { 0 };
    // Walls in ascending order, as a loop over all of them: a wall out of the mask is apart
    // with no history, which that loop skips too.
    let mut bits = (near | *live) & ((1u64 << walls) - 1) as u32;
    while bits != 0 {
        let w = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let (wall, wh) = (&su.walls[w], &mut wall_hist[w]);
        let gap = wall_gap(wall, xi, v3(si.pos_lo), ri, t_wall);
        // Bit w of `*live` is `!(wh.xi_d[3] <= 0)`: the same test without the memory read.
        if gap.delta <= 0.0 && *live & (1 << w) == 0 {
            continue;
        }
        let mut h = ContactHist { xi_d: wh.xi_d, force: wh.force, normal: wh.normal };
        let gn = Vec3A::from(gap.n);
        let ai = (ri - 0.5 * gap.delta) * gn;
        let vw = a3(wall.vel);
        let vr = (vi + wi.cross(ai)) - vw;
        let vr_old = if h.xi_d[3] > 0.0 {
            (a3(old.vel) + a3(old.omega).cross((ri - 0.5 * h.xi_d[3]) * a3(h.normal))) - vw
        } else {
            Vec3A::ZERO
        };
        let pp = &su.pairs[row + wall.material as usize];
        let c = law::contact(pp, gap.delta, gn, vr, vr_old, mi, ri, &mut h, p.dt, prime);
        wh.xi_d = h.xi_d;
        wh.force = h.force;
        wh.normal = h.normal;
        let remembers = h.xi_d[3] > 0.0 || h.xi_d[3].is_nan();
        *live = (*live & !(1 << w)) | (remembers as u32) << w;
        let de = 0.5 * if prime { c.elastic } else { c.d_energy };
        kahan_add(&mut acc, de, p.one);
        let mut we = [wh.energy[0], wh.energy[1]];
        kahan_add(&mut we, de, p.one);
        wh.energy[0] = we[0];
        wh.energy[1] = we[1];
        if c.touching {
            f += c.force;
            t += ai.cross(c.force);
            elastic += c.elastic;
            n_wall += 1;
            if gap.delta > p.max_overlap_ratio * ri && flag.is_none() {
                flag = Some(Flag { kind: ERR_OVERLAP, sphere: i as u32 });
            }
        }
    }
    put3(&mut ft.force, f.into());
    put3(&mut ft.torque, t.into());
    en.acc = acc;
    en.elastic = elastic;
    en.contacts = n_wall << 16;
    flag
}

impl ExternalForces for CpuBackend {
    fn set_external(&mut self, ext: &[ForceTorque]) -> Result<()> {
        if ext.len() != self.bodies.len() {
            return Err(Error::Other(format!(
                "set_external: {} loads for {} bodies (one per body is needed)",
                ext.len(),
                self.bodies.len()
            )));
        }
        if self.ext_work.is_empty() {
            self.ext_work = vec![[0.0; 2]; ext.len()];
        }
        // `ext` speaks the case order; the arrays are in memory (cell) order.
        self.ext.clear();
        self.ext.extend(self.order.body_case.iter().map(|&c| ext[c as usize]));
        Ok(())
    }
    fn external_work(&mut self) -> Result<Vec<f64>> {
        let mut w = vec![0.0; self.bodies.len()];
        for (int, &a) in self.ext_work.iter().enumerate() {
            w[self.order.body_case[int] as usize] = kahan_value(a);
        }
        Ok(w)
    }
}

impl Backend for CpuBackend {
    fn kind(&self) -> &'static str {
        "cpu"
    }
    fn adapter(&self) -> String {
        format!("CPU reference path ({} threads)", self.threads)
    }
    fn advance(&mut self, n: u64) -> Result<()> {
        for _ in 0..n {
            self.step_once()?;
        }
        Ok(())
    }
    /// The state in case order.
    fn snapshot(&mut self) -> Result<Snapshot> {
        let (bc, sc) = (&self.order.body_case, &self.order.sphere_case);
        let (si, bi) = (&self.order.sphere_int, &inverse(bc));
        let th = self.threads;
        let mut bodies = unpermute_par(&self.bodies, 1, bi, th, PAR_MIN);
        for b in &mut bodies {
            b.members[0] = sc[b.members[0] as usize];
        }
        let case_of = |j: u32| if j == NO_PARTNER { j } else { sc[j as usize] };
        let mut bonds = self.bonds.clone();
        for b in &mut bonds {
            b.ids[0] = case_of(b.ids[0]);
            b.ids[1] = case_of(b.ids[1]);
        }
        let np = 2 * self.scene_uniform.n_passage as usize;
        Ok(Snapshot {
            step: self.step,
            bodies,
            spheres: unpermute_par(&self.spheres, 1, si, th, PAR_MIN),
            energy: unpermute_par(&self.energy, 1, si, th, PAR_MIN),
            wall_hist: unpermute_par(&self.wall_hist, self.params.n_walls as usize, si, th, PAR_MIN),
            passage: unpermute_par(&self.passage, np, bi, th, PAR_MIN),
            bonds,
            wear: unpermute_par(&self.wear, 1, si, th, PAR_MIN),
            rebuilds: self.rebuilds,
            max_contacts: self.max_contacts,
            max_neighbors: self.max_neighbors,
        })
    }
    /// The lists in the device layout (N × cap slots) and case order (partners by case index).
    fn contact_state(&mut self) -> Result<ContactState> {
        let sc = &self.order.sphere_case;
        let n = self.spheres.len();
        let cap = self.params.nbr_cap as usize;
        let mut st = ContactState {
            counts: vec![0; n],
            partners: vec![NO_PARTNER; n * cap],
            hist: vec![ContactHist::default(); n * cap],
        };
        for (i, &c) in sc.iter().enumerate() {
            let (c, own) = (c as usize, self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize);
            st.counts[c] = own.len() as u32;
            for (s, k) in own.enumerate() {
                st.partners[c * cap + s] = sc[self.nbr[k] as usize];
                st.hist[c * cap + s] = self.hist[k];
            }
        }
        Ok(st)
    }
    fn save_state(&mut self, e: &mut crate::checkpoint::Enc) -> Result<()> {
        CpuBackend::save_state(self, e);
        Ok(())
    }
    fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        CpuBackend::load_state(self, d)
    }
    fn timings(&self) -> Vec<(String, f64)> {
        self.timings.iter().map(|(k, v)| (k.to_string(), *v)).collect()
    }
}

/// Checkpoints ([`crate::checkpoint`]): every array the next step reads, in memory order, with
/// the order itself, the step counter, the rebuild flag and counters, the external loads and
/// their work account, and the per-pass timings. What the case fixes (parameters, grid,
/// offsets' layout) is rebuilt from the case.
impl CpuBackend {
    pub fn save_state(&self, e: &mut crate::checkpoint::Enc) {
        e.tag("dem.cpu");
        e.u64(self.step);
        e.pods(&self.bodies);
        e.pods(&self.offsets);
        e.pods(&self.spheres);
        e.pods(&self.body_ft);
        e.pods(&self.sphere_ft);
        e.pods(&self.sphere_old);
        e.pods(&self.nbr_start);
        e.pods(&self.nbr);
        e.pods(&self.hist);
        // The pair results are rewritten before they are read: not state (an empty array in
        // the place older checkpoints kept them).
        e.pods::<PairOut>(&[]);
        e.pods(&self.inc_start);
        e.pods(&self.inc);
        e.pods(&self.wall_hist);
        e.pods(&self.wall_live);
        e.pods(&self.energy);
        e.pods(&self.wear);
        e.pods(&self.bonds);
        e.pods(&self.bond_out);
        e.pods(&self.bond_inc);
        e.pods(&self.home);
        e.pods(&self.pos_at_build);
        e.pods(&self.passage);
        e.bool(self.force_rebuild);
        e.pods(&self.cell_start);
        e.pods(&self.sorted);
        e.u64(self.rebuilds);
        e.u32(self.max_contacts);
        e.u32(self.max_neighbors);
        e.pods(&self.order.sphere_case);
        e.pods(&self.order.sphere_int);
        e.pods(&self.order.body_case);
        e.opt_u64(self.order.sorted_at);
        e.opt_u64(self.order.every);
        e.f64s(&self.timings.iter().map(|t| t.1).collect::<Vec<f64>>());
        e.pods(&self.ext);
        e.pods(&self.ext_work);
    }

    /// Restore what [`Self::save_state`] wrote (into a backend built from the same case:
    /// array lengths fixed by the case are checked).
    pub fn load_state(&mut self, d: &mut crate::checkpoint::Dec) -> Result<()> {
        d.tag("dem.cpu")?;
        self.step = d.u64()?;
        d.pods_into(&mut self.bodies, "bodies")?;
        d.pods_into(&mut self.offsets, "offsets")?;
        d.pods_into(&mut self.spheres, "spheres")?;
        d.pods_into(&mut self.body_ft, "body_ft")?;
        d.pods_into(&mut self.sphere_ft, "sphere_ft")?;
        d.pods_into(&mut self.sphere_old, "sphere_old")?;
        d.pods_into(&mut self.nbr_start, "nbr_start")?;
        self.nbr = d.pods()?;
        self.hist = d.pods()?;
        let _: Vec<PairOut> = d.pods()?;
        d.pods_into(&mut self.inc_start, "inc_start")?;
        self.inc = d.pods()?;
        if self.inc.len() != self.nbr.len() {
            return Err(d.corrupt(format!("{} incoming entries for {} listed pairs", self.inc.len(), self.nbr.len())));
        }
        self.pair_in = vec![PartnerOut::default(); self.nbr.len()];
        self.inc_pos = vec![u32::MAX; self.inc.len()];
        for (place, &k) in self.inc.iter().enumerate() {
            match self.inc_pos.get_mut(k as usize) {
                Some(p) if *p == u32::MAX => *p = place as u32,
                _ => return Err(d.corrupt(format!("incoming list names slot {k} twice or out of range"))),
            }
        }
        d.pods_into(&mut self.wall_hist, "wall_hist")?;
        d.pods_into(&mut self.wall_live, "wall_live")?;
        d.pods_into(&mut self.energy, "energy")?;
        d.pods_into(&mut self.wear, "wear")?;
        d.pods_into(&mut self.bonds, "bonds")?;
        d.pods_into(&mut self.bond_out, "bond_out")?;
        d.pods_into(&mut self.bond_inc, "bond_inc")?;
        d.pods_into(&mut self.home, "home")?;
        d.pods_into(&mut self.pos_at_build, "pos_at_build")?;
        let (p, su) = (&self.params, &self.scene_uniform);
        self.wall_near = self.pos_at_build.iter().map(|&x| near_walls(p, su, x)).collect();
        d.pods_into(&mut self.passage, "passage")?;
        self.force_rebuild = d.bool()?;
        // ids.w follows the bodies' states (`super::entry`), whatever the spheres array held.
        super::entry::mark_pending(&self.bodies, &mut self.spheres);
        self.next_due = super::entry::next_due(&self.bodies);
        d.pods_into(&mut self.cell_start, "cell_start")?;
        d.pods_into(&mut self.sorted, "sorted")?;
        self.rebuilds = d.u64()?;
        self.max_contacts = d.u32()?;
        self.max_neighbors = d.u32()?;
        d.pods_into(&mut self.order.sphere_case, "order.sphere_case")?;
        d.pods_into(&mut self.order.sphere_int, "order.sphere_int")?;
        d.pods_into(&mut self.order.body_case, "order.body_case")?;
        self.order.sorted_at = d.opt_u64()?;
        self.order.every = d.opt_u64()?;
        let t = d.f64s()?;
        if t.len() != self.timings.len() {
            return Err(d.corrupt(format!("{} pass timings where the CPU backend has {}", t.len(), self.timings.len())));
        }
        for (slot, v) in self.timings.iter_mut().zip(t) {
            slot.1 = v;
        }
        self.ext = d.pods()?;
        self.ext_work = d.pods()?;
        Ok(())
    }
}

#[cfg(test)]
mod lane_tests {
    //! The four-lane pair kernel against the scalar pair code, bit for bit.
    use super::*;
    use bytemuck::Zeroable;

    /// xorshift64*: a fixed, reproducible stream in [0, 1).
    pub(super) struct Rng(pub(super) u64);
    impl Rng {
        pub(super) fn f(&mut self) -> f32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
        }
        fn s(&mut self) -> f32 {
            2.0 * self.f() - 1.0
        }
    }

    fn bits<T: bytemuck::Pod>(x: &T) -> Vec<u8> {
        bytemuck::bytes_of(x).to_vec()
    }

    /// Random pairs around contact (apart, touching, deep), with and without history (fresh,
    /// remembered, remembered while apart = separation step), sticking and slipping, four laws
    /// mixed in one quad (γ_n and restitution damping, clipped or not, k_t = 0), primed or not:
    /// every lane of `lanes::pairs4` must give the bits of `pair_one` and the same overlap flag,
    /// and so must `pair_range` (the pass's entry, with its AVX / AVX-512 builds) on them.
    #[test]
    fn lanes_give_the_bits_of_the_scalar_pair_code() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut su = SceneUniform::zeroed();
        let laws = [
            (DAMP_GAMMA, 0u32, 2e5f32, 5.7e4f32),
            (DAMP_RESTITUTION, 1, 3e4, 1e4),
            (DAMP_GAMMA, 1, 1e5, 0.0),
            (DAMP_RESTITUTION, 0, 5e5, 2e5),
        ];
        for (m, &(damping, clip, kn, kt)) in laws.iter().enumerate() {
            su.pairs[m] = PairParams {
                model: MODEL_LINEAR,
                damping,
                clip,
                kn,
                kt,
                damp: 300.0 * (m as f32 + 0.5) / 4.0,
                tdamp: 0.5,
                friction: 0.3 + 0.1 * m as f32,
                ..Default::default()
            };
        }
        let p = Params { dt: 1e-4, max_overlap_ratio: 0.02, one: 1.0, ..Params::zeroed() };
        let cp = ConcreteParams { material: u32::MAX, ..ConcreteParams::zeroed() };
        let (mut cases, mut seen) = (0, [0usize; 4]);
        for round in 0..4000 {
            let prime = round % 7 == 0;
            // Lane l: owner 2l, partner 2l + 1.
            let mut spheres = vec![Sphere::zeroed(); 8];
            let mut olds = vec![SphereOld::zeroed(); 8];
            let mut hist = vec![ContactHist::default(); 4];
            for l in 0..4 {
                let r = [0.5 + 0.1 * rng.f(), 0.5 + 0.1 * rng.f()];
                let gap = (r[0] + r[1]) * (1.0 + 0.03 * rng.s());
                let dir = Vec3::new(rng.s(), rng.s(), rng.s()).normalize_or(Vec3::X);
                let c = Vec3::new(10.0 * rng.s(), 10.0 * rng.s(), 10.0 * rng.s());
                for (s, (x, rad)) in [(c, r[0]), (c + gap * dir, r[1])].into_iter().enumerate() {
                    let sp = &mut spheres[2 * l + s];
                    sp.pos_r = [x.x, x.y, x.z, rad];
                    sp.pos_lo = [1e-7 * rng.s(), 1e-7 * rng.s(), 1e-7 * rng.s(), 0.0];
                    sp.vel_m = [rng.s(), rng.s(), rng.s(), 0.5 + rng.f()];
                    sp.omega = [2.0 * rng.s(), 2.0 * rng.s(), 2.0 * rng.s(), 0.0];
                    let o = &mut olds[2 * l + s];
                    o.vel = [rng.s(), rng.s(), rng.s(), 0.0];
                    o.omega = [rng.s(), rng.s(), rng.s(), 0.0];
                }
                if rng.f() < 0.7 {
                    // Remembered contact: δ_old > 0, a tangential spring (some of them long
                    // enough to slip), the last force and normal.
                    let xs = if rng.f() < 0.5 { 1e-2 } else { 1e-5 };
                    hist[l] = ContactHist {
                        xi_d: [xs * rng.s(), xs * rng.s(), xs * rng.s(), 0.01 * rng.f()],
                        force: [100.0 * rng.s(), 100.0 * rng.s(), 100.0 * rng.s(), 0.0],
                        normal: [dir.x, dir.y, dir.z, 0.0],
                    };
                }
            }
            let pp: [&PairParams; 4] =
                if round % 2 == 0 { [&su.pairs[0]; 4] } else { [0, 1, 2, 3].map(|l| &su.pairs[(l + round) % 4]) };
            // Partner materials that select the same laws in the pair table (owners: material 0).
            for l in 0..4 {
                spheres[2 * l + 1].ids[1] = if round % 2 == 0 { 0 } else { ((l + round) % 4) as u32 };
            }
            // Incoming places of the four slots (prefetched by `select`, written by no one here).
            let inc_pos: Vec<u32> = (0..4).collect();
            let mut scatter_to = vec![PartnerOut::default(); 4];
            let c = PairCtx {
                p: &p,
                su: &su,
                bonded: Bonded { cp: &cp, bonds: &[], inc: &[], n: 8 },
                spheres: &spheres,
                olds: &olds,
                prime,
                inc_pos: &inc_pos,
                to: &Scatter::new(&mut scatter_to),
            };
            let flags = [0.0, 2.0, 4.0, 6.0];
            let (mut h1, mut o1) = (hist.clone(), vec![PairOut::default(); 4]);
            let mut want = 0u32;
            for l in 0..4 {
                if pair_one(&c, 2 * l, 2 * l + 1, flags[l], pp[l], &mut h1[l], &mut o1[l]) {
                    want |= 1 << l;
                }
                // Which path the scalar code took: apart without history, separation, touching.
                let kind = if o1[l].tj_on[3] >= 1.0 {
                    2
                } else if hist[l].xi_d[3] > 0.0 {
                    1
                } else {
                    0
                };
                seen[kind] += 1;
                if kind == 2 {
                    // Slipping: the tangential force sits on the Coulomb limit μ F_n.
                    let n = Vec3::from_slice(&h1[l].normal[..3]);
                    let f = Vec3::from_slice(&o1[l].f_de[..3]);
                    let f_n = -f.dot(n);
                    let f_t = (f + f_n * n).length();
                    if f_n > 0.0 && (f_t - pp[l].friction * f_n).abs() <= 1e-3 * f_n {
                        seen[3] += 1;
                    }
                }
            }
            let q = lanes::Quad { k: [0, 1, 2, 3], o: [3, 2, 1, 0], i: [0, 2, 4, 6], j: [1, 3, 5, 7], flags, pp };
            let (mut h4, mut o4) = (hist.clone(), vec![PairOut::default(); 4]);
            let got = lanes::pairs4(&q, &spheres, &olds, &mut h4, &mut o4, p.dt, p.max_overlap_ratio, prime);
            for l in 0..4 {
                assert_eq!(bits(&h4[l]), bits(&h1[l]), "round {round} lane {l}: history differs");
                assert_eq!(bits(&o4[3 - l]), bits(&o1[l]), "round {round} lane {l}: result differs");
            }
            assert_eq!(got, want, "round {round}: overlap flags");
            // The same pairs as own lists (sphere 2l owns slot l) through `pair_range`, which
            // dispatches to its AVX / AVX-512 builds where the CPU has them: the bits of
            // `pair_one` (no concrete here, so abrasion flags 0).
            let start: Vec<u32> = (0..=8u32).map(|s| s.div_ceil(2)).collect();
            let (nbr, case): (Vec<u32>, Vec<u32>) = ((0..4).map(|l| 2 * l + 1).collect(), (0..8).collect());
            let (mut h0, mut o0) = (hist.clone(), vec![PairOut::default(); 4]);
            for l in 0..4 {
                pair_one(&c, 2 * l, 2 * l + 1, 0.0, pp[l], &mut h0[l], &mut o0[l]);
            }
            let (mut hr, mut bo) = (hist.clone(), BlockOut::default());
            let f = pair_range(&c, 0, 8, &start, &nbr, &case, &mut hr, &mut bo);
            assert_eq!(bo.end, [1, 1, 2, 2, 3, 3, 4, 4].map(|e| bo.slot.iter().filter(|&&k| k < e).count() as u32));
            // Slots the pass left out have a zero result.
            let or: Vec<PairOut> = (0..4u32)
                .map(|l| bo.slot.iter().position(|&k| k == l).map_or(PairOut::default(), |x| bo.out[x]))
                .collect();
            for l in 0..4 {
                assert_eq!(bits(&hr[l]), bits(&h0[l]), "round {round} slot {l}: pair_range history differs");
                assert_eq!(bits(&or[l]), bits(&o0[l]), "round {round} slot {l}: pair_range result differs");
            }
            assert_eq!(f.map(|f| f.sphere), (want != 0).then(|| 2 * want.trailing_zeros()), "round {round}: flag");
            cases += 4;
        }
        // Every path was exercised many times (the counts are of lanes, out of `cases`).
        assert!(seen.iter().all(|&n| n > 200), "paths seen {seen:?} of {cases}");
    }
}

#[cfg(test)]
mod split_tests {
    use super::*;

    /// The work split covers 0..n in order and balances the list rows plus the per-sphere
    /// term to within one sphere's work.
    #[test]
    fn list_split_balances_rows() {
        let n = 3 * PAR_MIN + 17;
        // rows of 0..9 entries, heavier in the first third
        let mut start = vec![0u32];
        for i in 0..n {
            let len = if i < n / 3 { 9 } else { (i % 4) as u32 };
            start.push(start[i] + len);
        }
        for (threads, per) in [(2, 1u64), (3, 2), (4, 0)] {
            let rs = ranges_by_list(&start, n, threads, per);
            assert_eq!(rs.len(), threads);
            assert_eq!(rs[0].0, 0);
            assert_eq!(rs.last().unwrap().1, n);
            assert!(rs.windows(2).all(|w| w[0].1 == w[1].0));
            let work = |(a, b): (usize, usize)| (start[b] - start[a]) as u64 + per * (b - a) as u64;
            let (lo, hi) = (rs.iter().map(|&r| work(r)).min().unwrap(), rs.iter().map(|&r| work(r)).max().unwrap());
            assert!(hi - lo <= 2 * (9 + per), "threads {threads}: {lo} .. {hi}");
        }
        assert_eq!(ranges_by_list(&start[..101], 100, 2, 1), vec![(0, 100)]);
    }
}

#[cfg(test)]
mod wall_mask_tests {
    use super::*;
    use bytemuck::Zeroable;

    /// A wall left out of [`near_walls`] stays apart while the centre moves up to skin/2 from
    /// where the mask was made (split positions with a low part, as the pass sees them), for
    /// planes, rectangles and boxes at coordinates from 1 to 1e4, skins from 1e-4 to 0.3 of the
    /// radius; a moving wall is always in. Walls near enough are in the mask too often (it is
    /// conservative), never too rarely.
    #[test]
    fn a_wall_left_out_of_the_mask_stays_apart_until_the_rebuild() {
        let mut rng = super::lane_tests::Rng(0x9e37_79b9_7f4a_7c15);
        let mut f = move || rng.f();
        let mut su = SceneUniform::zeroed();
        let mut p = Params::zeroed();
        let (mut left_out, mut kept) = (0u32, 0u32);
        for round in 0..4000 {
            let scale = 10f32.powi((round % 5) as i32);
            let r = 0.5 * scale * (0.01 + f());
            p.skin = r * [1e-4, 1e-2, 0.1, 0.3][round % 4];
            let c0 = Vec3::new(f(), f(), f()) * scale;
            let walls = [
                // a plane through a point near the centre
                WallGpu {
                    a: [c0.x + (f() - 0.5) * 4.0 * r, c0.y, c0.z, 0.0],
                    b: [1.0, 0.0, 0.0, 0.0],
                    kind: WALL_PLANE,
                    ..WallGpu::zeroed()
                },
                WallGpu {
                    a: [c0.x, c0.y + (f() - 0.5) * 3.0 * r, c0.z + (f() - 0.5) * 3.0 * r, 0.0],
                    b: [0.0, r, 0.0, 0.0],
                    c: [0.0, 0.0, r, 0.0],
                    kind: WALL_RECT,
                    ..WallGpu::zeroed()
                },
                WallGpu {
                    a: [c0.x + r * (0.5 + f()), c0.y - r, c0.z - r, 0.0],
                    b: [c0.x + r * (2.0 + f()), c0.y + r, c0.z + r, 0.0],
                    kind: WALL_BOX,
                    ..WallGpu::zeroed()
                },
                WallGpu {
                    a: [c0.x + 10.0 * r, c0.y, c0.z, 0.0],
                    b: [-1.0, 0.0, 0.0, 0.0],
                    vel: [1.0, 0.0, 0.0, 0.0],
                    kind: WALL_PLANE,
                    ..WallGpu::zeroed()
                },
            ];
            su.walls[..4].copy_from_slice(&walls);
            p.n_walls = 4;
            let mask = near_walls(&p, &su, [c0.x, c0.y, c0.z, r]);
            assert!(mask & 8 != 0, "a moving wall is always tested");
            for (w, wall) in walls[..3].iter().enumerate() {
                if mask & (1 << w) != 0 {
                    kept += 1;
                    continue;
                }
                left_out += 1;
                for _ in 0..8 {
                    // a displacement of length ≤ skin/2 (the rebuild test), the hi/lo split of
                    // the moved centre
                    let dir = Vec3::new(f() - 0.5, f() - 0.5, f() - 0.5).normalize_or_zero();
                    let x = c0 + dir * (0.5 * p.skin * f());
                    let lo = Vec3::new(f() - 0.5, f() - 0.5, f() - 0.5) * (x.abs().max_element() * f32::EPSILON * 0.5);
                    let gap = wall_gap(wall, x, lo, r, 0.0);
                    assert!(gap.delta <= 0.0, "round {round}, wall {w}: gap {} after a move inside skin/2", gap.delta);
                }
            }
        }
        // Both outcomes are common, so the test exercised the bound.
        assert!(left_out > 1000 && kept > 1000, "left out {left_out}, kept {kept}");
    }
}
