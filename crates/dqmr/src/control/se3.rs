//! Geometric tracking on SE(3) (Lee, Leok & McClamroch, "Geometric tracking control of a
//! quadrotor UAV on SE(3)", CDC 2010): the controller the field flies quadrotors with, for every
//! airframe that can thrust along its body z axis and turn about each axis (docs/control.md,
//! "SE(3) tracking"). A fully actuated airframe flies it too, its sideways force unused.
//!
//! With the reference at `τ = t` (position `p_d`, velocity `v_d`, acceleration `a_d` of the path
//! on its schedule, and the path attitude's heading `ψ_d`):
//!
//! - force, world frame: `f = m (a_d + g e₃ − k_x e_x − k_v e_v)`, `e_x = p − p_d`,
//!   `e_v = v − v_d`; thrust `T = f · R e₃` (eq. (12) of Lee et al.);
//! - attitude from the force and the heading: `b₃ = f/|f|`, `b₂ = b₃ × c₁ / |b₃ × c₁|` with
//!   `c₁ = (cos ψ_d, sin ψ_d, 0)`, `b₁ = b₂ × b₃`, `R_c = [b₁ b₂ b₃]`;
//! - torque, body frame: `τ = J (−k_R e_R − k_Ω e_Ω) + Ω × J Ω` with
//!   `e_R = ½ vee(R_cᵀ R − Rᵀ R_c)` and `e_Ω = Ω − (0, 0, ψ̇_d)` (eq. (10)–(13)), the gains
//!   per unit of mass and inertia.
//!
//! The rates are fed forward as RotorPy's `SE3Control` does (yaw rate only): Lee's full
//! `Ω_c` needs the jerk of the force, which the feedback makes noisy. The wrench `(T e₃, τ)` is
//! allocated to the rotors within their limits.
//!
//! `se3-regulation` is maneuver regulation on SE(3) (as Spedicato et al. 2016 fly a VTOL
//! quadrotor along a circle): the reference time is τ*, the local minimum near the previous one
//! of the distance from position and velocity to the whole trajectory,
//! `φ(τ) = ‖[p − p_d(τ); v − v_d(τ)]‖²_P`, P the position loop's Lyapunov matrix (as (28) has
//! the linearized outputs' for the fully actuated vehicle; the attitude is not a target of its
//! own here), and the law above runs on the reference at τ*.

use super::regulation::{warm_started, Searched};
use super::{lyapunov_p, Command, Controller, Gains, LyapunovP, RegulationOptions};
use crate::allocation::{AllocationOptions, Allocator};
use crate::chart::Chart;
use crate::dynamics::{RigidBody, State};
use crate::error::{positive, Error, Result};
use crate::reference::{Reference, TimeLaw};
use crate::vehicle::{Vehicle, Wrench};
use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Gains of the geometric tracker (the `[se3]` table of a scenario; every key optional), per
/// unit of mass (position) and of inertia (attitude).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Se3Gains {
    /// `[k_x, k_v]`: the position loop, `ë = −k_x e − k_v ė`.
    #[schemars(extend("unit" = "[1/s², 1/s]"))]
    pub position: [f64; 2],
    /// `[k_R, k_Ω]`: the attitude loop, for small errors `ë_R = −k_R e_R − k_Ω ė_R`.
    #[schemars(extend("unit" = "[1/s², 1/s]"))]
    pub attitude: [f64; 2],
}

impl Default for Se3Gains {
    /// The position loop of the other controllers' PD (a double pole at −2/s), the attitude loop
    /// four times faster (a double pole at −8/s), so that the attitude follows the force.
    fn default() -> Self {
        Se3Gains { position: [4.0, 4.0], attitude: [64.0, 16.0] }
    }
}

impl Se3Gains {
    /// Every gain positive.
    pub fn validate(&self) -> Result<()> {
        for (name, [k, d]) in [("se3.position", self.position), ("se3.attitude", self.attitude)] {
            positive(&format!("{name}[0]"), k)?;
            positive(&format!("{name}[1]"), d)?;
        }
        Ok(())
    }
}

/// The geometric tracker, at τ = t or at maneuver regulation's τ*.
#[derive(Clone, Debug)]
pub struct Se3 {
    body: RigidBody,
    allocator: Allocator,
    gains: Se3Gains,
    reference: Reference,
    /// The position loop's Lyapunov matrix, one 2×2 block per axis (maneuver regulation's metric).
    metric: LyapunovP,
    regulation: Option<(RegulationOptions, Option<Searched>)>,
}

impl Se3 {
    /// A geometric tracker of `reference` (refused for rotors that cannot thrust along body z
    /// and turn about each axis on their own).
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: Se3Gains, reference: Reference) -> Result<Self> {
        vehicle.require_thrust_and_torques("SE(3) tracking")?;
        gains.validate()?;
        let [k, d] = gains.position;
        let metric = lyapunov_p(&Gains { kp: Vector6::repeat(k), kd: Vector6::repeat(d) });
        Ok(Se3 { body: RigidBody::of(vehicle, gravity), allocator: Allocator::new(vehicle, weights), gains, reference, metric, regulation: None })
    }

    /// Maneuver regulation on SE(3): the reference at τ*, searched as `options` say (`[regulation]`
    /// window and Newton steps, checked; its feedforward switch does not apply).
    pub fn regulating(self, options: RegulationOptions) -> Result<Self> {
        options.validate()?;
        Ok(Se3 { regulation: Some((options, None)), ..self })
    }

    /// `φ(τ)`, `φ'` and `φ''` of the distance from `(p, v)` to the trajectory at τ, in the
    /// position loop's Lyapunov metric (the closed-form P of [`lyapunov_p`], per axis):
    /// `φ' = −2 eᵀ P ż_d`, `φ'' = 2 (ż_dᵀ P ż_d − eᵀ P z̈_d)`, `z_d = [p_d; v_d]`.
    pub fn distance(&self, tau: f64, x: &State) -> (f64, f64, f64) {
        let (a, b, c) = (self.metric.a[0], self.metric.b[0], self.metric.c[0]);
        let dot = |(up, uv): (Vector3<f64>, Vector3<f64>), (wp, wv): (Vector3<f64>, Vector3<f64>)| a * up.dot(&wp) + b * (up.dot(&wv) + uv.dot(&wp)) + c * uv.dot(&wv);
        let timing = self.reference.time_law().at(tau);
        let j = self.reference.path().position_jet(timing.s);
        let (ds, dds) = (timing.ds, timing.dds);
        let (v_d, a_d) = (j.d1 * ds, j.d2 * (ds * ds) + j.d1 * dds);
        let jerk = j.d3 * (ds * ds * ds) + j.d2 * (3.0 * ds * dds);
        let e = (x.position() - j.value, x.velocity_world() - v_d);
        (dot(e, e), -2.0 * dot(e, (v_d, a_d)), 2.0 * (dot((v_d, a_d), (v_d, a_d)) - dot(e, (a_d, jerk))))
    }

    /// The reference time for `x` at `t`: t, or τ* (searched on, as the previous step left it).
    fn reference_time(&mut self, t: f64, x: &State) -> f64 {
        let Some((options, last)) = self.regulation else { return t };
        let law: TimeLaw = *self.reference.time_law();
        let searched = warm_started(last, t, &law, options.window, options.newton_steps, |tau| self.distance(tau, x));
        self.regulation = Some((options, Some(searched)));
        searched.tau_star()
    }

    /// The body wrench of the law at `x` for the reference at `tau`.
    pub fn wrench(&self, tau: f64, x: &State) -> Result<Wrench> {
        let d = self.reference.motion(tau);
        let [k_x, k_v] = self.gains.position;
        let [k_r, k_w] = self.gains.attitude;
        let m = self.body.mass;
        // Eq. (12): the force the position error asks for, and its part along the thrust axis.
        let f = (d.acceleration + Vector3::z() * self.body.gravity - (x.position() - d.position) * k_x - (x.velocity_world() - d.velocity) * k_v) * m;
        let r = x.attitude().to_rotation_matrix().into_inner();
        let thrust = f.dot(&r.column(2));
        // The commanded attitude: thrust axis along the force, heading from the path's attitude.
        let heading = d.attitude * Vector3::x();
        let (psi, psi_dot) = (heading.y.atan2(heading.x), yaw_rate(&heading, &(d.attitude * d.omega)));
        let b3 = if f.norm() > 1e-9 * m * self.body.gravity { f.normalize() } else { r.column(2).into_owned() };
        let c1 = Vector3::new(psi.cos(), psi.sin(), 0.0);
        let b2 = b3.cross(&c1);
        if b2.norm() < 1e-9 {
            return Err(Error::Infeasible(format!("SE(3) tracking at τ = {tau}: the force {:?} N lies along the heading, so no attitude has both", f.as_slice())));
        }
        let b2 = b2.normalize();
        let r_c = Matrix3::from_columns(&[b2.cross(&b3), b2, b3]);
        // Eq. (10), (11): the attitude and rate errors on SO(3).
        let e_r = vee(&((r_c.transpose() * r - r.transpose() * r_c) * 0.5));
        let e_w = x.omega - Vector3::new(0.0, 0.0, psi_dot);
        let j = &self.body.inertia;
        let torque = j * (-e_r * k_r - e_w * k_w) + x.omega.cross(&(j * x.omega));
        Ok(Wrench { force: Vector3::new(0.0, 0.0, thrust), torque })
    }
}

/// `ψ̇` of a heading vector `h` (world frame) turning at `ω` (world frame): `d/dt atan2(h_y, h_x)`.
fn yaw_rate(h: &Vector3<f64>, omega: &Vector3<f64>) -> f64 {
    let dh = omega.cross(h);
    (h.x * dh.y - h.y * dh.x) / (h.x * h.x + h.y * h.y).max(f64::MIN_POSITIVE)
}

/// The vector of a skew-symmetric matrix.
fn vee(s: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

impl Controller for Se3 {
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        if !t.is_finite() {
            return Err(Error::field("t", t, "a finite time"));
        }
        let tau = self.reference_time(t, x);
        let allocation = self.allocator.allocate(&self.wrench(tau, x)?);
        let command = Command::of(allocation, Vector6::repeat(f64::NAN), tau, self.reference.time_law().at(tau), Chart::world());
        Ok(Command { tau_star: if self.regulation.is_some() { tau } else { f64::NAN }, ..command })
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::Path;
    use crate::reference::TimeLaw;
    use nalgebra::UnitQuaternion;

    #[test]
    fn vee_and_the_yaw_rate_against_their_definitions() {
        let w = Vector3::new(0.3, -1.2, 2.0);
        assert_eq!(vee(&w.cross_matrix()), w);
        // A heading at 40° turning about z at 0.7 rad/s, and the same seen through a roll.
        let h = Vector3::new(40f64.to_radians().cos(), 40f64.to_radians().sin(), 0.0);
        assert!((yaw_rate(&h, &Vector3::new(0.0, 0.0, 0.7)) - 0.7).abs() < 1e-12);
        let (dt, tilt) = (1e-6, UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0));
        let (a, b) = (tilt * h, UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.0, 0.7) * dt) * (tilt * h));
        let by_difference = (b.y.atan2(b.x) - a.y.atan2(a.x)) / dt;
        assert!((yaw_rate(&a, &Vector3::new(0.1, 0.0, 0.7)) - by_difference).abs() < 1e-5, "{by_difference}");
    }

    #[test]
    fn the_distance_to_the_trajectory_has_the_derivatives_of_its_differences() {
        // φ, φ', φ'' of maneuver regulation on SE(3) at a state off the paper's spiral, moving:
        // φ' and φ'' against central differences of φ and φ' (step 1e-4 s), inside the ramp
        // (σ'' ≠ 0) and after it.
        let v = Vehicle::preset("crazyflie").unwrap();
        let path = crate::path::tests::paper_spiral(40.0);
        let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
        let se3 = Se3::new(&v, 9.81, AllocationOptions::default(), Se3Gains::default(), Reference::new(path, law)).unwrap();
        let x = State::from_pose(&Vector3::new(0.9, 0.3, 0.1), &UnitQuaternion::identity(), Vector3::zeros(), Vector3::new(0.2, 0.4, -0.1));
        let h = 1e-4;
        for tau in [6.0, 6.7, 12.0, 30.0] {
            let (_, d1, d2) = se3.distance(tau, &x);
            let (up, down) = (se3.distance(tau + h, &x), se3.distance(tau - h, &x));
            assert!((d1 - (up.0 - down.0) / (2.0 * h)).abs() < 1e-6 * (1.0 + d1.abs()), "τ = {tau}: {d1}");
            assert!((d2 - (up.1 - down.1) / (2.0 * h)).abs() < 1e-5 * (1.0 + d2.abs()), "τ = {tau}: {d2}");
        }
    }

    #[test]
    fn at_rest_on_a_hovering_reference_it_asks_for_its_weight_and_no_torque() {
        let v = Vehicle::preset("crazyflie").unwrap();
        let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 1]\nend = [1, 0, 1]\nspeed = 0.5").unwrap();
        let law = TimeLaw::new(100.0, 1.0, 1.0, path.duration()).unwrap(); // motion starts at 100 s
        let se3 = Se3::new(&v, 9.81, AllocationOptions::default(), Se3Gains::default(), Reference::new(path, law)).unwrap();
        let w = se3.wrench(0.0, &State::at_rest(Vector3::new(0.0, 0.0, 1.0))).unwrap();
        assert!((w.force.z - 0.03 * 9.81).abs() < 1e-12 && w.force.xy().norm() == 0.0 && w.torque.norm() < 1e-15, "{w:?}");
    }
}
