//! Controllers of one's own: a law that gives rotor speeds, a body wrench, a collective thrust
//! and body rates, or the linearizing input μ each step, completed by dqmr's own tail into a
//! [`Command`] (speeds within the rotor limits, the wrench through the allocation, the rates
//! through the [`RateLoop`], μ through the linearization (20) + (25) in the world frame's
//! outputs), so that it flies the same plant, disturbances, log and metrics as the
//! built-in controllers ([`crate::flight::fly_with`]).
//!
//! ```
//! use dqmr::control::{Command, Controller, Output, Tail};
//! use dqmr::dynamics::State;
//! use dqmr::scenario::Scenario;
//! use dqmr::vehicle::Wrench;
//! use nalgebra::Vector3;
//!
//! /// Holds the start with a PD on position, level attitude, in body-frame wrench.
//! struct Hover { tail: Tail, start: Vector3<f64>, weight: f64 }
//! impl Controller for Hover {
//!     fn command(&mut self, t: f64, x: &State) -> dqmr::error::Result<Command> {
//!         let world = (self.start - x.position()) * 8.0 - x.velocity_world() * 5.0 + Vector3::z() * self.weight;
//!         let force = x.attitude().inverse() * world;
//!         let torque = -x.omega * 0.5 - x.attitude().scaled_axis() * 2.0;
//!         self.tail.command(t, x, Output::Wrench(Wrench { force, torque }))
//!     }
//! }
//!
//! // The schedule hovers at the path's start until t0 = 5 s: two seconds of holding still.
//! let text = "duration = 2.0\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n";
//! let s = Scenario::from_toml(text).unwrap();
//! let weight = s.vehicle().mass() * s.spec().gravity;
//! let mut hover = Hover { tail: s.tail(), start: s.initial_state().position(), weight };
//! let flown = dqmr::flight::fly_with(&s, "hover", &mut hover).unwrap();
//! assert!(flown.flight.outcome.is_ok());
//! assert!(flown.metrics.lambda_max_m < 1e-3);
//! ```

use super::{Command, Linearizing, RateLoop};
use crate::allocation::{Allocation, AllocationOptions, Allocator};
use crate::chart::Chart;
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::reference::TimeLaw;
use crate::vehicle::{RotorVector, Vehicle, Wrench};
use nalgebra::{Vector3, Vector6};

/// What a controller of one's own gives each control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Output {
    /// Rotor speed commands, rad/s (the first n entries), clamped to the rotors' limits.
    Speeds(RotorVector),
    /// A body-frame wrench `[f; τ]`, N and N m, allocated within the rotor limits.
    Wrench(Wrench),
    /// A collective thrust along body z (N) and body rates (rad/s), turned into a torque by the
    /// tail's [`RateLoop`] at the state the controller sees, then allocated as a wrench: what a
    /// quadrotor's flight controller takes from a learned policy.
    ThrustRates {
        /// N, along the body z axis.
        thrust: f64,
        /// Body rates wanted, rad/s.
        rates: Vector3<f64>,
    },
    /// The linearizing input μ of the paper's outputs read in the world frame, through (20) +
    /// (25) and the allocation, scaled down along its direction where the rotors cannot deliver
    /// it, as the built-in controllers' (a fully actuated vehicle only).
    Mu(Vector6<f64>),
}

/// dqmr's tail for an [`Output`]: allocation, linearization, and the log's reference time.
#[derive(Clone, Debug)]
pub struct Tail {
    vehicle: Vehicle,
    /// The linearizing tail, whose allocator serves every output; or, for a vehicle that has
    /// none (not fully actuated), why, and the allocator.
    linearizing: std::result::Result<Linearizing, (Error, Allocator)>,
    rate_loop: RateLoop,
    law: TimeLaw,
}

impl Tail {
    /// For `vehicle` under gravity `g`, thrust and rates through `rate_loop`, the log's
    /// reference on `law` (τ = t).
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, rate_loop: RateLoop, law: TimeLaw) -> Self {
        let linearizing = Linearizing::new(vehicle, gravity, weights, "a controller giving μ").map_err(|why| (why, Allocator::new(vehicle, weights)));
        Tail { vehicle: vehicle.clone(), linearizing, rate_loop, law }
    }

    /// The vehicle it completes commands for.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The [`Command`] of `output` at state `x` and time `t`.
    pub fn command(&self, t: f64, x: &State, output: Output) -> Result<Command> {
        let (allocation, mu) = match output {
            Output::Speeds(speeds) => (self.clamped(&speeds)?, Vector6::repeat(f64::NAN)),
            Output::Wrench(wrench) => {
                let w = wrench.force_first();
                if let Some(i) = (0..6).find(|&i| !w[i].is_finite()) {
                    return Err(Error::field(format!("wrench[{i}]"), w[i], "a finite body force (N, entries 0-2) or torque (N m, 3-5)"));
                }
                (self.allocator().allocate(&wrench), Vector6::repeat(f64::NAN))
            }
            Output::ThrustRates { thrust, rates } => {
                let asked = [thrust, rates.x, rates.y, rates.z];
                if let Some(i) = (0..4).find(|&i| !asked[i].is_finite()) {
                    return Err(Error::field(format!("thrust_rates[{i}]"), asked[i], "a finite collective thrust (N, entry 0) or body rate (rad/s, 1-3)"));
                }
                let torque = self.rate_loop.torque(self.vehicle.inertia(), &x.omega, &rates);
                (self.allocator().allocate(&Wrench { force: Vector3::z() * thrust, torque }), Vector6::repeat(f64::NAN))
            }
            Output::Mu(mu) => {
                // The built-ins' own tail: where the rotors cannot, the largest α μ they can.
                let lin = self.linearizing.as_ref().map_err(|(why, _)| why.clone())?;
                return lin.command(&Chart::world(), x, mu, t, self.law.at(t));
            }
        };
        Ok(Command::of(allocation, mu, t, self.law.at(t), Chart::world()))
    }

    fn allocator(&self) -> &Allocator {
        match &self.linearizing {
            Ok(lin) => &lin.allocator,
            Err((_, allocator)) => allocator,
        }
    }

    /// `speeds` within each rotor's `[w_min, w_max]`; the wrench asked for is that of the speeds
    /// given, the one delivered that of the clamped ones.
    fn clamped(&self, speeds: &RotorVector) -> Result<Allocation> {
        let n = self.vehicle.n_rotors();
        if let Some(i) = (0..n).find(|&i| !speeds[i].is_finite()) {
            return Err(Error::field(format!("speeds[{i}]"), speeds[i], "a finite rotor speed in rad/s"));
        }
        let rotors = self.vehicle.rotors();
        let clamped = RotorVector::from_fn(|i, _| if i < n { speeds[i].clamp(rotors[i].w_min, rotors[i].w_max) } else { 0.0 });
        let asked = RotorVector::from_fn(|i, _| if i < n { speeds[i].max(0.0).powi(2) } else { 0.0 });
        let saturated = (0..n).any(|i| clamped[i] != speeds[i]);
        let delivered = self.vehicle.wrench(&clamped.map(|w| w * w));
        Ok(Allocation { speeds: clamped, delivered, requested: self.vehicle.wrench(&asked), saturated, iterations: 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::GRAVITY;

    #[test]
    fn a_vehicle_without_a_linearization_still_flies_wrenches() {
        // The coplanar hexarotor cannot push sideways: no μ, but a vertical wrench it can give
        // is allocated and delivered (A w² of the speeds it commands).
        let v = Vehicle::preset("hex-coplanar").unwrap();
        let tail = Tail::new(&v, GRAVITY, AllocationOptions::default(), RateLoop::default(), TimeLaw::new(1.0, 1.0, 1.0, 5.0).unwrap());
        let x = State::at_rest(nalgebra::Vector3::zeros());
        let hover = Wrench { force: nalgebra::Vector3::z() * (v.mass() * GRAVITY), torque: Default::default() };
        let cmd = tail.command(0.0, &x, Output::Wrench(hover)).unwrap();
        let delivered = v.wrench(&cmd.speeds.map(|w| w * w));
        assert!((delivered.force - hover.force).norm() < 1e-9 && delivered.torque.norm() < 1e-9, "{delivered:?}");
        assert!(!cmd.allocation.saturated);
        let refused = tail.command(0.0, &x, Output::Mu(Vector6::zeros())).unwrap_err();
        assert!(matches!(refused, Error::NotFullyActuated { .. }), "{refused}");
    }

    #[test]
    fn thrust_and_rates_are_delivered_as_thrust_along_body_z_and_the_rate_loops_torque() {
        // A quadrotor turning about all three axes: its rotors deliver [0, 0, T] and the rate
        // loop's torque (the law checked against Euler's equations in its doctest), the wrench
        // read back from the speeds themselves; a rate that is not finite is named.
        let v = Vehicle::preset("x500").unwrap();
        let rate_loop = RateLoop { gains: [12.0, 14.0, 6.0] };
        let tail = Tail::new(&v, GRAVITY, AllocationOptions::default(), rate_loop, TimeLaw::new(1.0, 1.0, 1.0, 5.0).unwrap());
        let mut x = State::at_rest(Vector3::zeros());
        x.omega = Vector3::new(0.2, -0.1, 0.3);
        let (thrust, rates) = (1.1 * v.mass() * GRAVITY, Vector3::new(-0.1, 0.2, 0.0));
        let cmd = tail.command(0.0, &x, Output::ThrustRates { thrust, rates }).unwrap();
        let delivered = v.wrench(&cmd.speeds.map(|w| w * w));
        let torque = rate_loop.torque(v.inertia(), &x.omega, &rates);
        assert!(!cmd.allocation.saturated && torque.norm() > 0.01, "{torque:?}");
        assert!((delivered.force - Vector3::z() * thrust).norm() < 1e-9 && (delivered.torque - torque).norm() < 1e-9, "{delivered:?}");
        let nan = tail.command(0.0, &x, Output::ThrustRates { thrust, rates: Vector3::new(0.0, f64::NAN, 0.0) }).unwrap_err();
        assert!(nan.to_string().contains("thrust_rates[2] = NaN"), "{nan}");
    }
}
