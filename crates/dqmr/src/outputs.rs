//! The paper's outputs (18), `y = [vec q_r; vec q_d]`, and the linear coordinates `z = [y; ẏ]`
//! the feedback linearization ([`crate::linearize`]) and the charts ([`crate::chart`]) read. They
//! sit below both: a pose's outputs need neither a vehicle nor a frame to read them in.

use crate::dq::{self, DualQuaternion};
use crate::dynamics::State;
use nalgebra::{SVector, Vector6};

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
