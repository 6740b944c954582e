//! A whole experiment in one TOML file: vehicle, path, schedule, controllers and their
//! parameters, disturbances, rates, duration and seed. Every field is validated
//! before a run, with errors that name it. A `Scenario` describes the experiment and builds its
//! parts (vehicle, reference, controllers, disturbances, limits, the native plant); flying and
//! measuring them is [`crate::flight`]'s. The format is `spec.rs`, the controller factory
//! `controllers.rs`, the TOPP front end `topp.rs`.
//!
//! ```
//! let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap();
//! let scenario = dqmr::scenario::Scenario::from_toml(&text).unwrap();
//! assert_eq!(scenario.controllers().len(), 7); // the paper's five, recovery-optimal and mpcc
//! ```

use crate::allocation::AllocationOptions;
use crate::chart::Atlas;
use crate::control::{Gains, Observer, PidGains, Progress, Recovery, RecoveryVariant, Regulation, RegulationOptions, Tail};
use crate::disturbance::{Disturbance, Disturbances};
use crate::dynamics::State;
use crate::error::{finite, positive, Error, Result};
use crate::metrics;
use crate::path::PathSpec;
use crate::reference::{Reference, TimeLaw};
use crate::sim::{Limits, NativePlant, Rates};
use crate::topp::RotorMargin;
use crate::vehicle::Vehicle;
use nalgebra::Vector3;
use std::sync::Arc;

mod controllers;
mod spec;
mod topp;

pub use controllers::ControllerKind;
use spec::TABLES;
pub use spec::{
    ChartsSpec, GainSpec, GainsSpec, LimitsSpec, ObserverSpec, RatesSpec, RecoveryOptimalSpec, RecoverySpec, RegulationSpec, ScenarioSpec, TimingSpec, ToppSpec, SETTLE_S,
};
pub use topp::TOPP_SPAN;

/// A validated scenario, ready to fly.
#[derive(Clone, Debug)]
pub struct Scenario {
    spec: ScenarioSpec,
    /// Shared with the plants of its episodes ([`NativePlant::sharing`]).
    vehicle: Arc<Vehicle>,
    reference: Reference,
    gains: Gains,
    rates: Rates,
    weights: AllocationOptions,
    pid: PidGains,
    regulation: RegulationOptions,
    controllers: Vec<ControllerKind>,
    mu_max: Option<f64>,
    observer: Observer,
    observed: Vec<ControllerKind>,
    limits: Limits,
    /// The progress governor of `recovery-optimal`, built once (its TOPP grids) and cloned for
    /// each flight.
    progress: std::sync::OnceLock<Progress>,
    /// The tail of its episodes, built once and shared: its allocator (2.6 KB for a hexarotor)
    /// then sits in the cache once for a whole batch of episodes.
    tail: std::sync::OnceLock<Arc<Tail>>,
}

/// The limits of `spec` around `path`: its bounding box ([`crate::path::Path::bounds`]) widened by
/// `max_distance`, and the ground 2 m under its lowest point unless placed.
fn limits(spec: &LimitsSpec, path: &crate::path::Path) -> Result<Limits> {
    crate::error::positive("limits.max_distance", spec.max_distance)?;
    if !(spec.max_tilt_deg > 0.0 && spec.max_tilt_deg <= 180.0) {
        return Err(Error::field("limits.max_tilt_deg", spec.max_tilt_deg, "an angle in (0, 180] degrees"));
    }
    if let Some(z) = spec.ground_z {
        finite("limits.ground_z", &[z])?;
    }
    let (lo, hi) = path.bounds();
    let ground_z = spec.ground.then(|| spec.ground_z.unwrap_or(lo.z - 2.0));
    let margin = Vector3::repeat(spec.max_distance);
    Ok(Limits { ground_z, region: Some((lo - margin, hi + margin)), max_tilt: spec.max_tilt_deg.to_radians() })
}

/// How a scenario that names other files becomes one the core reads.
const RESOLVE: &str = "resolve it first with the Python package (dqmr.Scenario.load(FILE).resolved_toml(), or the scenario.toml that dqmr run writes)";

impl Scenario {
    /// Parses and validates a scenario.
    pub fn from_toml(text: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::Parse(format!("scenario TOML: {}", e.to_string().trim_end())))?;
        // Inheritance is the Python package's (it reads the files a scenario names); the core
        // reads one whole scenario.
        if let Some(base) = table.get("base") {
            return Err(Error::field("base", base, format!("a self-contained scenario: {RESOLVE}")));
        }
        // Serde takes a struct from an array too, field by field in order, dropping extras:
        // `rates = [1000.0, 500.0, 7]` would pass as a table. Refuse it where a table is meant.
        for (name, inner) in TABLES {
            let Some(value) = table.get(*name) else { continue };
            let toml::Value::Table(t) = value else {
                // A file name is the Python package's to read, as `base` is.
                let file = if value.is_str() { format!(" (a file name is read by the Python package: {RESOLVE})") } else { String::new() };
                return Err(Error::field(*name, value, format!("a table [{name}]{file}")));
            };
            for sub in *inner {
                if let Some(v) = t.get(*sub).filter(|v| !v.is_table()) {
                    return Err(Error::field(format!("{name}.{sub}"), v, format!("a table [{name}.{sub}]")));
                }
            }
        }
        // The path's errors as the path gives them, not as text through serde.
        if let Some(toml::Value::Table(path)) = table.get("path") {
            PathSpec::from_table(path.clone())?;
        }
        let spec: ScenarioSpec = toml::Value::Table(table).try_into().map_err(|e| Error::Parse(format!("scenario TOML: {}", e.to_string().trim_end())))?;
        Self::new(spec)
    }

    /// Most physics steps one flight may take (about a minute of computing).
    pub const MAX_PHYSICS_STEPS: u64 = 200_000_000;
    /// Most log rows (control steps) one flight may keep, about 600 bytes each.
    pub const MAX_LOG_ROWS: u64 = 2_000_000;

    /// Validates a parsed scenario.
    /// A `duration` left out becomes the default ([`SETTLE_S`]) in [`Scenario::spec`].
    pub fn new(mut spec: ScenarioSpec) -> Result<Self> {
        positive("gravity", spec.gravity)?;
        finite("start_offset", &spec.start_offset)?;
        let vehicle = spec.vehicle.build()?;
        let path = spec.path.build()?;
        let law = TimeLaw::new(spec.timing.t0, spec.timing.ramp, spec.timing.speed, path.duration())?;
        let held: f64 = spec.disturbances.iter().map(|d| if let Disturbance::Hold { duration, .. } = d { *duration } else { 0.0 }).sum();
        let duration = positive("duration", spec.duration.unwrap_or(law.end_time() + held.max(0.0) + SETTLE_S))?;
        spec.duration = Some(duration);
        let reference = Reference::new(path, law);
        let gains = Gains::new(spec.gains.kp.vector(), spec.gains.kd.vector())?;
        let rates = Rates::from_hz(spec.rates.physics_hz, spec.rates.control_hz)?;
        if duration < rates.control_dt() {
            return Err(Error::field("duration", duration, format!("at least one control period, {} s", rates.control_dt())));
        }
        // Bounds on what one flight may cost, stated before it flies (docs/scenarios.md).
        let longest = (Self::MAX_PHYSICS_STEPS as f64 * rates.physics_dt).min(Self::MAX_LOG_ROWS as f64 * rates.control_dt());
        if duration > longest {
            return Err(Error::field(
                "duration",
                duration,
                format!(
                    "at most {longest} s at physics_hz = {} and control_hz = {} (a flight takes at most {} physics steps and keeps at most {} log rows, about 1.2 GB)",
                    spec.rates.physics_hz,
                    spec.rates.control_hz,
                    Self::MAX_PHYSICS_STEPS,
                    Self::MAX_LOG_ROWS
                ),
            ));
        }
        let weights = spec.allocation;
        weights.validate("allocation")?;
        let pid = spec.pid;
        pid.validate()?;
        spec.se3.validate()?;
        spec.rate_loop.validate()?;
        spec.mpcc.validate()?;
        Atlas::new(spec.charts.max_distance)?;
        let regulation = RegulationOptions { feedforward: true, window: spec.regulation.window, newton_steps: spec.regulation.newton_steps };
        if spec.controllers.is_empty() {
            return Err(Error::field("controllers", "[]", "at least one controller"));
        }
        let controllers = spec.controllers.iter().map(|n| ControllerKind::from_name(n)).collect::<Result<Vec<_>>>()?;
        let needs_recovery = controllers.iter().any(|k| matches!(k, ControllerKind::Recovery | ControllerKind::RecoveryPaper));
        let r = &spec.recovery;
        Recovery::new(RecoveryVariant::SaturationAware, r.k_rc, r.mu_max.unwrap_or(1.0), r.rho_time_constant)?;
        if let Some(k) = r.k_rc_paper {
            Recovery::new(RecoveryVariant::Paper, k, 1.0, 0.0).map_err(|_| Error::field("recovery.k_rc_paper", k, "a finite number >= 0"))?;
        }
        let mu_max = match r.mu_max {
            Some(m) => Some(m),
            None if needs_recovery => Some(Regulation::default_mu_max(&vehicle, spec.gravity, weights, &reference)?),
            None => None,
        };
        RotorMargin::new("topp.margin", spec.topp.margin[0], spec.topp.margin[1])?;
        if !(2..=ToppSpec::MAX_INTERVALS).contains(&spec.topp.intervals) {
            return Err(Error::field(
                "topp.intervals",
                spec.topp.intervals,
                format!("from 2 to {} grid intervals (each costs about 130 bytes and a small LP per profile)", ToppSpec::MAX_INTERVALS),
            ));
        }
        let observer = Observer::new(spec.observer.bandwidth, spec.observer.limit)?;
        // "all": every controller with outputs to observe.
        let observed = if spec.observer.controllers.iter().any(|n| n == ObserverSpec::ALL) {
            ControllerKind::ALL.into_iter().filter(|k| k.observes()).collect()
        } else {
            spec.observer
                .controllers
                .iter()
                .map(|n| {
                    ControllerKind::from_name(n).map_err(|_| {
                        Error::field(
                            "observer.controllers",
                            n,
                            "controllers with outputs to observe: tracking, regulation, regulation-30, recovery, recovery-paper, recovery-optimal, mpcc, or \"all\"",
                        )
                    })
                })
                .collect::<Result<Vec<_>>>()?
        };
        if let Some(k) = observed.iter().find(|k| !k.observes()) {
            return Err(Error::field("observer.controllers", k.name(), "controllers with outputs to observe (the PID has its integral; SE(3) tracking has no linearized outputs)"));
        }
        let limits = limits(&spec.limits, reference.path())?;
        let s = Scenario {
            spec: spec.clone(),
            vehicle: Arc::new(vehicle),
            reference,
            gains,
            rates,
            weights,
            pid,
            regulation,
            controllers,
            mu_max,
            observer,
            observed,
            limits,
            progress: Default::default(),
            tail: Default::default(),
        };
        if let Some(reason) = s.limits.violation(&s.initial_state()) {
            return Err(Error::field("start_offset", format!("{:?}", spec.start_offset), format!("a start within the [limits] ({reason})")));
        }
        s.disturbances_seeded(s.spec.seed)?;
        for k in &s.controllers {
            s.controller(*k)?;
        }
        Ok(s)
    }

    /// The parsed file.
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }
    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }
    /// Path and schedule.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
    /// Controllers to fly, in order.
    pub fn controllers(&self) -> &[ControllerKind] {
        &self.controllers
    }
    /// μ_max in use (given, or derived from the rotor limits), if any controller needs it.
    pub fn mu_max(&self) -> Option<f64> {
        self.mu_max
    }
    /// Rates.
    pub fn rates(&self) -> &Rates {
        &self.rates
    }
    /// Hold windows `(start, end)`.
    pub fn hold_windows(&self) -> Vec<(f64, f64)> {
        crate::disturbance::hold_windows(&self.spec.disturbances)
    }

    /// Flight time, s: the file's `duration`, or its default.
    pub fn duration(&self) -> f64 {
        self.spec.duration.expect("set in Scenario::new")
    }

    /// The windows `(start, end)` of the holds, pulses and gusts: what can set the vehicle back
    /// ([`crate::disturbance::setback_windows`]).
    pub fn setback_windows(&self) -> Vec<(f64, f64)> {
        crate::disturbance::setback_windows(&self.spec.disturbances)
    }

    /// The hold that ends last, `(start, end)` s.
    pub fn last_hold(&self) -> Option<(f64, f64)> {
        metrics::last_window(&self.hold_windows())
    }

    /// The end of the last hold, pulse or gust, s: the release, where the recovery is timed
    /// from and the catch-up bound starts ([`Scenario::bound_after`]). `None` without one.
    pub fn release_time(&self) -> Option<f64> {
        metrics::last_release(&self.setback_windows())
    }

    /// From when the metrics count "after the release" (`lambda_max_after_release_m`,
    /// `delta_recovery_time_s`), s: the release, or the schedule's start where nothing sets the
    /// vehicle back.
    pub fn after_release(&self) -> f64 {
        metrics::counted_from(self.release_time(), self.reference.time_law().t0())
    }

    /// The `[limits]` that stop a flight.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The scenario's disturbances, their random draws from `seed` instead of the file's.
    pub fn disturbances_seeded(&self, seed: u64) -> Result<Disturbances> {
        let d = Disturbances::new(self.spec.disturbances.clone(), self.spec.sensor_noise, self.duration(), self.rates.physics_dt, seed)?;
        match &self.spec.estimator {
            Some(spec) => d.with_estimator(spec, self.rates.control_dt()),
            None => Ok(d),
        }
    }

    /// The scenario's disturbances, their random draws from the file's `seed`.
    pub fn disturbances(&self) -> Disturbances {
        self.disturbances_seeded(self.spec.seed).expect("validated in Scenario::new")
    }

    /// The start: hovering at the path's first pose, plus `start_offset`.
    pub fn initial_state(&self) -> State {
        let path = self.reference.path();
        State::from_pose(&(path.position(0.0) + Vector3::from(self.spec.start_offset)), &path.attitude(0.0), Vector3::zeros(), Vector3::zeros())
    }

    /// The native plant at the scenario's start, sharing the scenario's vehicle.
    pub fn plant(&self) -> NativePlant {
        NativePlant::sharing(self.vehicle.clone(), self.spec.gravity, self.initial_state())
    }

    /// The tail of the episodes of this scenario ([`Scenario::tail`]), built once and shared:
    /// its allocator (2.6 KB for a hexarotor) then sits in the cache once for a whole batch.
    pub fn shared_tail(&self) -> Arc<Tail> {
        self.tail.get_or_init(|| Arc::new(self.tail())).clone()
    }

    /// dqmr's tail for a controller of one's own on this scenario's vehicle, gravity,
    /// allocation weights, rate loop and schedule.
    pub fn tail(&self) -> Tail {
        Tail::new(&self.vehicle, self.spec.gravity, self.weights, self.spec.rate_loop, *self.reference.time_law())
    }
}
