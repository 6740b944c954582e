//! The baseline: a cascaded PID trajectory tracker, "the popular trajectory tracking PID
//! regulator" the paper compares against, written for a fully actuated vehicle.
//!
//! Position loop (world frame): `a = a_d + k_p e_p + k_i ∫e_p + k_d e_v`, force
//! `f = Rᵀ m (a + g e_z)` in the body frame (no tilting needed: the rotors push sideways).
//! Attitude loop (body frame): `e_R = 2 vec(q⁻¹ ⊗ q_d)` (rotation-vector error, w >= 0),
//! `τ = J (k_p e_R + k_i ∫e_R + k_d (ω_d − ω) + ω̇_d) + ω × Jω`, with ω_d and ω̇_d moved into the
//! current body frame. Reference at `τ = t`. Anti-windup: each integral is clamped to its limit
//! and frozen while the allocation is saturated (conditional integration).

use super::{Command, Controller};
use crate::allocation::{AllocationOptions, Allocator};
use crate::chart::Chart;
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::reference::Reference;
use crate::vehicle::{Vehicle, Wrench};
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Gains of the two loops (the `[pid]` table of a scenario; every key optional).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Position loop `[k_p, k_i, k_d]`; k_p, k_d > 0, 0 <= k_i < k_p k_d (Routh).
    #[schemars(extend("unit" = "[1/s², 1/s³, 1/s]"))]
    pub position: [f64; 3],
    /// Attitude loop `[k_p, k_i, k_d]`, the same conditions.
    #[schemars(extend("unit" = "[1/s², 1/s³, 1/s]"))]
    pub attitude: [f64; 3],
    /// Clamp on each component of ∫e_p.
    #[schemars(extend("unit" = "m s", "exclusiveMinimum" = 0.0))]
    pub position_integral_limit: f64,
    /// Clamp on each component of ∫e_R.
    #[schemars(extend("unit" = "rad s", "exclusiveMinimum" = 0.0))]
    pub attitude_integral_limit: f64,
}

impl Default for PidGains {
    /// The position loop as fast as the PD of the other controllers (k_p = k_d = 4), the
    /// attitude loop four times faster.
    fn default() -> Self {
        PidGains { position: [4.0, 1.0, 4.0], attitude: [16.0, 2.0, 8.0], position_integral_limit: 0.5, attitude_integral_limit: 0.2 }
    }
}

impl PidGains {
    /// Checks each loop's stability: `s³ + k_d s² + k_p s + k_i` is Hurwitz iff all gains are
    /// positive (k_i >= 0) and `k_d k_p > k_i` (Routh).
    pub fn validate(&self) -> Result<()> {
        for (name, [kp, ki, kd]) in [("pid.position", self.position), ("pid.attitude", self.attitude)] {
            for (g, v) in [("kp", kp), ("kd", kd)] {
                crate::error::positive(&format!("{name}.{g}"), v)?;
            }
            crate::error::non_negative(&format!("{name}.ki"), ki)?;
            if kd * kp <= ki {
                return Err(Error::field(format!("{name}.ki"), ki, format!("less than kp·kd = {} (Routh: the loop is unstable otherwise)", kp * kd)));
            }
        }
        crate::error::positive("pid.position_integral_limit", self.position_integral_limit)?;
        crate::error::positive("pid.attitude_integral_limit", self.attitude_integral_limit)?;
        Ok(())
    }
}

/// The cascaded PID tracker.
#[derive(Clone, Debug)]
pub struct Pid {
    body: RigidBody,
    allocator: Allocator,
    gains: PidGains,
    reference: Reference,
    integral_p: Vector3<f64>,
    integral_r: Vector3<f64>,
    last: Option<(f64, bool)>,
}

impl Pid {
    /// A PID tracker of `reference` (refused unless the vehicle is fully actuated: the force is
    /// commanded in the body frame directly).
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: PidGains, reference: Reference) -> Result<Self> {
        vehicle.require_full_actuation("the PID baseline")?;
        gains.validate()?;
        Ok(Pid {
            body: RigidBody::of(vehicle, gravity),
            allocator: Allocator::new(vehicle, weights),
            gains,
            reference,
            integral_p: Vector3::zeros(),
            integral_r: Vector3::zeros(),
            last: None,
        })
    }
}

impl Controller for Pid {
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        if !t.is_finite() {
            return Err(Error::field("t", t, "a finite time"));
        }
        // A time that goes back would un-integrate the error.
        if let Some((t_prev, _)) = self.last.filter(|(t_prev, _)| t < *t_prev) {
            return Err(Error::field("t", t, format!("a time at or after the previous one, {t_prev}")));
        }
        let d = self.reference.motion(t);
        let q = x.attitude();
        let e_p = d.position - x.position();
        let e_v = d.velocity - x.velocity_world();
        let q_err = q.inverse() * d.attitude;
        let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
        let e_r = q_err.imag() * (2.0 * sign);
        if let Some((t_prev, saturated)) = self.last {
            if !saturated {
                let dt = t - t_prev;
                let (lp, lr) = (self.gains.position_integral_limit, self.gains.attitude_integral_limit);
                self.integral_p = (self.integral_p + e_p * dt).map(|v| v.clamp(-lp, lp));
                self.integral_r = (self.integral_r + e_r * dt).map(|v| v.clamp(-lr, lr));
            }
        }
        let [kp, ki, kd] = self.gains.position;
        let a = d.acceleration + e_p * kp + self.integral_p * ki + e_v * kd + Vector3::z() * self.body.gravity;
        let force = q.inverse_transform_vector(&(a * self.body.mass));
        let [kpr, kir, kdr] = self.gains.attitude;
        let omega_d = q_err * d.omega;
        let alpha = e_r * kpr + self.integral_r * kir + (omega_d - x.omega) * kdr + q_err * d.omega_dot;
        let j = &self.body.inertia;
        let torque = j * alpha + x.omega.cross(&(j * x.omega));
        let allocation = self.allocator.allocate(&Wrench { force, torque });
        self.last = Some((t, allocation.saturated));
        Ok(Command::of(allocation, Vector6::repeat(f64::NAN), t, self.reference.time_law().at(t), Chart::world()))
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}
