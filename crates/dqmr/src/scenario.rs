//! A whole experiment in one TOML file: vehicle, path, schedule, controllers and their
//! parameters, disturbances, rates, duration and seed. Every field is validated
//! before a run, with errors that name it.
//!
//! ```
//! let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap();
//! let scenario = dqmr::scenario::Scenario::from_toml(&text).unwrap();
//! assert_eq!(scenario.controllers().len(), 6);
//! ```

use crate::allocation::AllocationWeights;
use crate::chart::Atlas;
use crate::control::{
    Controller, Gains, Observer, Pid, PidGains, Progress, ProgressOptions, Recovery, RecoveryOptimal, RecoveryVariant, Regulation, RegulationOptions, Tail, Tracking,
};
use crate::disturbance::{Disturbance, Disturbances, SensorNoise};
use crate::dynamics::State;
use crate::episode::Episode;
use crate::error::{finite, positive, Error, Result};
use crate::metrics::{self, FlightMetrics, Meter, PathErrors, Release};
use crate::path::PathSpec;
use crate::reference::{Reference, TimeLaw};
use crate::sim::{self, Flight, Limits, NativePlant, Plant, Rates};
use crate::topp::{CatchUp, Discretization, Options, RotorMargin, Topp, WrenchSet};
use crate::vehicle::{Vehicle, VehicleSpec, GRAVITY};
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The controllers a scenario can fly, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
pub enum ControllerKind {
    /// PD trajectory tracking (Observation 1).
    #[serde(rename = "tracking")]
    Tracking,
    /// Cascaded PID baseline.
    #[serde(rename = "pid")]
    Pid,
    /// Maneuver regulation (29), with μ_d.
    #[serde(rename = "regulation")]
    Regulation,
    /// Maneuver regulation (30), without μ_d.
    #[serde(rename = "regulation-30")]
    RegulationNoFeedforward,
    /// Maneuver regulation with the saturation-aware recovery term.
    #[serde(rename = "recovery")]
    Recovery,
    /// Maneuver regulation with recovery (32) as printed.
    #[serde(rename = "recovery-paper")]
    RecoveryPaper,
    /// Time-optimal recovery: the reference's progress governed by TOPP, leashed to the vehicle.
    #[serde(rename = "recovery-optimal")]
    RecoveryOptimal,
}

impl ControllerKind {
    /// Every kind, in the order reports list them.
    pub const ALL: [ControllerKind; 7] = [
        ControllerKind::Tracking,
        ControllerKind::Pid,
        ControllerKind::Regulation,
        ControllerKind::RegulationNoFeedforward,
        ControllerKind::Recovery,
        ControllerKind::RecoveryPaper,
        ControllerKind::RecoveryOptimal,
    ];

    /// What a scenario flies when it names none: the paper's comparison (docs/paper.md).
    pub const DEFAULT: [ControllerKind; 6] =
        [ControllerKind::Tracking, ControllerKind::Pid, ControllerKind::Regulation, ControllerKind::Recovery, ControllerKind::RecoveryPaper, ControllerKind::RecoveryOptimal];

    /// The name used in files, logs and plots.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Tracking => "tracking",
            ControllerKind::Pid => "pid",
            ControllerKind::Regulation => "regulation",
            ControllerKind::RegulationNoFeedforward => "regulation-30",
            ControllerKind::Recovery => "recovery",
            ControllerKind::RecoveryPaper => "recovery-paper",
            ControllerKind::RecoveryOptimal => "recovery-optimal",
        }
    }

    /// The kind of a name.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| Error::field("controllers", name, format!("one of {}", Self::ALL.map(|k| k.name()).join(", "))))
    }
}

/// Scalar or per-channel gain.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
#[allow(missing_docs)]
pub enum GainSpec {
    Uniform(f64),
    PerChannel([f64; 6]),
}

// By hand, so that a wrong value says what a gain is (serde's untagged enum says only "data did
// not match any variant").
impl<'de> Deserialize<'de> for GainSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = GainSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a gain (a number) or 6 gains [x, y, z, roll, pitch, yaw]")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> std::result::Result<GainSpec, E> {
                Ok(GainSpec::Uniform(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<GainSpec, E> {
                Ok(GainSpec::Uniform(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<GainSpec, E> {
                Ok(GainSpec::Uniform(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<GainSpec, A::Error> {
                let mut k = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    k.push(x);
                }
                <[f64; 6]>::try_from(k.as_slice()).map(GainSpec::PerChannel).map_err(|_| serde::de::Error::invalid_length(k.len(), &"6 gains [x, y, z, roll, pitch, yaw]"))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// `[[disturbances]]`, each entry parsed alone so that an error says which one.
fn indexed_disturbances<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<Disturbance>, D::Error> {
    let entries = Vec::<toml::Value>::deserialize(d)?;
    entries.into_iter().enumerate().map(|(i, v)| Disturbance::deserialize(v).map_err(|e| serde::de::Error::custom(format!("disturbances[{i}]: {}", e.message())))).collect()
}

impl schemars::JsonSchema for GainSpec {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "GainSpec".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "oneOf": [
                {"type": "number", "exclusiveMinimum": 0.0},
                {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0.0}, "minItems": 6, "maxItems": 6}
            ]
        })
    }
}

impl GainSpec {
    fn vector(&self) -> Vector6<f64> {
        match self {
            GainSpec::Uniform(k) => Vector6::repeat(*k),
            GainSpec::PerChannel(k) => Vector6::from(*k),
        }
    }
}

/// `[gains]`: the gains K = [K_p K_d] of the linearizing controllers' PD on the output error
/// (30), one number for every channel or six `[x, y, z, roll, pitch, yaw]`. The default is one
/// critically damped pair (k_d = 2√k_p): error time constant 0.5 s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct GainsSpec {
    /// Proportional gain k_p.
    #[schemars(extend("unit" = "1/s²"))]
    pub kp: GainSpec,
    /// Derivative gain k_d.
    #[schemars(extend("unit" = "1/s"))]
    pub kd: GainSpec,
}

impl Default for GainsSpec {
    fn default() -> Self {
        GainsSpec { kp: GainSpec::Uniform(4.0), kd: GainSpec::Uniform(4.0) }
    }
}

/// `[timing]`: the schedule σ(t) along the path: hover at its start until `t0`, speed up at
/// constant σ'' over `ramp`, then `speed` seconds of path per second.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct TimingSpec {
    /// Start of motion (the paper's 5 s).
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub t0: f64,
    /// Length of the constant-acceleration start, from rest to `speed` (0: a step in speed).
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub ramp: f64,
    /// Path seconds per second once the ramp is over (1: the path's own pace).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub speed: f64,
}

impl Default for TimingSpec {
    fn default() -> Self {
        TimingSpec { t0: 5.0, ramp: 2.0, speed: 1.0 }
    }
}

/// `[rates]`: the plant's integration rate and the controller's rate (a whole number of
/// physics steps per control step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RatesSpec {
    /// Physics steps per second (RK4).
    #[schemars(extend("unit" = "Hz", "exclusiveMinimum" = 0.0))]
    pub physics_hz: f64,
    /// Control steps per second; divides `physics_hz`.
    #[schemars(extend("unit" = "Hz", "exclusiveMinimum" = 0.0))]
    pub control_hz: f64,
}

impl Default for RatesSpec {
    fn default() -> Self {
        RatesSpec { physics_hz: 1000.0, control_hz: 500.0 }
    }
}

/// `[regulation]`: how maneuver regulation finds τ*, the reference time that minimizes the
/// distance from the state to the desired trajectory (28).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RegulationSpec {
    /// Search window around the previous τ*.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub window: f64,
    /// Newton steps on the distance per control step, from the previous τ* moved on at its rate
    /// (a 16-point grid on the window where the distance is not convex there).
    pub newton_steps: usize,
}

impl Default for RegulationSpec {
    fn default() -> Self {
        let d = RegulationOptions::default();
        RegulationSpec { window: d.window, newton_steps: d.newton_steps }
    }
}

/// `[charts]`: how the feedback-linearizing controllers re-anchor their outputs (docs/model.md,
/// "Charts"). Attitudes always re-anchor past 90°.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ChartsSpec {
    /// Largest distance of the vehicle from its chart's origin before the chart moves (`inf`:
    /// never).
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub max_distance: f64,
}

impl Default for ChartsSpec {
    fn default() -> Self {
        ChartsSpec { max_distance: crate::chart::DEFAULT_MAX_DISTANCE }
    }
}

/// `[recovery]`: the recovery term of `recovery` and `recovery-paper`, which speeds the
/// reference up while the linearizing input ‖μ‖ stays under μ_max (32).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RecoverySpec {
    /// Gain of `recovery`: ρ's target is clamp(k_rc (μ_max − ‖μ‖), 0, 1).
    #[schemars(extend("minimum" = 0.0))]
    pub k_rc: f64,
    /// Gain of `recovery-paper`, ρ = k_rc_paper |‖μ‖ − μ_max| as printed in (32) (default: k_rc).
    #[schemars(extend("minimum" = 0.0))]
    pub k_rc_paper: Option<f64>,
    /// The bound on ‖μ‖ (default: the largest ball of μ the rotors deliver in every direction
    /// along the nominal trajectory).
    #[schemars(extend("unit" = "units of μ (m/s², rad/s²)", "exclusiveMinimum" = 0.0))]
    pub mu_max: Option<f64>,
    /// Time constant of the lag through which ρ follows its target (`recovery` only).
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub rho_time_constant: f64,
}

impl Default for RecoverySpec {
    fn default() -> Self {
        RecoverySpec { k_rc: 10.0, k_rc_paper: None, mu_max: None, rho_time_constant: 0.2 }
    }
}

/// `[recovery_optimal]`: the progress governor of `recovery-optimal` (docs/control.md), which
/// advances the reference as fast as the time-optimal bound allows; its grid is `[topp]`'s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RecoveryOptimalSpec {
    /// How far the reference may lead the vehicle's own path point at the nominal pace, in
    /// path parameter.
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub leash: f64,
    /// How far it may lead a vehicle that stands still (0 < probe <= leash).
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub probe: f64,
    /// Fraction of the rotors' deceleration the braking curves plan with, in (0, 1].
    #[schemars(extend("exclusiveMinimum" = 0.0, "maximum" = 1.0))]
    pub brake: f64,
    /// Gain of the reference's speed on its target speed.
    #[schemars(extend("unit" = "1/s", "exclusiveMinimum" = 0.0))]
    pub gain: f64,
    /// Largest rate of change of the reference's acceleration where the rotors force none.
    #[schemars(extend("unit" = "1/s³", "exclusiveMinimum" = 0.0))]
    pub jerk: f64,
    /// Fraction of ω_max² kept off both ends of the rotor range by the speed cap.
    #[schemars(extend("minimum" = 0.0))]
    pub reserve: f64,
    /// `[lo, hi]`, fractions of ω_max²: the range for the path's wrench and the controller's
    /// extra together.
    pub rotor_range: [f64; 2],
}

impl Default for RecoveryOptimalSpec {
    fn default() -> Self {
        let o = ProgressOptions::default();
        RecoveryOptimalSpec { leash: o.leash, probe: o.probe, brake: o.brake, gain: o.gain, jerk: o.jerk, reserve: o.reserve, rotor_range: [0.02, 0.97] }
    }
}

/// `[observer]`: the disturbance observer of the linearizing controllers (docs/control.md),
/// for the controllers named (by default the time-optimal recovery only: the paper's controllers
/// fly the PD as printed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverSpec {
    /// Bandwidth of the estimate.
    #[schemars(extend("unit" = "rad/s", "exclusiveMinimum" = 0.0))]
    pub bandwidth: f64,
    /// Bound on each channel of the estimate.
    #[schemars(extend("unit" = "units of μ (m/s², rad/s²)", "minimum" = 0.0))]
    pub limit: f64,
    /// Which controllers use it: any but pid.
    #[schemars(with = "Vec<ControllerKind>")]
    pub controllers: Vec<String>,
}

impl Default for ObserverSpec {
    fn default() -> Self {
        ObserverSpec { bandwidth: 10.0, limit: 0.5, controllers: vec![ControllerKind::RecoveryOptimal.name().to_string()] }
    }
}

/// `[limits]`: where a flight counts as crashed and stops with the reason: a ground plane, a
/// distance from the path's bounding box, a tilt from upright.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsSpec {
    /// Whether there is a ground plane.
    pub ground: bool,
    /// Its height, world z (default: 2 m below the path's lowest point).
    #[schemars(extend("unit" = "m"))]
    pub ground_z: Option<f64>,
    /// How far outside the path's bounding box the vehicle may go.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub max_distance: f64,
    /// Largest tilt of the body z axis from world up.
    #[schemars(extend("unit" = "deg", "exclusiveMinimum" = 0.0, "maximum" = 180.0))]
    pub max_tilt_deg: f64,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        LimitsSpec { ground: true, ground_z: None, max_distance: 10.0, max_tilt_deg: 90.0 }
    }
}

/// A scenario file. Only `vehicle` and `path` are required; everything else has the paper's
/// values (docs/scenario-reference.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// A name for reports and output files.
    #[serde(default)]
    pub name: Option<String>,
    /// One line on what the scenario is for.
    #[serde(default)]
    pub description: Option<String>,
    /// Flight time (default: the schedule's end, plus every hold, plus 10 s to settle).
    #[serde(default)]
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: Option<f64>,
    /// Seed of every random draw (turbulence, sensor noise).
    #[serde(default)]
    pub seed: u64,
    /// Gravitational acceleration, along world −z.
    #[serde(default = "gravity")]
    #[schemars(extend("unit" = "m/s²", "exclusiveMinimum" = 0.0))]
    pub gravity: f64,
    /// The controllers to fly, each over the whole scenario.
    #[serde(default = "default_controllers")]
    #[schemars(with = "Vec<ControllerKind>")]
    pub controllers: Vec<String>,
    /// Start this far from the path's first point (default: on it, hovering).
    #[serde(default)]
    #[schemars(extend("unit" = "m"))]
    pub start_offset: [f64; 3],
    /// `[vehicle]`: the airframe.
    pub vehicle: VehicleSpec,
    /// `[path]`: the desired path's geometry and attitude.
    pub path: PathSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub timing: TimingSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub rates: RatesSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub gains: GainsSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub regulation: RegulationSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub charts: ChartsSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub recovery: RecoverySpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub recovery_optimal: RecoveryOptimalSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub observer: ObserverSpec,
    #[serde(default)]
    #[allow(missing_docs)]
    pub limits: LimitsSpec,
    /// `[pid]`: the cascaded PID baseline.
    #[serde(default)]
    pub pid: PidGains,
    /// `[allocation]`: how the rotors share a wrench they cannot all deliver.
    #[serde(default)]
    pub allocation: AllocationWeights,
    /// `[[disturbances]]`: what happens to the vehicle besides its controller, by `kind`.
    #[serde(default, deserialize_with = "indexed_disturbances")]
    pub disturbances: Vec<Disturbance>,
    /// `[sensor_noise]`: Gaussian noise on the state the controllers see.
    #[serde(default)]
    pub sensor_noise: SensorNoise,
    #[serde(default)]
    #[allow(missing_docs)]
    pub topp: ToppSpec,
}

fn gravity() -> f64 {
    GRAVITY
}

fn default_controllers() -> Vec<String> {
    ControllerKind::DEFAULT.map(|k| k.name().to_string()).to_vec()
}

/// Seconds a default `duration` leaves after the schedule's end and every hold, for a late
/// controller to arrive: maneuver regulation ends the paper's flight 7 to 9 s late.
pub const SETTLE_S: f64 = 10.0;

/// `[topp]`: the rotor range and grid of the time-optimal bound (docs/topp.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ToppSpec {
    /// `[lo, hi]`, fractions of ω_max²: the rotor range the bound may use.
    pub margin: [f64; 2],
    /// Grid intervals over the whole path (a sub-range gets its share, at least 2).
    #[schemars(extend("minimum" = 2))]
    pub intervals: usize,
    /// Where the limits hold on each grid interval.
    pub discretization: Discretization,
}

impl Default for ToppSpec {
    fn default() -> Self {
        let m = RotorMargin::default();
        let o = Options::default();
        ToppSpec { margin: [m.lo, m.hi], intervals: o.intervals, discretization: o.discretization }
    }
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

/// The tables of a scenario file, with the tables inside them.
const TABLES: &[(&str, &[&str])] = &[
    ("vehicle", &[]),
    ("path", &["attitude"]),
    ("timing", &[]),
    ("rates", &[]),
    ("gains", &[]),
    ("regulation", &[]),
    ("charts", &[]),
    ("recovery", &[]),
    ("recovery_optimal", &[]),
    ("observer", &[]),
    ("limits", &[]),
    ("pid", &[]),
    ("allocation", &[]),
    ("sensor_noise", &[]),
    ("topp", &[]),
];

/// A validated scenario, ready to fly.
#[derive(Clone, Debug)]
pub struct Scenario {
    spec: ScenarioSpec,
    /// Shared with the plants of its episodes ([`NativePlant::sharing`]).
    vehicle: Arc<Vehicle>,
    reference: Reference,
    gains: Gains,
    rates: Rates,
    weights: AllocationWeights,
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

/// What recovery-optimal's progress governor is built from: path, vehicle, gravity, schedule,
/// `[topp]` and `[recovery_optimal]`.
type ProgressKey = (PathSpec, VehicleSpec, f64, TimingSpec, ToppSpec, RecoveryOptimalSpec);

/// Progress governors built last ([`Scenario::progress`]).
static BUILT_PROGRESS: crate::recent::Recent<ProgressKey, Progress, 4> = crate::recent::Recent::new();

/// A metrics-only flight of a scenario between two control steps, owning what it carries, so
/// that it can be copied mid-air and flown on as the flight of another scenario that agrees with
/// it so far ([`Scenario::shared_until`]): how [`crate::batch`] flies the start such flights
/// share once.
pub(crate) struct Airborne<'a> {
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
    /// Which controller: a [`ControllerKind`]'s name, or the name given to
    /// [`Scenario::fly_with`].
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
}

impl Scenario {
    /// Parses and validates a scenario.
    pub fn from_toml(text: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::Parse(format!("scenario TOML: {}", e.to_string().trim_end())))?;
        // Inheritance is the Python package's (it reads the files a scenario names); the core
        // reads one whole scenario.
        if let Some(base) = table.get("base") {
            return Err(Error::field(
                "base",
                base,
                "a self-contained scenario: resolve it first with the Python package (dqmr.Scenario.load(FILE).resolved_toml(), or the scenario.toml that dqmr run writes)",
            ));
        }
        // Serde takes a struct from an array too, field by field in order, dropping extras:
        // `rates = [1000.0, 500.0, 7]` would pass as a table. Refuse it where a table is meant.
        for (name, inner) in TABLES {
            let Some(value) = table.get(*name) else { continue };
            let toml::Value::Table(t) = value else {
                return Err(Error::field(*name, value, format!("a table [{name}]")));
            };
            for sub in *inner {
                if let Some(v) = t.get(*sub).filter(|v| !v.is_table()) {
                    return Err(Error::field(format!("{name}.{sub}"), v, format!("a table [{name}.{sub}]")));
                }
            }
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
        positive("allocation.force", weights.force)?;
        positive("allocation.torque", weights.torque)?;
        let pid = spec.pid;
        pid.validate()?;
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
        if spec.topp.intervals < 2 {
            return Err(Error::field("topp.intervals", spec.topp.intervals, "at least 2 grid intervals"));
        }
        let observer = Observer::new(spec.observer.bandwidth, spec.observer.limit)?;
        let observed = spec
            .observer
            .controllers
            .iter()
            .map(|n| {
                ControllerKind::from_name(n).map_err(|_| {
                    Error::field("observer.controllers", n, "controllers with outputs to observe: tracking, regulation, regulation-30, recovery, recovery-paper, recovery-optimal")
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if observed.contains(&ControllerKind::Pid) {
            return Err(Error::field("observer.controllers", "pid", "controllers with outputs to observe (the PID has its integral)"));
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
        s.try_disturbances()?;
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

    /// The scenario's disturbances, their random draws from `seed`.
    fn disturbances_seeded(&self, seed: u64) -> Result<Disturbances> {
        Disturbances::new(self.spec.disturbances.clone(), self.spec.sensor_noise, self.duration(), self.rates.physics_dt, seed)
    }

    fn try_disturbances(&self) -> Result<Disturbances> {
        self.disturbances_seeded(self.spec.seed)
    }

    fn disturbances(&self) -> Disturbances {
        self.try_disturbances().expect("validated in Scenario::new")
    }

    /// A fresh controller of `kind`.
    pub fn controller(&self, kind: ControllerKind) -> Result<Box<dyn Controller>> {
        let (v, g, w, r) = (&self.vehicle, self.spec.gravity, self.weights, self.reference.clone());
        let rc = &self.spec.recovery;
        // A recovery controller the file does not list still flies, with the default μ_max.
        let recovery = |variant, k_rc: f64| {
            let lag = if variant == RecoveryVariant::Paper { 0.0 } else { rc.rho_time_constant };
            let mu_max = match self.mu_max {
                Some(m) => m,
                None => Regulation::default_mu_max(v, g, w, &self.reference)?,
            };
            Recovery::new(variant, k_rc, mu_max, lag)
        };
        let atlas = Atlas::new(self.spec.charts.max_distance)?;
        let observer = self.observed.contains(&kind).then_some(self.observer);
        let regulation =
            |options, recovery| Ok::<_, Error>(Box::new(Regulation::new(v, g, w, self.gains, r.clone(), options, recovery)?.with_atlas(atlas).with_observer(observer)));
        Ok(match kind {
            ControllerKind::Tracking => Box::new(Tracking::new(v, g, w, self.gains, r.clone())?.with_atlas(atlas).with_observer(observer)),
            ControllerKind::Pid => Box::new(Pid::new(v, g, w, self.pid, r.clone())?),
            ControllerKind::Regulation => regulation(self.regulation, None)?,
            ControllerKind::RegulationNoFeedforward => regulation(RegulationOptions { feedforward: false, ..self.regulation }, None)?,
            ControllerKind::Recovery => regulation(self.regulation, Some(recovery(RecoveryVariant::SaturationAware, rc.k_rc)?))?,
            ControllerKind::RecoveryPaper => regulation(self.regulation, Some(recovery(RecoveryVariant::Paper, rc.k_rc_paper.unwrap_or(rc.k_rc))?))?,
            ControllerKind::RecoveryOptimal => Box::new(RecoveryOptimal::new(v, g, w, self.gains, observer, r.clone(), self.progress()?)?.with_atlas(atlas)),
        })
    }

    /// The progress governor of `recovery-optimal` (`[recovery_optimal]` on the `[topp]` grid),
    /// shared by the scenarios of one path, vehicle, schedule and grid (a sweep's runs; its two
    /// TOPP grids were 2.8 ms of building each such scenario).
    fn progress(&self) -> Result<Progress> {
        if let Some(p) = self.progress.get() {
            return Ok(p.clone());
        }
        let sp = &self.spec;
        let key = (sp.path.clone(), sp.vehicle.clone(), sp.gravity, sp.timing.clone(), sp.topp.clone(), sp.recovery_optimal.clone());
        let progress = BUILT_PROGRESS.get_or_build(&key, || {
            let o = &self.spec.recovery_optimal;
            let options = ProgressOptions { leash: o.leash, probe: o.probe, brake: o.brake, gain: o.gain, jerk: o.jerk, reserve: o.reserve };
            let end = self.reference.path().duration();
            let reserved = self.topp(0.0, end, Some(self.topp_margin().reserve(o.reserve)))?;
            let [lo, hi] = o.rotor_range;
            let physical = WrenchSet::new(&self.vehicle, RotorMargin::new("recovery_optimal.rotor_range", lo, hi)?)?;
            Progress::new(self.topp(0.0, end, None)?, &reserved, physical, *self.reference.time_law(), options)
        })?;
        Ok(self.progress.get_or_init(|| progress).clone())
    }

    /// The rotor range of the TOPP bound, `[topp] margin`.
    pub fn topp_margin(&self) -> RotorMargin {
        RotorMargin { lo: self.spec.topp.margin[0], hi: self.spec.topp.margin[1] }
    }

    /// TOPP on the scenario's path between `s0` and `s1` for its vehicle and gravity, on the
    /// `[topp]` grid density (intervals per path duration, at least 2), with `margin` or the
    /// scenario's.
    pub fn topp(&self, s0: f64, s1: f64, margin: Option<RotorMargin>) -> Result<Topp> {
        let path = self.reference.path();
        let n = ((self.spec.topp.intervals as f64 * (s1 - s0) / path.duration()).ceil() as usize).max(2);
        let options = Options { margin: margin.unwrap_or(self.topp_margin()), intervals: n, discretization: self.spec.topp.discretization };
        Topp::new(path, &self.vehicle, self.spec.gravity, s0, s1, &options)
    }

    /// The catch-up bound from `(s, ṡ)` at time `t` on the scenario's schedule
    /// ([`Topp::catch_up`]).
    pub fn catch_up_bound(&self, t: f64, s: f64, s_dot: f64, margin: Option<RotorMargin>) -> Result<CatchUp> {
        self.topp(s, self.reference.path().duration(), margin)?.catch_up(self.reference.time_law(), t, s_dot)
    }

    /// The start: hovering at the path's first pose, plus `start_offset`.
    pub fn initial_state(&self) -> State {
        let path = self.reference.path();
        State::from_pose(&(path.position(0.0) + Vector3::from(self.spec.start_offset)), &path.attitude(0.0), Vector3::zeros(), Vector3::zeros())
    }

    /// Flies `kind` over the whole scenario on the native plant and measures it.
    pub fn fly(&self, kind: ControllerKind) -> Result<FlightResult> {
        self.fly_on(kind, &mut NativePlant::new(&self.vehicle, self.spec.gravity, self.initial_state()))
    }

    /// Flies `kind` over the whole scenario on `plant` (which must start at
    /// [`Scenario::initial_state`]) and measures it.
    pub fn fly_on(&self, kind: ControllerKind, plant: &mut dyn Plant) -> Result<FlightResult> {
        self.fly_controller_on(kind.name(), self.controller(kind)?.as_mut(), plant)
    }

    /// Flies a controller of one's own, called `name` in the result, over the whole scenario on
    /// the native plant: its disturbances, noise, limits, log and metrics, as a built-in's
    /// ([`crate::control::external`]).
    pub fn fly_with(&self, name: &str, controller: &mut dyn Controller) -> Result<FlightResult> {
        self.fly_controller_on(name, controller, &mut NativePlant::new(&self.vehicle, self.spec.gravity, self.initial_state()))
    }

    /// This scenario's flight to step from outside ([`crate::episode`]), its random draws
    /// (turbulence, sensor noise) from `seed` instead of the file's.
    pub fn episode(&self, seed: u64) -> Result<Episode> {
        let disturbances = self.disturbances_seeded(seed)?;
        let plant = NativePlant::sharing(self.vehicle.clone(), self.spec.gravity, self.initial_state());
        let steps = self.rates.steps(self.duration());
        let tail = self.tail.get_or_init(|| Arc::new(self.tail())).clone();
        Episode::new(plant, disturbances, self.rates, self.limits, tail, self.reference.path().clone(), *self.reference.time_law(), steps)
    }

    /// dqmr's tail for a controller of one's own on this scenario's vehicle, gravity,
    /// allocation weights and schedule.
    pub fn tail(&self) -> Tail {
        Tail::new(&self.vehicle, self.spec.gravity, self.weights, *self.reference.time_law())
    }

    /// Flies `controller` on `plant` and measures it.
    pub fn fly_controller_on(&self, name: &str, controller: &mut dyn Controller, plant: &mut dyn Plant) -> Result<FlightResult> {
        self.fly_keeping(name, controller, plant, Keep::Full)
    }

    /// Flies `controller` on `plant`, measures it and keeps what `keep` says of the log.
    ///
    /// ```
    /// use dqmr::scenario::{ControllerKind, Keep, Scenario};
    /// use dqmr::sim::NativePlant;
    ///
    /// let s = Scenario::from_toml(&std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap();
    /// let full = s.fly(ControllerKind::Tracking).unwrap();
    /// let mut c = s.controller(ControllerKind::Tracking).unwrap();
    /// let mut plant = NativePlant::new(s.vehicle(), s.spec().gravity, s.initial_state());
    /// let lean = s.fly_keeping("tracking", c.as_mut(), &mut plant, Keep::Metrics).unwrap();
    /// assert!(lean.flight.log.is_empty());
    /// assert_eq!(lean.metrics, full.metrics);
    /// ```
    pub fn fly_keeping(&self, name: &str, controller: &mut dyn Controller, plant: &mut dyn Plant, keep: Keep) -> Result<FlightResult> {
        let start = std::time::Instant::now();
        let mut disturbances = self.disturbances();
        let (rates, duration, limits) = (&self.rates, self.duration(), &self.limits);
        let mut result = if keep == Keep::Metrics {
            let mut meter = self.meter();
            let outcome = sim::fly_recording(&mut meter, plant, controller, rates, duration, &mut disturbances, limits);
            self.measured(name, meter, outcome)?
        } else {
            let mut log = sim::Log::with_capacity(rates.steps(duration));
            let outcome = sim::fly_recording(&mut log, plant, controller, rates, duration, &mut disturbances, limits);
            let (s_desired, errors, metrics) = self.measure(&log)?;
            FlightResult { controller: name.to_string(), flight: Flight { log, outcome }, s_desired, errors, metrics, seconds: 0.0 }
        };
        if let Keep::Every(n) = keep {
            result.decimate(n);
        }
        result.seconds = start.elapsed().as_secs_f64();
        Ok(result)
    }

    /// How this scenario's flights are measured as they fly.
    fn meter(&self) -> Meter<'_> {
        Meter::new(self.reference.path(), self.reference.time_law(), &self.hold_windows(), &self.vehicle, 1.0)
    }

    /// A metrics-only flight's result from its meter and outcome.
    fn measured(&self, name: &str, meter: Meter, outcome: Result<()>) -> Result<FlightResult> {
        let (mut result, release) = Self::unbounded(name, meter, outcome)?;
        result.metrics.catch_up_bound_s = release.and_then(|r| self.bound_after(&r));
        Ok(result)
    }

    /// [`Scenario::measured`] but for the catch-up bound, and the state it starts from.
    fn unbounded(name: &str, meter: Meter, outcome: Result<()>) -> Result<(FlightResult, Option<Release>)> {
        let (metrics, release) = meter.finish()?;
        let flight = Flight { log: sim::Log::default(), outcome };
        Ok((FlightResult { controller: name.to_string(), flight, s_desired: Vec::new(), errors: PathErrors::default(), metrics, seconds: 0.0 }, release))
    }

    /// The time up to which a flight of this scenario and one of `other` under the same
    /// controller are one flight, s: where the scenarios are the same but for their names,
    /// descriptions, durations and disturbances, the shorter duration, the time their
    /// disturbances part ([`crate::disturbance::shared_until`]) or, where their last holds end
    /// apart, the first of those ends (the metrics count "after the release" from it), whichever
    /// is first; 0 otherwise.
    ///
    /// ```
    /// use dqmr::scenario::Scenario;
    /// let paper = std::fs::read_to_string("../../scenarios/paper.toml").unwrap();
    /// let held = |d: &str| Scenario::from_toml(&paper.replace("duration = 7.0", &format!("duration = {d}"))).unwrap();
    /// // Held from 9 s for 3 s or for 7 s: one flight until the shorter hold ends.
    /// assert_eq!(held("3.0").shared_until(&held("7.0")), 12.0);
    /// let other_seed = Scenario::from_toml(&paper.replace("seed = 1", "seed = 2")).unwrap();
    /// assert_eq!(held("7.0").shared_until(&other_seed), 0.0);
    /// ```
    pub fn shared_until(&self, other: &Scenario) -> f64 {
        if self.trunk_spec() != other.trunk_spec() {
            return 0.0;
        }
        self.schedule_shared_until(other)
    }

    /// What flights of one controller must have in common to share their start: the spec but
    /// its name, description, duration and disturbances.
    fn trunk_spec(&self) -> ScenarioSpec {
        ScenarioSpec { name: None, description: None, duration: None, disturbances: Vec::new(), ..self.spec.clone() }
    }

    /// [`Scenario::trunk_spec`] as text, to group many scenarios by (`None`: not groupable).
    pub(crate) fn trunk_key(&self) -> Option<String> {
        serde_json::to_string(&self.trunk_spec()).ok()
    }

    /// [`Scenario::shared_until`] of two scenarios with the same [`Scenario::trunk_key`].
    pub(crate) fn schedule_shared_until(&self, other: &Scenario) -> f64 {
        let shared = crate::disturbance::shared_until(&self.spec.disturbances, &other.spec.disturbances).min(self.duration()).min(other.duration());
        // The metrics count "after the release" from the last hold's end (the schedule's start
        // without one): flights that end their holds apart are measured alike only until then.
        let release = |s: &Scenario| metrics::last_release(&s.hold_windows());
        match (release(self), release(other)) {
            (a, b) if a == b => shared,
            (a, b) => {
                let t0 = self.reference.time_law().t0();
                shared.min(a.unwrap_or(t0)).min(b.unwrap_or(t0))
            }
        }
    }

    /// This scenario's flight of `kind` before its first step, measured as it flies.
    pub(crate) fn take_off(&self, kind: ControllerKind) -> Result<Airborne<'_>> {
        Ok(Airborne {
            controller: self.controller(kind)?,
            plant: NativePlant::sharing(self.vehicle.clone(), self.spec.gravity, self.initial_state()),
            disturbances: self.disturbances(),
            meter: self.meter(),
            k: 0,
            outcome: Ok(()),
            seconds: 0.0,
        })
    }

    /// Flies `flight` on to control step `k`, or to this scenario's end; nothing once it has
    /// stopped.
    pub(crate) fn fly_to(&self, flight: &mut Airborne, k: usize) {
        let end = k.min(self.rates.steps(self.duration()));
        if flight.outcome.is_err() || flight.k >= end {
            return;
        }
        let start = std::time::Instant::now();
        let Airborne { controller, plant, disturbances, meter, k: done, outcome, seconds } = flight;
        *outcome = sim::fly_steps(meter, plant, controller.as_mut(), &self.rates, *done..end, disturbances, &self.limits);
        *done = end;
        *seconds += start.elapsed().as_secs_f64();
    }

    /// A copy of `flight`, the flight of a scenario that agrees with this one until its control
    /// step now ([`Scenario::shared_until`], [`sim::Rates::steps_before`]), flying on as this
    /// scenario's: under its disturbances from now on, measured against its holds. `None` where
    /// the controller cannot be copied.
    pub(crate) fn continue_from<'a>(&self, flight: &Airborne<'a>) -> Option<Airborne<'a>> {
        let mut meter = flight.meter.clone();
        meter.rescheduled(&self.hold_windows());
        Some(Airborne {
            controller: flight.controller.fork()?,
            plant: flight.plant.clone(),
            disturbances: flight.disturbances.continued_as(self.disturbances()),
            meter,
            k: flight.k,
            outcome: flight.outcome.clone(),
            seconds: flight.seconds,
        })
    }

    /// `flight`'s result, flown to the end or stopped, and its state at the last release: what
    /// [`Scenario::fly_keeping`] gives with [`Keep::Metrics`] once
    /// [`Scenario::bounds_after`] adds the catch-up bound.
    pub(crate) fn land(name: &str, flight: Airborne) -> Result<(FlightResult, Option<Release>)> {
        let start = std::time::Instant::now();
        let (mut result, release) = Self::unbounded(name, flight.meter, flight.outcome)?;
        result.seconds = flight.seconds + start.elapsed().as_secs_f64();
        Ok((result, release))
    }

    /// The schedule σ(t), the path errors and the metrics of a log on this scenario, whoever
    /// flew it: what [`Scenario::fly`] reports. Of the log, the metrics use the times, the
    /// states (positions; velocities for the catch-up bound), the rotor speeds and the
    /// saturation flags, where given (empty: none).
    pub fn measure(&self, log: &sim::Log) -> Result<(Vec<f64>, PathErrors, FlightMetrics)> {
        let holds = self.hold_windows();
        let law = self.reference.time_law();
        let s_desired: Vec<f64> = log.t.iter().map(|t| law.at(*t).s).collect();
        let positions: Vec<Vector3<f64>> = log.states.iter().map(State::position).collect();
        let errors = metrics::path_errors(self.reference.path(), &log.t, &positions, &s_desired, 1.0)?;
        let mut metrics = FlightMetrics::compute(log, &errors, self.reference.path(), law, &holds, &self.vehicle);
        let release = holds.iter().map(|h| h.1).reduce(f64::max);
        let i = release.and_then(|r| log.t.iter().position(|t| *t >= r));
        metrics.catch_up_bound_s = i.and_then(|i| self.bound_after(&Release { index: i, t: log.t[i], s: errors.s_closest[i], velocity: log.states[i].velocity_world() }));
        Ok((s_desired, errors, metrics))
    }

    /// The catch-up bound from the vehicle's state at the last release: its foot point on the
    /// path and the foot point's speed `v·p'/|p'|²`. `None` where the vehicle is not behind the
    /// schedule then.
    fn bound_after(&self, release: &Release) -> Option<f64> {
        self.bounds_after(&[*release])[0]
    }

    /// [`Scenario::bound_after`] of many flights, with one TOPP for those released at one point
    /// with one velocity (flights held for different lengths there) and each profile to a node
    /// computed once for them ([`Topp::catch_ups`]).
    pub(crate) fn bounds_after(&self, releases: &[Release]) -> Vec<Option<f64>> {
        let (law, end) = (self.reference.time_law(), self.reference.path().duration());
        let mut bounds = vec![None; releases.len()];
        let mut done = vec![false; releases.len()];
        for (i, r) in releases.iter().enumerate() {
            if done[i] {
                continue;
            }
            let alike: Vec<usize> =
                (i..releases.len()).filter(|&j| j == i || (!done[j] && releases[j].s.to_bits() == r.s.to_bits() && releases[j].velocity == r.velocity)).collect();
            alike.iter().for_each(|&j| done[j] = true);
            let tangent = self.reference.path().position_jet(r.s).d1;
            let s_dot = (r.velocity.dot(&tangent) / tangent.norm_squared()).max(0.0);
            let times: Vec<f64> = alike.iter().map(|&j| releases[j].t).collect();
            let Ok(Ok(catch_ups)) = self.topp(r.s, end, None).map(|topp| topp.catch_ups(law, &times, s_dot)) else { continue };
            for (&j, c) in alike.iter().zip(catch_ups) {
                bounds[j] = c.ok().map(|c| c.time - releases[j].t);
            }
        }
        bounds
    }
}
