//! The controllers a scenario flies, by name, and the factory that builds each from the
//! scenario's vehicle, reference, gains and tables.

use super::{RecoveryOptimalSpec, Scenario, TimingSpec, ToppSpec};
use crate::chart::Atlas;
use crate::control::{
    Controller, Mpcc, Pid, Progress, ProgressOptions, Recovery, RecoveryOptimal, RecoveryVariant, Regulation, RegulationOptions, Se3, Tracking, MPCC_CAP_RESERVE,
};
use crate::error::{Error, Result};
use crate::path::PathSpec;
use crate::topp::{RotorMargin, WrenchSet};
use crate::vehicle::VehicleSpec;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
    /// Geometric tracking on SE(3) (Lee et al. 2010), for quadrotors and every airframe.
    #[serde(rename = "se3")]
    Se3,
    /// Maneuver regulation on SE(3): the geometric law on the reference at τ*.
    #[serde(rename = "se3-regulation")]
    Se3Regulation,
    /// Model predictive contouring control: progress against contouring and lag error over a
    /// horizon, within the rotor limits (a QP each solve).
    #[serde(rename = "mpcc")]
    Mpcc,
}

impl ControllerKind {
    /// Every kind, in the order reports list them.
    pub const ALL: [ControllerKind; 10] = [
        ControllerKind::Tracking,
        ControllerKind::Pid,
        ControllerKind::Regulation,
        ControllerKind::RegulationNoFeedforward,
        ControllerKind::Recovery,
        ControllerKind::RecoveryPaper,
        ControllerKind::RecoveryOptimal,
        ControllerKind::Se3,
        ControllerKind::Se3Regulation,
        ControllerKind::Mpcc,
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
            ControllerKind::Se3 => "se3",
            ControllerKind::Se3Regulation => "se3-regulation",
            ControllerKind::Mpcc => "mpcc",
        }
    }

    /// Whether the controller has linearized outputs for the disturbance observer to watch (all
    /// but the PID, which has its integral, and the SE(3) controllers).
    pub fn observes(self) -> bool {
        !matches!(self, ControllerKind::Pid | ControllerKind::Se3 | ControllerKind::Se3Regulation)
    }

    /// The kind of a name.
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| Error::field("controllers", name, format!("one of {}", Self::ALL.map(|k| k.name()).join(", "))))
    }
}

/// What recovery-optimal's progress governor is built from: path, vehicle, gravity, schedule,
/// `[topp]`, `[recovery_optimal]` and the steady wind.
type ProgressKey = (PathSpec, VehicleSpec, f64, TimingSpec, ToppSpec, RecoveryOptimalSpec, [f64; 3]);

/// Progress governors built last ([`Scenario::progress`]).
static BUILT_PROGRESS: crate::recent::Recent<ProgressKey, Progress, 4> = crate::recent::Recent::new();

impl Scenario {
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
            ControllerKind::Se3 => Box::new(Se3::new(v, g, w, self.spec.se3, r.clone())?),
            ControllerKind::Se3Regulation => Box::new(Se3::new(v, g, w, self.spec.se3, r.clone())?.regulating(self.regulation)?),
            ControllerKind::Mpcc => {
                let [lo, hi] = self.spec.mpcc.rotor_range;
                let planned = self.topp(0.0, self.reference.path().duration(), Some(RotorMargin { lo, hi }.reserve(MPCC_CAP_RESERVE)))?;
                Box::new(Mpcc::new(v, g, w, self.gains, observer, r.clone(), self.spec.mpcc)?.with_speed_cap(&planned).with_atlas(atlas))
            }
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
        let key = (sp.path.clone(), sp.vehicle.clone(), sp.gravity, sp.timing.clone(), sp.topp.clone(), sp.recovery_optimal.clone(), self.steady_wind().into());
        let progress = BUILT_PROGRESS.get_or_build(&key, || {
            let o = &self.spec.recovery_optimal;
            let options = ProgressOptions { leash: o.leash, probe: o.probe, brake: o.brake, gain: o.gain, jerk: o.jerk, reserve: o.reserve };
            let end = self.reference.path().duration();
            let [lo, hi] = o.rotor_range;
            let whole = RotorMargin::new("recovery_optimal.rotor_range", lo, hi)?;
            let topp = self.topp(0.0, end, None)?;
            let reserved = topp.with_set(&WrenchSet::new(&self.vehicle, self.topp_margin().reserve(o.reserve))?);
            // The floor under the cap: the rotor range less the reserve, or where some node of
            // the path admits no speed in it (a strong wind), the range itself, or the rotors'
            // physical one; refused where not even that lets the vehicle through.
            let (physical, mut last) = (WrenchSet::new(&self.vehicle, whole)?, None);
            for range in [whole.reserve(o.reserve), whole, RotorMargin { lo: 0.0, hi: 1.0 }] {
                let wide = topp.with_set(&WrenchSet::new(&self.vehicle, range)?);
                match Progress::new(topp.clone(), &reserved, &wide, physical.clone(), *self.reference.time_law(), options) {
                    Err(Error::Infeasible(why)) => last = Some(why),
                    built => return built,
                }
            }
            let wind = self.steady_wind();
            let wind = if wind == Vector3::zeros() { String::new() } else { format!(" in the steady wind of [{:.2}, {:.2}, {:.2}] m/s", wind.x, wind.y, wind.z) };
            Err(Error::Infeasible(format!("{} (not even the rotors' whole range holds the path's pose there{wind})", last.expect("three ranges tried"))))
        })?;
        Ok(self.progress.get_or_init(|| progress).clone())
    }
}
