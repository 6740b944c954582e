//! Many flights at once on a thread pool (rayon), for sweeps and Monte Carlo studies. Each
//! flight is the one [`Scenario::fly_keeping`] flies alone, with its own controller, plant and
//! disturbances, so a batch gives the same numbers as the flights flown one by one, in any
//! order and on any number of threads.
//!
//! ```
//! use dqmr::batch::{fly_many, pool, Job};
//! use dqmr::scenario::{ControllerKind, Keep, Scenario};
//!
//! let text = "duration = 2.0\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n";
//! let short = Scenario::from_toml(text).unwrap();
//! let longer = Scenario::from_toml(&text.replace("2.0", "3.0")).unwrap();
//! let jobs: Vec<Job> = [&short, &longer]
//!     .into_iter()
//!     .flat_map(|s| [ControllerKind::Tracking, ControllerKind::Regulation].map(|controller| Job { scenario: s, controller }))
//!     .collect();
//! let flights = fly_many(&jobs, Keep::Metrics, &pool(2).unwrap());
//! let alone = longer.fly(ControllerKind::Regulation).unwrap();
//! assert_eq!(flights[3].as_ref().unwrap().metrics, alone.metrics);
//! ```

use crate::error::{Error, Result};
use crate::scenario::{ControllerKind, FlightResult, Keep, Scenario};
use crate::sim::NativePlant;
use rayon::prelude::*;
use rayon::ThreadPool;

/// One flight of a batch: a scenario and one of its controllers, on the native plant.
#[derive(Clone, Copy, Debug)]
pub struct Job<'a> {
    /// What to fly.
    pub scenario: &'a Scenario,
    /// Which controller.
    pub controller: ControllerKind,
}

impl Job<'_> {
    /// This flight alone, measured, keeping `keep` of its log.
    pub fn fly(&self, keep: Keep) -> Result<FlightResult> {
        let s = self.scenario;
        let mut controller = s.controller(self.controller)?;
        let mut plant = NativePlant::new(s.vehicle(), s.spec().gravity, s.initial_state());
        s.fly_keeping(self.controller.name(), controller.as_mut(), &mut plant, keep)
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

/// Flies every job on `pool`, keeping `keep` of each log; the results in the jobs' order, each
/// the flight's own (a flight that diverged is `Ok` with its reason in its outcome; `Err` is a
/// job that could not fly, e.g. a controller the vehicle cannot carry).
pub fn fly_many(jobs: &[Job], keep: Keep, pool: &ThreadPool) -> Vec<Result<FlightResult>> {
    // One job per task: flights differ in cost by 10× (controllers, durations), so work
    // stealing, not equal shares, keeps both cores busy to the end.
    pool.install(|| jobs.par_iter().with_max_len(1).map(|job| job.fly(keep)).collect())
}
