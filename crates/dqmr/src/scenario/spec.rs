//! The scenario format: the tables of a scenario file as serde reads them and the JSON Schema
//! derives them ([`crate::schema`]). Each table keeps the paper's values as its defaults;
//! [`super::Scenario::new`] checks what the types alone cannot.

use super::ControllerKind;
use crate::allocation::AllocationOptions;
use crate::control::{MpccOptions, PidGains, ProgressOptions, RateLoop, RegulationOptions, Se3Gains};
use crate::disturbance::{Disturbance, SensorNoise};
use crate::estimator::EstimatorSpec;
use crate::path::PathSpec;
use crate::topp::{Discretization, Options, RotorMargin};
use crate::vehicle::{VehicleSpec, GRAVITY};
use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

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
    pub(super) fn vector(&self) -> Vector6<f64> {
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
    /// Length of the constant-acceleration start, from rest to `speed` (> 0: a step in speed
    /// would make μ_d an impulse).
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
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
    #[schemars(extend("minimum" = 1, "maximum" = RegulationOptions::MAX_NEWTON_STEPS))]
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
/// for the controllers named (by default the time-optimal recovery and MPCC, its baseline,
/// alike: the paper's controllers fly the PD as printed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverSpec {
    /// Bandwidth of the estimate.
    #[schemars(extend("unit" = "rad/s", "exclusiveMinimum" = 0.0))]
    pub bandwidth: f64,
    /// Bound on each channel of the estimate.
    #[schemars(extend("unit" = "units of μ (m/s², rad/s²)", "minimum" = 0.0))]
    pub limit: f64,
    /// Which controllers use it: any but pid and se3, or "all" (every one but those).
    #[serde(deserialize_with = "names_or_all")]
    #[schemars(with = "ObservedControllers")]
    pub controllers: Vec<String>,
}

impl ObserverSpec {
    /// The word for every controller with outputs to observe.
    pub const ALL: &'static str = "all";
}

/// What `[observer] controllers` reads, for the schema: controller names, or "all".
#[derive(schemars::JsonSchema)]
#[serde(untagged)]
#[allow(dead_code)] // described to schemars, never built: the field deserializes as names
enum ObservedControllers {
    All(AllControllers),
    Names(Vec<ControllerKind>),
}

/// The string "all".
#[derive(schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
#[allow(dead_code)]
enum AllControllers {
    All,
}

/// `[observer] controllers`: a list of names, or the string "all" (as `["all"]`).
fn names_or_all<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<String>, D::Error> {
    struct Names;
    impl<'de> serde::de::Visitor<'de> for Names {
        type Value = Vec<String>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a list of controller names, or \"all\"")
        }
        fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<Vec<String>, E> {
            if s == ObserverSpec::ALL {
                Ok(vec![s.to_string()])
            } else {
                Err(E::invalid_value(serde::de::Unexpected::Str(s), &self))
            }
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Vec<String>, A::Error> {
            let mut names = Vec::new();
            while let Some(name) = seq.next_element()? {
                names.push(name);
            }
            Ok(names)
        }
    }
    d.deserialize_any(Names)
}

impl Default for ObserverSpec {
    fn default() -> Self {
        ObserverSpec { bandwidth: 10.0, limit: 0.5, controllers: [ControllerKind::RecoveryOptimal, ControllerKind::Mpcc].map(|k| k.name().to_string()).to_vec() }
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
    /// `[se3]`: geometric tracking on SE(3).
    #[serde(default)]
    pub se3: Se3Gains,
    /// `[mpcc]`: model predictive contouring control.
    #[serde(default)]
    pub mpcc: MpccOptions,
    /// `[allocation]`: how the rotors share a wrench they cannot all deliver.
    #[serde(default)]
    pub allocation: AllocationOptions,
    /// `[rate_loop]`: the body-rate loop under a thrust-and-rates output (a controller of one's
    /// own, the Gymnasium environment's `thrust_rates` action).
    #[serde(default)]
    pub rate_loop: RateLoop,
    /// `[[disturbances]]`: what happens to the vehicle besides its controller, by `kind`.
    #[serde(default, deserialize_with = "indexed_disturbances")]
    pub disturbances: Vec<Disturbance>,
    /// `[sensor_noise]`: Gaussian noise on the state the sensors measure, which the controllers
    /// see as it is or through the `[estimator]`.
    #[serde(default)]
    pub sensor_noise: SensorNoise,
    /// `[estimator]`: a Kalman filter between the sensors and the controllers; without the table,
    /// the controllers see the measurement as it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<EstimatorSpec>,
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
    /// Grid intervals over the whole path, or over each 100 s of path parameter of a longer
    /// one (a sub-range gets its share: at least 2, at most 100,000 on one grid).
    #[schemars(extend("minimum" = 2, "maximum" = ToppSpec::MAX_INTERVALS))]
    pub intervals: usize,
    /// Where the limits hold on each grid interval.
    pub discretization: Discretization,
}

impl ToppSpec {
    /// Most grid intervals (`[topp] intervals`): 100 times the default, a 13 MB grid.
    pub const MAX_INTERVALS: usize = 100_000;
}

impl Default for ToppSpec {
    fn default() -> Self {
        let m = RotorMargin::default();
        let o = Options::default();
        ToppSpec { margin: [m.lo, m.hi], intervals: o.intervals, discretization: o.discretization }
    }
}

/// The tables of a scenario file, with the tables inside them.
pub(super) const TABLES: &[(&str, &[&str])] = &[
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
    ("se3", &[]),
    ("mpcc", &[]),
    ("allocation", &[]),
    ("rate_loop", &[]),
    ("sensor_noise", &[]),
    ("estimator", &[]),
    ("topp", &[]),
];
