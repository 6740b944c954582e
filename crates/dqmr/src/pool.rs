//! The thread pools that batches of flights ([`crate::flight::batch`]) and of episodes
//! ([`crate::flight::Episodes`]) run on, kept below both, as polars keeps its runtime.

use crate::error::{Error, Result};
use rayon::ThreadPool;
use std::sync::{Arc, Mutex};

/// The pool of `threads` threads (one per core for 0) that this process keeps, for its whole
/// life, for every batch asking that many: batches flown at once from several threads (a sweep
/// keeps two in flight, so that the next one fills the threads that the last flights of the
/// other leave idle) share its threads, so that they are `threads` in all.
pub fn shared_pool(threads: usize) -> Result<Arc<ThreadPool>> {
    static POOLS: Mutex<Vec<(u32, usize, Arc<ThreadPool>)>> = Mutex::new(Vec::new());
    let pid = std::process::id();
    // The kept pool of `threads`, if any. A forked child (a process pool's worker) has the
    // parent's pools without their threads: it makes its own, and leaves those alone (dropping
    // one would signal threads it has not).
    let kept = || {
        let mut pools = POOLS.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let (own, inherited): (Vec<_>, Vec<_>) = std::mem::take(&mut *pools).into_iter().partition(|(p, _, _)| *p == pid);
        inherited.into_iter().for_each(std::mem::forget);
        *pools = own;
        let found = pools.iter().find(|(_, n, _)| *n == threads).map(|(_, _, p)| p.clone());
        (pools, found)
    };
    if let (_, Some(p)) = kept() {
        return Ok(p);
    }
    // Built without the lock, which a fork while the threads start would leave held in the child.
    let built = Arc::new(pool(threads)?);
    match kept() {
        (_, Some(p)) => Ok(p),
        (mut pools, None) => {
            pools.push((pid, threads, built.clone()));
            Ok(built)
        }
    }
}

/// A pool of `threads` threads, or one per core for 0.
pub fn pool(threads: usize) -> Result<ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("dqmr-{i}"))
        .build()
        .map_err(|e| Error::Infeasible(format!("a pool of {threads} threads could not be started: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_asking_one_thread_count_share_one_pool_of_that_many() {
        let (a, b, c) = (shared_pool(3).unwrap(), shared_pool(3).unwrap(), shared_pool(1).unwrap());
        assert!(Arc::ptr_eq(&a, &b) && !Arc::ptr_eq(&a, &c));
        assert_eq!((a.current_num_threads(), c.current_num_threads()), (3, 1));
    }
}
