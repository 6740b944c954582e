//! Many flights at once on a thread pool (rayon), for sweeps and Monte Carlo studies. Each
//! flight is the one [`super::fly_keeping`] flies alone, with its own controller, plant and
//! disturbances, so a batch gives the same numbers as the flights flown one by one, in any
//! order and on any number of threads.
//!
//! Flights that are one flight for a while are flown that far once: metrics-only flights of one
//! controller whose scenarios differ only in their disturbances' windows or their durations
//! ([`super::shared_until`]), such as a sweep of the paper's hold length, share everything up
//! to the first moment they can part. Of such a family, the flight that shares the most with the
//! others is flown from the start, and each other flight is copied off it at the last control
//! step they share and flown on from there as its own (the same numbers, to the bit).
//!
//! ```
//! use dqmr::flight::{self, fly_many, Job, Keep};
//! use dqmr::pool::pool;
//! use dqmr::scenario::{ControllerKind, Scenario};
//!
//! let text = "duration = 2.0\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n";
//! let short = Scenario::from_toml(text).unwrap();
//! let longer = Scenario::from_toml(&text.replace("2.0", "3.0")).unwrap();
//! let jobs: Vec<Job> = [&short, &longer]
//!     .into_iter()
//!     .flat_map(|s| [ControllerKind::Tracking, ControllerKind::Regulation].map(|controller| Job { scenario: s, controller }))
//!     .collect();
//! let flights = fly_many(&jobs, Keep::Metrics, &pool(2).unwrap());
//! let alone = flight::fly(&longer, ControllerKind::Regulation).unwrap();
//! assert_eq!(flights[3].as_ref().unwrap().metrics, alone.metrics);
//! ```

use super::trunk::{schedule_shared_until, trunk_key, Airborne};
use super::{FlightResult, Keep};
use crate::error::{Error, Result};
use crate::metrics::Release;
use crate::scenario::{ControllerKind, Scenario};
use rayon::prelude::*;
use rayon::ThreadPool;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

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
        super::fly_keeping(s, self.controller.name(), s.controller(self.controller)?.as_mut(), &mut s.plant(), keep)
    }
}

/// Flies every job on `pool`, keeping `keep` of each log; the results in the jobs' order, each
/// the flight's own (a flight that diverged is `Ok` with its reason in its outcome; `Err` is a
/// job that could not fly, e.g. a controller the vehicle cannot carry).
pub fn fly_many(jobs: &[Job], keep: Keep, pool: &ThreadPool) -> Vec<Result<FlightResult>> {
    if keep != Keep::Metrics {
        // One job per task: flights differ in cost by 10× (controllers, durations), so work
        // stealing, not equal shares, keeps both cores busy to the end.
        return pool.install(|| jobs.par_iter().with_max_len(1).map(|job| job.fly(keep)).collect());
    }
    let slots: Vec<OnceLock<Result<FlightResult>>> = jobs.iter().map(|_| OnceLock::new()).collect();
    pool.install(|| families(jobs).par_iter().with_max_len(1).for_each(|family| fly_family(jobs, family, &slots)));
    slots.into_iter().map(|slot| slot.into_inner().unwrap_or_else(|| Err(Error::Infeasible("a job of the batch was not flown".into())))).collect()
}

/// Metrics-only flights of one controller that share their start: `trunk` flies from the
/// first step, and each branch `(job, k)` is copied off it at control step `k`, by `k`.
#[derive(Debug, PartialEq)]
struct Family {
    trunk: usize,
    branches: Vec<(usize, usize)>,
}

/// The jobs in families: by controller and everything but disturbances and duration, then
/// around the flight that shares the most control steps with the others; flights that share
/// no step with it form families of their own the same way.
fn families(jobs: &[Job]) -> Vec<Family> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut by_key: HashMap<(ControllerKind, String), usize> = HashMap::new();
    for (i, job) in jobs.iter().enumerate() {
        match trunk_key(job.scenario) {
            Some(key) => {
                let g = *by_key.entry((job.controller, key)).or_insert_with(|| {
                    groups.push(Vec::new());
                    groups.len() - 1
                });
                groups[g].push(i);
            }
            None => groups.push(vec![i]),
        }
    }
    let mut families = Vec::new();
    for mut group in groups {
        while !group.is_empty() {
            let rates = *jobs[group[0]].scenario.rates();
            let shared = |a: usize, b: usize| rates.steps_before(schedule_shared_until(jobs[a].scenario, jobs[b].scenario));
            let trunk = *group.iter().max_by_key(|&&a| group.iter().filter(|&&b| b != a).map(|&b| shared(a, b)).sum::<usize>()).expect("not empty");
            let (mut branches, rest): (Vec<_>, Vec<_>) = group.iter().filter(|&&b| b != trunk).map(|&b| (b, shared(trunk, b))).partition(|(_, k)| *k > 0);
            branches.sort_by_key(|(_, k)| *k);
            families.push(Family { trunk, branches });
            group = rest.into_iter().map(|(b, _)| b).collect();
        }
    }
    families
}

/// Flies `family` into the jobs' `slots`, each branch on as its own task (so that one family
/// keeps every thread busy too), then the catch-up bounds of them all at once
/// ([`Scenario::bounds_after`]: the flights of a hold-length family are released from one
/// point).
fn fly_family(jobs: &[Job], family: &Family, slots: &[OnceLock<Result<FlightResult>>]) {
    let trunk = &jobs[family.trunk];
    let Ok(mut flight) = Airborne::take_off(trunk.scenario, trunk.controller) else {
        // Each job reports its own error.
        let members: Vec<usize> = std::iter::once(family.trunk).chain(family.branches.iter().map(|(i, _)| *i)).collect();
        members.par_iter().for_each(|&i| drop(slots[i].set(jobs[i].fly(Keep::Metrics))));
        return;
    };
    let landed = Mutex::new(Vec::new());
    rayon::scope(|scope| {
        for &(i, k) in &family.branches {
            flight.fly_to(k);
            let (job, landed, slot) = (&jobs[i], &landed, &slots[i]);
            match flight.continue_as(job.scenario) {
                Some(mut branch) => scope.spawn(move |_| {
                    branch.fly_to(usize::MAX);
                    landed.lock().expect("no flight panics").push((i, branch.land(job.controller)));
                }),
                None => scope.spawn(move |_| drop(slot.set(job.fly(Keep::Metrics)))),
            }
        }
        flight.fly_to(usize::MAX);
        landed.lock().expect("no flight panics").push((family.trunk, flight.land(trunk.controller)));
    });
    let landed = landed.into_inner().expect("no flight panics");
    // The members' scenarios differ in their disturbances only: the trunk's path, schedule
    // and TOPP grid are theirs.
    let released: Vec<(usize, Release)> = landed.iter().enumerate().filter_map(|(n, (_, r))| Some((n, r.as_ref().ok()?.release()?))).collect();
    let bounds = trunk.scenario.bounds_after(&released.iter().map(|(_, r)| *r).collect::<Vec<_>>());
    let mut bound_of = vec![None; landed.len()];
    released.iter().zip(bounds).for_each(|((n, _), b)| bound_of[*n] = b);
    for ((i, result), bound) in landed.into_iter().zip(bound_of) {
        drop(slots[i].set(result.map(|r| r.bounded(bound))));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_family_grows_around_a_long_hold_and_parts_where_the_holds_end() {
        let text = |seed: u64, hold: f64| {
            format!("duration = 8.0\nseed = {seed}\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n[[disturbances]]\nkind = \"hold\"\nstart = 2.0\nduration = {hold}\n")
        };
        let scenarios: Vec<Scenario> = [(0, 1.5), (0, 3.0), (1, 3.0), (0, 2.0)].iter().map(|&(seed, hold)| Scenario::from_toml(&text(seed, hold)).unwrap()).collect();
        let mut jobs: Vec<Job> = scenarios.iter().map(|scenario| Job { scenario, controller: ControllerKind::Tracking }).collect();
        jobs.push(Job { scenario: &scenarios[0], controller: ControllerKind::Regulation });
        // Control step k runs physics from 2k ms and 2k + 1 ms: a family parts at the first step
        // with a physics step at or after the shorter hold's end.
        let rates = *scenarios[0].rates();
        let parts = |end: f64| (0..).find(|&k: &usize| (0..2).any(|j| k as f64 * rates.control_dt() + j as f64 * rates.physics_dt >= end)).unwrap();
        assert_eq!(parts(3.5), 1750);
        let mut found = families(&jobs);
        found.sort_by_key(|f| f.trunk);
        // The 2 s and 3 s holds share as much with the rest (the last of them is the trunk); the
        // other seed and the other controller fly alone.
        assert_eq!(found, [Family { trunk: 2, branches: vec![] }, Family { trunk: 3, branches: vec![(0, parts(3.5)), (1, parts(4.0))] }, Family { trunk: 4, branches: vec![] }]);
    }
}
