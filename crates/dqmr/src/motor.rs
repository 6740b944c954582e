//! Motors as a first-order lag on rotor speed, a stage of its own between the controller's
//! command and the rigid body (docs/vehicles.md).
//!
//! Each step the command is clamped to `[w_min, w_max]` and the speed moves toward it exactly as
//! the linear lag would over `dt`: `w += (1 − exp(−dt/T)) (w_cmd − w)`, with `T = tau_up` when
//! speeding up and `tau_down` when slowing down (T = 0: the speed jumps to the command).
//!
//! ```
//! use dqmr::{motor::Motors, Vehicle};
//! let v = Vehicle::preset("neo11").unwrap();
//! let mut m = Motors::at(v.hover_speeds().unwrap());
//! let cmd = m.speeds().add_scalar(100.0);
//! let before = m.speeds()[0];
//! m.step(&v, &cmd, 0.0182); // one time constant
//! let frac = (m.speeds()[0] - before) / 100.0;
//! assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
//! ```

use crate::vehicle::{RotorVector, Vehicle};

/// Actual rotor speeds, rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motors {
    speeds: RotorVector,
    /// The lag's gains `1 − exp(−dt/T)` up and down, kept for the `dt` and the vehicle of the
    /// last step: every step of a flight has the same ones (six `exp_m1` a step were 2% of a
    /// flight).
    lag: Option<Lag>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Lag {
    dt: f64,
    /// The vehicle's address: it cannot change while borrowed, and a plant holds its own.
    vehicle: usize,
    gain: [RotorVector; 2],
}

impl Lag {
    fn of(vehicle: &Vehicle, dt: f64) -> Self {
        let mut gain = [RotorVector::zeros(); 2];
        for (i, r) in vehicle.rotors().iter().enumerate() {
            for (k, tau) in [r.tau_up, r.tau_down].into_iter().enumerate() {
                gain[k][i] = if tau > 0.0 { -(-dt / tau).exp_m1() } else { 1.0 };
            }
        }
        Lag { dt, vehicle: std::ptr::from_ref(vehicle) as usize, gain }
    }
}

impl Motors {
    /// Motors spinning at `speeds`.
    pub fn at(speeds: RotorVector) -> Self {
        Motors { speeds, lag: None }
    }

    /// Current speeds, rad/s.
    pub fn speeds(&self) -> &RotorVector {
        &self.speeds
    }

    /// Advances by `dt` toward `command` (clamped to each rotor's limits). Returns whether any
    /// command had to be clamped.
    pub fn step(&mut self, vehicle: &Vehicle, command: &RotorVector, dt: f64) -> bool {
        let address = std::ptr::from_ref(vehicle) as usize;
        if !self.lag.as_ref().is_some_and(|lag| lag.dt == dt && lag.vehicle == address) {
            self.lag = Some(Lag::of(vehicle, dt));
        }
        let lag = self.lag.as_ref().expect("kept just above");
        let mut clamped = false;
        for (i, r) in vehicle.rotors().iter().enumerate() {
            let cmd = if command[i].is_nan() { r.w_min } else { command[i] };
            let target = cmd.clamp(r.w_min, r.w_max);
            clamped |= target != cmd;
            let gain = lag.gain[usize::from(target <= self.speeds[i])][i];
            self.speeds[i] += gain * (target - self.speeds[i]);
        }
        clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_response_is_exponential_and_limits_hold() {
        let v = Vehicle::preset("neo11").unwrap();
        let mut m = Motors::at(RotorVector::zeros());
        let cmd = RotorVector::from_element(2000.0); // above w_max = 1047.2
        let dt = 1e-3;
        let mut clamped = false;
        for _ in 0..50 {
            clamped |= m.step(&v, &cmd, dt);
        }
        let t: f64 = 0.05;
        let expected = 1047.2 * (1.0 - (-t / 0.0182).exp());
        assert!(clamped);
        assert!((m.speeds()[3] - expected).abs() < 1e-9, "{} vs {expected}", m.speeds()[3]);
        // Past the rotor count nothing moves.
        assert_eq!(m.speeds()[6], 0.0);
    }
}
