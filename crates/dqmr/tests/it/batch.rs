//! A batch of flights on a thread pool gives each flight exactly as it flies alone, whatever
//! the number of threads, and what it keeps of a log is the alone flight's rows.

use dqmr::flight::{self, fly_many, Job, Keep};
use dqmr::pool::pool;
use dqmr::scenario::{ControllerKind, Scenario};

const TEXT: &str = "duration = 8.0\nseed = 3\n[vehicle]\npreset = \"neo11-tilted\"\n[timing]\nt0 = 1.0\n\
    [path]\nshape = \"lemniscate\"\na = 1.5\nzeta = 0.4\nduration = 10.0\n\
    [[disturbances]]\nkind = \"hold\"\nstart = 2.0\nduration = 1.5\n\
    [[disturbances]]\nkind = \"turbulence\"\nsigma = 0.5\nlength = 5.0\nairspeed = 2.0\n[sensor_noise]\nposition = 0.002\n";

fn scenarios() -> Vec<Scenario> {
    (0..3).map(|seed| Scenario::from_toml(&TEXT.replace("seed = 3", &format!("seed = {seed}"))).unwrap()).collect()
}

#[test]
fn a_batch_on_any_number_of_threads_is_each_flight_alone() {
    let scenarios = scenarios();
    let kinds = [ControllerKind::Tracking, ControllerKind::Pid, ControllerKind::Recovery, ControllerKind::RecoveryOptimal];
    let jobs: Vec<Job> = scenarios.iter().flat_map(|s| kinds.map(|controller| Job { scenario: s, controller })).collect();
    let alone: Vec<_> = jobs.iter().map(|j| flight::fly(j.scenario, j.controller).unwrap()).collect();
    // Different seeds draw different turbulence and noise: the flights differ.
    assert_ne!(alone[0].metrics, alone[kinds.len()].metrics);
    for threads in [1, 2] {
        let flights = fly_many(&jobs, Keep::Full, &pool(threads).unwrap());
        for (f, a) in flights.iter().zip(&alone) {
            let f = f.as_ref().unwrap();
            assert_eq!(f.controller, a.controller);
            assert_eq!(f.metrics, a.metrics, "{} on {threads} threads", a.controller);
            assert_eq!(f.errors, a.errors);
            let states = |r: &flight::FlightResult| r.flight.log.states.iter().map(|x| x.to_vector()).collect::<Vec<_>>();
            assert_eq!(states(f), states(a));
            assert_eq!(f.flight.log.commands, a.flight.log.commands);
        }
    }
}

#[test]
fn what_a_flight_keeps_is_the_full_logs_rows() {
    let s = &scenarios()[1];
    let full = flight::fly(s, ControllerKind::Regulation).unwrap();
    let jobs = [Job { scenario: s, controller: ControllerKind::Regulation }];
    let pool = pool(1).unwrap();
    let every = fly_many(&jobs, Keep::Every(7), &pool).pop().unwrap().unwrap();
    let rows = full.flight.log.len().div_ceil(7);
    assert_eq!(every.flight.log.len(), rows);
    assert_eq!(every.errors.lambda.len(), rows);
    for (i, k) in (0..full.flight.log.len()).step_by(7).enumerate() {
        assert_eq!(every.flight.log.t[i], full.flight.log.t[k]);
        assert_eq!(every.flight.log.mu[i], full.flight.log.mu[k]);
        assert_eq!(every.flight.log.tau_star[i], full.flight.log.tau_star[k]);
        assert_eq!(every.errors.delta[i], full.errors.delta[k]);
        assert_eq!(every.s_desired[i], full.s_desired[k]);
    }
    // The metrics are measured on every row before any is dropped.
    assert_eq!(every.metrics, full.metrics);
    let lean = fly_many(&jobs, Keep::Metrics, &pool).pop().unwrap().unwrap();
    assert!(lean.flight.log.is_empty() && lean.errors.lambda.is_empty() && lean.s_desired.is_empty());
    assert_eq!(lean.metrics, full.metrics);
    assert!(lean.seconds > 0.0);
}

#[test]
fn flights_that_share_their_start_in_a_batch_are_each_flight_alone() {
    // Hold lengths (one family per seed and controller), a gust from two starts, and a torque
    // pulse that throws one flight out of its region after the hold: each flown alone and in
    // a batch that flies their common start once.
    let with = |seed: u64, hold: f64, extra: &str| {
        Scenario::from_toml(&(TEXT.replace("seed = 3", &format!("seed = {seed}")).replace("duration = 1.5", &format!("duration = {hold}")) + extra)).unwrap()
    };
    let gust = |start: f64| format!("[[disturbances]]\nkind = \"gust\"\nstart = {start}\nduration = 1.0\npeak = [2.0, 0.0, 0.0]\n");
    let crash = "[[disturbances]]\nkind = \"pulse\"\nstart = 5.0\nduration = 1.0\ntorque = [0.0, 40.0, 0.0]\n";
    let mut scenarios: Vec<Scenario> = [(0, 1.5), (0, 3.0), (0, 0.5), (1, 1.5), (1, 2.5)].iter().map(|&(seed, hold)| with(seed, hold, &gust(5.0))).collect();
    scenarios.extend([with(0, 1.5, &gust(6.0)), with(0, 3.0, crash), with(0, 1.0, crash)]);
    assert_eq!(flight::shared_until(&scenarios[0], &scenarios[1]), 3.5);
    assert_eq!(flight::shared_until(&scenarios[0], &scenarios[5]), 5.0);
    assert_eq!(flight::shared_until(&scenarios[1], &scenarios[5]), 3.5);
    assert_eq!(flight::shared_until(&scenarios[0], &scenarios[3]), 0.0);
    let kinds = [ControllerKind::Regulation, ControllerKind::Recovery, ControllerKind::RecoveryOptimal];
    let jobs: Vec<Job> = scenarios.iter().flat_map(|s| kinds.map(|controller| Job { scenario: s, controller })).collect();
    let alone: Vec<_> = jobs.iter().map(|j| j.fly(Keep::Metrics).unwrap()).collect();
    let crashed = alone.iter().filter(|a| a.flight.outcome.is_err()).count();
    assert!(crashed >= 3, "{crashed} of the pulsed flights crashed");
    let bounded = alone.iter().filter(|a| a.metrics.catch_up_bound_s.is_some()).count();
    assert!(bounded >= 12, "{bounded} flights with a catch-up bound");
    // The hold lengths part the flights: none is another's.
    assert_ne!(alone[0].metrics, alone[kinds.len()].metrics);
    assert_ne!(alone[0].metrics.delta_max_m, alone[2 * kinds.len()].metrics.delta_max_m);
    for threads in [1, 2] {
        assert_alone(&jobs, &alone, threads);
    }
    // Pairs (one family each, so that one is copied off the other) where the metrics' release
    // matters: a second hold against a gust from its start (each releases the flight when it
    // ends, 6 s; they part when they start), and two durations (one flight until the shorter
    // ends, long after the release).
    let shorter = Scenario::from_toml(&(TEXT.replace("seed = 3", "seed = 0").replace("duration = 8.0", "duration = 7.5") + &gust(5.0))).unwrap();
    let pairs = [(&scenarios[0], with(0, 1.5, "[[disturbances]]\nkind = \"hold\"\nstart = 5.0\nduration = 1.0\n")), (&scenarios[0], shorter)];
    assert_eq!(flight::shared_until(pairs[0].0, &pairs[0].1), 5.0);
    assert_eq!(flight::shared_until(pairs[1].0, &pairs[1].1), 7.5);
    for (a, b) in &pairs {
        let jobs: Vec<Job> = kinds.iter().flat_map(|&controller| [Job { scenario: a, controller }, Job { scenario: b, controller }]).collect();
        let alone: Vec<_> = jobs.iter().map(|j| j.fly(Keep::Metrics).unwrap()).collect();
        assert_alone(&jobs, &alone, 2);
    }
}

/// `jobs` flown in one batch on `threads` threads give the flights `alone`, to the bit.
fn assert_alone(jobs: &[Job], alone: &[flight::FlightResult], threads: usize) {
    let flights = fly_many(jobs, Keep::Metrics, &pool(threads).unwrap());
    for ((f, a), job) in flights.iter().zip(alone).zip(jobs) {
        let f = f.as_ref().unwrap();
        let what = format!("{} held {:?} for {} s on {threads} threads", a.controller, job.scenario.hold_windows(), job.scenario.duration());
        assert_eq!(f.controller, a.controller, "{what}");
        assert_eq!(f.metrics, a.metrics, "{what}");
        assert_eq!(f.flight.outcome, a.flight.outcome, "{what}");
    }
}

#[test]
fn scenarios_alike_share_the_governor_and_another_reserve_builds_its_own() {
    // recovery-optimal's TOPP grids are built once for the scenarios of one path, vehicle,
    // schedule and [topp]/[recovery_optimal]: the same file built again flies the same flight,
    // and one with another speed-cap reserve, built in between, flies its own.
    let text = TEXT.replace("seed = 3", "seed = 5");
    let other = Scenario::from_toml(&(text.clone() + "[recovery_optimal]\nreserve = 0.2\n")).unwrap();
    let (first, again) = (Scenario::from_toml(&text).unwrap(), Scenario::from_toml(&text).unwrap());
    let fly = |s: &Scenario| Job { scenario: s, controller: ControllerKind::RecoveryOptimal }.fly(Keep::Metrics).unwrap().metrics;
    let (a, b, c) = (fly(&first), fly(&other), fly(&again));
    assert_eq!(a, c);
    assert_ne!(a, b);
}
