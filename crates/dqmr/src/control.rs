//! Controllers: state estimate and time in, rotor-speed commands out, through the linearizing
//! input (20) + (25) and the allocation.
//!
//! The linear part shared by all of them (DESIGN §6): `μ = μ_d − K_p e_y − K_d ė_y` with
//! `e = z − z_d` and diagonal gains, the sign convention `A_c = A − BK`. Each channel then obeys
//! `ë + k_d ė + k_p e = 0`, stable exactly when `k_p > 0` and `k_d > 0`.

use crate::allocation::{Allocation, AllocationWeights, Allocator};
use crate::dq;
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::linearize::{self, ZVector};
use crate::vehicle::{RotorVector, Vehicle};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

/// Diagonal PD gains on the six output channels `[vec q_r; vec q_d]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K_p, 1/s².
    pub kp: Vector6<f64>,
    /// K_d, 1/s.
    pub kd: Vector6<f64>,
}

impl Gains {
    /// The same `k_p`, `k_d` on every channel; refused unless both are finite and positive.
    pub fn uniform(kp: f64, kd: f64) -> Result<Self> {
        Self::new(Vector6::repeat(kp), Vector6::repeat(kd))
    }

    /// Per-channel gains; refused unless every closed-loop channel is stable (k_p, k_d > 0).
    pub fn new(kp: Vector6<f64>, kd: Vector6<f64>) -> Result<Self> {
        for i in 0..6 {
            if !(kp[i].is_finite() && kp[i] > 0.0) {
                return Err(Error::field(format!("gains.kp[{i}]"), kp[i], "a finite number > 0 (s² + k_d s + k_p is stable only then)"));
            }
            if !(kd[i].is_finite() && kd[i] > 0.0) {
                return Err(Error::field(format!("gains.kd[{i}]"), kd[i], "a finite number > 0 (s² + k_d s + k_p is stable only then)"));
            }
        }
        Ok(Gains { kp, kd })
    }

    /// The linear law `μ = μ_d − K_p e_y − K_d ė_y`.
    #[inline]
    pub fn mu(&self, z: &ZVector, z_d: &ZVector, mu_d: &Vector6<f64>) -> Vector6<f64> {
        let e = z - z_d;
        mu_d - self.kp.component_mul(&e.fixed_rows::<6>(0)) - self.kd.component_mul(&e.fixed_rows::<6>(6))
    }
}

/// What a controller returns each control step.
#[derive(Clone, Copy, Debug)]
pub struct Command {
    /// Rotor speed commands, rad/s.
    pub speeds: RotorVector,
    /// The new input μ that was asked for.
    pub mu: Vector6<f64>,
    /// The allocation that turned the linearizing wrench into speeds.
    pub allocation: Allocation,
}

/// Anything that flies the vehicle.
pub trait Controller {
    /// Rotor speed commands for state estimate `x` at time `t`.
    fn command(&mut self, t: f64, x: &State) -> Result<Command>;
}

/// The common tail of every feedback-linearizing controller: μ → wrench (20) + (25) → speeds.
#[derive(Clone, Debug)]
pub struct Linearizing {
    body: RigidBody,
    allocator: Allocator,
}

impl Linearizing {
    /// For `vehicle` under gravity `g`; refused unless the vehicle is fully actuated.
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationWeights, needed_by: &str) -> Result<Self> {
        vehicle.require_full_actuation(needed_by)?;
        Ok(Linearizing { body: RigidBody::of(vehicle, gravity), allocator: Allocator::new(vehicle, weights) })
    }

    /// Speeds that realize `mu` at `x` as closely as the rotors allow.
    #[inline]
    pub fn command(&self, x: &State, mu: Vector6<f64>) -> Result<Command> {
        let wrench = linearize::linearizing_input(&self.body, x, &mu)?;
        let allocation = self.allocator.allocate(&wrench);
        Ok(Command { speeds: allocation.speeds, mu, allocation })
    }
}

/// Holds a fixed pose: the PD law with `z_d = [y_d; 0]`, `μ_d = 0`.
#[derive(Clone, Debug)]
pub struct PoseHold {
    tail: Linearizing,
    gains: Gains,
    z_d: ZVector,
}

impl PoseHold {
    /// Hold position `p` (world, m) at attitude `q` (body to world).
    pub fn new(vehicle: &Vehicle, gravity: f64, gains: Gains, p: &Vector3<f64>, q: &UnitQuaternion<f64>) -> Result<Self> {
        let tail = Linearizing::new(vehicle, gravity, AllocationWeights::default(), "pose hold")?;
        let mut z_d = ZVector::zeros();
        z_d.fixed_rows_mut::<6>(0).copy_from(&linearize::output(&dq::renormalize(&dq::from_pose(p, q))));
        Ok(PoseHold { tail, gains, z_d })
    }
}

impl Controller for PoseHold {
    fn command(&mut self, _t: f64, x: &State) -> Result<Command> {
        let mu = self.gains.mu(&linearize::z_coordinates(x), &self.z_d, &Vector6::zeros());
        self.tail.command(x, mu)
    }
}
