//! Flying a scenario: its parts ([`Scenario`]: vehicle, reference, controller, disturbances,
//! limits, rates) in the closed loop ([`crate::sim`]), measured into its metrics
//! ([`crate::metrics`]). Three ways, one measurement:
//!
//! - whole: [`fly`] and its variants, a result with the log (or part of it, [`Keep`]) and every
//!   metric;
//! - stepped from outside, one control period per call: [`Episode`], [`Episodes`];
//! - many at once, flights that agree for a while flown that far once: [`batch`].
//!
//! Metrics come out whole: the catch-up bound from the flight's state at its release
//! ([`Scenario::bound_after`]) is part of measuring a flight, never added afterwards.
//!
//! ```
//! use dqmr::flight::{self, Keep};
//! use dqmr::scenario::{ControllerKind, Scenario};
//!
//! let s = Scenario::from_toml(&std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap();
//! let full = flight::fly(&s, ControllerKind::Tracking).unwrap();
//! let mut c = s.controller(ControllerKind::Tracking).unwrap();
//! let lean = flight::fly_keeping(&s, "tracking", c.as_mut(), &mut s.plant(), Keep::Metrics).unwrap();
//! assert!(lean.flight.log.is_empty());
//! assert_eq!(lean.metrics, full.metrics);
//! assert!(full.metrics.catch_up_bound_s.is_some()); // the paper's flight is held, then behind
//! ```

pub mod batch;
mod episode;
mod status;
mod trunk;

pub use batch::{fly_many, Job};
pub use episode::{Episode, Episodes, Standing, StepErrors, OBSERVED};
pub use status::{Status, STALL_S};
pub use trunk::{shared_until, PARTING_FIELDS};

use crate::control::Controller;
use crate::dynamics::State;
use crate::error::Result;
use crate::metrics::{self, FlightMetrics, Meter, PathErrors, Release};
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::{self, Flight, Plant};
use nalgebra::Vector3;

/// What a flight keeps of its log once measured: the metrics always see every row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keep {
    /// Every row and column.
    Full,
    /// Every n-th row (n at least 1), of the log and of σ, λ, Δ and the foot points.
    Every(usize),
    /// The metrics only, measured while flying ([`crate::metrics::Meter`]): no log, and memory
    /// that does not grow with the flight's duration.
    Metrics,
}

/// One controller's flight with its path errors and metrics.
#[derive(Clone, Debug)]
pub struct FlightResult {
    /// Which controller: a [`ControllerKind`]'s name, or the name given to [`fly_with`].
    pub controller: String,
    /// The log and how it ended.
    pub flight: Flight,
    /// σ(t) of each log row.
    pub s_desired: Vec<f64>,
    /// λ, Δ, foot points.
    pub errors: PathErrors,
    /// The report's numbers.
    pub metrics: FlightMetrics,
    /// What flying and measuring it took, wall-clock s.
    pub seconds: f64,
}

impl FlightResult {
    /// How it ended ([`Status::of`] its outcome and metrics).
    pub fn status(&self) -> Status {
        Status::of(&self.flight.outcome, &self.metrics)
    }

    /// Keeps rows 0, `n`, 2`n`, ... of the log and of the per-row errors; a jump of the foot
    /// point is kept at the first kept row at or after it.
    pub fn decimate(&mut self, n: usize) {
        let n = n.max(1);
        self.flight.log.decimate(n);
        sim::keep_every(&mut self.s_desired, n);
        sim::keep_every(&mut self.errors.lambda, n);
        sim::keep_every(&mut self.errors.delta, n);
        sim::keep_every(&mut self.errors.s_closest, n);
        let rows = self.flight.log.len();
        self.errors.jumps = self.errors.jumps.iter().map(|k| k.div_ceil(n)).filter(|k| *k < rows).collect();
        self.errors.jumps.dedup();
    }

    /// A metrics-only flight's result: no log, its metrics whole.
    fn metrics_only(controller: &str, outcome: Result<()>, metrics: FlightMetrics, seconds: f64) -> Self {
        let flight = Flight { log: sim::Log::default(), outcome };
        FlightResult { controller: controller.to_string(), flight, s_desired: Vec::new(), errors: PathErrors::default(), metrics, seconds }
    }
}

/// Flies `kind` over the whole scenario on the native plant and measures it.
pub fn fly(scenario: &Scenario, kind: ControllerKind) -> Result<FlightResult> {
    fly_on(scenario, kind, &mut scenario.plant())
}

/// Flies `kind` over the whole scenario on `plant` (which must start at
/// [`Scenario::initial_state`]) and measures it.
pub fn fly_on(scenario: &Scenario, kind: ControllerKind, plant: &mut dyn Plant) -> Result<FlightResult> {
    fly_keeping(scenario, kind.name(), scenario.controller(kind)?.as_mut(), plant, Keep::Full)
}

/// Flies a controller of one's own, called `name` in the result, over the whole scenario on
/// the native plant: its disturbances, noise, limits, log and metrics, as a built-in's
/// ([`crate::control::external`]).
pub fn fly_with(scenario: &Scenario, name: &str, controller: &mut dyn Controller) -> Result<FlightResult> {
    fly_keeping(scenario, name, controller, &mut scenario.plant(), Keep::Full)
}

/// Flies `controller`, called `name` in the result, on `plant`, measures it and keeps what
/// `keep` says of the log.
pub fn fly_keeping(scenario: &Scenario, name: &str, controller: &mut dyn Controller, plant: &mut dyn Plant, keep: Keep) -> Result<FlightResult> {
    let start = std::time::Instant::now();
    let mut disturbances = scenario.disturbances();
    let (rates, duration, limits) = (scenario.rates(), scenario.duration(), scenario.limits());
    let mut result = if keep == Keep::Metrics {
        let mut meter = meter(scenario);
        let outcome = sim::fly_recording(&mut meter, plant, controller, rates, duration, &mut disturbances, limits);
        let measured = meter.finish()?;
        let bound = measured.release.and_then(|r| scenario.bound_after(&r));
        FlightResult::metrics_only(name, outcome, measured.with_bound(bound), 0.0)
    } else {
        let mut log = sim::Log::with_capacity(rates.steps(duration));
        let outcome = sim::fly_recording(&mut log, plant, controller, rates, duration, &mut disturbances, limits);
        let (s_desired, errors, metrics) = measure(scenario, &log)?;
        FlightResult { controller: name.to_string(), flight: Flight { log, outcome }, s_desired, errors, metrics, seconds: 0.0 }
    };
    if let Keep::Every(n) = keep {
        result.decimate(n);
    }
    result.seconds = start.elapsed().as_secs_f64();
    Ok(result)
}

/// How a scenario's flights are measured as they fly.
fn meter(scenario: &Scenario) -> Meter<'_> {
    let reference = scenario.reference();
    Meter::new(reference.path(), reference.time_law(), &scenario.setback_windows(), scenario.vehicle(), 1.0)
}

/// The schedule σ(t), the path errors and the metrics of a log of `scenario`, whoever flew it:
/// what [`fly`] reports. Of the log, the metrics use the times, the states (positions;
/// velocities for the catch-up bound, none where they are not finite), the rotor speeds and
/// the saturation flags, where given (empty: none).
pub fn measure(scenario: &Scenario, log: &sim::Log) -> Result<(Vec<f64>, PathErrors, FlightMetrics)> {
    let (reference, setbacks) = (scenario.reference(), scenario.setback_windows());
    let law = reference.time_law();
    let s_desired: Vec<f64> = log.t.iter().map(|t| law.at(*t).s).collect();
    let positions: Vec<Vector3<f64>> = log.states.iter().map(State::position).collect();
    let errors = metrics::path_errors(reference.path(), &log.t, &positions, &s_desired, 1.0)?;
    // The release as the metrics find it: the first sample from the end of the last setback on
    // at which the vehicle does not move backwards along the path.
    let moving_on = |i: usize| metrics::moving_on(reference.path(), errors.s_closest[i], &log.states[i].velocity_world());
    let from = scenario.after_release();
    let i = scenario.release_time().and_then(|_| (0..log.len()).find(|&i| log.t[i] >= from && moving_on(i)));
    let release = i.map(|i| Release { index: i, t: log.t[i], s: errors.s_closest[i], velocity: log.states[i].velocity_world() });
    let bound = release.and_then(|r| scenario.bound_after(&r));
    let metrics = FlightMetrics::compute(log, &errors, reference.path(), law, &setbacks, scenario.vehicle(), bound);
    Ok((s_desired, errors, metrics))
}
