//! The CPU backend's memory order of bodies and spheres: bodies sorted along a Z-order
//! (Morton) curve of their grid cells, each body's member spheres kept contiguous and in their
//! case order, so spheres that touch sit near each other in memory (issue 11: the gather's
//! first read of a partner's pair entry through the incoming list took 17 % of a 10k-bed run
//! in case order, and the cost per sphere-step grew 1.8× from 10k to 100k spheres).
//!
//! The order is internal: snapshots, contact states, errors and every input (`set_wear`) speak
//! case indices, and the arithmetic does not see it. A pair's owner is the sphere with the
//! lower *case* index, each own list visits cells z, y, x and within a cell the spheres in case
//! order, and each incoming list is in ascending case order of its owners: every sum is taken
//! in the same order as with no sorting, so a sorted run has the same bits as an unsorted one
//! (and as any other thread count).

use super::setup::Grid;
use super::types::{Body, BODY_REMOVED};

/// Steps between two re-sorts; a re-sort happens at the first neighbour-list rebuild that
/// many steps after the last (LAMMPS' `atom_modify sort 1000`). The first sort is at t = 0.
pub const SORT_EVERY: u64 = 1000;

/// Internal ↔ case indices of spheres and bodies.
#[derive(Clone, Debug)]
pub struct Order {
    /// Case index of each internal sphere.
    pub sphere_case: Vec<u32>,
    /// Internal index of each case sphere.
    pub sphere_int: Vec<u32>,
    /// Case index of each internal body.
    pub body_case: Vec<u32>,
    /// Step of the last sort (`None`: never sorted).
    pub sorted_at: Option<u64>,
    /// Steps between sorts ([`SORT_EVERY`]); `None`: keep the case order (tests).
    pub every: Option<u64>,
}

/// A new order: for each new position, the old internal index it takes its row from.
pub struct Moves {
    pub bodies: Vec<u32>,
    pub spheres: Vec<u32>,
    /// New internal index of each old internal sphere.
    pub sphere_new: Vec<u32>,
}

impl Order {
    /// The case order (identity), re-sorted every `every` steps from the first rebuild on.
    pub fn identity(n_bodies: usize, n_spheres: usize, every: Option<u64>) -> Order {
        let id = |n: usize| (0..n as u32).collect::<Vec<u32>>();
        Order { sphere_case: id(n_spheres), sphere_int: id(n_spheres), body_case: id(n_bodies), sorted_at: None, every }
    }

    /// Whether the rebuild at `step` re-sorts.
    pub fn due(&self, step: u64) -> bool {
        self.every.is_some_and(|e| self.sorted_at.is_none_or(|s| step >= s.saturating_add(e)))
    }

    /// The Z-order of the bodies' cells (bodies that left go last; ties in case order), and
    /// the index maps updated to it.
    pub fn sort(&mut self, bodies: &[Body], grid: &Grid, step: u64) -> Moves {
        let key = |k: usize| -> (u64, u32) {
            let b = &bodies[k];
            let m = if b.members[2] == BODY_REMOVED {
                u64::MAX
            } else {
                morton(grid.coords([b.pos_mass[0], b.pos_mass[1], b.pos_mass[2]]))
            };
            (m, self.body_case[k])
        };
        let mut new_bodies: Vec<u32> = (0..bodies.len() as u32).collect();
        new_bodies.sort_unstable_by_key(|&k| key(k as usize));
        let n = self.sphere_case.len();
        let mut spheres = Vec::with_capacity(n);
        for &k in &new_bodies {
            let b = &bodies[k as usize];
            spheres.extend(b.members[0]..b.members[0] + b.members[1]);
        }
        debug_assert_eq!(spheres.len(), n, "the bodies' member ranges cover the spheres");
        let mut sphere_new = vec![0u32; n];
        for (new, &old) in spheres.iter().enumerate() {
            sphere_new[old as usize] = new as u32;
        }
        self.body_case = new_bodies.iter().map(|&k| self.body_case[k as usize]).collect();
        self.sphere_case = spheres.iter().map(|&k| self.sphere_case[k as usize]).collect();
        for (int, &case) in self.sphere_case.iter().enumerate() {
            self.sphere_int[case as usize] = int as u32;
        }
        self.sorted_at = Some(step);
        Moves { bodies: new_bodies, spheres, sphere_new }
    }
}

/// Interleaved bits of the cell coordinates (x lowest): cells close in space are close on the
/// curve at every scale.
fn morton(c: [i32; 3]) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut x = (v as u64) & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    spread(c[0] as u32) | spread(c[1] as u32) << 1 | spread(c[2] as u32) << 2
}

/// `rows` re-ordered: new row r is old row `from[r]`, `stride` entries per row.
pub fn permute<T: Copy>(rows: &[T], stride: usize, from: &[u32]) -> Vec<T> {
    let mut out = Vec::with_capacity(rows.len());
    for &k in from {
        out.extend_from_slice(&rows[k as usize * stride..(k as usize + 1) * stride]);
    }
    out
}

/// Packed lists (row r is `items[start[r]..start[r + 1]]`) re-ordered like [`permute`]: the
/// new starts and items.
pub fn permute_lists<T: Copy>(start: &[u32], items: &[T], from: &[u32]) -> (Vec<u32>, Vec<T>) {
    let mut new_start = Vec::with_capacity(start.len());
    let mut out = Vec::with_capacity(items.len());
    new_start.push(0);
    for &k in from {
        out.extend_from_slice(&items[start[k as usize] as usize..start[k as usize + 1] as usize]);
        new_start.push(out.len() as u32);
    }
    (new_start, out)
}

/// Case index → internal index, from the internal → case map `case`.
pub fn inverse(case: &[u32]) -> Vec<u32> {
    let mut int = vec![0u32; case.len()];
    for (i, &c) in case.iter().enumerate() {
        int[c as usize] = i as u32;
    }
    int
}

/// The inverse of [`permute`] for case order as a gather: case row c ← internal row `int[c]`
/// (`int` = [`inverse`] of the internal → case map), in contiguous pieces of case rows on up
/// to `threads` threads of the CPU pool (from `min_rows` rows; a copy, so the same rows for
/// any thread count). A snapshot of a 10k bed copies ~5 MB this way every series row (issue
/// 11: the serial scatter was ~10 % of a 2-thread `cdema run`).
pub(crate) fn unpermute_par<T: Copy + Send + Sync>(
    rows: &[T],
    stride: usize,
    int: &[u32],
    threads: usize,
    min_rows: usize,
) -> Vec<T> {
    let n = int.len();
    assert_eq!(rows.len(), n * stride, "unpermute_par: rows of another length");
    debug_assert!(is_permutation(int), "unpermute_par: `int` is not a permutation");
    let mut out: Vec<T> = Vec::with_capacity(rows.len());
    if rows.is_empty() {
        return out;
    }
    // each piece writes (and first touches) its own case rows: no serial zero fill first
    let gather = |c0: usize, piece: &mut [std::mem::MaybeUninit<T>]| {
        for (dst, &i) in piece.chunks_exact_mut(stride).zip(&int[c0..]) {
            for (d, &v) in dst.iter_mut().zip(&rows[i as usize * stride..(i as usize + 1) * stride]) {
                d.write(v);
            }
        }
    };
    let t = if n < min_rows { 1 } else { threads.max(1).min(n) };
    let spare = &mut out.spare_capacity_mut()[..rows.len()];
    if t == 1 {
        gather(0, spare);
    } else {
        let chunk = n.div_ceil(t);
        let gather = &gather;
        let jobs: Vec<_> = spare.chunks_mut(chunk * stride).enumerate().map(|(k, piece)| move || gather(k * chunk, piece)).collect();
        crate::pool::run_jobs_hot(jobs);
    }
    // SAFETY: `int` is a permutation of 0..n (the inverse of the case map), so the pieces
    // wrote every one of the n·stride entries above.
    unsafe { out.set_len(rows.len()) };
    out
}

fn is_permutation(int: &[u32]) -> bool {
    let mut seen = vec![false; int.len()];
    int.iter().all(|&i| (i as usize) < seen.len() && !std::mem::replace(&mut seen[i as usize], true))
}

/// The inverse of [`permute`] for case order as a scatter: new row `int` of `rows` goes to row
/// `case[int]` (the reference [`unpermute_par`] is tested against).
#[cfg(test)]
pub fn unpermute<T: Copy + Default>(rows: &[T], stride: usize, case: &[u32]) -> Vec<T> {
    let mut out = vec![T::default(); rows.len()];
    for (int, &c) in case.iter().enumerate() {
        out[c as usize * stride..(c as usize + 1) * stride].copy_from_slice(&rows[int * stride..(int + 1) * stride]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Backend;
    use crate::dem::cpu::CpuBackend;

    /// The memory order is invisible: the bundled clump case (feeds, multi-sphere bodies,
    /// many rebuilds) and the concrete case (bonds, wear) give the same bits, snapshots and
    /// contact lists, sorted (at t = 0 and again after step 1000) and in case order. The
    /// reference is the same backend without sorting, so any slip in the permutation, the
    /// renaming or the summation order shows.
    #[test]
    fn sorted_runs_have_the_bits_of_unsorted_ones() {
        fn bits<T: bytemuck::Pod>(v: &[T]) -> Vec<u8> {
            bytemuck::cast_slice(v).to_vec()
        }
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
        for (name, steps) in [("gravel_box.json", 1300), ("concrete_rain.json", 1300)] {
            let scene = crate::case::load(&dir.join(name)).unwrap();
            let mut sorted = CpuBackend::new(&scene, 2).unwrap();
            let mut plain = CpuBackend::with_order(&scene, 2, None).unwrap();
            assert!(
                sorted.order().sphere_case.iter().enumerate().any(|(i, &c)| i as u32 != c),
                "{name}: no permutation"
            );
            sorted.advance(steps).unwrap();
            plain.advance(steps).unwrap();
            assert!(sorted.order().sorted_at.unwrap() >= SORT_EVERY, "{name}: no re-sort in {steps} steps");
            let (a, b) = (sorted.snapshot().unwrap(), plain.snapshot().unwrap());
            assert_eq!(bits(&a.bodies), bits(&b.bodies), "{name}: bodies");
            assert_eq!(bits(&a.spheres), bits(&b.spheres), "{name}: spheres");
            assert_eq!(bits(&a.energy), bits(&b.energy), "{name}: energy");
            assert_eq!(bits(&a.wall_hist), bits(&b.wall_hist), "{name}: wall histories");
            assert_eq!(a.passage, b.passage, "{name}: passages");
            assert_eq!(bits(&a.bonds), bits(&b.bonds), "{name}: bonds");
            assert_eq!(bits(&a.wear), bits(&b.wear), "{name}: wear");
            assert_eq!((a.rebuilds, a.max_contacts, a.max_neighbors), (b.rebuilds, b.max_contacts, b.max_neighbors));
            let (a, b) = (sorted.contact_state().unwrap(), plain.contact_state().unwrap());
            assert_eq!(a.counts, b.counts, "{name}: list lengths");
            assert_eq!(a.partners, b.partners, "{name}: partners");
            assert_eq!(bits(&a.hist), bits(&b.hist), "{name}: histories");
        }
    }

    #[test]
    fn morton_interleaves_the_bits() {
        assert_eq!(morton([1, 0, 0]), 1);
        assert_eq!(morton([0, 1, 0]), 2);
        assert_eq!(morton([0, 0, 1]), 4);
        assert_eq!(morton([3, 3, 3]), 63);
        // Bit 20 of each coordinate lands at 60, 61, 62.
        assert_eq!(morton([1 << 20, 1 << 20, 1 << 20]), 7 << 60);
    }

    #[test]
    fn unpermute_inverts_permute() {
        let rows: Vec<u32> = (0..12).collect();
        let from = [2u32, 0, 3, 1];
        let p = permute(&rows, 3, &from);
        assert_eq!(p, vec![6, 7, 8, 0, 1, 2, 9, 10, 11, 3, 4, 5]);
        assert_eq!(unpermute(&p, 3, &from), rows);
        let int = inverse(&from);
        assert_eq!(int, vec![1, 3, 0, 2]);
        for threads in 1..=3 {
            assert_eq!(unpermute_par(&p, 3, &int, threads, 1), rows, "threads {threads}");
        }
        assert_eq!(unpermute_par::<u32>(&[], 3, &[], 2, 1), Vec::<u32>::new());
    }

    #[test]
    fn packed_lists_move_whole_rows() {
        // Rows [10], [], [20, 21], [30].
        let (start, items) = ([0u32, 1, 1, 3, 4], [10u32, 20, 21, 30]);
        let (s, v) = permute_lists(&start, &items, &[2, 3, 1, 0]);
        assert_eq!(s, vec![0, 2, 3, 3, 4]);
        assert_eq!(v, vec![20, 21, 30, 10]);
    }
}
