//! The paper's outputs (18), `y = [vec q_r; vec q_d]`, and the linear coordinates `z = [y; ẏ]`
//! the feedback linearization ([`crate::linearize`]) and the charts ([`crate::chart`]) read. They
//! sit below both: a pose's outputs need neither a vehicle nor a frame to read them in.

use crate::dq::{self, DualQuaternion};
use crate::dynamics::State;
use crate::error::{Error, Result};
use nalgebra::{Matrix3, Matrix3x6, SVector, Vector3, Vector6};

/// `z = [y; ẏ] ∈ R¹²`.
pub type ZVector = SVector<f64, 12>;

/// Output (18): `y = [vec q_r; vec q_d]`.
#[inline]
pub fn output(pose: &DualQuaternion<f64>) -> Vector6<f64> {
    let mut y = Vector6::zeros();
    y.fixed_rows_mut::<3>(0).copy_from(&pose.real.imag());
    y.fixed_rows_mut::<3>(3).copy_from(&pose.dual.imag());
    y
}

/// `ẏ` from the body twist: `[½ G_r ω; ½ (G_r v + G_d ω)]`.
#[inline]
pub fn output_rate(x: &State) -> Vector6<f64> {
    let gr = dq::g_matrix(&x.pose.real);
    let gd = dq::g_matrix(&x.pose.dual);
    let mut yd = Vector6::zeros();
    yd.fixed_rows_mut::<3>(0).copy_from(&(gr * x.omega * 0.5));
    yd.fixed_rows_mut::<3>(3).copy_from(&((gr * x.v + gd * x.omega) * 0.5));
    yd
}

/// The linear coordinates `z = [y; ẏ]` of a state.
#[inline]
pub fn z_coordinates(x: &State) -> ZVector {
    let mut z = ZVector::zeros();
    z.fixed_rows_mut::<6>(0).copy_from(&output(&x.pose));
    z.fixed_rows_mut::<6>(6).copy_from(&output_rate(x));
    z
}

/// Below this |q_r0| the outputs are refused: the pose read off them, and E⁻¹ of the
/// linearization, grow like 1/q_r0, and 1e-3 is a rotation within 0.12° of a half turn, far
/// outside any flight.
pub const MIN_QR0: f64 = 1e-3;

/// The pose whose outputs are `y`: `q_r0 = √(1 − |r|²)` (`r = vec q_r`, the charts keep
/// `q_r0 >= 0`) and `q_d0 = −r·d / q_r0` (`d = vec q_d`; a unit dual quaternion's parts are
/// orthogonal). Refused within [`MIN_QR0`] of a half turn.
pub fn pose_of(y: &Vector6<f64>) -> Result<DualQuaternion<f64>> {
    let (r, d) = (y.fixed_rows::<3>(0).into_owned(), y.fixed_rows::<3>(3).into_owned());
    let w = (1.0 - r.norm_squared()).max(0.0).sqrt();
    if w < MIN_QR0 {
        return Err(Error::Singular { q_r0: w, limit: MIN_QR0 });
    }
    Ok(DualQuaternion::from_real_and_dual(dq::Quaternion::from_parts(w, r), dq::Quaternion::from_parts(-r.dot(&d) / w, d)))
}

/// The position of the pose whose outputs are `y` ([`pose_of`]), `p = 2 vec(q_d ⊗ q_r*)`
/// `= 2 (q_r0 d + (r·d / q_r0) r + r × d)`, and its Jacobian `∂p/∂y`.
pub fn position_of(y: &Vector6<f64>) -> Result<(Vector3<f64>, Matrix3x6<f64>)> {
    let w = pose_of(y)?.real.w;
    let (r, d) = (y.fixed_rows::<3>(0).into_owned(), y.fixed_rows::<3>(3).into_owned());
    let rd = r.dot(&d);
    let p = (d * w + r * (rd / w) + r.cross(&d)) * 2.0;
    let by_r = (-d * r.transpose() / w + r * d.transpose() / w + r * r.transpose() * (rd / w.powi(3)) + Matrix3::identity() * (rd / w) - d.cross_matrix()) * 2.0;
    let by_d = (Matrix3::identity() * w + r * r.transpose() / w + r.cross_matrix()) * 2.0;
    let mut jac = Matrix3x6::zeros();
    jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&by_r);
    jac.fixed_view_mut::<3, 3>(0, 3).copy_from(&by_d);
    Ok((p, jac))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn a_position_read_off_the_outputs_is_the_poses_with_its_derivative() {
        let p = Vector3::new(1.7, -2.3, 0.8);
        let x = State::from_pose(&p, &UnitQuaternion::from_euler_angles(0.4, -0.3, 2.1), Vector3::zeros(), Vector3::zeros());
        let y = output(&x.pose);
        let (back, jac) = position_of(&y).unwrap();
        assert!((back - p).norm() < 1e-12, "{back} vs {p}");
        let pose = pose_of(&y).unwrap();
        assert!((pose.real.coords - x.pose.real.coords).norm() < 1e-12 && (pose.dual.coords - x.pose.dual.coords).norm() < 1e-12);
        // Central differences in each output, against the closed form.
        for i in 0..6 {
            let h = 1e-6;
            let mut step = Vector6::zeros();
            step[i] = h;
            let diff = (position_of(&(y + step)).unwrap().0 - position_of(&(y - step)).unwrap().0) / (2.0 * h);
            assert!((diff - jac.column(i)).norm() < 1e-7, "column {i}: {diff} vs {}", jac.column(i));
        }
    }
}
