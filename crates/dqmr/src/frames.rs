//! PX4's frames and dqmr's. dqmr's world is ENU (x east, y north, z up) and its body frame FLU
//! (x forward, y left, z up), as in ROS (REP 103); PX4 logs and estimates in NED (x north,
//! y east, z down) and FRD (x forward, y right, z down). Both changes are half turns: NED → ENU
//! about (x + y)/√2, FRD → FLU about x, so positions, velocities and rates map by swapping and
//! negating components, and an attitude by a product on each side.
//!
//! ```
//! use dqmr::frames::Px4State;
//! use nalgebra::{UnitQuaternion, Vector3};
//! // PX4 yawed 90° (nose east), 2 m up, flying east at 1 m/s.
//! let px4 = Px4State {
//!     position_ned: Vector3::new(0.0, 0.0, -2.0),
//!     attitude: UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
//!     velocity_ned: Vector3::new(0.0, 1.0, 0.0),
//!     angular_velocity_frd: Vector3::zeros(),
//! };
//! let x = px4.to_state();
//! // In ENU, east is x: the nose points along world x and the body moves forward.
//! assert!((x.attitude() * Vector3::x() - Vector3::x()).norm() < 1e-12);
//! assert!((x.position() - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
//! assert!((x.v - Vector3::x()).norm() < 1e-12);
//! ```

use crate::dynamics::State;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A vector in NED to ENU (and back: the map is its own inverse).
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// A vector in FRD to FLU (and back).
pub fn frd_to_flu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// The rotation taking NED coordinates to ENU: a half turn about (x + y)/√2.
fn enu_from_ned() -> UnitQuaternion<f64> {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    UnitQuaternion::new_unchecked(Quaternion::new(0.0, h, h, 0.0))
}

/// The rotation taking FLU coordinates to FRD: a half turn about x.
fn frd_from_flu() -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0))
}

/// A PX4 attitude (FRD body to NED world, `vehicle_attitude.q`) as dqmr's (FLU body to ENU
/// world): `q_enu←flu = q_enu←ned q_ned←frd q_frd←flu`.
pub fn attitude_from_ned_frd(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    enu_from_ned() * q * frd_from_flu()
}

/// dqmr's attitude as PX4's: the inverse of [`attitude_from_ned_frd`].
pub fn attitude_to_ned_frd(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    enu_from_ned().inverse() * q * frd_from_flu().inverse()
}

/// A state estimate as PX4 publishes it (`vehicle_local_position`, `vehicle_attitude`,
/// `vehicle_angular_velocity`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Px4State {
    /// Position in the local NED frame, m.
    pub position_ned: Vector3<f64>,
    /// FRD body to NED world.
    pub attitude: UnitQuaternion<f64>,
    /// Velocity in the local NED frame, m/s.
    pub velocity_ned: Vector3<f64>,
    /// Body rate in FRD, rad/s.
    pub angular_velocity_frd: Vector3<f64>,
}

impl Px4State {
    /// dqmr's state: position and attitude in ENU/FLU, body rate and body-frame velocity in FLU.
    pub fn to_state(&self) -> State {
        let q = attitude_from_ned_frd(&self.attitude);
        let v_body = q.inverse() * ned_to_enu(&self.velocity_ned);
        State::from_pose(&ned_to_enu(&self.position_ned), &q, frd_to_flu(&self.angular_velocity_frd), v_body)
    }

    /// PX4's view of dqmr's state `x`.
    pub fn from_state(x: &State) -> Self {
        Px4State {
            position_ned: ned_to_enu(&x.position()),
            attitude: attitude_to_ned_frd(&x.attitude()),
            velocity_ned: ned_to_enu(&x.velocity_world()),
            angular_velocity_frd: frd_to_flu(&x.omega),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// The frame changes as the matrices of their definitions, written out by hand.
    fn enu_from_ned_matrix() -> Matrix3<f64> {
        Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
    }

    fn frd_from_flu_matrix() -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
    }

    #[test]
    fn quaternions_are_the_frame_matrices() {
        assert!((enu_from_ned().to_rotation_matrix().matrix() - enu_from_ned_matrix()).norm() < 1e-15);
        assert!((frd_from_flu().to_rotation_matrix().matrix() - frd_from_flu_matrix()).norm() < 1e-15);
        let v = Vector3::new(0.3, -1.2, 2.5);
        assert_eq!(ned_to_enu(&v), enu_from_ned_matrix() * v);
        assert_eq!(frd_to_flu(&v), frd_from_flu_matrix() * v);
    }

    #[test]
    fn attitudes_map_body_axes_as_the_matrices_do() {
        // R_enu←flu = M_enu←ned R_ned←frd M_frd←flu, for attitudes all around.
        for (i, (r, p, y)) in [(0.0, 0.0, 0.0), (0.4, -0.3, 2.9), (-1.2, 0.7, -1.9), (3.0, 1.4, 0.1)].into_iter().enumerate() {
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            let expected = enu_from_ned_matrix() * q.to_rotation_matrix().matrix() * frd_from_flu_matrix();
            let got = attitude_from_ned_frd(&q).to_rotation_matrix().into_inner();
            assert!((got - expected).norm() < 1e-14, "case {i}");
            assert!(attitude_to_ned_frd(&attitude_from_ned_frd(&q)).angle_to(&q) < 1e-12, "case {i}");
        }
    }

    #[test]
    fn level_px4_is_level_dqmr_with_nose_north() {
        // Level with the nose north in PX4 is level in dqmr with the nose along world y (north),
        // its body z (up) along world z.
        let x =
            Px4State { position_ned: Vector3::zeros(), attitude: UnitQuaternion::identity(), velocity_ned: Vector3::zeros(), angular_velocity_frd: Vector3::zeros() }.to_state();
        assert!((x.attitude() * Vector3::x() - Vector3::y()).norm() < 1e-15);
        assert!((x.attitude() * Vector3::z() - Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn states_round_trip() {
        let px4 = Px4State {
            position_ned: Vector3::new(1.0, -2.0, -3.0),
            attitude: UnitQuaternion::from_euler_angles(0.2, -0.5, 1.1),
            velocity_ned: Vector3::new(0.5, 0.25, -0.75),
            angular_velocity_frd: Vector3::new(0.1, -0.2, 0.3),
        };
        let back = Px4State::from_state(&px4.to_state());
        assert!((back.position_ned - px4.position_ned).norm() < 1e-14);
        assert!(back.attitude.angle_to(&px4.attitude) < 1e-12);
        assert!((back.velocity_ned - px4.velocity_ned).norm() < 1e-14);
        assert!((back.angular_velocity_frd - px4.angular_velocity_frd).norm() < 1e-15);
    }
}
