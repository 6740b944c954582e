//! The rigid-body model (11)–(14) with gravity, rotor thrust, rotor drag against the air, and a
//! fixed-step RK4 integrator on the dual-quaternion state.
//!
//! With the left side of (13) read as a time derivative, the dual cross product expands to
//! `J ω̇ = τ − ω × Jω` and `m v̇ = f + f_g − ω × m v`, `f_g = m Rᵀ [0, 0, −g]`; the pose obeys
//! (11). `ω` is the body rate and `v = Rᵀ ṗ` the CoM velocity in the body frame.
//!
//! ```
//! use dqmr::{dynamics::{RigidBody, State}, Wrench};
//! use nalgebra::{Matrix3, Vector3};
//! let body = RigidBody::new(2.0, Matrix3::identity() * 0.1, 9.81);
//! let mut x = State::at_rest(Vector3::zeros());
//! for _ in 0..1000 {
//!     x = body.rk4_step(&x, 1e-3, |_| Wrench::default());
//! }
//! // One second of free fall: p_z = −g/2 (RK4 is exact on a parabola).
//! assert!((x.position().z + 9.81 / 2.0).abs() < 1e-12);
//! ```

use crate::dq::{self, DualQuaternion, UnitQuaternion};
use crate::error::{Error, Result};
use crate::vehicle::{RotorVector, Vehicle, Wrench};
use nalgebra::{Matrix3, SVector, Vector3};
use std::sync::Arc;

/// Flat state `[q_r (4), q_d (4), ω (3), v (3)]`, scalar parts first (docs/model.md).
pub type StateVector = SVector<f64, 14>;

/// Pose as a unit dual quaternion, body rate and body-frame CoM velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// `q̂ = q_r + ε q_d`, body to world.
    pub pose: DualQuaternion<f64>,
    /// Body angular rate ω, rad/s, body frame.
    pub omega: Vector3<f64>,
    /// CoM velocity v, m/s, body frame.
    pub v: Vector3<f64>,
}

impl State {
    /// Level and still at `p`.
    pub fn at_rest(p: Vector3<f64>) -> Self {
        Self::from_pose(&p, &UnitQuaternion::identity(), Vector3::zeros(), Vector3::zeros())
    }

    /// From position, attitude (body to world), body rate and body-frame velocity.
    pub fn from_pose(p: &Vector3<f64>, q: &UnitQuaternion<f64>, omega: Vector3<f64>, v: Vector3<f64>) -> Self {
        State { pose: dq::renormalize(&dq::from_pose(p, q)), omega, v }
    }

    /// From the flat layout, checking that the pose is a unit dual quaternion (within 1e-6).
    pub fn from_slice(x: &[f64]) -> Result<Self> {
        if x.len() != 14 {
            return Err(Error::field("x", format!("an array of length {}", x.len()), "length 14: [q_r(4), q_d(4), ω(3), v(3)]"));
        }
        crate::error::finite("x", x)?;
        let pose = DualQuaternion::from_real_and_dual(dq::from_wxyz(&x[0..4]), dq::from_wxyz(&x[4..8]));
        if (pose.real.norm() - 1.0).abs() > 1e-6 {
            return Err(Error::field("x[0:4] (q_r)", format!("{:?} with norm {}", &x[0..4], pose.real.norm()), "a unit quaternion"));
        }
        if pose.real.dot(&pose.dual).abs() > 1e-6 {
            return Err(Error::field("x[4:8] (q_d)", format!("{:?}", &x[4..8]), "orthogonal to q_r (q_r · q_d = 0), as for any pose ½ p ⊗ q_r"));
        }
        Ok(State { pose, omega: Vector3::from_column_slice(&x[8..11]), v: Vector3::from_column_slice(&x[11..14]) })
    }

    /// The flat layout.
    pub fn to_vector(&self) -> StateVector {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(&dq::to_wxyz(&self.pose.real));
        x.fixed_rows_mut::<4>(4).copy_from(&dq::to_wxyz(&self.pose.dual));
        x.fixed_rows_mut::<3>(8).copy_from(&self.omega);
        x.fixed_rows_mut::<3>(11).copy_from(&self.v);
        x
    }

    /// From the flat layout without any check (the integrator's stages are not exactly unit).
    pub fn from_vector(x: &StateVector) -> Self {
        State {
            pose: DualQuaternion::from_real_and_dual(dq::from_wxyz(&x.as_slice()[0..4]), dq::from_wxyz(&x.as_slice()[4..8])),
            omega: x.fixed_rows::<3>(8).into(),
            v: x.fixed_rows::<3>(11).into(),
        }
    }

    /// World position of the CoM, m.
    pub fn position(&self) -> Vector3<f64> {
        dq::position(&self.pose)
    }
    /// Attitude, body to world.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        dq::attitude(&self.pose)
    }
    /// CoM velocity in the world frame, m/s.
    pub fn velocity_world(&self) -> Vector3<f64> {
        self.attitude() * self.v
    }
}

/// Mass properties and gravity: everything (13) needs besides the wrench.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia J, kg m², body frame.
    pub inertia: Matrix3<f64>,
    /// J⁻¹.
    pub inertia_inv: Matrix3<f64>,
    /// Gravity g, m/s², along world −z.
    pub gravity: f64,
}

impl RigidBody {
    /// From mass, a positive-definite inertia and gravity (validated by [`Vehicle`]).
    pub fn new(mass: f64, inertia: Matrix3<f64>, gravity: f64) -> Self {
        // Through the Cholesky factor that Vehicle validated: the general 3×3 inverse goes through
        // the determinant, which underflows for tiny (still positive-definite) moments.
        let inertia_inv = inertia.cholesky().expect("inertia is positive definite (validated by Vehicle)").inverse();
        RigidBody { mass, inertia, inertia_inv, gravity }
    }

    /// The body of `vehicle` under gravity `g`.
    pub fn of(vehicle: &Vehicle, gravity: f64) -> Self {
        Self::new(vehicle.mass(), *vehicle.inertia(), gravity)
    }

    /// Gravity in the body frame, `f_g = m Rᵀ [0, 0, −g]`, N.
    #[inline]
    pub fn gravity_body(&self, pose: &DualQuaternion<f64>) -> Vector3<f64> {
        // Rᵀ e_z, the third row of R, read off q_r directly (RK4 stages are unit to O(dt²);
        // dividing by |q_r|² keeps the magnitude exact there too).
        let q = &pose.real;
        let up = Vector3::new(2.0 * (q.i * q.k - q.w * q.j), 2.0 * (q.j * q.k + q.w * q.i), q.w * q.w - q.i * q.i - q.j * q.j + q.k * q.k);
        up * (-self.mass * self.gravity / q.norm_squared())
    }

    /// Eq. (11) and (13): the state derivative under the body wrench `u` (gravity added here).
    #[inline]
    pub fn derivative(&self, x: &State, u: &Wrench) -> StateVector {
        let pose_dot = dq::kinematics(&x.pose, &x.omega, &x.v);
        let omega_dot = self.inertia_inv * (u.torque - x.omega.cross(&(self.inertia * x.omega)));
        let v_dot = (u.force + self.gravity_body(&x.pose)) / self.mass - x.omega.cross(&x.v);
        let mut d = StateVector::zeros();
        d.fixed_rows_mut::<4>(0).copy_from(&dq::to_wxyz(&pose_dot.real));
        d.fixed_rows_mut::<4>(4).copy_from(&dq::to_wxyz(&pose_dot.dual));
        d.fixed_rows_mut::<3>(8).copy_from(&omega_dot);
        d.fixed_rows_mut::<3>(11).copy_from(&v_dot);
        d
    }

    /// One classical RK4 step of length `dt` with the wrench `wrench(state)` re-evaluated at
    /// each stage, then [`dq::renormalize`] (q_r unit, q_d ⟂ q_r, q_r0 >= 0).
    #[inline]
    pub fn rk4_step(&self, x: &State, dt: f64, wrench: impl Fn(&State) -> Wrench) -> State {
        let f = |s: &StateVector| {
            let st = State::from_vector(s);
            self.derivative(&st, &wrench(&st))
        };
        let x0 = x.to_vector();
        let k1 = f(&x0);
        let k2 = f(&(x0 + k1 * (0.5 * dt)));
        let k3 = f(&(x0 + k2 * (0.5 * dt)));
        let k4 = f(&(x0 + k3 * dt));
        let next = State::from_vector(&(x0 + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)));
        State { pose: dq::renormalize(&next.pose), ..next }
    }
}

/// What acts on the vehicle besides its rotors over one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Environment {
    /// Wind velocity in the world frame, m/s (enters through rotor drag).
    pub wind: Vector3<f64>,
    /// External force at the CoM, world frame, N.
    pub force: Vector3<f64>,
    /// External torque, body frame, N m.
    pub torque: Vector3<f64>,
}

/// A vehicle as a plant: rigid body plus rotor thrust, rotor drag torque, and rotor drag
/// against the air `−c |w_i| v_⊥,i` at each hub (v_⊥,i: the air-relative hub velocity across
/// the rotor disc, as in RotorS).
#[derive(Clone, Debug)]
pub struct Multirotor {
    /// The vehicle, shared by the plants of one scenario's episodes (read at every RK4 stage,
    /// so one copy in the cache serves them all).
    pub vehicle: Arc<Vehicle>,
    /// Its rigid body under gravity.
    pub body: RigidBody,
}

impl Multirotor {
    /// The plant of `vehicle` under gravity `g`.
    pub fn new(vehicle: impl Into<Arc<Vehicle>>, gravity: f64) -> Self {
        let vehicle = vehicle.into();
        let body = RigidBody::of(&vehicle, gravity);
        Multirotor { vehicle, body }
    }

    /// Total body wrench of the rotors at `speeds` (rad/s) and of `env` on state `x`.
    #[inline]
    pub fn wrench(&self, x: &State, speeds: &RotorVector, env: &Environment) -> Wrench {
        self.vehicle.wrench(&speeds.component_mul(speeds)) + self.air_and_external(x, speeds, env)
    }

    /// Everything but the rotors' thrust and drag torque: rotor drag against the air and `env`'s
    /// force and torque, as a body wrench. An outside engine that models the rotors itself (the
    /// MuJoCo backend) applies this part.
    #[inline]
    pub fn air_and_external(&self, x: &State, speeds: &RotorVector, env: &Environment) -> Wrench {
        let mut w = Wrench::default();
        let q = x.attitude();
        let wind_body = if env.wind == Vector3::zeros() { env.wind } else { q.inverse_transform_vector(&env.wind) };
        for (i, r) in self.vehicle.rotors().iter().enumerate() {
            if r.drag == 0.0 {
                continue;
            }
            let air = x.v + x.omega.cross(&r.position) - wind_body;
            let z = r.axis.into_inner();
            let across = air - z * z.dot(&air);
            let drag = across * (-r.drag * speeds[i].abs());
            w.force += drag;
            w.torque += r.position.cross(&drag);
        }
        if env.force != Vector3::zeros() {
            w.force += q.inverse_transform_vector(&env.force);
        }
        w.torque += env.torque;
        w
    }

    /// One RK4 step with rotor speeds and the wrench, drag included, held over the step (the
    /// motor stage runs before it; docs/model.md measures what holding the drag changes).
    #[inline]
    pub fn step(&self, x: &State, speeds: &RotorVector, env: &Environment, dt: f64) -> State {
        let wrench = self.wrench(x, speeds, env);
        self.body.rk4_step(x, dt, |_| wrench)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn neo_body() -> RigidBody {
        RigidBody::new(3.42, Matrix3::from_diagonal(&Vector3::new(0.0609, 0.0688, 0.1489)), 9.81)
    }

    #[test]
    fn free_fall_is_a_parabola_at_any_attitude() {
        let body = neo_body();
        let q = UnitQuaternion::from_euler_angles(0.7, -0.4, 2.0);
        let v0 = Vector3::new(1.0, -2.0, 3.0);
        let mut x = State::from_pose(&Vector3::new(0.1, 0.2, 0.3), &q, Vector3::zeros(), q.inverse() * v0);
        let dt = 0.01;
        for _ in 0..300 {
            x = body.rk4_step(&x, dt, |_| Wrench::default());
        }
        let t = 3.0;
        let expected = Vector3::new(0.1, 0.2, 0.3) + v0 * t - Vector3::z() * (0.5 * 9.81 * t * t);
        assert_relative_eq!(x.position(), expected, epsilon = 1e-11);
        assert_relative_eq!(x.velocity_world(), v0 - Vector3::z() * 9.81 * t, epsilon = 1e-11);
        assert!(x.attitude().angle_to(&q) < 1e-9);
    }

    #[test]
    fn constant_body_force_while_spinning_about_a_principal_axis() {
        // ω = w e_z is torque-free (principal axis); a body-frame force f e_x then turns with
        // the body, and from rest the CoM moves on p(t) = f/(m w²) [1 − cos w t, w t − sin w t, 0]
        // (plus −g t²/2 along z, gravity being on).
        let body = neo_body();
        let (w, f) = (1.3, 4.0);
        let mut x = State::from_pose(&Vector3::zeros(), &UnitQuaternion::identity(), Vector3::z() * w, Vector3::zeros());
        let u = Wrench { force: Vector3::x() * f, torque: Vector3::zeros() };
        let (dt, steps) = (1e-3, 5000);
        for _ in 0..steps {
            x = body.rk4_step(&x, dt, |_| u);
        }
        let t = dt * steps as f64;
        let c = f / (body.mass * w * w);
        let expected = Vector3::new(c * (1.0 - (w * t).cos()), c * (w * t - (w * t).sin()), -0.5 * 9.81 * t * t);
        assert_relative_eq!(x.position(), expected, epsilon = 1e-9);
        assert_relative_eq!(x.omega, Vector3::z() * w, epsilon = 1e-12);
    }

    #[test]
    fn constant_torque_from_rest_about_a_principal_axis() {
        let body = neo_body();
        let tau = 0.05;
        let mut x = State::at_rest(Vector3::zeros());
        let u = Wrench { force: Vector3::z() * (body.mass * 9.81), torque: Vector3::x() * tau };
        for _ in 0..1000 {
            x = body.rk4_step(&x, 1e-3, |_| u);
        }
        // θ = ½ (τ / J_x) t² about x; the body-frame lift tilts, so only check the attitude.
        let expected = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5 * tau / 0.0609);
        assert!(x.attitude().angle_to(&expected) < 1e-10);
        assert_relative_eq!(x.omega, Vector3::x() * (tau / 0.0609), epsilon = 1e-12);
    }

    #[test]
    fn torque_free_rotation_conserves_energy_and_world_momentum() {
        let body = RigidBody { gravity: 0.0, ..neo_body() };
        let omega0 = Vector3::new(1.5, -0.8, 2.2);
        let q0 = UnitQuaternion::from_euler_angles(0.3, 0.2, -0.1);
        let mut x = State::from_pose(&Vector3::zeros(), &q0, omega0, Vector3::new(0.5, 0.0, -0.2));
        let energy = |x: &State| 0.5 * x.omega.dot(&(body.inertia * x.omega));
        let momentum = |x: &State| x.attitude() * (body.inertia * x.omega);
        let (e0, l0, p0v) = (energy(&x), momentum(&x), x.velocity_world());
        for _ in 0..60_000 {
            x = body.rk4_step(&x, 1e-3, |_| Wrench::default());
        }
        assert!((energy(&x) - e0).abs() < 1e-9 * e0, "energy drift {}", energy(&x) - e0);
        assert!((momentum(&x) - l0).norm() < 1e-9 * l0.norm(), "momentum drift {}", (momentum(&x) - l0).norm());
        assert_relative_eq!(x.velocity_world(), p0v, epsilon = 1e-9);
        assert_relative_eq!(x.position(), p0v * 60.0, epsilon = 1e-7);
    }

    /// An independent model: position, world velocity, rotation matrix and body rate, the
    /// textbook Newton–Euler equations integrated by RK4 on the 18 numbers.
    fn matrix_model_step(body: &RigidBody, y: &SVector<f64, 18>, dt: f64, u: &Wrench) -> SVector<f64, 18> {
        let f = |y: &SVector<f64, 18>| {
            let r = Matrix3::from_column_slice(&y.as_slice()[6..15]);
            let w: Vector3<f64> = y.fixed_rows::<3>(15).into();
            let pdot: Vector3<f64> = y.fixed_rows::<3>(3).into();
            let a = r * u.force / body.mass - Vector3::z() * body.gravity;
            let rdot = r * w.cross_matrix();
            let wdot = body.inertia_inv * (u.torque - w.cross(&(body.inertia * w)));
            let mut d = SVector::<f64, 18>::zeros();
            d.fixed_rows_mut::<3>(0).copy_from(&pdot);
            d.fixed_rows_mut::<3>(3).copy_from(&a);
            d.fixed_rows_mut::<9>(6).copy_from_slice(rdot.as_slice());
            d.fixed_rows_mut::<3>(15).copy_from(&wdot);
            d
        };
        let k1 = f(y);
        let k2 = f(&(y + k1 * (0.5 * dt)));
        let k3 = f(&(y + k2 * (0.5 * dt)));
        let k4 = f(&(y + k3 * dt));
        y + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
    }

    #[test]
    fn agrees_with_a_rotation_matrix_integration() {
        let body = neo_body();
        let q0 = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.5);
        let (w0, v0) = (Vector3::new(0.4, -0.9, 1.7), Vector3::new(1.0, 0.3, -0.5));
        let mut x = State::from_pose(&Vector3::new(1.0, 2.0, 3.0), &q0, w0, v0);
        let mut y = SVector::<f64, 18>::zeros();
        y.fixed_rows_mut::<3>(0).copy_from(&Vector3::new(1.0, 2.0, 3.0));
        y.fixed_rows_mut::<3>(3).copy_from(&(q0 * v0));
        y.fixed_rows_mut::<9>(6).copy_from_slice(q0.to_rotation_matrix().matrix().as_slice());
        y.fixed_rows_mut::<3>(15).copy_from(&w0);
        let u = Wrench { force: Vector3::new(2.0, -1.0, 36.0), torque: Vector3::new(0.02, -0.01, 0.03) };
        for _ in 0..5000 {
            x = body.rk4_step(&x, 1e-3, |_| u);
            y = matrix_model_step(&body, &y, 1e-3, &u);
        }
        let p_ref: Vector3<f64> = y.fixed_rows::<3>(0).into();
        let r_ref = Matrix3::from_column_slice(&y.as_slice()[6..15]);
        assert_relative_eq!(x.position(), p_ref, epsilon = 1e-8);
        assert!((x.attitude().to_rotation_matrix().into_inner() - r_ref).norm() < 1e-8);
        assert_relative_eq!(x.omega, Vector3::from(y.fixed_rows::<3>(15)), epsilon = 1e-9);
    }

    #[test]
    fn derivative_is_the_dual_form_of_eq_13() {
        // (13): d/dt (ω̂)^S = M⁻¹ (f̂ + f̂_g − ω̂ × M (ω̂)^S), with ω̂ = ω + ε v, f̂ = f + ε τ and
        // the dual inertia (14) acting as M (a + ε b) = m a + ε J b on pure quaternions.
        // Built here with the paper's own operators, against the expanded form in `derivative`.
        let body = RigidBody::new(3.42, Matrix3::new(0.0609, 0.003, -0.002, 0.003, 0.0688, 0.001, -0.002, 0.001, 0.1489), 9.81);
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let x = State::from_pose(&Vector3::new(0.5, -1.0, 2.0), &q, Vector3::new(0.4, -0.7, 1.3), Vector3::new(1.2, 0.3, -0.6));
        let u = Wrench { force: Vector3::new(2.0, -1.0, 30.0), torque: Vector3::new(0.05, -0.02, 0.1) };
        let twist = DualQuaternion::from_real_and_dual(dq::pure(&x.omega), dq::pure(&x.v));
        let m = |a: &DualQuaternion<f64>| DualQuaternion::from_real_and_dual(a.real * body.mass, dq::pure(&(body.inertia * a.dual.imag())));
        let m_inv = |a: &DualQuaternion<f64>| DualQuaternion::from_real_and_dual(a.real / body.mass, dq::pure(&(body.inertia_inv * a.dual.imag())));
        let wrench = DualQuaternion::from_real_and_dual(dq::pure(&(u.force + body.gravity_body(&x.pose))), dq::pure(&u.torque));
        let rhs = m_inv(&(wrench - dq::dual_cross(&twist, &m(&dq::swap(&twist)))));
        let d = body.derivative(&x, &u);
        let v_dot: Vector3<f64> = d.fixed_rows::<3>(11).into();
        let omega_dot: Vector3<f64> = d.fixed_rows::<3>(8).into();
        // d/dt (ω̂)^S = v̇ + ε ω̇.
        assert!((rhs.real.imag() - v_dot).norm() < 1e-12 && rhs.real.w.abs() < 1e-15);
        assert!((rhs.dual.imag() - omega_dot).norm() < 1e-12 && rhs.dual.w.abs() < 1e-15);
    }

    #[test]
    fn flat_states_are_validated() {
        let x = State::from_pose(&Vector3::new(1.0, 2.0, 3.0), &UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3), Vector3::x(), Vector3::y());
        let flat = x.to_vector();
        assert_eq!(State::from_slice(flat.as_slice()).unwrap(), x);
        let mut bad = flat;
        bad[0] *= 1.1;
        assert!(State::from_slice(bad.as_slice()).unwrap_err().to_string().contains("x[0:4] (q_r)"));
        let mut bad = flat;
        bad[5] += 0.1;
        assert!(State::from_slice(bad.as_slice()).unwrap_err().to_string().contains("x[4:8] (q_d)"));
        let mut bad = flat;
        bad[12] = f64::NAN;
        assert!(State::from_slice(bad.as_slice()).unwrap_err().to_string().contains("finite"));
        assert!(State::from_slice(&flat.as_slice()[..13]).unwrap_err().to_string().contains("length 14"));
    }

    #[test]
    fn rotor_drag_opposes_crosswind() {
        let m = Multirotor::new(Vehicle::preset("neo11").unwrap(), 9.81);
        let w = m.vehicle.hover_speeds().unwrap();
        let x = State::at_rest(Vector3::zeros());
        let still = m.wrench(&x, &w, &Environment::default());
        let windy = m.wrench(&x, &w, &Environment { wind: Vector3::new(3.0, 0.0, 0.0), ..Default::default() });
        // A wind along +x pushes the vehicle along +x: Δf = c Σ |w_i| (wind across disc i).
        let expected: f64 = m
            .vehicle
            .rotors()
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let z = r.axis.into_inner();
                let wind = Vector3::new(3.0, 0.0, 0.0);
                (wind - z * z.dot(&wind)).x * r.drag * w[i]
            })
            .sum();
        assert_relative_eq!((windy.force - still.force).x, expected, epsilon = 1e-12);
        assert!(expected > 0.0);
    }
}
