//! Variable-coefficient pressure Poisson solver: conjugate gradients preconditioned by one
//! geometric multigrid V-cycle (CPU reference; `shaders/fluid/mg.wgsl` is its twin).
//!
//! Operator (cell-centred, integral form, symmetric positive semi-definite):
//! `(A p)_c = Σ_f w_f (p_c − p_nb(f))` over the cell's faces, with `w_f = 1/ρ_f` on open faces,
//! 0 on walls and blocked faces, and `2 w_f p_c` for a Dirichlet (p = 0) boundary face. The
//! caller scales the right-hand side (`b = −(h/Δt) Σ_out u*`). Without Dirichlet faces `A` is
//! singular (constants); then `b` and every preconditioned residual are made mean-free.
//!
//! Levels: an axis is coarsened by 2 while its extent is ≥ 4 (a periodic one only while the
//! coarse extent stays even; a 1-cell periodic axis stays; an odd one only on levels of more
//! than [`ODD_MIN_CELLS`] cells). An odd extent n coarsens to
//! ⌈n/2⌉ cells, the last of which covers the one last fine cell (an axis that stopped at an odd
//! extent left every finer level to the coarsest solve: a 53 × 53 × 85 grid had one level and
//! ran 10× slower per step than 54 × 54 × 86). Coarse face weights: the sum of the fine faces
//! the coarse face covers, times h_fine over the distance of the two coarse centres it joins
//! (½ between cells of two fine cells, ⅔ next to the single last cell; at a boundary face over
//! twice the half-width of its cell: ½, or 1 for the single cell) when the face-normal axis was
//! coarsened (transmissibility = β·area/distance). Prolongation is cell-centred (bi/tri)linear
//! (weights ¾, ¼ per coarsened axis; constant next to a wall and in the single last cell),
//! restriction its transpose, so the V-cycle is a symmetric operator. Smoother: red-black
//! Gauss-Seidel, pre red→black, post black→red (`nu` sweeps each); coarsest level:
//! `coarse_sweeps` symmetric sweeps. Every loop runs in a fixed order: the result is
//! deterministic. The two half sweeps of a pair run in one pass over the planes
//! (`Level::gs_pair`, the second colour one plane behind), and the prolongation separably
//! (x, then y per coarse plane, then z): both with the arithmetic of the plain loops, so the
//! same bits with less memory traffic.
//!
//! Threads ([`Multigrid::set_threads`]): smoothing, residual, A x, restriction and
//! prolongation split their output into z-slabs; a colour's half sweep reads only cells of the
//! other colour, which it does not change, so the slabs sweep the one array at once (the
//! neighbour slabs' planes read in place, no copies) and the result is the serial one (an odd
//! periodic z extent keeps one slab). PCG
//! vector updates split by index; the dot products and mean sums are chunked
//! ([`super::par::sum_chunked`]): the same bits for any thread count.

use super::par;

/// One multigrid level.
#[derive(Clone, Debug)]
pub struct Level {
    pub n: [usize; 3],
    /// Face weights per axis (extent n[a] + 1 along axis a), boundary faces included.
    pub w: [Vec<f64>; 3],
    /// Diagonal of A.
    pub diag: Vec<f64>,
    pub periodic: [bool; 3],
    /// Dirichlet (p = 0) boundary per axis and side.
    pub dirichlet: [[bool; 2]; 3],
    /// Whether this level's axis was halved to get the next coarser level.
    pub coarsen: [bool; 3],
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    /// Threads the loops of this level use.
    threads: usize,
}

/// Statistics of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    pub iterations: u32,
    /// ‖b − A p‖₂ / ‖b‖₂ at exit (0 when b = 0).
    pub residual: f64,
    pub converged: bool,
}

fn cells(n: [usize; 3]) -> usize {
    n[0] * n[1] * n[2]
}

fn face_dims(n: [usize; 3], a: usize) -> [usize; 3] {
    let mut d = n;
    d[a] += 1;
    d
}

#[inline(always)]
fn fidx(d: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    (k * d[1] + j) * d[0] + i
}

impl Level {
    /// A level with zero weights.
    pub fn new(n: [usize; 3], periodic: [bool; 3], dirichlet: [[bool; 2]; 3]) -> Level {
        let nc = cells(n);
        let w = [0, 1, 2].map(|a| vec![0.0; cells(face_dims(n, a))]);
        // A periodic axis is halved only while the coarse extent stays even, so red-black
        // colouring stays valid across the wrap (the GPU smoother relies on it).
        let coarsen = coarsen_axes(n, periodic);
        Level {
            n,
            w,
            diag: vec![0.0; nc],
            periodic,
            dirichlet,
            coarsen,
            x: vec![0.0; nc],
            b: vec![0.0; nc],
            r: vec![0.0; nc],
            threads: 1,
        }
    }

    pub fn cells(&self) -> usize {
        cells(self.n)
    }

    /// Diagonal from the weights (after the weights changed), z-planes on the level's threads.
    pub fn update_diag(&mut self) {
        let n = self.n;
        let nxy = n[0] * n[1];
        let mut diag = std::mem::take(&mut self.diag);
        let this = &*self;
        par::for_units(&mut diag, nxy, self.threads, |k0, ds| {
            for (kk, plane) in ds.chunks_mut(nxy).enumerate() {
                let k = k0 + kk;
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        plane[j * n[0] + i] = this.diag_of([i, j, k]);
                    }
                }
            }
        });
        self.diag = diag;
    }

    /// A's diagonal at cell `c` from the weights.
    fn diag_of(&self, c: [usize; 3]) -> f64 {
        let n = self.n;
        let mut d = 0.0;
        for a in 0..3 {
            let fd = face_dims(n, a);
            for s in 0..2 {
                let mut t = c;
                t[a] += s;
                let f = t[a];
                let wv = self.w[a][fidx(fd, t[0], t[1], t[2])];
                let coupled = if self.periodic[a] { n[a] > 1 } else { f > 0 && f < n[a] };
                if coupled {
                    d += wv;
                } else if !self.periodic[a] && self.dirichlet[a][s] {
                    d += 2.0 * wv;
                }
            }
        }
        d
    }

    /// Whether all six neighbours of cell (i, j, k) are inside the level (no wrap, every face
    /// coupled): [`Level::offsum_inner`] applies.
    #[inline(always)]
    fn inner(&self, i: usize, j: usize, k: usize) -> bool {
        let n = self.n;
        i > 0 && j > 0 && k > 0 && i + 1 < n[0] && j + 1 < n[1] && k + 1 < n[2]
    }

    /// [`Level::offsum`] of an inner cell from its neighbours' values (x−, x+, y−, y+, z−, z+):
    /// the same terms in the same order, without the per-face bounds and wrap logic (the
    /// pressure solve is ~80 % of a water step; profile in the README).
    #[inline(always)]
    fn offsum_inner(&self, nb: [f64; 6], i: usize, j: usize, k: usize) -> f64 {
        let n = self.n;
        let fx = (k * n[1] + j) * (n[0] + 1) + i;
        let fy = (k * (n[1] + 1) + j) * n[0] + i;
        let fz = (k * n[1] + j) * n[0] + i;
        let mut s = 0.0;
        s += self.w[0][fx] * nb[0];
        s += self.w[0][fx + 1] * nb[1];
        s += self.w[1][fy] * nb[2];
        s += self.w[1][fy + n[0]] * nb[3];
        s += self.w[2][fz] * nb[4];
        s += self.w[2][fz + n[0] * n[1]] * nb[5];
        s
    }

    /// Σ_f w_f p_nb(f) for cell (i, j, k) over coupled faces.
    #[inline(always)]
    fn offsum(&self, p: &[f64], i: usize, j: usize, k: usize) -> f64 {
        self.offsum_with(|q| p[q], i, j, k)
    }

    /// [`Level::offsum`] with the values read through `p` (cell index → value).
    #[inline(always)]
    fn offsum_with(&self, p: impl Fn(usize) -> f64, i: usize, j: usize, k: usize) -> f64 {
        let n = self.n;
        if self.inner(i, j, k) {
            let (c, nx, nxy) = (fidx(n, i, j, k), n[0], n[0] * n[1]);
            return self.offsum_inner([p(c - 1), p(c + 1), p(c - nx), p(c + nx), p(c - nxy), p(c + nxy)], i, j, k);
        }
        let mut s = 0.0;
        let c = [i, j, k];
        for a in 0..3 {
            let na = n[a];
            let fd = face_dims(n, a);
            // low face (index c[a]) and high face (c[a] + 1)
            let lo_ok = c[a] > 0 || (self.periodic[a] && na > 1);
            let hi_ok = c[a] + 1 < na || (self.periodic[a] && na > 1);
            if lo_ok {
                let wl = self.w[a][fidx(fd, i, j, k)];
                let mut t = c;
                t[a] = if c[a] == 0 { na - 1 } else { c[a] - 1 };
                s += wl * p(fidx(n, t[0], t[1], t[2]));
            }
            if hi_ok {
                let mut tf = c;
                tf[a] += 1;
                let wh = self.w[a][fidx(fd, tf[0], tf[1], tf[2])];
                let mut t = c;
                t[a] = if c[a] + 1 == na { 0 } else { c[a] + 1 };
                s += wh * p(fidx(n, t[0], t[1], t[2]));
            }
        }
        s
    }

    /// y = A x (z-slabs on the level's threads).
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        let nxy = n[0] * n[1];
        par::for_units(y, nxy, self.threads, |k0, ys| {
            for (kk, plane) in ys.chunks_mut(nxy).enumerate() {
                let k = k0 + kk;
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let c = fidx(n, i, j, k);
                        plane[j * n[0] + i] = self.diag[c] * x[c] - self.offsum(x, i, j, k);
                    }
                }
            }
        });
    }

    /// y = A x and Σ xᵢyᵢ in one pass over the fixed [`par::CHUNK`] chunks (the sum as
    /// [`dot_par`]`(x, y)` gives it; each yᵢ as [`Level::apply`] gives it).
    pub fn apply_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        let n = self.n;
        let parts = par::chunks_mut2(y, &mut [], self.threads, |lo, yc, _| {
            let (mut i, mut j, mut k) = (lo % n[0], (lo / n[0]) % n[1], lo / (n[0] * n[1]));
            let mut s = 0.0;
            for (q, yv) in yc.iter_mut().enumerate() {
                let c = lo + q;
                *yv = self.diag[c] * x[c] - self.offsum(x, i, j, k);
                s += x[c] * *yv;
                i += 1;
                if i == n[0] {
                    i = 0;
                    j += 1;
                    if j == n[1] {
                        j = 0;
                        k += 1;
                    }
                }
            }
            s
        });
        par::add_in_order(parts)
    }

    /// The reference `gs_pair` is tested against (tests only): one Gauss-Seidel half sweep
    /// over the cells of `color` ((i+j+k) mod 2), in z-slabs on
    /// the level's threads, all on the one `x` ([`SweepX`]): a slab writes cells of `color` in
    /// its planes and reads the other colour, which no slab changes in this half sweep, in its
    /// planes and the two around it; within a plane it goes in the serial order. So the
    /// result is the serial one.
    #[cfg(test)]
    fn gs_color(&mut self, color: usize) {
        if self.odd_periodic_z() {
            self.gs_color_serial(color);
            return;
        }
        self.on_shared_x(|this, shared, slabs| {
            // SAFETY: see SweepX: a slab writes `color` in its planes and reads the other
            // colour, which no slab writes in this half sweep.
            let sweep = |k0: usize, k1: usize| (k0..k1).for_each(|k| unsafe { this.gs_plane(shared, color, k) });
            let sweep = &sweep;
            par::run_jobs(slabs.iter().map(|&(k0, k1)| move || sweep(k0, k1)).collect());
        });
    }

    /// An odd periodic z extent couples plane n−1 to plane 0 of the same colour: the sweeps
    /// keep the serial order (one slab).
    fn odd_periodic_z(&self) -> bool {
        self.periodic[2] && self.n[2] > 1 && self.n[2] % 2 == 1
    }

    /// `f(level, x shared by the slabs, the z-slabs of the level's threads)` with `x` taken out
    /// of the level for the call ([`SweepX`]).
    fn on_shared_x(&mut self, f: impl FnOnce(&Level, &SweepX, &[(usize, usize)])) {
        let threads = par::threads_for(self.cells(), self.threads);
        let slabs = par::ranges(self.n[2], threads);
        let mut x = std::mem::take(&mut self.x);
        let shared = SweepX { ptr: x.as_mut_ptr(), len: x.len() };
        f(self, &shared, &slabs);
        self.x = x;
    }

    /// `gs_color(first)` then `gs_color(second)` in one pass over the planes (issue 11: each
    /// plane's x, b, diag and weights come from memory once for both half sweeps, not twice):
    /// within a slab, `second` follows one plane behind `first` (plane k of `second` after
    /// plane k + 1 of `first`), so every cell reads what the two half sweeps in turn give it;
    /// the slab's first and last planes of `second`, which read the neighbouring slabs'
    /// `first` planes, follow in a second pass. The same bits as the two half sweeps.
    fn gs_pair(&mut self, first: usize, second: usize) {
        if self.odd_periodic_z() {
            self.gs_color_serial(first);
            self.gs_color_serial(second);
            return;
        }
        self.on_shared_x(|this, shared, slabs| {
            // SAFETY (in both passes): see SweepX and the doc above: a slab writes `first` in its
            // planes and `second` in its inner planes, then (second pass) `second` in its first
            // and last plane; what it reads there no other slab writes in that pass.
            let plane = |color: usize, k: usize| unsafe { this.gs_plane(shared, color, k) };
            let sweep = |k0: usize, k1: usize| {
                for k in k0..k1 {
                    plane(first, k);
                    if k >= k0 + 2 {
                        plane(second, k - 1);
                    }
                }
            };
            let edges = |k0: usize, k1: usize| {
                plane(second, k0);
                if k1 - 1 > k0 {
                    plane(second, k1 - 1);
                }
            };
            let (sweep, edges) = (&sweep, &edges);
            par::run_jobs(slabs.iter().map(|&(k0, k1)| move || sweep(k0, k1)).collect());
            par::run_jobs(slabs.iter().map(|&(k0, k1)| move || edges(k0, k1)).collect());
        });
    }

    /// The Gauss–Seidel update of the cells of `color` in plane k, in index order.
    ///
    /// # Safety
    /// No other thread writes plane k's cells of `color` or their neighbours of the other
    /// colour during the call.
    #[inline(always)]
    unsafe fn gs_plane(&self, shared: &SweepX, color: usize, k: usize) {
        let n = self.n;
        let get = |q: usize| unsafe { shared.get(q) };
        for j in 0..n[1] {
            let mut i = (color + j + k) % 2;
            while i < n[0] {
                let c = fidx(n, i, j, k);
                let d = self.diag[c];
                if d > 0.0 {
                    let v = (self.b[c] + self.offsum_with(get, i, j, k)) / d;
                    unsafe { shared.set(c, v) };
                }
                i += 2;
            }
        }
    }

    /// One half sweep of `color` in one pass in index order (a cell may read one updated this
    /// sweep): the sweeps of an odd periodic z extent.
    fn gs_color_serial(&mut self, color: usize) {
        let mut x = std::mem::take(&mut self.x);
        let shared = SweepX { ptr: x.as_mut_ptr(), len: x.len() };
        for k in 0..self.n[2] {
            // SAFETY: one thread, the planes in order.
            unsafe { self.gs_plane(&shared, color, k) };
        }
        self.x = x;
    }

    fn residual(&mut self) {
        let n = self.n;
        let nxy = n[0] * n[1];
        let mut r = std::mem::take(&mut self.r);
        let this = &*self;
        par::for_units(&mut r, nxy, self.threads, |k0, rs| {
            for (kk, plane) in rs.chunks_mut(nxy).enumerate() {
                let k = k0 + kk;
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let c = fidx(n, i, j, k);
                        plane[j * n[0] + i] = this.b[c] - (this.diag[c] * this.x[c] - this.offsum(&this.x, i, j, k));
                    }
                }
            }
        });
        self.r = r;
    }

    /// The next coarser level's weight of axis-`a` face `t`: the sum of this level's faces it
    /// covers, halved when axis `a` is coarsened.
    fn coarse_weight(&self, a: usize, t: [usize; 3]) -> f64 {
        let fd = face_dims(self.n, a);
        let scale = if self.coarsen[a] { coarse_face_scale(self.n[a], t[a], self.periodic[a]) } else { 1.0 };
        // fine index ranges per axis
        let rng = |b: usize| -> (usize, usize) {
            if b == a {
                let fi = if self.coarsen[b] { (2 * t[b]).min(self.n[b]) } else { t[b] };
                (fi, fi + 1)
            } else if self.coarsen[b] {
                (2 * t[b], (2 * t[b] + 2).min(self.n[b]))
            } else {
                (t[b], t[b] + 1)
            }
        };
        let (x0, x1) = rng(0);
        let (y0, y1) = rng(1);
        let (z0, z1) = rng(2);
        let mut s = 0.0;
        for fz in z0..z1 {
            for fy in y0..y1 {
                for fx in x0..x1 {
                    s += self.w[a][fidx(fd, fx, fy, fz)];
                }
            }
        }
        s * scale
    }

    fn coarse_dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| coarse_extent(self.n[a], self.coarsen[a]))
    }
}

/// A level of at most this many cells halves no odd axis: its coarsest solve (2·max(n)
/// symmetric sweeps) is cheap there, and the semi-coarsened small levels an odd axis would add
/// cost PCG iterations (`channel_short`, 200 × 12 × 16: halving 25 × 3 × 2 on down to
/// 2 × 3 × 2 took 47.6 iterations per solve against 38.9 with 25 × 3 × 2 the coarsest).
const ODD_MIN_CELLS: usize = 256;

/// Axes a level of extent `n` halves: ≥ 4; an odd one only on a level of more than
/// [`ODD_MIN_CELLS`] cells; on a periodic axis only while the coarse extent stays even (so
/// red-black colouring stays valid across the wrap).
fn coarsen_axes(n: [usize; 3], periodic: [bool; 3]) -> [bool; 3] {
    let big = cells(n) > ODD_MIN_CELLS;
    [0, 1, 2].map(|a| n[a] >= 4 && (big || n[a].is_multiple_of(2)) && (!periodic[a] || n[a].is_multiple_of(4)))
}

/// The coarse extent of an axis of `n` fine cells: ⌈n/2⌉ when halved (an odd n leaves a last
/// coarse cell of one fine cell).
fn coarse_extent(n: usize, coarsened: bool) -> usize {
    if coarsened { n.div_ceil(2) } else { n }
}

/// Fine cells in coarse cell `ci` of a halved axis of `nf` fine cells: 2, or 1 for the last
/// cell of an odd `nf`.
fn coarse_width(ci: usize, nf: usize) -> usize {
    if 2 * ci + 1 < nf { 2 } else { 1 }
}

/// h_fine / (distance of the coarse centres face `t` joins) on a halved axis of `nf` fine cells
/// (a boundary face: 1 / (2 × half-width) of its cell, as the Dirichlet term 2 w p reads it).
/// ½ wherever the cells hold two fine cells, so an even axis keeps the plain halving.
fn coarse_face_scale(nf: usize, t: usize, periodic: bool) -> f64 {
    if periodic {
        // n % 4 == 0: every coarse cell holds two fine cells, the wrap face included
        return 0.5;
    }
    let nc = nf.div_ceil(2);
    let wd = |c: usize| coarse_width(c, nf) as f64;
    match (t.checked_sub(1), (t < nc).then_some(t)) {
        (Some(l), Some(r)) => 2.0 / (wd(l) + wd(r)),
        (Some(c), None) | (None, Some(c)) => 1.0 / wd(c),
        (None, None) => 0.5,
    }
}

/// Cell extents of every level [`Multigrid::new`] builds for `n` (without allocating them).
pub fn level_extents(n: [usize; 3], periodic: [bool; 3]) -> Vec<[usize; 3]> {
    let mut out = vec![n];
    loop {
        let last = out[out.len() - 1];
        let c = coarsen_axes(last, periodic);
        if !c.iter().any(|&x| x) || cells(last) <= 8 {
            return out;
        }
        out.push([0, 1, 2].map(|a| coarse_extent(last[a], c[a])));
    }
}

/// A level's `x` shared by the z-slabs of the red-black sweeps ([`Level::gs_pair`]).
/// Each slab writes only cells of the sweep's colour in its own planes and reads only cells of
/// the other colour outside them (the 7-point neighbours of a cell; an odd periodic z extent,
/// whose wrap pairs cells of one colour, takes the serial sweep instead), so no cell is read and
/// written by two slabs at once: element accesses through the raw pointer never race, and no
/// reference to the whole array exists while the slabs run.
struct SweepX {
    ptr: *mut f64,
    len: usize,
}

// SAFETY: see the type's comment (disjoint writes, no read of a cell another slab writes).
unsafe impl Sync for SweepX {}

impl SweepX {
    /// # Safety
    /// `q < len`, and no other slab writes cell `q` in this half sweep.
    #[inline(always)]
    unsafe fn get(&self, q: usize) -> f64 {
        debug_assert!(q < self.len);
        unsafe { *self.ptr.add(q) }
    }

    /// # Safety
    /// `q < len`, `q` lies in the calling slab's planes and has the sweep's colour.
    #[inline(always)]
    unsafe fn set(&self, q: usize, v: f64) {
        debug_assert!(q < self.len);
        unsafe { *self.ptr.add(q) = v }
    }
}

/// 1-D prolongation weights of fine index `i` on an axis of `nf` fine and `nc` coarse cells:
/// (I, J, w_I, w_J) with e_f = w_I e_I + w_J e_J. The single last cell of an odd `nf` shares
/// its coarse cell's centre and takes its value.
#[inline]
fn prolong_1d(i: usize, nf: usize, nc: usize, coarsened: bool, periodic: bool) -> (usize, usize, f64, f64) {
    if !coarsened {
        return (i, i, 1.0, 0.0);
    }
    let ci = i / 2;
    if coarse_width(ci, nf) == 1 {
        return (ci, ci, 1.0, 0.0);
    }
    let j = if i.is_multiple_of(2) { ci as isize - 1 } else { ci as isize + 1 };
    if j < 0 || j >= nc as isize {
        if periodic {
            (ci, j.rem_euclid(nc as isize) as usize, 0.75, 0.25)
        } else {
            (ci, ci, 1.0, 0.0)
        }
    } else {
        (ci, j as usize, 0.75, 0.25)
    }
}

/// Coarse plane `zc` of `c` interpolated onto the fine (x, y) plane of extents `fnn`:
/// out[j nx + i] = w_yi X(yi) + w_yj X(yj), X(yc) = w_xi e(xi, yc) + w_xj e(xj, yc); `rows`
/// (scratch, c.n[1] × nx) takes X per coarse row and fine i.
fn prolong_plane(
    c: &Level,
    tabs: &[Vec<(usize, usize, f64, f64)>; 3],
    fnn: [usize; 3],
    zc: usize,
    rows: &mut Vec<f64>,
    out: &mut [f64],
) {
    let nx = fnn[0];
    let e = |x: usize, y: usize| c.x[fidx(c.n, x, y, zc)];
    rows.resize(c.n[1] * nx, 0.0);
    for yc in 0..c.n[1] {
        let row = &mut rows[yc * nx..(yc + 1) * nx];
        for (i, v) in row.iter_mut().enumerate() {
            let (xi, xj, wxi, wxj) = tabs[0][i];
            *v = wxi * e(xi, yc) + wxj * e(xj, yc);
        }
    }
    for j in 0..fnn[1] {
        let (yi, yj, wyi, wyj) = tabs[1][j];
        let (ri, rj) = (&rows[yi * nx..(yi + 1) * nx], &rows[yj * nx..(yj + 1) * nx]);
        for ((o, &a), &b) in out[j * nx..(j + 1) * nx].iter_mut().zip(ri).zip(rj) {
            *o = wyi * a + wyj * b;
        }
    }
}

/// The (x, y)-interpolated coarse planes one slab of [`Multigrid::prolong_add`] needs: the
/// fine planes 2m − 1 … 2m + 2 read coarse plane m, so three kept planes make each one once.
struct ProlongPlanes {
    keys: [Option<usize>; 3],
    data: [Vec<f64>; 3],
    next: usize,
    /// Scratch of the plane maker.
    rows: Vec<f64>,
}

impl ProlongPlanes {
    fn new(nxy: usize) -> ProlongPlanes {
        ProlongPlanes {
            keys: [None; 3],
            data: [vec![0.0; nxy], vec![0.0; nxy], vec![0.0; nxy]],
            next: 0,
            rows: Vec::new(),
        }
    }

    /// Planes `zi` and `zj` (made by `make(zc, scratch, out)` when not kept; `zi` is not
    /// evicted for `zj`).
    fn pair(
        &mut self,
        zi: usize,
        zj: usize,
        mut make: impl FnMut(usize, &mut Vec<f64>, &mut [f64]),
    ) -> (&[f64], &[f64]) {
        let a = self.slot(zi, None, &mut make);
        let b = self.slot(zj, Some(a), &mut make);
        (&self.data[a], &self.data[b])
    }

    fn slot(&mut self, z: usize, keep: Option<usize>, make: &mut impl FnMut(usize, &mut Vec<f64>, &mut [f64])) -> usize {
        if let Some(s) = self.keys.iter().position(|&k| k == Some(z)) {
            return s;
        }
        let mut s = self.next;
        if Some(s) == keep {
            s = (s + 1) % 3;
        }
        self.next = (s + 1) % 3;
        make(z, &mut self.rows, &mut self.data[s]);
        self.keys[s] = Some(z);
        s
    }
}

/// Fine cells and weights feeding coarse index `ci` (the transpose of [`prolong_1d`]).
fn restrict_1d(ci: usize, nf: usize, coarsened: bool, periodic: bool) -> Vec<(usize, f64)> {
    if !coarsened {
        return vec![(ci, 1.0)];
    }
    let nc = nf.div_ceil(2);
    let mut out = Vec::new();
    for d in [-1isize, 0, 1, 2] {
        let fi = 2 * ci as isize + d;
        if (fi < 0 || fi >= nf as isize) && !periodic {
            continue;
        }
        let fi = fi.rem_euclid(nf as isize) as usize;
        let (a, b, wa, wb) = prolong_1d(fi, nf, nc, true, periodic);
        let mut w = 0.0;
        if a == ci {
            w += wa;
        }
        if b == ci {
            w += wb;
        }
        if w > 0.0 {
            out.push((fi, w));
        }
    }
    out
}

/// The level hierarchy and the PCG work vectors.
#[derive(Clone, Debug)]
pub struct Multigrid {
    pub levels: Vec<Level>,
    /// Smoothing sweeps before and after the coarse correction.
    pub nu: u32,
    /// Symmetric sweeps on the coarsest level.
    pub coarse_sweeps: u32,
    singular: bool,
    threads: usize,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
}

impl Multigrid {
    /// Hierarchy for a fine grid of `n` cells (weights zero until [`Multigrid::set_weights`]).
    pub fn new(n: [usize; 3], periodic: [bool; 3], dirichlet: [[bool; 2]; 3], nu: u32) -> Multigrid {
        let mut levels = vec![Level::new(n, periodic, dirichlet)];
        loop {
            let last = levels.last().unwrap();
            if !last.coarsen.iter().any(|&c| c) || last.cells() <= 8 {
                break;
            }
            let nc = last.coarse_dims();
            levels.push(Level::new(nc, periodic, dirichlet));
        }
        let l = levels.len();
        levels[l - 1].coarsen = [false; 3];
        let nf = cells(n);
        let singular = !dirichlet.iter().flatten().any(|&d| d);
        let coarse_n = levels[l - 1].n;
        let coarse_sweeps = (2 * coarse_n.iter().max().copied().unwrap_or(1)).max(8) as u32;
        Multigrid {
            levels,
            nu,
            coarse_sweeps,
            singular,
            threads: 1,
            r: vec![0.0; nf],
            z: vec![0.0; nf],
            d: vec![0.0; nf],
            q: vec![0.0; nf],
        }
    }

    /// Set the fine face weights (`w[a]` with the extents of level 0) and rebuild the coarse
    /// levels' weights and every diagonal.
    pub fn set_weights(&mut self, w: [Vec<f64>; 3]) {
        self.levels[0].w = w;
        self.levels[0].update_diag();
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            let f = &fine[l - 1];
            let c = &mut coarse[0];
            for a in 0..3 {
                let cd = face_dims(c.n, a);
                // z-planes of coarse faces on the level's threads (each face on its own)
                par::for_units(&mut c.w[a], cd[0] * cd[1], f.threads, |k0, ws| {
                    for (kk, plane) in ws.chunks_mut(cd[0] * cd[1]).enumerate() {
                        for j in 0..cd[1] {
                            for i in 0..cd[0] {
                                plane[j * cd[0] + i] = f.coarse_weight(a, [i, j, k0 + kk]);
                            }
                        }
                    }
                });
            }
            c.update_diag();
        }
    }

    /// Threads for every loop of the solve (1: serial); the result is the same for any count.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
        for l in &mut self.levels {
            l.threads = self.threads;
        }
    }

    /// Threads the solve uses.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Is the system singular (no Dirichlet face)?
    pub fn singular(&self) -> bool {
        self.singular
    }

    fn restrict(&mut self, l: usize) {
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let f = &fine[l];
        let c = &mut coarse[0];
        let tabs: [Vec<Vec<(usize, f64)>>; 3] =
            [0, 1, 2].map(|a| (0..c.n[a]).map(|ci| restrict_1d(ci, f.n[a], f.coarsen[a], f.periodic[a])).collect());
        let cn = c.n;
        let nxy = cn[0] * cn[1];
        // the work is the fine level's (8–27 reads per coarse entry)
        par::for_units_on(&mut c.b, nxy, par::threads_for(f.r.len(), f.threads), |k0, bs| {
            for (kk, plane) in bs.chunks_mut(nxy).enumerate() {
                let k = k0 + kk;
                for j in 0..cn[1] {
                    for i in 0..cn[0] {
                        let mut s = 0.0;
                        for &(fz, wz) in &tabs[2][k] {
                            for &(fy, wy) in &tabs[1][j] {
                                let wyz = wy * wz;
                                for &(fx, wx) in &tabs[0][i] {
                                    s += wx * wyz * f.r[fidx(f.n, fx, fy, fz)];
                                }
                            }
                        }
                        plane[j * cn[0] + i] = s;
                    }
                }
            }
        });
    }

    /// x_fine += P x_coarse (trilinear, [`prolong_1d`] per axis), separably: per fine z-plane
    /// the x-interpolations of the coarse rows, then their y-interpolations (each coarse plane's
    /// once per slab, [`ProlongPlanes`]), then z. Every value is the nested expression
    /// w_zi (w_yi X(yi, zi) + w_yj X(yj, zi)) + w_zj (w_yi X(yi, zj) + w_yj X(yj, zj)) with
    /// X = w_xi e(xi) + w_xj e(xj), evaluated in that order: the bits of the direct 8-point form
    /// (issue 11: the direct form re-read 8 coarse values and 14 weights per fine cell).
    fn prolong_add(&mut self, l: usize) {
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let f = &mut fine[l];
        let c = &coarse[0];
        let tabs: [Vec<(usize, usize, f64, f64)>; 3] =
            [0, 1, 2].map(|a| (0..f.n[a]).map(|i| prolong_1d(i, f.n[a], c.n[a], f.coarsen[a], f.periodic[a])).collect());
        let fnn = f.n;
        let nxy = fnn[0] * fnn[1];
        let threads = f.threads;
        let tabs = &tabs;
        par::for_units(&mut f.x, nxy, threads, |k0, xs| {
            let mut planes = ProlongPlanes::new(nxy);
            for (kk, plane) in xs.chunks_mut(nxy).enumerate() {
                let (zi, zj, wzi, wzj) = tabs[2][k0 + kk];
                let (bi, bj) = planes.pair(zi, zj, |zc, rows, out| prolong_plane(c, tabs, fnn, zc, rows, out));
                for ((x, &vi), &vj) in plane.iter_mut().zip(bi).zip(bj) {
                    *x += wzi * vi + wzj * vj;
                }
            }
        });
    }

    fn vcycle(&mut self, l: usize) {
        let last = self.levels.len() - 1;
        let lv = &mut self.levels[l];
        par::for_units(&mut lv.x, 1, lv.threads, |_, xs| xs.iter_mut().for_each(|v| *v = 0.0));
        if l == last {
            for _ in 0..self.coarse_sweeps {
                lv.gs_pair(0, 1);
            }
            for _ in 0..self.coarse_sweeps {
                lv.gs_pair(1, 0);
            }
            return;
        }
        for _ in 0..self.nu {
            lv.gs_pair(0, 1);
        }
        lv.residual();
        self.restrict(l);
        self.vcycle(l + 1);
        self.prolong_add(l);
        let lv = &mut self.levels[l];
        for _ in 0..self.nu {
            lv.gs_pair(1, 0);
        }
    }

    /// z = M⁻¹ r (one V-cycle from zero).
    pub fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        self.levels[0].b.copy_from_slice(r);
        self.vcycle(0);
        z.copy_from_slice(&self.levels[0].x);
    }

    /// [`Multigrid::precondition`] without the two copies: `r` is the fine level's right-hand
    /// side during the V-cycle (which only reads it) and comes back unchanged; `z` takes the
    /// fine level's x (whose old content the next V-cycle clears first).
    fn precondition_swap(&mut self, r: &mut Vec<f64>, z: &mut Vec<f64>) {
        std::mem::swap(&mut self.levels[0].b, r);
        self.vcycle(0);
        std::mem::swap(&mut self.levels[0].b, r);
        std::mem::swap(&mut self.levels[0].x, z);
    }

    /// Subtract the mean over the cells with a positive diagonal d (chunked sums), zero the
    /// rest: plain (b and r: mean-free) or `weighted` by d, Σ dᵢvᵢ / Σ dᵢ, the gauge of the
    /// preconditioned residual z, hence of every search direction and of p (a constant shift
    /// of z leaves rᵀz and A z unchanged since r is mean-free and A·1 = 0, so CG is the same in
    /// exact arithmetic). Weighting by d = Σ 1/ρ_f puts p ≈ 0 where the weights are large (the
    /// light phase): there f32 rounding of p costs 1/ρ times more divergence (docs/FLUID.md,
    /// Validation).
    fn remove_mean(&self, v: &mut [f64], weighted: bool) {
        let sw = self.mean_weight(weighted);
        if sw <= 0.0 {
            return;
        }
        let mean = self.weighted_sum(v, weighted) / sw;
        let d = &self.levels[0].diag;
        par::for_units(v, 1, self.threads, |a, vs| {
            for (x, &dd) in vs.iter_mut().zip(&d[a..]) {
                if dd > 0.0 {
                    *x -= mean;
                } else {
                    *x = 0.0;
                }
            }
        });
    }

    /// Σ wᵢ over the cells with d > 0 (w = d, or 1 unless `weighted`; the count of cells is
    /// exact in f64), chunked: the denominator of [`Multigrid::remove_mean`].
    fn mean_weight(&self, weighted: bool) -> f64 {
        let d = &self.levels[0].diag;
        par::sum_chunked(d.len(), self.threads, |a, b| {
            let mut s = 0.0;
            for &dd in &d[a..b] {
                if dd > 0.0 {
                    s += if weighted { dd } else { 1.0 };
                }
            }
            s
        })
    }

    /// Σ wᵢvᵢ over the cells with d > 0 (w as in [`Multigrid::mean_weight`]), chunked.
    fn weighted_sum(&self, v: &[f64], weighted: bool) -> f64 {
        let d = &self.levels[0].diag;
        par::sum_chunked(v.len(), self.threads, |a, b| {
            let mut s = 0.0;
            for (x, &dd) in v[a..b].iter().zip(&d[a..b]) {
                if dd > 0.0 {
                    let w = if weighted { dd } else { 1.0 };
                    s += w * *x;
                }
            }
            s
        })
    }

    /// `v` ← v − mean on the cells with d > 0 and 0 elsewhere (nothing when `sw` ≤ 0, as in
    /// [`Multigrid::remove_mean`]), in the same pass Σ uᵢvᵢ of the new v (u = `other`, or v
    /// itself when `None`) chunked as [`dot_par`]: one loop for the gauge and the next dot.
    fn shift_and_dot(&self, v: &mut [f64], mean: f64, sw: f64, other: Option<&[f64]>) -> f64 {
        let d = &self.levels[0].diag;
        let parts = par::chunks_mut2(v, &mut [], self.threads, |lo, vc, _| {
            let mut s = 0.0;
            for (q, x) in vc.iter_mut().enumerate() {
                if sw > 0.0 {
                    if d[lo + q] > 0.0 {
                        *x -= mean;
                    } else {
                        *x = 0.0;
                    }
                }
                s += match other {
                    Some(u) => u[lo + q] * *x,
                    None => *x * *x,
                };
            }
            s
        });
        par::add_in_order(parts)
    }

    /// z ← its d-weighted gauge (singular A) and rᵀz, as `remove_mean(z, true)` then
    /// `dot_par(r, z)` would give them, in two passes instead of four.
    fn gauge_z_dot(&self, r: &[f64], z: &mut [f64], sw_weighted: f64) -> f64 {
        if !self.singular {
            return dot_par(r, z, self.threads);
        }
        let mean = if sw_weighted > 0.0 { self.weighted_sum(z, true) / sw_weighted } else { 0.0 };
        self.shift_and_dot(z, mean, sw_weighted, Some(r))
    }

    /// Solve A p = b by MG-preconditioned CG from the initial guess in `p`, to
    /// ‖r‖ ≤ tol ‖b‖ or `max_it` iterations. `b` is made mean-free when A is singular.
    ///
    /// The loops of an iteration are fused where one pass can do both (the arithmetic and the
    /// order of every sum are those of the separate loops: the same bits): A d with dᵀA d, p
    /// and r updates with the partial sums of r's mean, r's gauge with rᵀr, z's gauge with rᵀz.
    pub fn solve(&mut self, p: &mut [f64], b: &mut [f64], tol: f64, max_it: u32) -> SolveStats {
        if self.singular {
            self.remove_mean(b, false);
        }
        let th = self.threads;
        let bn = dot_par(b, b, th).sqrt();
        if bn == 0.0 {
            p.iter_mut().for_each(|v| *v = 0.0);
            return SolveStats { iterations: 0, residual: 0.0, converged: true };
        }
        // the mean weights depend on the diagonal only, fixed during the solve
        let (sw_plain, sw_weighted) =
            if self.singular { (self.mean_weight(false), self.mean_weight(true)) } else { (0.0, 0.0) };
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut q = std::mem::take(&mut self.q);
        self.levels[0].apply(p, &mut q);
        par::for_units(&mut r, 1, th, |a, rs| {
            for (i, v) in rs.iter_mut().enumerate() {
                *v = b[a + i] - q[a + i];
            }
        });
        let mut res = dot_par(&r, &r, th).sqrt() / bn;
        let mut it = 0;
        if res > tol {
            self.precondition_swap(&mut r, &mut z);
            let mut rz = self.gauge_z_dot(&r, &mut z, sw_weighted);
            par::for_units(&mut d, 1, th, |a, ds| ds.copy_from_slice(&z[a..a + ds.len()]));
            let singular = self.singular;
            while it < max_it {
                it += 1;
                let dq = self.levels[0].apply_dot(&d, &mut q);
                if dq <= 0.0 {
                    break;
                }
                let alpha = rz / dq;
                // p += α d, r −= α q; per chunk Σ r over d > 0 (singular: r's mean) or Σ r²
                let (dr, qr, diag) = (&d, &q, &self.levels[0].diag);
                let parts = par::chunks_mut2(p, &mut r, th, |lo, pc, rc| {
                    let mut s = 0.0;
                    for (i, (pv, rv)) in pc.iter_mut().zip(rc.iter_mut()).enumerate() {
                        *pv += alpha * dr[lo + i];
                        *rv -= alpha * qr[lo + i];
                        if !singular {
                            s += *rv * *rv;
                        } else if diag[lo + i] > 0.0 {
                            s += 1.0 * *rv;
                        }
                    }
                    s
                });
                let sum = par::add_in_order(parts);
                let rr = if singular {
                    // keep r mean-free (rounding in A's row sums), as the GPU twin does
                    let mean = if sw_plain > 0.0 { sum / sw_plain } else { 0.0 };
                    self.shift_and_dot(&mut r, mean, sw_plain, None)
                } else {
                    sum
                };
                res = rr.sqrt() / bn;
                if res <= tol {
                    break;
                }
                self.precondition_swap(&mut r, &mut z);
                let rz_new = self.gauge_z_dot(&r, &mut z, sw_weighted);
                let beta = rz_new / rz;
                rz = rz_new;
                par::for_units(&mut d, 1, th, |a, ds| {
                    for (i, v) in ds.iter_mut().enumerate() {
                        *v = z[a + i] + beta * *v;
                    }
                });
            }
        }
        self.r = r;
        self.z = z;
        self.d = d;
        self.q = q;
        SolveStats { iterations: it, residual: res, converged: res <= tol }
    }

    /// y = A x on the fine level.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.levels[0].apply(x, y);
    }
}

/// Σ a_i b_i over fixed chunks of [`par::CHUNK`] (each in index order, chunk sums in chunk
/// order) on up to `threads` threads: the same bits for any thread count.
pub fn dot_par(a: &[f64], b: &[f64], threads: usize) -> f64 {
    par::sum_chunked(a.len(), threads, |lo, hi| dot(&a[lo..hi], &b[lo..hi]))
}

/// Σ a_i b_i in index order.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..a.len() {
        s += a[i] * b[i];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `gs_pair` (both half sweeps in one pass, the slabs' edge planes after) against the two
    /// half sweeps it replaces, bit for bit, on random SPD levels: even and odd extents, open
    /// and periodic axes (an odd periodic z takes the serial path), 1–3 threads.
    #[test]
    fn fused_red_black_pair_gives_the_bits_of_two_half_sweeps() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let cases: [([usize; 3], [bool; 3]); 4] = [
            ([40, 8, 17], [false; 3]),
            ([16, 18, 16], [false, false, true]),
            ([17, 15, 20], [true, true, false]),
            ([16, 16, 19], [false, false, true]),
        ];
        for (n, periodic) in cases {
            let mut mg = Multigrid::new(n, periodic, [[false; 2]; 3], 2);
            let w = [0, 1, 2].map(|a| {
                let d = face_dims(n, a);
                let mut v = vec![0.0; cells(d)];
                for k in 0..d[2] {
                    for j in 0..d[1] {
                        for i in 0..d[0] {
                            let t = [i, j, k];
                            let boundary = t[a] == 0 || t[a] == n[a];
                            if !boundary || periodic[a] {
                                v[fidx(d, i, j, k)] = 0.5 + rnd();
                            }
                        }
                    }
                }
                v
            });
            mg.set_weights(w);
            let lv = &mut mg.levels[0];
            lv.b = (0..lv.cells()).map(|_| rnd() - 0.5).collect();
            lv.x = (0..lv.cells()).map(|_| rnd() - 0.5).collect();
            for threads in 1..=3 {
                for (first, second) in [(0, 1), (1, 0)] {
                    let mut a = lv.clone();
                    let mut b = lv.clone();
                    a.threads = threads;
                    b.threads = threads;
                    a.gs_color(first);
                    a.gs_color(second);
                    b.gs_pair(first, second);
                    let same = a.x.iter().zip(&b.x).all(|(p, q)| p.to_bits() == q.to_bits());
                    assert!(same, "{n:?} periodic {periodic:?}, {threads} threads, colours {first}{second}");
                }
            }
        }
    }

    #[test]
    fn restriction_is_transpose_of_prolongation() {
        for &(nf, per) in &[(8usize, false), (8, true), (4, true), (6, false), (5, false), (7, false), (53, false)] {
            let nc = nf.div_ceil(2);
            for ci in 0..nc {
                for (fi, w) in restrict_1d(ci, nf, true, per) {
                    let (a, b, wa, wb) = prolong_1d(fi, nf, nc, true, per);
                    let wp = if a == ci { wa } else { 0.0 } + if b == ci { wb } else { 0.0 };
                    assert!((wp - w).abs() < 1e-15);
                }
            }
            // every fine cell's weights sum to 1
            for fi in 0..nf {
                let (_, _, wa, wb) = prolong_1d(fi, nf, nc, true, per);
                assert!((wa + wb - 1.0).abs() < 1e-15);
            }
        }
    }

    /// Face weights 1/ρ of a two-layer column (ρ = 1 below the middle plane, 1000 above),
    /// zero on the boundary faces but the Dirichlet ones.
    fn layered_weights(n: [usize; 3], dirichlet: [[bool; 2]; 3]) -> [Vec<f64>; 3] {
        [0, 1, 2].map(|a| {
            let d = face_dims(n, a);
            let mut w = vec![0.0; cells(d)];
            for k in 0..d[2] {
                for j in 0..d[1] {
                    for i in 0..d[0] {
                        let t = [i, j, k];
                        let rho = |z: usize| if 2 * z < n[2] { 1.0 } else { 1000.0 };
                        let v = if t[a] == 0 || t[a] == n[a] {
                            let side = (t[a] == n[a]) as usize;
                            if dirichlet[a][side] { 1.0 / rho(k.min(n[2] - 1)) } else { 0.0 }
                        } else if a == 2 {
                            2.0 / (rho(k - 1) + rho(k))
                        } else {
                            1.0 / rho(k)
                        };
                        w[fidx(d, i, j, k)] = v;
                    }
                }
            }
            w
        })
    }

    fn smooth_rhs(n: [usize; 3]) -> Vec<f64> {
        let mut b = vec![0.0; cells(n)];
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let (x, y, z) = ((i as f64 + 0.5) / n[0] as f64, (j as f64 + 0.5) / n[1] as f64, (k as f64 + 0.5) / n[2] as f64);
                    b[fidx(n, i, j, k)] = (3.0 * x).sin() * (2.0 * z).cos() + 0.7 * y * y + 0.3 * x * z;
                }
            }
        }
        b
    }

    /// Odd extents coarsen (⌈n/2⌉, the last coarse cell one fine cell wide): the V-cycle stays
    /// a symmetric operator, and PCG on an odd grid takes about the iterations of the even grid
    /// one cell larger (before, an odd axis stopped the coarsening: one level, a plain
    /// Gauss-Seidel-preconditioned CG with 2 × max n symmetric sweeps).
    #[test]
    fn odd_extents_coarsen_and_keep_the_v_cycle_symmetric() {
        let mut free_top = [[false; 2]; 3];
        free_top[2][1] = true;
        for dirichlet in [[[false; 2]; 3], free_top] {
            let mut its = Vec::new();
            for n in [[21usize, 13, 27], [22, 14, 28]] {
                let mut mg = Multigrid::new(n, [false; 3], dirichlet, 2);
                assert!(mg.levels.len() >= 3, "{n:?}: {} levels", mg.levels.len());
                assert_eq!(level_extents(n, [false; 3]), mg.levels.iter().map(|l| l.n).collect::<Vec<_>>());
                mg.set_weights(layered_weights(n, dirichlet));
                // symmetry: <M r1, r2> = <r1, M r2>
                let r1 = smooth_rhs(n);
                let r2: Vec<f64> = (0..cells(n)).map(|q| ((q * 7919 % 1000) as f64 / 1000.0) - 0.5).collect();
                let (mut z1, mut z2) = (vec![0.0; r1.len()], vec![0.0; r1.len()]);
                mg.precondition(&r1, &mut z1);
                mg.precondition(&r2, &mut z2);
                let (a, b) = (dot(&z1, &r2), dot(&r1, &z2));
                assert!((a - b).abs() <= 1e-10 * a.abs().max(b.abs()), "{n:?}: {a} vs {b}");
                let mut b = smooth_rhs(n);
                let mut p = vec![0.0; b.len()];
                let st = mg.solve(&mut p, &mut b, 1e-8, 200);
                assert!(st.converged, "{n:?}: {st:?}");
                its.push(st.iterations);
            }
            println!("dirichlet {dirichlet:?}: PCG iterations odd {} / even {}", its[0], its[1]);
            assert!(its[0] <= its[1] + 3, "odd grid {} iterations, even {}", its[0], its[1]);
        }
    }
}
