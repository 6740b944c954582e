//! Flights that are one flight for a while: where two scenarios' flights part, and a flight
//! that can be copied mid-air and flown on as another scenario's ([`super::batch`] flies the
//! start such flights share once).

use super::FlightResult;
use crate::control::Controller;
use crate::disturbance::Disturbances;
use crate::error::Result;
use crate::metrics::{Bound, Measured, Meter, Release};
use crate::scenario::{ControllerKind, Scenario};
use crate::sim::{self, NativePlant};

/// The time up to which flights of `a` and `b` under the same controller are one flight, s:
/// where the scenarios are the same but for their [`PARTING_FIELDS`], the shorter duration or
/// the time their disturbances part ([`crate::disturbance::shared_until`]), whichever is first;
/// 0 otherwise.
///
/// ```
/// use dqmr::flight::shared_until;
/// use dqmr::scenario::Scenario;
/// let paper = std::fs::read_to_string("../../scenarios/paper.toml").unwrap();
/// let held = |d: &str| Scenario::from_toml(&paper.replace("duration = 7.0", &format!("duration = {d}"))).unwrap();
/// // Held from 9 s for 3 s or for 7 s: one flight until the shorter hold ends.
/// assert_eq!(shared_until(&held("3.0"), &held("7.0")), 12.0);
/// let other_seed = Scenario::from_toml(&paper.replace("seed = 1", "seed = 2")).unwrap();
/// assert_eq!(shared_until(&held("7.0"), &other_seed), 0.0);
/// ```
pub fn shared_until(a: &Scenario, b: &Scenario) -> f64 {
    match (trunk(a), trunk(b)) {
        (Some(ta), Some(tb)) if ta == tb => schedule_shared_until(a, b),
        _ => 0.0,
    }
}

/// The fields of a scenario in which flights of one controller may differ and still be one
/// flight for a while ([`shared_until`]): a sweep over them alone flies families of flights
/// that share their start.
pub const PARTING_FIELDS: [&str; 4] = ["name", "description", "duration", "disturbances"];

/// What flights of one controller must have in common to share their start: the spec but its
/// [`PARTING_FIELDS`] (`None`: not comparable).
fn trunk(s: &Scenario) -> Option<serde_json::Value> {
    let mut spec = serde_json::to_value(s.spec()).ok()?;
    let fields = spec.as_object_mut()?;
    PARTING_FIELDS.iter().for_each(|f| drop(fields.shift_remove(*f)));
    Some(spec)
}

/// [`trunk`] as text, to group many scenarios by (`None`: not groupable).
pub(super) fn trunk_key(s: &Scenario) -> Option<String> {
    trunk(s).map(|t| t.to_string())
}

/// [`shared_until`] of two scenarios with the same [`trunk_key`].
pub(super) fn schedule_shared_until(a: &Scenario, b: &Scenario) -> f64 {
    // The metrics count "after the release" from the end of the last hold, pulse or gust: two
    // lists that part at a window's start part no later than either's release, which is the end
    // of a window no sooner than it starts, so the disturbances alone decide.
    crate::disturbance::shared_until(&a.spec().disturbances, &b.spec().disturbances).min(a.duration()).min(b.duration())
}

/// A metrics-only flight of a scenario between two control steps, owning what it carries, so
/// that it can be copied mid-air and flown on as the flight of another scenario that agrees
/// with it so far ([`shared_until`]).
pub(super) struct Airborne<'a> {
    scenario: &'a Scenario,
    controller: Box<dyn Controller>,
    plant: NativePlant,
    disturbances: Disturbances,
    meter: Meter<'a>,
    /// Control steps flown.
    k: usize,
    outcome: Result<()>,
    /// Wall time spent flying it, s (a continued flight's includes the start it shares).
    seconds: f64,
}

/// A flight flown to its end or stopped, measured but for its catch-up bound: flights
/// released alike get their bounds together ([`Scenario::bounds_after`]).
pub(super) struct Landed {
    controller: &'static str,
    outcome: Result<()>,
    measured: Measured,
    seconds: f64,
}

impl<'a> Airborne<'a> {
    /// `scenario`'s flight of `kind` before its first step, measured as it flies.
    pub(super) fn take_off(scenario: &'a Scenario, kind: ControllerKind) -> Result<Self> {
        Ok(Airborne {
            scenario,
            controller: scenario.controller(kind)?,
            plant: scenario.plant(),
            disturbances: scenario.disturbances(),
            meter: super::meter(scenario),
            k: 0,
            outcome: Ok(()),
            seconds: 0.0,
        })
    }

    /// Flies on to control step `k`, or to the scenario's end; nothing once it has stopped.
    pub(super) fn fly_to(&mut self, k: usize) {
        let (rates, limits) = (self.scenario.rates(), self.scenario.limits());
        let end = k.min(rates.steps(self.scenario.duration()));
        if self.outcome.is_err() || self.k >= end {
            return;
        }
        let start = std::time::Instant::now();
        self.outcome = sim::fly_steps(&mut self.meter, &mut self.plant, self.controller.as_mut(), rates, self.k..end, &mut self.disturbances, limits);
        self.k = end;
        self.seconds += start.elapsed().as_secs_f64();
    }

    /// A copy of this flight, the flight of a `scenario` that agrees with its own until its
    /// control step now ([`shared_until`], [`sim::Rates::steps_before`]), flying on as that
    /// scenario's: under its disturbances from now on, measured against its setbacks. `None`
    /// where the controller cannot be copied.
    pub(super) fn continue_as(&self, scenario: &'a Scenario) -> Option<Self> {
        let mut meter = self.meter.clone();
        meter.rescheduled(&scenario.setback_windows());
        Some(Airborne {
            scenario,
            controller: self.controller.fork()?,
            plant: self.plant.clone(),
            disturbances: self.disturbances.continued_as(scenario.disturbances()),
            meter,
            k: self.k,
            outcome: self.outcome.clone(),
            seconds: self.seconds,
        })
    }

    /// The flight, flown to the end or stopped, measured: what [`super::fly_keeping`] gives with
    /// [`super::Keep::Metrics`] once its bound is known ([`Landed::bounded`]).
    pub(super) fn land(self, kind: ControllerKind) -> Result<Landed> {
        let start = std::time::Instant::now();
        let measured = self.meter.finish()?;
        Ok(Landed { controller: kind.name(), outcome: self.outcome, measured, seconds: self.seconds + start.elapsed().as_secs_f64() })
    }
}

impl Landed {
    /// The flight's state at its release, where the catch-up bound starts.
    pub(super) fn release(&self) -> Option<Release> {
        self.measured.release
    }

    /// The flight's result, with `bound` its catch-up bound.
    pub(super) fn bounded(self, bound: Option<Bound>) -> FlightResult {
        FlightResult::metrics_only(self.controller, self.outcome, self.measured.with_bound(bound), self.seconds)
    }
}
