//! The body-rate loop under a collective-thrust-and-body-rates output ("CTBR", the action most
//! learned quadrotor controllers give): the torque that makes the rigid body's rates follow the
//! commanded ones at first order,
//!
//! `τ = J K (ω_d − ω) + ω × J ω`, so that `J ω̇ + ω × J ω = τ` gives `ω̇ = K (ω_d − ω)`,
//!
//! `K = diag(k_x, k_y, k_z)` per unit of inertia (Euler's equations; the rotors' own gyroscopic
//! and drag torques are left to the loop, as RotorPy's `cmd_ctbr` leaves them, which also
//! leaves out `ω × J ω`).
//!
//! ```
//! use dqmr::control::RateLoop;
//! use nalgebra::{Matrix3, Vector3};
//!
//! let j = Matrix3::from_diagonal(&Vector3::new(0.02, 0.02, 0.04));
//! let (omega, wanted) = (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.5, 0.0, 1.0));
//! let tau = RateLoop::default().torque(&j, &omega, &wanted);
//! // Euler's equations give back ω̇ = K (ω_d − ω).
//! let omega_dot = j.try_inverse().unwrap() * (tau - omega.cross(&(j * omega)));
//! assert!((omega_dot - Vector3::new(16.0 * 0.5, 0.0, 0.0)).norm() < 1e-12);
//! ```

use crate::error::{positive, Result};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// `[rate_loop]`: the gains of the body-rate loop a thrust-and-rates output is flown through.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RateLoop {
    /// `[k_x, k_y, k_z]`: each body rate's error decays as `e^{−k t}` on the rigid body.
    #[schemars(extend("unit" = "1/s"))]
    pub gains: [f64; 3],
}

impl Default for RateLoop {
    /// The rate gain of the SE(3) tracker's attitude loop (`[se3] attitude[1]` = 16/s), so that a
    /// learned controller commanding rates gets the inner loop the geometric one has.
    fn default() -> Self {
        RateLoop { gains: [16.0; 3] }
    }
}

impl RateLoop {
    /// Every gain positive.
    pub fn validate(&self) -> Result<()> {
        for (i, k) in self.gains.iter().enumerate() {
            positive(&format!("rate_loop.gains[{i}]"), *k)?;
        }
        Ok(())
    }

    /// The body torque (N m) that turns body rates `omega` toward `wanted` (rad/s) on a body of
    /// inertia `j`.
    pub fn torque(&self, j: &Matrix3<f64>, omega: &Vector3<f64>, wanted: &Vector3<f64>) -> Vector3<f64> {
        j * (wanted - omega).component_mul(&Vector3::from(self.gains)) + omega.cross(&(j * omega))
    }
}
