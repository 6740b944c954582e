//! The closed loop: controller at the control rate, motors and rigid body at the physics rate,
//! and a log of everything (DESIGN §9).
//!
//! ```
//! use dqmr::{control::{Gains, PoseHold}, dynamics::State, sim::{self, Rates}, Vehicle};
//! use nalgebra::{UnitQuaternion, Vector3};
//! let v = Vehicle::preset("neo11-tilted").unwrap();
//! let mut c = PoseHold::new(&v, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap();
//! let x0 = State::at_rest(Vector3::new(0.3, 0.0, 0.0));
//! let flight = sim::fly(&v, 9.81, x0, &mut c, &Rates::default(), 5.0);
//! assert!(flight.outcome.is_ok());
//! assert!(flight.log.states.last().unwrap().position().norm() < 0.01);
//! ```

use crate::control::Controller;
use crate::dynamics::{Environment, Multirotor, State};
use crate::error::{positive, Error, Result};
use crate::motor::Motors;
use crate::vehicle::{RotorVector, Vehicle};

/// Physics and control rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Physics (RK4) step, s.
    pub physics_dt: f64,
    /// Physics steps per control step.
    pub physics_per_control: usize,
}

impl Default for Rates {
    /// 1 kHz physics, 500 Hz control.
    fn default() -> Self {
        Rates { physics_dt: 1e-3, physics_per_control: 2 }
    }
}

impl Rates {
    /// Validated rates.
    pub fn new(physics_dt: f64, physics_per_control: usize) -> Result<Self> {
        positive("rates.physics_dt", physics_dt)?;
        if physics_per_control == 0 {
            return Err(Error::field("rates.physics_per_control", 0, "an integer >= 1"));
        }
        Ok(Rates { physics_dt, physics_per_control })
    }
}

/// One row per control step.
#[derive(Clone, Debug, Default)]
pub struct Log {
    /// Time, s.
    pub t: Vec<f64>,
    /// State at the start of the control step.
    pub states: Vec<State>,
    /// Actual rotor speeds then, rad/s.
    pub speeds: Vec<RotorVector>,
    /// Commanded rotor speeds, rad/s.
    pub commands: Vec<RotorVector>,
    /// Whether the allocation hit a rotor limit.
    pub saturated: Vec<bool>,
}

/// A finished (or stopped) flight: the log up to the end or the failure, and why it stopped.
#[derive(Clone, Debug)]
pub struct Flight {
    /// Everything logged.
    pub log: Log,
    /// `Ok` when the full duration was flown.
    pub outcome: Result<()>,
}

/// Flies `controller` from `x0` for `duration` seconds, motors starting at the hover speeds.
pub fn fly(vehicle: &Vehicle, gravity: f64, x0: State, controller: &mut dyn Controller, rates: &Rates, duration: f64) -> Flight {
    let plant = Multirotor::new(vehicle.clone(), gravity);
    let mut motors = Motors::at(vehicle.hover_speeds_with_gravity(gravity).unwrap_or_else(|_| RotorVector::zeros()));
    let env = Environment::default();
    let dt_control = rates.physics_dt * rates.physics_per_control as f64;
    let steps = (duration / dt_control).round() as usize;
    let mut log = Log::default();
    let mut x = x0;
    for k in 0..steps {
        let t = k as f64 * dt_control;
        let cmd = match controller.command(t, &x) {
            Ok(c) => c,
            Err(e) => return Flight { log, outcome: Err(Error::Diverged { t, reason: e.to_string() }) },
        };
        log.t.push(t);
        log.states.push(x);
        log.speeds.push(*motors.speeds());
        log.commands.push(cmd.speeds);
        log.saturated.push(cmd.allocation.saturated);
        for _ in 0..rates.physics_per_control {
            motors.step(vehicle, &cmd.speeds, rates.physics_dt);
            x = plant.step(&x, motors.speeds(), &env, rates.physics_dt);
        }
        if !x.to_vector().iter().all(|v| v.is_finite()) {
            return Flight { log, outcome: Err(Error::Diverged { t: t + dt_control, reason: "state is not finite".into() }) };
        }
    }
    Flight { log, outcome: Ok(()) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Gains, PoseHold};
    use crate::linearize;
    use crate::vehicle::VehicleSpec;
    use nalgebra::{UnitQuaternion, Vector3};

    /// Closed-form solution of ë + k_d ė + k_p e = 0 from (e0, 0), critically damped at k_d = 2√k_p.
    fn critically_damped(e0: f64, kp: f64, t: f64) -> f64 {
        let w = kp.sqrt();
        e0 * (1.0 + w * t) * (-w * t).exp()
    }

    #[test]
    fn ideal_plant_follows_the_designed_error_dynamics() {
        // No motor lag, no limits, no rotor drag: the output error must obey the linear design.
        let spec = VehicleSpec {
            preset: Some("neo11-tilted".into()),
            motor: crate::vehicle::MotorSpec { tau_up: Some(0.0), tau_down: Some(0.0), drag: Some(0.0), w_max: Some(1e5), ..Default::default() },
            ..Default::default()
        };
        let v = spec.build().unwrap();
        let (kp, kd) = (4.0, 4.0);
        let target = UnitQuaternion::from_euler_angles(0.05, -0.03, 0.2);
        let mut c = PoseHold::new(&v, 9.81, Gains::uniform(kp, kd).unwrap(), &Vector3::zeros(), &target).unwrap();
        let x0 = State::at_rest(Vector3::new(0.4, -0.2, 0.1));
        let flight = fly(&v, 9.81, x0, &mut c, &Rates { physics_dt: 1e-4, physics_per_control: 1 }, 3.0);
        flight.outcome.unwrap();
        let y_d = linearize::output(&crate::dq::renormalize(&crate::dq::from_pose(&Vector3::zeros(), &target)));
        let e0 = linearize::output(&x0.pose) - y_d;
        let mut worst: f64 = 0.0;
        for (t, x) in flight.log.t.iter().zip(&flight.log.states) {
            let e = linearize::output(&x.pose) - y_d;
            for i in 0..6 {
                worst = worst.max((e[i] - critically_damped(e0[i], kp, *t)).abs());
            }
        }
        // Zero-order hold of μ over 0.1 ms bounds the mismatch to O(dt) of the error scale.
        assert!(worst < 1e-4 * e0.amax(), "worst deviation {worst:e} of {:e}", e0.amax());
    }

    #[test]
    fn zero_error_hover_commands_the_hover_speeds() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let mut c = PoseHold::new(&v, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap();
        let cmd = c.command(0.0, &State::at_rest(Vector3::zeros())).unwrap();
        assert!((cmd.speeds - v.hover_speeds().unwrap()).amax() < 1e-9);
    }

    /// Flies like `inner` until `t_fail`, then reports the attitude singularity.
    struct FailsAt {
        inner: PoseHold,
        t_fail: f64,
    }

    impl Controller for FailsAt {
        fn command(&mut self, t: f64, x: &State) -> Result<crate::control::Command> {
            if t >= self.t_fail {
                return Err(Error::Singular { q_r0: 0.0, limit: linearize::MIN_QR0 });
            }
            self.inner.command(t, x)
        }
    }

    #[test]
    fn a_failing_controller_stops_the_flight_and_keeps_the_log() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let inner = PoseHold::new(&v, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap();
        let mut c = FailsAt { inner, t_fail: 0.5 };
        let flight = fly(&v, 9.81, State::at_rest(Vector3::zeros()), &mut c, &Rates { physics_dt: 1e-3, physics_per_control: 1 }, 1.0);
        let err = flight.outcome.unwrap_err().to_string();
        assert!(err.contains("t = 0.5000") && err.contains("singularity"), "{err}");
        assert_eq!(flight.log.t.len(), 500);
    }

    #[test]
    fn starting_at_the_singularity_is_refused_at_once() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let mut c = PoseHold::new(&v, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap();
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI - 1e-3);
        let flight = fly(&v, 9.81, State::from_pose(&Vector3::zeros(), &q, Vector3::zeros(), Vector3::zeros()), &mut c, &Rates::default(), 1.0);
        assert!(flight.outcome.unwrap_err().to_string().contains("t = 0.0000"));
        assert!(flight.log.t.is_empty());
    }

    #[test]
    fn coplanar_vehicle_is_refused() {
        let v = Vehicle::preset("hex-coplanar").unwrap();
        let err = PoseHold::new(&v, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap_err();
        assert!(err.to_string().contains("not fully actuated"));
        assert!(Gains::uniform(-1.0, 2.0).unwrap_err().to_string().contains("gains.kp[0] = -1"));
    }
}
