//! The desired trajectory in the linear coordinates: `z_d(τ) = [y_d; ẏ_d]`, `μ_d(τ) = ÿ_d` and
//! the next derivative, from a path and a time law `s = σ(τ)` (docs/paths.md).
//!
//! The time law hovers at the path's start until `t0`, speeds up with constant `σ''` over
//! `ramp` seconds (`σ'(t0) = 0`, `σ''(t0+) > 0`: a velocity step would make μ_d an impulse, and
//! `σ''(t0) = 0` would leave maneuver regulation at a fixed point), flies at `speed`, slows down
//! symmetrically and holds the path's end. A path too short for both ramps gets a triangular
//! speed profile with the same acceleration.
//!
//! ```
//! use dqmr::reference::TimeLaw;
//! let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
//! assert_eq!(law.at(4.0).s, 0.0);                       // hovering
//! assert!((law.at(7.0).s - 1.0).abs() < 1e-12);         // end of the ramp: ½ · 2 s · 1
//! assert!((law.at(law.end_time()).s - 40.0).abs() < 1e-12);
//! ```

use crate::chart::Chart;
use crate::dq;
use crate::dynamics::State;
use crate::error::{positive, Error, Result};
use crate::jet::Jet;
use crate::outputs::ZVector;
use crate::path::Path;
use nalgebra::{DualQuaternion, Quaternion, UnitQuaternion, Vector3, Vector6};

/// `σ` and its derivatives at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// σ(τ).
    pub s: f64,
    /// σ'(τ).
    pub ds: f64,
    /// σ''(τ).
    pub dds: f64,
}

/// Hover, ramp up, cruise, ramp down, hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeLaw {
    t0: f64,
    accel: f64,
    ramp: f64,
    peak: f64,
    s_end: f64,
    cruise: f64,
}

impl TimeLaw {
    /// Start at `t0` (s), ramp for `ramp` seconds to `speed` (units of s per second; 1 flies the
    /// path at its nominal pace), end at `s_end`.
    pub fn new(t0: f64, ramp: f64, speed: f64, s_end: f64) -> Result<Self> {
        if !(t0.is_finite() && t0 >= 0.0) {
            return Err(Error::field("timing.t0", t0, "a start time >= 0 s"));
        }
        if !(ramp.is_finite() && ramp > 0.0) {
            return Err(Error::field("timing.ramp", ramp, "a ramp > 0 s (a velocity step makes μ_d an impulse)"));
        }
        positive("timing.speed", speed)?;
        positive("path.duration", s_end)?;
        let accel = speed / ramp;
        // Both ramps need speed · ramp of path; shorter paths peak below `speed`.
        let (ramp, peak) = if speed * ramp <= s_end { (ramp, speed) } else { ((s_end / accel).sqrt(), (s_end * accel).sqrt()) };
        let cruise = (s_end - peak * ramp) / peak;
        Ok(TimeLaw { t0, accel, ramp, peak, s_end, cruise })
    }

    /// Start of motion, s.
    pub fn t0(&self) -> f64 {
        self.t0
    }

    /// When the path's end is reached at rest, s.
    pub fn end_time(&self) -> f64 {
        self.t0 + 2.0 * self.ramp + self.cruise
    }

    /// The inverse of the schedule on its moving part: the first time at which `σ = s`
    /// (`t0` for `s <= 0`, the end time for `s >= s_end`).
    pub fn time_of(&self, s: f64) -> f64 {
        let (a, r, v) = (self.accel, self.ramp, self.peak);
        let u = if s <= 0.0 {
            0.0
        } else if s < 0.5 * v * r {
            (2.0 * s / a).sqrt()
        } else if s < self.s_end - 0.5 * v * r {
            r + (s - 0.5 * v * r) / v
        } else if s < self.s_end {
            2.0 * r + self.cruise - (2.0 * (self.s_end - s) / a).sqrt()
        } else {
            2.0 * r + self.cruise
        };
        self.t0 + u
    }

    /// The path parameter the schedule asks for at time `tau`.
    pub fn at(&self, tau: f64) -> Timing {
        let u = tau - self.t0;
        let (a, r, v) = (self.accel, self.ramp, self.peak);
        if u <= 0.0 {
            Timing { s: 0.0, ds: 0.0, dds: 0.0 }
        } else if u < r {
            Timing { s: 0.5 * a * u * u, ds: a * u, dds: a }
        } else if u < r + self.cruise {
            Timing { s: 0.5 * v * r + v * (u - r), ds: v, dds: 0.0 }
        } else if u < 2.0 * r + self.cruise {
            let w = 2.0 * r + self.cruise - u;
            Timing { s: self.s_end - 0.5 * a * w * w, ds: a * w, dds: -a }
        } else {
            Timing { s: self.s_end, ds: 0.0, dds: 0.0 }
        }
    }
}

/// The desired trajectory at one time `τ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceSample {
    /// Path parameter σ(τ).
    pub s: f64,
    /// `z_d = [y_d; ẏ_d]`.
    pub z: ZVector,
    /// `μ_d = ÿ_d`.
    pub mu: Vector6<f64>,
    /// `y⃛_d`, for Newton's method on τ* (docs/control.md).
    pub jerk: Vector6<f64>,
}

impl ReferenceSample {
    /// `ż_d = [ẏ_d; μ_d]`.
    pub fn z_rate(&self) -> ZVector {
        let mut d = ZVector::zeros();
        d.fixed_rows_mut::<6>(0).copy_from(&self.z.fixed_rows::<6>(6));
        d.fixed_rows_mut::<6>(6).copy_from(&self.mu);
        d
    }

    /// `z̈_d = [μ_d; y⃛_d]`.
    pub fn z_accel(&self) -> ZVector {
        let mut d = ZVector::zeros();
        d.fixed_rows_mut::<6>(0).copy_from(&self.mu);
        d.fixed_rows_mut::<6>(6).copy_from(&self.jerk);
        d
    }
}

/// The schedule's timing and the path's pose with its derivatives in s, at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseJet {
    /// σ and its derivatives.
    pub timing: Timing,
    /// The pose `q̂(σ)` and its derivatives in s.
    pub pose: Jet<DualQuaternion<f64>>,
}

impl PoseJet {
    /// Position (world, m) and attitude of the pose.
    #[inline]
    pub fn pose(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (dq::position(&self.pose.value), dq::attitude(&self.pose.value))
    }

    /// The sample of the outputs read in `chart`.
    #[inline]
    pub fn in_chart(&self, chart: &Chart) -> ReferenceSample {
        let (t, y) = (&self.timing, chart.output_jet(&self.pose));
        let mut z = ZVector::zeros();
        z.fixed_rows_mut::<6>(0).copy_from(&y.value);
        z.fixed_rows_mut::<6>(6).copy_from(&(y.d1 * t.ds));
        ReferenceSample { s: t.s, z, mu: y.d2 * (t.ds * t.ds) + y.d1 * t.dds, jerk: y.d3 * (t.ds * t.ds * t.ds) + y.d2 * (3.0 * t.ds * t.dds) }
    }
}

/// The desired motion at one time in the usual rigid-body terms, for controllers that do not
/// work in the dual-quaternion outputs (the PID baseline).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DesiredMotion {
    /// Position, world, m.
    pub position: Vector3<f64>,
    /// Velocity, world, m/s.
    pub velocity: Vector3<f64>,
    /// Acceleration, world, m/s².
    pub acceleration: Vector3<f64>,
    /// Attitude, body to world.
    pub attitude: UnitQuaternion<f64>,
    /// Angular rate in the desired body frame, rad/s.
    pub omega: Vector3<f64>,
    /// Its derivative, rad/s².
    pub omega_dot: Vector3<f64>,
}

/// A path flown on a schedule.
#[derive(Clone, Debug)]
pub struct Reference {
    path: Path,
    law: TimeLaw,
}

impl Reference {
    /// The reference of `path` under `law`.
    pub fn new(path: Path, law: TimeLaw) -> Self {
        Reference { path, law }
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The time law.
    pub fn time_law(&self) -> &TimeLaw {
        &self.law
    }

    /// `z_d(τ)`, `μ_d(τ)` and `y⃛_d(τ)` of the paper's outputs (world chart).
    #[inline]
    pub fn at(&self, tau: f64) -> ReferenceSample {
        self.at_in(tau, &Chart::world())
    }

    /// `z_d(τ)`, `μ_d(τ)` and `y⃛_d(τ)` of the outputs read in `chart`, by the chain rule through
    /// `s = σ(τ)`: `ẏ = y' σ'`, `ÿ = y'' σ'² + y' σ''`, `y⃛ = y''' σ'³ + 3 y'' σ' σ''` (σ''' = 0
    /// piecewise).
    #[inline]
    pub fn at_in(&self, tau: f64, chart: &Chart) -> ReferenceSample {
        self.jet(tau).in_chart(chart)
    }

    /// The schedule's timing and the path's pose jet at `tau`, from which the sample in any
    /// chart follows without evaluating the path again.
    #[inline]
    pub fn jet(&self, tau: f64) -> PoseJet {
        let timing = self.law.at(tau);
        PoseJet { timing, pose: self.path.pose_jet(timing.s) }
    }

    /// The position and attitude the schedule asks for at `tau`.
    #[inline]
    pub fn pose(&self, tau: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let s = self.law.at(tau).s;
        (self.path.position(s), self.path.attitude(s))
    }

    /// [`Reference::pose`] at the time of `jet`, its attitude read off the jet: to the bit for a
    /// jet the path evaluated, to rounding for one carried ([`crate::path::JetMemo`]).
    #[inline]
    pub fn pose_of(&self, jet: &PoseJet) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (self.path.position(jet.timing.s), UnitQuaternion::new_unchecked(jet.pose.value.real))
    }

    /// The state the schedule asks for at `tau`: its pose, body rate and body-frame velocity.
    pub fn state(&self, tau: f64) -> State {
        self.state_near(tau, Vector3::zeros(), [0.0; 3])
    }

    /// The state the schedule asks for at `tau`, displaced by `offset` (world, m) and turned by
    /// the body-frame roll, pitch, yaw `tilt` (rad): a state "near the reference", for benchmarks.
    pub fn state_near(&self, tau: f64, offset: Vector3<f64>, tilt: [f64; 3]) -> State {
        let m = self.motion(tau);
        let q = m.attitude * UnitQuaternion::from_euler_angles(tilt[0], tilt[1], tilt[2]);
        State::from_pose(&(m.position + offset), &q, m.omega, q.inverse() * m.velocity)
    }

    /// Position, velocity, acceleration, attitude and body rate the schedule asks for at `tau`.
    /// The rate is `ω = 2 vec(q* ⊗ q̇)` and its derivative `ω̇ = 2 vec(q* ⊗ q̈)` (`q̇* ⊗ q̇` is
    /// real), defined at every attitude.
    pub fn motion(&self, tau: f64) -> DesiredMotion {
        let t = self.law.at(tau);
        let p = self.path.position_jet(t.s);
        let q = self.path.pose_jet(t.s);
        let (q0, q1, q2) = (q.value.real, q.d1.real * t.ds, q.d2.real * (t.ds * t.ds) + q.d1.real * t.dds);
        let rate = |d: &Quaternion<f64>| (q0.conjugate() * d).imag() * 2.0;
        DesiredMotion {
            position: p.value,
            velocity: p.d1 * t.ds,
            acceleration: p.d2 * (t.ds * t.ds) + p.d1 * t.dds,
            attitude: UnitQuaternion::new_unchecked(q0),
            omega: rate(&q1),
            omega_dot: rate(&q2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dq;

    fn spiral_reference() -> Reference {
        let path = crate::path::tests::paper_spiral(40.0);
        Reference::new(path, TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap())
    }

    #[test]
    fn time_law_is_continuous_with_the_right_derivatives() {
        for law in [TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap(), TimeLaw::new(1.0, 3.0, 1.5, 2.0).unwrap()] {
            let h = 1e-6;
            let mut t = 0.0;
            while t < law.end_time() + 2.0 {
                let a = law.at(t);
                let fd = (law.at(t + h).s - law.at(t - h).s) / (2.0 * h);
                assert!((a.ds - fd).abs() < 1e-6, "σ' at {t}: {} vs {fd}", a.ds);
                let fdd = (law.at(t + h).ds - law.at(t - h).ds) / (2.0 * h);
                // σ'' jumps at the ramp ends; away from them it is the derivative of σ'.
                if (law.at(t + 1e-3).dds - law.at(t - 1e-3).dds).abs() < 1e-12 {
                    assert!((a.dds - fdd).abs() < 1e-6, "σ'' at {t}");
                }
                assert!(a.ds >= 0.0 && a.s >= 0.0 && a.s <= law.s_end + 1e-12);
                t += 0.01;
            }
            assert_eq!(law.at(law.end_time() + 1.0).s, law.s_end);
        }
        // The short path gets a triangle: it never reaches the asked-for speed.
        let short = TimeLaw::new(1.0, 3.0, 1.5, 2.0).unwrap();
        let peak = (0..1000).map(|k| short.at(k as f64 * 0.01).ds).fold(0.0, f64::max);
        assert!(peak < 1.5 && (short.at(short.end_time()).s - 2.0).abs() < 1e-12);
    }

    #[test]
    fn time_of_inverts_the_schedule() {
        for law in [TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap(), TimeLaw::new(1.0, 3.0, 1.5, 2.0).unwrap()] {
            // Independent: bisection on the monotone σ.
            let bisect = |s: f64| {
                let (mut lo, mut hi) = (law.t0(), law.end_time());
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if law.at(mid).s >= s {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                hi
            };
            for k in 0..=200 {
                let s = law.s_end * k as f64 / 200.0;
                // Near the ends σ' → 0, and σ rounds to its end value ~1e-7 s early.
                assert!((law.time_of(s) - bisect(s)).abs() < 1e-6, "s = {s}: {} vs {}", law.time_of(s), bisect(s));
            }
            assert_eq!(law.time_of(-1.0), law.t0());
            assert_eq!(law.time_of(law.s_end + 1.0), law.end_time());
        }
    }

    #[test]
    fn rates_are_derivatives_of_the_reference() {
        let r = spiral_reference();
        let h = 1e-4;
        for tau in [3.0, 5.5, 6.3, 9.0, 20.0, 44.2, 45.9] {
            let (a, prev, next) = (r.at(tau), r.at(tau - h), r.at(tau + h));
            let ydot = (next.z.fixed_rows::<6>(0) - prev.z.fixed_rows::<6>(0)) / (2.0 * h);
            let ydd = (next.z.fixed_rows::<6>(6) - prev.z.fixed_rows::<6>(6)) / (2.0 * h);
            let yddd = (next.mu - prev.mu) / (2.0 * h);
            assert!((a.z.fixed_rows::<6>(6) - ydot).norm() < 1e-8, "ẏ_d at {tau}");
            assert!((a.mu - ydd).norm() < 1e-7, "ÿ_d at {tau}");
            assert!((a.jerk - yddd).norm() < 1e-6, "y⃛_d at {tau}");
        }
    }

    #[test]
    fn pose_from_z_is_the_path_and_its_attitude() {
        let r = spiral_reference();
        for tau in [0.0, 6.0, 17.3, 30.0, 60.0] {
            let sample = r.at(tau);
            let y = sample.z.fixed_rows::<6>(0);
            // Rebuild the dual quaternion from y with q_r0 >= 0 and q_d0 = −q_dv·q_rv/q_r0.
            let qv = nalgebra::Vector3::new(y[0], y[1], y[2]);
            let q0 = (1.0 - qv.norm_squared()).sqrt();
            let dv = nalgebra::Vector3::new(y[3], y[4], y[5]);
            let pose = nalgebra::DualQuaternion::from_real_and_dual(nalgebra::Quaternion::from_parts(q0, qv), nalgebra::Quaternion::from_parts(-dv.dot(&qv) / q0, dv));
            assert!((dq::position(&pose) - r.path().position(sample.s)).norm() < 1e-12);
            assert!(dq::attitude(&pose).angle_to(&r.path().attitude(sample.s)) < 1e-7);
        }
        assert_eq!(r.at(2.0).z.fixed_rows::<6>(6).norm(), 0.0);
        assert_eq!(r.at(100.0).s, 40.0);
    }

    #[test]
    fn desired_motion_is_consistent_with_the_pose() {
        let r = spiral_reference();
        let h = 1e-5;
        for tau in [6.0, 12.0, 30.0] {
            let (m, lo, hi) = (r.motion(tau), r.motion(tau - h), r.motion(tau + h));
            assert!((m.velocity - (hi.position - lo.position) / (2.0 * h)).norm() < 1e-8);
            assert!((m.acceleration - (hi.velocity - lo.velocity) / (2.0 * h)).norm() < 1e-7);
            // q̇ = ½ q ⊗ [0, ω] against a finite difference of the attitude.
            let qdot = (hi.attitude.quaternion() - lo.attitude.quaternion()) / (2.0 * h);
            let expected = m.attitude.quaternion() * dq::pure(&m.omega) * 0.5;
            assert!((qdot - expected).norm() < 1e-8);
            assert!((m.omega_dot - (hi.omega - lo.omega) / (2.0 * h)).norm() < 1e-7);
        }
    }

    #[test]
    fn bad_time_laws_are_refused() {
        assert!(TimeLaw::new(5.0, 2.0, -1.0, 40.0).unwrap_err().to_string().contains("timing.speed = -1"));
        assert!(TimeLaw::new(5.0, 0.0, 1.0, 40.0).unwrap_err().to_string().contains("timing.ramp = 0"));
        assert!(TimeLaw::new(-1.0, 2.0, 1.0, 40.0).unwrap_err().to_string().contains("timing.t0 = -1"));
        assert!(TimeLaw::new(5.0, 2.0, f64::NAN, 40.0).is_err());
    }
}
