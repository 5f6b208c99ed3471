//! Parallel-loop helpers for the CPU fluid step, on the CPU path's persistent pool
//! ([`crate::pool`]).
//!
//! Determinism for any thread count: a parallel loop writes disjoint pieces of its output with
//! the same per-entry arithmetic as the serial loop, so where the pieces start does not matter;
//! a sum is taken over fixed chunks of [`CHUNK`] entries (boundaries independent of the thread
//! count), each chunk summed in index order, and the chunk sums added in chunk order.

/// Entries per partial sum of a reduction (fixed: it defines the rounding of every sum).
pub const CHUNK: usize = 4096;

/// Below this many output entries a loop runs on the calling thread (handing pieces to the
/// pool's workers costs more than the work).
pub const PAR_MIN: usize = 4096;

/// Split `0..n` into at most `threads` contiguous non-empty ranges of near-equal length.
pub fn ranges(n: usize, threads: usize) -> Vec<(usize, usize)> {
    let t = threads.max(1).min(n.max(1));
    let chunk = n.div_ceil(t).max(1);
    (0..t).map(|k| (k * chunk, ((k + 1) * chunk).min(n))).filter(|(a, b)| a < b).collect()
}

/// Threads a loop over `entries` output entries uses.
#[inline]
pub fn threads_for(entries: usize, threads: usize) -> usize {
    if entries < PAR_MIN {
        1
    } else {
        threads.max(1)
    }
}

/// The water step's loops follow each other within microseconds: hot helpers
/// ([`crate::pool::run_jobs_hot`]) poll for the next loop's piece instead of parking.
pub use crate::pool::run_jobs_hot as run_jobs;

/// Call `f(first_unit, piece)` on contiguous pieces of `out` made of whole units of `unit`
/// entries (e.g. z-planes), on up to `threads` threads. `f` must give every entry of a piece
/// the value the serial loop would.
pub fn for_units<T: Send>(out: &mut [T], unit: usize, threads: usize, f: impl Fn(usize, &mut [T]) + Sync) {
    map_units(out, unit, threads, f);
}

/// [`for_units`] with a result per piece, in piece order (for exact reductions such as max).
pub fn map_units<T: Send, R: Send>(
    out: &mut [T],
    unit: usize,
    threads: usize,
    f: impl Fn(usize, &mut [T]) -> R + Sync,
) -> Vec<R> {
    let t = threads_for(out.len(), threads);
    map_units_on(out, unit, t, f)
}

/// [`for_units`] on exactly `threads` pieces (at most one per unit), for a loop whose work is
/// not its output's length (a restriction reads 8–27 fine entries per coarse one): the caller
/// picks `threads`, e.g. by [`threads_for`] of the entries it reads.
pub fn for_units_on<T: Send>(out: &mut [T], unit: usize, threads: usize, f: impl Fn(usize, &mut [T]) + Sync) {
    map_units_on(out, unit, threads, f);
}

fn map_units_on<T: Send, R: Send>(
    out: &mut [T],
    unit: usize,
    threads: usize,
    f: impl Fn(usize, &mut [T]) -> R + Sync,
) -> Vec<R> {
    let unit = unit.max(1);
    let units = out.len() / unit;
    let t = threads.max(1).min(units.max(1));
    if t == 1 {
        return vec![f(0, out)];
    }
    let f = &f;
    let mut rest = out;
    let mut jobs = Vec::new();
    for (a, b) in ranges(units, t) {
        let (piece, r) = std::mem::take(&mut rest).split_at_mut((b - a) * unit);
        rest = r;
        jobs.push(move || f(a, piece));
    }
    run_jobs(jobs)
}

/// Σ over `0..n` as Σ_chunks (in chunk order) of `part(lo, hi)` over the fixed chunks
/// `[m·CHUNK, (m+1)·CHUNK)`; `part` sums its range in index order. The same bits for any
/// `threads`.
pub fn sum_chunked(n: usize, threads: usize, part: impl Fn(usize, usize) -> f64 + Sync) -> f64 {
    let chunks = n.div_ceil(CHUNK);
    let t = threads_for(n, threads);
    let part = &part;
    let sums: Vec<f64> = if t == 1 {
        (0..chunks).map(|m| part(m * CHUNK, ((m + 1) * CHUNK).min(n))).collect()
    } else {
        let jobs: Vec<_> = ranges(chunks, t)
            .into_iter()
            .map(|(a, b)| move || (a..b).map(|m| part(m * CHUNK, ((m + 1) * CHUNK).min(n))).collect::<Vec<f64>>())
            .collect();
        run_jobs(jobs).into_iter().flatten().collect()
    };
    let mut s = 0.0;
    for v in sums {
        s += v;
    }
    s
}

/// max(0, max over `0..n` of `part(lo, hi)`), the range split into at most `threads` pieces
/// ([`ranges`]; the caller picks `threads`, e.g. by [`threads_for`] of the entries the loop
/// reads): a max is exact, so the value is the serial fold's for any thread count (`part`
/// folds its range with `f64::max`, which skips NaN).
pub fn max_over(n: usize, threads: usize, part: impl Fn(usize, usize) -> f64 + Sync) -> f64 {
    let t = threads.max(1).min(n.max(1));
    if t == 1 {
        return part(0, n).max(0.0);
    }
    let part = &part;
    let jobs: Vec<_> = ranges(n, t).into_iter().map(|(a, b)| move || part(a, b)).collect();
    run_jobs(jobs).into_iter().fold(0.0, f64::max)
}

/// The sum of per-chunk partial sums in chunk order (how [`sum_chunked`] adds them).
pub fn add_in_order(parts: impl IntoIterator<Item = f64>) -> f64 {
    let mut s = 0.0;
    for v in parts {
        s += v;
    }
    s
}

/// Call `f(lo, a_chunk, b_chunk)` on the fixed chunks `[m·CHUNK, (m+1)·CHUNK)` of two arrays of
/// one length (pieces of whole chunks on up to `threads` threads), results in chunk order: a
/// loop that updates vectors and returns each chunk's partial sum (summed in chunk order, the
/// bits of [`sum_chunked`] over the updated values) in one pass. `b` may be empty (then every
/// `b_chunk` is).
pub fn chunks_mut2<R: Send>(
    a: &mut [f64],
    b: &mut [f64],
    threads: usize,
    f: impl Fn(usize, &mut [f64], &mut [f64]) -> R + Sync,
) -> Vec<R> {
    let n = a.len();
    assert!(b.is_empty() || b.len() == n, "chunks_mut2: arrays of different lengths");
    let chunks = n.div_ceil(CHUNK);
    let t = threads_for(n, threads);
    let f = &f;
    let run = move |m0: usize, pa: &mut [f64], pb: &mut [f64]| -> Vec<R> {
        let mut out = Vec::with_capacity(pa.len().div_ceil(CHUNK));
        let mut pb_rest = pb;
        for (q, ca) in pa.chunks_mut(CHUNK).enumerate() {
            let take = if pb_rest.is_empty() { 0 } else { ca.len() };
            let (cb, r) = std::mem::take(&mut pb_rest).split_at_mut(take);
            pb_rest = r;
            out.push(f((m0 + q) * CHUNK, ca, cb));
        }
        out
    };
    if t == 1 {
        return run(0, a, b);
    }
    let (mut ra, mut rb) = (a, b);
    let mut jobs = Vec::new();
    for (m0, m1) in ranges(chunks, t) {
        let len = ((m1 * CHUNK).min(n)) - m0 * CHUNK;
        let (pa, r) = std::mem::take(&mut ra).split_at_mut(len);
        ra = r;
        let lb = if rb.is_empty() { 0 } else { len };
        let (pb, r) = std::mem::take(&mut rb).split_at_mut(lb);
        rb = r;
        jobs.push(move || run(m0, pa, pb));
    }
    run_jobs(jobs).into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_over_is_the_serial_fold_for_any_threads() {
        let n = 3 * PAR_MIN + 77;
        let mut v: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1013) as f64 * 1e-3 - 0.4).collect();
        v[5] = f64::NAN;
        v[2 * PAR_MIN + 3] = 2.5;
        let serial = v.iter().copied().fold(0.0, f64::max);
        for t in 1..=4 {
            let m = max_over(n, t, |a, b| v[a..b].iter().copied().fold(0.0, f64::max));
            assert_eq!(m.to_bits(), serial.to_bits(), "threads {t}");
        }
        assert_eq!(serial, 2.5);
    }

    #[test]
    fn chunked_sum_is_independent_of_threads() {
        let n = 3 * CHUNK + 1234 + PAR_MIN;
        let v: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 * 1e-3 + 1.0 / (i + 1) as f64).collect();
        let s1 = sum_chunked(n, 1, |a, b| v[a..b].iter().sum());
        for t in [2, 3, 8] {
            assert_eq!(s1.to_bits(), sum_chunked(n, t, |a, b| v[a..b].iter().sum()).to_bits());
        }
    }

    #[test]
    fn chunked_update_sums_match_sum_chunked() {
        let n = 5 * CHUNK + 77;
        let v: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 * 1e-3 + 1.0 / (i + 1) as f64).collect();
        let want = sum_chunked(n, 1, |a, b| v[a..b].iter().map(|x| 2.0 * x).sum());
        for t in [1, 2, 3, 8] {
            let mut a = v.clone();
            let mut b = vec![0.0; n];
            let parts = chunks_mut2(&mut a, &mut b, t, |lo, ca, cb| {
                let mut s = 0.0;
                for (q, (x, y)) in ca.iter_mut().zip(cb.iter_mut()).enumerate() {
                    *x *= 2.0;
                    *y = (lo + q) as f64;
                    s += *x;
                }
                s
            });
            assert_eq!(parts.len(), n.div_ceil(CHUNK));
            assert_eq!(add_in_order(parts).to_bits(), want.to_bits());
            assert!(b.iter().enumerate().all(|(i, &y)| y == i as f64));
        }
    }

    #[test]
    fn units_cover_the_output() {
        let mut out = vec![0usize; 7 * 5000];
        for_units(&mut out, 5000, 3, |u0, piece| {
            for (q, x) in piece.iter_mut().enumerate() {
                *x = u0 * 5000 + q;
            }
        });
        assert!(out.iter().enumerate().all(|(i, &x)| i == x));
    }
}
