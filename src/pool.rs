//! One persistent worker pool for the whole CPU path (DEM backend and water step).
//!
//! Every parallel loop of the CPU path splits its index range into at most `threads` contiguous
//! pieces (the split is the caller's, fixed by the item count and the thread count, never by
//! timing) and hands the pieces to [`run_jobs`]: the last piece runs on the calling thread, the
//! others on the workers of a pool that lives for the whole process. A spawn per loop cost
//! ~20 µs per thread and a traced 2-thread water run created 47,016 threads in 60 steps (issue
//! 11); handing a job to a parked worker costs a wake-up. Results come back in piece order, so
//! a caller's reduction is the same whatever thread ran which piece.
//!
//! The pools are rayon thread pools (the crate brings tested work queues, sleeping and panic
//! propagation), one per worker count, made on first use and kept.

use std::sync::{Arc, Mutex, OnceLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

/// The pool with `workers` worker threads (made on first use, then kept for the process).
fn pool(workers: usize) -> Arc<ThreadPool> {
    static POOLS: OnceLock<Mutex<Vec<Option<Arc<ThreadPool>>>>> = OnceLock::new();
    let mut pools = POOLS.get_or_init(|| Mutex::new(Vec::new())).lock().unwrap_or_else(|e| e.into_inner());
    if pools.len() <= workers {
        pools.resize(workers + 1, None);
    }
    pools[workers]
        .get_or_insert_with(|| {
            let p = ThreadPoolBuilder::new()
                .num_threads(workers)
                .thread_name(|k| format!("cdema-cpu-{k}"))
                .build()
                .expect("the CPU worker pool could not start its threads");
            Arc::new(p)
        })
        .clone()
}

/// Run the jobs: the last on this thread, the others on the persistent pool's workers (one
/// worker per other job); results in job order. A panic in a job is raised here.
pub fn run_jobs<R: Send, F: FnOnce() -> R + Send>(mut jobs: Vec<F>) -> Vec<R> {
    let last = match jobs.pop() {
        Some(j) => j,
        None => return Vec::new(),
    };
    if jobs.is_empty() {
        return vec![last()];
    }
    let pool = pool(jobs.len());
    let mut out: Vec<Option<R>> = jobs.iter().map(|_| None).collect();
    let r_last = pool.in_place_scope(|s| {
        for (job, slot) in jobs.into_iter().zip(out.iter_mut()) {
            s.spawn(move |_| *slot = Some(job()));
        }
        last()
    });
    let mut res: Vec<R> = out.into_iter().map(|r| r.expect("a pool job finished without a result")).collect();
    res.push(r_last);
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_job_order() {
        for n in [1, 2, 3, 8] {
            let jobs: Vec<_> = (0..n).map(|k| move || (k, std::thread::current().id())).collect();
            let r = run_jobs(jobs);
            assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), (0..n).collect::<Vec<_>>());
            // The last job runs on the calling thread.
            assert_eq!(r[n - 1].1, std::thread::current().id());
        }
    }

    #[test]
    fn workers_persist_across_calls() {
        // The same pool (and so the same worker threads) serves every call with 2 jobs.
        let ids = |_: usize| {
            let jobs: Vec<_> = (0..2).map(|_| || std::thread::current().id()).collect();
            run_jobs(jobs)[0]
        };
        let first = ids(0);
        assert!((1..20).map(ids).all(|t| t == first));
    }

    #[test]
    fn a_panic_in_a_job_reaches_the_caller() {
        let r = std::panic::catch_unwind(|| {
            let jobs: Vec<Box<dyn FnOnce() -> u32 + Send>> = vec![Box::new(|| panic!("job 0")), Box::new(|| 1)];
            run_jobs(jobs)
        });
        assert!(r.is_err());
    }
}
