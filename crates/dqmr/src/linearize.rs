//! Input-output feedback linearization of the pose (sec. 3.2), derived in closed form (docs/model.md).
//!
//! Output (18) `y = [vec q_r; vec q_d]`, coordinates `z = [y; ẏ]`. With
//! `G(a) = a0 I + [a_v]×` (see [`dq::g_matrix`]):
//!
//! ```text
//! ẏ_r = ½ G(q_r) ω                  ẏ_d = ½ (G(q_r) v + G(q_d) ω)
//! ÿ = D(x) + E(x) (u + [0; f_g]),   u = [τ; f]
//! E = [[ ½ G_r J⁻¹, 0 ], [ ½ G_d J⁻¹, G_r / 2m ]]
//! D = [ −¼|ω|² vec q_r − ½ G_r J⁻¹ (ω × Jω) ;
//!       −¼|ω|² vec q_d − ½ (ω·v) vec q_r − ½ G_d J⁻¹ (ω × Jω) − ½ G_r (ω × v) ]
//! ```
//!
//! so `u = E⁻¹ (μ − D) − [0; f_g]` ((20) with the gravity term (25)) gives `ÿ = μ` exactly.
//! `det E = q_r0² / (64 m³ det J)` (unit q_r): the linearization exists except at half turns.
//!
//! ```
//! use dqmr::{dynamics::{RigidBody, State}, linearize};
//! use nalgebra::{Matrix3, Vector3, Vector6};
//! let body = RigidBody::new(3.42, Matrix3::from_diagonal(&Vector3::new(0.06, 0.07, 0.15)), 9.81);
//! let x = State::at_rest(Vector3::new(0.0, 0.0, 1.0));
//! // μ = 0 at rest: the linearizing input is exactly the weight, upward.
//! let u = linearize::linearizing_input(&body, &x, &Vector6::zeros()).unwrap();
//! assert!((u.force - Vector3::z() * 3.42 * 9.81).norm() < 1e-12 && u.torque.norm() < 1e-15);
//! ```

use crate::chart::Chart;
use crate::dq::{self, DualQuaternion};
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::vehicle::Wrench;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

pub use crate::outputs::MIN_QR0;

/// `E(x)`, `D(x)` and the closed-form `E(x)⁻¹` at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Linearization {
    /// Decoupling matrix E(x), acting on `u = [τ; f]`.
    pub e: Matrix6<f64>,
    /// Its inverse, in closed form.
    pub e_inv: Matrix6<f64>,
    /// Drift D(x).
    pub d: Vector6<f64>,
}

fn check(pose: &DualQuaternion<f64>) -> Result<()> {
    let q_r0 = pose.real.w;
    if !pose.as_ref().iter().all(|c| c.is_finite()) {
        Err(Error::NotFinite(format!("pose {:?}", pose.as_ref())))
    } else if q_r0.abs() < MIN_QR0 {
        Err(Error::Singular { q_r0, limit: MIN_QR0 })
    } else {
        Ok(())
    }
}

/// Back from `ẏ` to the body twist: `ω = 2 G_r⁻¹ ẏ_r`, `v = G_r⁻¹ (2 ẏ_d − G_d ω)`.
pub fn twist_from_output_rate(pose: &DualQuaternion<f64>, ydot: &Vector6<f64>) -> Result<(Vector3<f64>, Vector3<f64>)> {
    check(pose)?;
    let gr_inv = dq::g_matrix_inverse(&pose.real);
    let omega = gr_inv * ydot.fixed_rows::<3>(0) * 2.0;
    let v = gr_inv * (ydot.fixed_rows::<3>(3) * 2.0 - dq::g_matrix(&pose.dual) * omega);
    Ok((omega, v))
}

/// `(D_r, D_d)`, the two halves of the drift.
#[inline]
fn drift(body: &RigidBody, x: &State, gr: &Matrix3<f64>, gd: &Matrix3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (w, v) = (&x.omega, &x.v);
    let gyro = body.inertia_inv * w.cross(&(body.inertia * w));
    let w2 = w.norm_squared();
    let d_r = -x.pose.real.imag() * (0.25 * w2) - gr * gyro * 0.5;
    let d_d = -x.pose.dual.imag() * (0.25 * w2) - x.pose.real.imag() * (0.5 * w.dot(v)) - gd * gyro * 0.5 - gr * w.cross(v) * 0.5;
    (d_r, d_d)
}

/// `E(x)`, `E(x)⁻¹` and `D(x)`; refused near the singularity (|q_r0| < [`MIN_QR0`]).
pub fn linearize(body: &RigidBody, x: &State) -> Result<Linearization> {
    check(&x.pose)?;
    let gr = dq::g_matrix(&x.pose.real);
    let gd = dq::g_matrix(&x.pose.dual);
    let gr_inv = dq::g_matrix_inverse(&x.pose.real);
    let m = body.mass;
    let mut e = Matrix6::zeros();
    e.fixed_view_mut::<3, 3>(0, 0).copy_from(&(gr * body.inertia_inv * 0.5));
    e.fixed_view_mut::<3, 3>(3, 0).copy_from(&(gd * body.inertia_inv * 0.5));
    e.fixed_view_mut::<3, 3>(3, 3).copy_from(&(gr / (2.0 * m)));
    let mut e_inv = Matrix6::zeros();
    e_inv.fixed_view_mut::<3, 3>(0, 0).copy_from(&(body.inertia * gr_inv * 2.0));
    e_inv.fixed_view_mut::<3, 3>(3, 0).copy_from(&(gr_inv * gd * gr_inv * (-2.0 * m)));
    e_inv.fixed_view_mut::<3, 3>(3, 3).copy_from(&(gr_inv * (2.0 * m)));
    let (d_r, d_d) = drift(body, x, &gr, &gd);
    let mut d = Vector6::zeros();
    d.fixed_rows_mut::<3>(0).copy_from(&d_r);
    d.fixed_rows_mut::<3>(3).copy_from(&d_d);
    Ok(Linearization { e, e_inv, d })
}

/// `E`, `E⁻¹` and `D` of the outputs read in `chart`: those of the chart state (the body-frame
/// wrench they act on, gravity included, does not depend on the chart).
pub fn linearize_in(body: &RigidBody, chart: &Chart, x: &State) -> Result<Linearization> {
    linearize(body, &chart.state(x))
}

/// Eq. (20) with the gravity term of Lemma 1 (25): the body wrench `u = E⁻¹ (μ − D) − [0; f_g]`
/// under which `ÿ = μ`. Evaluated block-wise, without forming E⁻¹.
#[inline]
pub fn linearizing_input(body: &RigidBody, x: &State, mu: &Vector6<f64>) -> Result<Wrench> {
    input(body, x, mu, body.gravity_body(&x.pose))
}

/// (20) + (25) for the outputs read in `chart`: `ÿ_c = μ`. Gravity comes from the true attitude.
#[inline]
pub fn linearizing_input_in(body: &RigidBody, chart: &Chart, x: &State, mu: &Vector6<f64>) -> Result<Wrench> {
    input(body, &chart.state(x), mu, body.gravity_body(&x.pose))
}

/// `E⁻¹ (μ − D) − [0; f_g]` at the (chart) state `x`, `f_g` the body-frame gravity force.
#[inline]
fn input(body: &RigidBody, x: &State, mu: &Vector6<f64>, f_g: Vector3<f64>) -> Result<Wrench> {
    check(&x.pose)?;
    let gr = dq::g_matrix(&x.pose.real);
    let gd = dq::g_matrix(&x.pose.dual);
    let gr_inv = dq::g_matrix_inverse(&x.pose.real);
    let (d_r, d_d) = drift(body, x, &gr, &gd);
    let a_r = gr_inv * (mu.fixed_rows::<3>(0) - d_r);
    let a_d = mu.fixed_rows::<3>(3) - d_d;
    let torque = body.inertia * a_r * 2.0;
    let force = gr_inv * (a_d - gd * a_r) * (2.0 * body.mass) - f_g;
    Ok(Wrench { force, torque })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dq::UnitQuaternion;
    use crate::dynamics::StateVector;
    use crate::outputs::{output, z_coordinates};
    use proptest::prelude::*;

    fn body() -> RigidBody {
        // A full (non-diagonal) inertia so no term can hide behind symmetry.
        let j = Matrix3::new(0.0609, 0.003, -0.002, 0.003, 0.0688, 0.001, -0.002, 0.001, 0.1489);
        RigidBody::new(3.42, j, 9.81)
    }

    prop_compose! {
        fn arb_state()(e in prop::array::uniform3(-1.4..1.4f64), p in prop::array::uniform3(-3.0..3.0f64),
                       w in prop::array::uniform3(-3.0..3.0f64), v in prop::array::uniform3(-3.0..3.0f64)) -> State {
            State::from_pose(&Vector3::from(p), &UnitQuaternion::from_euler_angles(e[0], e[1], e[2]), Vector3::from(w), Vector3::from(v))
        }
    }

    /// ÿ along the model's own flow, by a 4th-order central difference of ẏ(x) = vec(q̂̇(x))
    /// taken from the kinematics (11), in the direction ẋ given by the model (13).
    fn ydd_numeric(body: &RigidBody, x: &State, u: &Wrench) -> Vector6<f64> {
        ydd_numeric_in(body, &Chart::world(), x, u)
    }

    /// The same for the outputs read in `chart`: `ẏ_c = ± vec(c* ⊗ q̂̇)`, the sign of the chart pose.
    fn ydd_numeric_in(body: &RigidBody, chart: &Chart, x: &State, u: &Wrench) -> Vector6<f64> {
        let xdot = body.derivative(x, u);
        let ydot = |s: &StateVector| {
            let st = State::from_vector(s);
            let k = dq::kinematics(&st.pose, &st.omega, &st.v);
            let jet = crate::jet::Jet { value: st.pose, d1: k, d2: k, d3: k };
            chart.output_jet(&jet).d1
        };
        let x0 = x.to_vector();
        let h = 1e-3;
        let f = |c: f64| ydot(&(x0 + xdot * (c * h)));
        (f(-2.0) - f(2.0) + (f(1.0) - f(-1.0)) * 8.0) / (12.0 * h)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn second_derivative_is_d_plus_e_u(x in arb_state(), uf in prop::array::uniform3(-40.0..40.0f64),
                                           ut in prop::array::uniform3(-2.0..2.0f64)) {
            let b = body();
            let u = Wrench { force: Vector3::from(uf), torque: Vector3::from(ut) };
            let lin = linearize(&b, &x).unwrap();
            let with_gravity = Wrench { force: u.force + b.gravity_body(&x.pose), ..u };
            let analytic = lin.d + lin.e * with_gravity.torque_first();
            let numeric = ydd_numeric(&b, &x, &u);
            prop_assert!((analytic - numeric).norm() <= 1e-8 * numeric.norm().max(1.0),
                "analytic {analytic:?} numeric {numeric:?}");
        }

        #[test]
        fn linearizing_input_gives_mu(x in arb_state(), mu in prop::array::uniform6(-5.0..5.0f64)) {
            let b = body();
            let mu = Vector6::from(mu);
            let u = linearizing_input(&b, &x, &mu).unwrap();
            let numeric = ydd_numeric(&b, &x, &u);
            prop_assert!((numeric - mu).norm() <= 1e-8 * mu.norm().max(1.0), "{numeric:?} vs {mu:?}");
            // The block-wise evaluation equals the closed-form E⁻¹ route.
            let lin = linearize(&b, &x).unwrap();
            let via_inverse = lin.e_inv * (mu - lin.d);
            let mut u2 = Wrench::from_torque_first(&via_inverse);
            u2.force -= b.gravity_body(&x.pose);
            prop_assert!((u.force_first() - u2.force_first()).norm() < 1e-9 * (1.0 + u.force_first().norm()));
        }

        /// At any attitude, half turns from the world frame included: in a chart anchored within
        /// 80° of the vehicle, ÿ_c = D_c + E_c (u + [0; f_g]) and the linearizing input gives μ.
        #[test]
        fn any_attitude_is_linearized_in_a_chart(x in arb_state(), turn in prop::array::uniform3(-3.2..3.2f64),
                                                 off in prop::array::uniform3(-0.8..0.8f64), mu in prop::array::uniform6(-5.0..5.0f64),
                                                 uf in prop::array::uniform3(-40.0..40.0f64), ut in prop::array::uniform3(-2.0..2.0f64)) {
            let b = body();
            let turn = UnitQuaternion::from_euler_angles(turn[0], turn[1], turn[2]);
            let x = State { pose: dq::renormalize(&(DualQuaternion::from_real(*turn.quaternion()) * x.pose)), ..x };
            let chart = Chart::anchored(x.position() * 0.7 + Vector3::new(off[2], off[0], 1.0), x.attitude() * UnitQuaternion::from_euler_angles(off[0], off[1], off[2]));
            let u = Wrench { force: Vector3::from(uf), torque: Vector3::from(ut) };
            let lin = linearize_in(&b, &chart, &x).unwrap();
            let with_gravity = Wrench { force: u.force + b.gravity_body(&x.pose), ..u };
            let numeric = ydd_numeric_in(&b, &chart, &x, &u);
            prop_assert!((lin.d + lin.e * with_gravity.torque_first() - numeric).norm() <= 1e-8 * numeric.norm().max(1.0));
            let mu = Vector6::from(mu);
            let u = linearizing_input_in(&b, &chart, &x, &mu).unwrap();
            prop_assert!((ydd_numeric_in(&b, &chart, &x, &u) - mu).norm() <= 1e-8 * mu.norm().max(1.0));
            // det E in the chart: its q_r0 is the cosine of half the vehicle's angle to the anchor.
            let q0 = chart.cos_half_angle(&x.attitude());
            let det = q0 * q0 / (64.0 * b.mass.powi(3) * b.inertia.determinant());
            prop_assert!((lin.e.determinant() - det).abs() < 1e-9 * det);
        }

        #[test]
        fn inverse_and_determinant(x in arb_state()) {
            let b = body();
            let lin = linearize(&b, &x).unwrap();
            prop_assert!((lin.e * lin.e_inv - Matrix6::identity()).norm() < 1e-9);
            let q0 = x.pose.real.w;
            let det = q0 * q0 / (64.0 * b.mass.powi(3) * b.inertia.determinant());
            prop_assert!((lin.e.determinant() - det).abs() < 1e-9 * det);
        }

        #[test]
        fn twist_round_trip(x in arb_state()) {
            let z = z_coordinates(&x);
            let (w, v) = twist_from_output_rate(&x.pose, &z.fixed_rows::<6>(6).into()).unwrap();
            prop_assert!((w - x.omega).norm() < 1e-10 && (v - x.v).norm() < 1e-10);
        }
    }

    #[test]
    fn closed_loop_follows_mu_with_gravity_on() {
        // Integrate with u from the linearizing input for a constant μ: y must follow
        // y0 + ẏ0 t + ½ μ t² exactly (up to the integrator), with gravity acting throughout.
        let b = body();
        let mut x = State::from_pose(&Vector3::new(0.2, -0.1, 1.0), &UnitQuaternion::from_euler_angles(0.1, 0.05, 0.3), Vector3::new(0.1, 0.0, -0.2), Vector3::new(0.3, 0.1, 0.0));
        let mu = Vector6::new(0.01, -0.02, 0.015, 0.05, -0.03, 0.02);
        let z0 = z_coordinates(&x);
        let (dt, steps) = (1e-3, 2000);
        for _ in 0..steps {
            x = b.rk4_step(&x, dt, |s| linearizing_input(&b, s, &mu).unwrap());
        }
        let t = dt * steps as f64;
        let expected = z0.fixed_rows::<6>(0) + z0.fixed_rows::<6>(6) * t + mu * (0.5 * t * t);
        assert!((output(&x.pose) - expected).norm() < 1e-9, "{:?}", output(&x.pose) - expected);
    }

    #[test]
    fn singular_attitude_is_refused() {
        let half_turn = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI - 1e-4);
        let x = State::from_pose(&Vector3::zeros(), &half_turn, Vector3::zeros(), Vector3::zeros());
        let err = linearize(&body(), &x).unwrap_err();
        assert!(matches!(err, Error::Singular { .. }));
        assert!(err.to_string().contains("q_r0 = 5.000e-5"), "{err}");
        assert!(linearizing_input(&body(), &x, &Vector6::zeros()).is_err());
    }
}
