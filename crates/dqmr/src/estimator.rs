//! A state estimator between the sensors and the controllers (docs/control.md, "A state
//! estimator", eq. (E1)–(E4)): the steady-state Kalman filter of a body whose acceleration,
//! linear and angular, walks randomly, on measured position, velocity, attitude and body rate.
//!
//! Per world axis the model is `[p, v, a]` with `ȧ` white (spectral density `jerk²`), measured in
//! `p` and `v` with the sensors' noise: the Wiener-process acceleration model of tracking
//! (Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
//! 2001, ch. 6). Per body axis the same runs on the attitude's small rotation from the prediction,
//! the rate and the angular acceleration, the attitude corrected multiplicatively (Markley,
//! "Attitude error representations for Kalman filtering", 2003). It needs no model of the
//! vehicle, so it serves every controller, one's own and the Gymnasium environment's alike; what
//! it costs is lag where the acceleration changes faster than the jerk allows (a hold's instant
//! stop).

use crate::dq;
use crate::dynamics::State;
use crate::error::{Error, Result};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// `[estimator]`: the filter's process noise. Present, the controllers see its estimate instead
/// of the noisy measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSpec {
    /// √ of the spectral density of the white jerk the filter allows, per world axis.
    #[schemars(extend("unit" = "m/s^2.5", "minimum" = EstimatorSpec::MIN_JERK, "maximum" = EstimatorSpec::MAX_JERK))]
    pub jerk: f64,
    /// The same for the body's angular jerk, per body axis.
    #[schemars(extend("unit" = "rad/s^2.5", "minimum" = EstimatorSpec::MIN_JERK, "maximum" = EstimatorSpec::MAX_JERK))]
    pub angular_jerk: f64,
}

impl EstimatorSpec {
    /// The range of `jerk` and `angular_jerk`: below it the filter believes its model alone
    /// (it would take hours to follow a turn), above it its sensors alone, and far beyond either
    /// Q's entries (`jerk² dt⁵/20`) leave the floating-point range.
    pub const MIN_JERK: f64 = 1e-6;
    /// See [`EstimatorSpec::MIN_JERK`].
    pub const MAX_JERK: f64 = 1e6;
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        EstimatorSpec { jerk: 3.0, angular_jerk: 3.0 }
    }
}

/// The steady-state Kalman filter of one axis: `x = [x, ẋ, ẍ]` sampled every `dt`, `ẍ` a random
/// walk of intensity `q`, `x` and `ẋ` measured with standard deviations `sigma`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisFilter {
    /// The step, s.
    pub dt: f64,
    /// Eq. (E1): the transition over one step.
    pub f: Matrix3<f64>,
    /// Eq. (E3): the steady-state gain (after the prediction, on the innovation `[x, ẋ]`).
    pub gain: Matrix3x2<f64>,
    /// The steady-state covariance of the estimate's error before the update (the prediction's).
    pub predicted: Matrix3<f64>,
    /// The steady-state covariance of the estimate's error after the update.
    pub covariance: Matrix3<f64>,
}

impl AxisFilter {
    /// Eq. (E1)–(E3): the filter at `dt`, by iterating the Riccati recursion to its fixed point;
    /// an error where it does not settle (it does for `q` and `dt` whose Q is a normal number).
    pub fn new(dt: f64, q: f64, sigma: [f64; 2]) -> Result<Self> {
        let f = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let qm = white_jerk(dt, q);
        let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let r = Matrix2::from_diagonal(&Vector2::new(sigma[0] * sigma[0], sigma[1] * sigma[1]));
        let (mut p, mut last) = (qm, Matrix3x2::zeros());
        for _ in 0..1_000_000 {
            let predicted = f * p * f.transpose() + qm;
            let Some(s) = (h * predicted * h.transpose() + r).try_inverse() else { break };
            let gain = predicted * h.transpose() * s;
            // Joseph's form: symmetric and positive while the iteration runs.
            let a = Matrix3::identity() - gain * h;
            p = a * predicted * a.transpose() + gain * r * gain.transpose();
            // Relative to the largest entry: the entries differ in units.
            if (gain - last).amax() <= 1e-12 * gain.amax() {
                return Ok(AxisFilter { dt, f, gain, predicted, covariance: p });
            }
            last = gain;
        }
        Err(Error::Infeasible(format!("estimator: the Riccati recursion did not settle at dt = {dt} s, q = {q}")))
    }
}

/// Eq. (E1): the covariance of a white jerk of intensity `q` integrated over `dt` into
/// `[x, ẋ, ẍ]`.
fn white_jerk(dt: f64, q: f64) -> Matrix3<f64> {
    let (d2, d3, d4, d5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
    Matrix3::new(d5 / 20.0, d4 / 8.0, d3 / 6.0, d4 / 8.0, d3 / 3.0, d2 / 2.0, d3 / 6.0, d2 / 2.0, dt) * q
}

/// The estimate between steps.
#[derive(Clone, Copy, Debug)]
struct Estimate {
    /// `[p, v, a]` per world axis (rows are axes).
    linear: Matrix3<f64>,
    /// Body to world.
    attitude: UnitQuaternion<f64>,
    /// `[ω, α]` per body axis.
    angular: Matrix3x2<f64>,
}

/// The estimator running at the control rate.
#[derive(Clone, Debug)]
pub struct Estimator {
    translation: AxisFilter,
    rotation: AxisFilter,
    /// None before the first measurement.
    x: Option<Estimate>,
}

impl Estimator {
    /// The filter of `spec` updated every `dt` s on sensors whose noise (standard deviations per
    /// axis) is `translation` in position and world velocity and `rotation` in attitude and body
    /// rate; errors name `estimator.jerk` or `estimator.angular_jerk`.
    pub fn new(spec: &EstimatorSpec, translation: [f64; 2], rotation: [f64; 2], dt: f64) -> Result<Self> {
        let filter = |field: &str, jerk: f64, sigma: [f64; 2]| {
            let expected = || format!("between {:e} and {:e}", EstimatorSpec::MIN_JERK, EstimatorSpec::MAX_JERK);
            if !(EstimatorSpec::MIN_JERK..=EstimatorSpec::MAX_JERK).contains(&jerk) {
                return Err(Error::field(field, jerk, expected()));
            }
            AxisFilter::new(dt, jerk * jerk, sigma).map_err(|e| Error::field(field, jerk, format!("{} ({e})", expected())))
        };
        let translation = filter("estimator.jerk", spec.jerk, translation)?;
        let rotation = filter("estimator.angular_jerk", spec.angular_jerk, rotation)?;
        Ok(Estimator { translation, rotation, x: None })
    }

    /// The estimate after the measurement `z` of this step (the first one is taken as it is):
    /// eq. (E1)–(E3) per world axis, and per body axis on the attitude's small rotation from the
    /// prediction, eq. (E4).
    pub fn update(&mut self, z: &State) -> State {
        let (pz, qz, vz, wz) = (z.position(), z.attitude(), z.velocity_world(), z.omega);
        let Some(Estimate { mut linear, mut attitude, angular }) = self.x else {
            let linear = Matrix3::from_columns(&[pz, vz, Vector3::zeros()]);
            self.x = Some(Estimate { linear, attitude: qz, angular: Matrix3x2::from_columns(&[wz, Vector3::zeros()]) });
            return *z;
        };
        let (t, r) = (&self.translation, &self.rotation);
        // Rows are axes, columns the filter's states: predicting is x Fᵀ for every axis at once,
        // and the update adds the innovation Kᵀ.
        linear *= t.f.transpose();
        let innovation = Matrix3x2::from_columns(&[pz - linear.column(0), vz - linear.column(1)]);
        linear += innovation * t.gain.transpose();
        let (w, alpha, dt) = (angular.column(0), angular.column(1), r.dt);
        attitude *= UnitQuaternion::from_scaled_axis(w * dt + alpha * (0.5 * dt * dt));
        let w_pred = w + alpha * dt;
        let innovation = Matrix3x2::from_columns(&[(attitude.inverse() * qz).scaled_axis(), wz - w_pred]);
        let correction = innovation * r.gain.transpose();
        attitude *= UnitQuaternion::from_scaled_axis(correction.column(0).into_owned());
        let angular = Matrix3x2::from_columns(&[w_pred + correction.column(1), alpha + correction.column(2)]);
        self.x = Some(Estimate { linear, attitude, angular });
        State {
            pose: dq::renormalize(&dq::from_pose(&linear.column(0).into_owned(), &attitude)),
            omega: angular.column(0).into_owned(),
            v: attitude.inverse_transform_vector(&linear.column(1).into_owned()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix6;
    use rand::rngs::ChaCha8Rng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    const DT: f64 = 0.002;

    /// Eq. (E1) against Van Loan's method: for ẋ = A x + G w, w white of intensity q, the
    /// exponential of `[[−A, G q Gᵀ], [0, Aᵀ]] dt` holds `Fᵀ` in its lower right block and
    /// `F⁻¹ Q` in its upper right one.
    #[test]
    fn the_transition_and_its_noise_are_van_loans() {
        let (q, filter) = (9.0, AxisFilter::new(DT, 9.0, [0.01, 0.02]).unwrap());
        let mut m = Matrix6::zeros();
        m[(0, 1)] = -1.0;
        m[(1, 2)] = -1.0;
        m[(2, 5)] = q;
        m[(4, 3)] = 1.0;
        m[(5, 4)] = 1.0;
        let e = (m * DT).exp();
        let f: Matrix3<f64> = e.fixed_view::<3, 3>(3, 3).transpose();
        let qm = f * e.fixed_view::<3, 3>(0, 3);
        assert!((f - filter.f).amax() < 1e-15, "{f}");
        let q_ours = white_jerk(DT, q);
        for (a, b) in qm.iter().zip(q_ours.iter()) {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "Q: Van Loan {a:e}, ours {b:e}");
        }
    }

    /// The gain is the optimal one: at the Riccati fixed point the prediction is `F P Fᵀ + Q`
    /// and the update `(I − K H) P⁻`, which Joseph's form (true for any gain) equals only for
    /// Kalman's; and moving any entry of the gain makes the error's covariance larger.
    #[test]
    fn the_gain_is_kalmans() {
        let (q, sigma) = (9.0, [0.01, 0.02]);
        let filter = AxisFilter::new(DT, q, sigma).unwrap();
        let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let (p, pm) = (filter.covariance, filter.predicted);
        let close = |a: Matrix3<f64>, b: Matrix3<f64>| (a - b).amax() <= 1e-9 * b.amax();
        assert!(close(filter.f * p * filter.f.transpose() + white_jerk(DT, q), pm));
        assert!(close((Matrix3::identity() - filter.gain * h) * pm, p));
        // The steady-state error covariance of another gain, by the same recursion held fixed.
        let r = Matrix2::from_diagonal(&Vector2::new(sigma[0] * sigma[0], sigma[1] * sigma[1]));
        let steady = |gain: Matrix3x2<f64>| {
            let a = Matrix3::identity() - gain * h;
            let mut p = pm;
            for _ in 0..200_000 {
                p = a * (filter.f * p * filter.f.transpose() + white_jerk(DT, q)) * a.transpose() + gain * r * gain.transpose();
            }
            p.trace()
        };
        let best = steady(filter.gain);
        for i in 0..6 {
            let mut other = filter.gain;
            other[i] *= 1.05;
            assert!(steady(other) > best * (1.0 + 1e-9), "entry {i} of the gain moved by 5% does as well");
        }
    }

    /// The filter's own claim, checked by simulating the process it assumes: a white jerk
    /// integrated exactly, measured with white noise. The errors' covariance over many steps is
    /// the Riccati's fixed point, within what the samples allow: the position's error is
    /// correlated over about 250 steps, so 390,000 steps are about 1,600 samples of it (3.5% of
    /// spread; 12% at most over 64 seeds), the velocity's and acceleration's far fewer.
    #[test]
    fn the_errors_have_the_covariance_the_riccati_claims() {
        let (q, sigma) = (10.0, [0.01, 0.02]);
        let filter = AxisFilter::new(DT, q, sigma).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = Normal::new(0.0, 1.0).unwrap();
        let l = white_jerk(DT, q).cholesky().unwrap().l();
        let (mut x, mut est) = (Vector3::zeros(), Vector3::zeros());
        let mut sum = Matrix3::zeros();
        let steps = 400_000;
        for k in 0..steps {
            x = filter.f * x + l * Vector3::from_fn(|_, _| n.sample(&mut rng));
            let z = Vector2::new(x[0] + sigma[0] * n.sample(&mut rng), x[1] + sigma[1] * n.sample(&mut rng));
            let predicted = filter.f * est;
            est = predicted + filter.gain * (z - predicted.fixed_rows::<2>(0));
            if k > 10_000 {
                let e = est - x;
                sum += e * e.transpose();
            }
        }
        let measured = sum / (steps - 10_001) as f64;
        for (i, tolerance) in [0.2, 0.05, 0.05].into_iter().enumerate() {
            let (m, c) = (measured[(i, i)], filter.covariance[(i, i)]);
            assert!((m / c - 1.0).abs() < tolerance, "state {i}: measured variance {m:e} against the filter's {c:e}");
        }
        // What the filter is for: the velocity 2.5 times surer than its sensor.
        assert!(filter.covariance[(1, 1)].sqrt() < sigma[1] / 2.5, "{}", filter.covariance[(1, 1)].sqrt());
    }

    /// A motion of constant acceleration and a rotation about a body axis at a constant angular
    /// acceleration from a tilted start, measured exactly, are tracked without lag once the
    /// filter has settled: its model holds them exactly. (From the identity, or about a world
    /// axis, a prediction or an error taken in the wrong frame would agree too.)
    #[test]
    fn a_constant_acceleration_and_angular_acceleration_are_followed_without_lag() {
        let mut e = Estimator::new(&EstimatorSpec::default(), [0.01, 0.02], [0.005, 0.01], DT).unwrap();
        let (a, alpha, axis) = (Vector3::new(0.3, -0.2, 0.5), 0.4, Vector3::new(1.0, 2.0, -0.5).normalize());
        let q0 = UnitQuaternion::from_euler_angles(0.7, -0.4, 2.0);
        let mut worst = [0.0f64; 4];
        for k in 0..20_000 {
            let t = k as f64 * DT;
            let q = q0 * UnitQuaternion::from_scaled_axis(axis * (0.5 * alpha * t * t));
            let p = Vector3::new(1.0, 2.0, 3.0) + a * (0.5 * t * t);
            let x = State { pose: dq::from_pose(&p, &q), omega: axis * (alpha * t), v: q.inverse_transform_vector(&(a * t)) };
            let x_hat = e.update(&x);
            if k >= 19_000 {
                let errors = [
                    (x_hat.position() - x.position()).norm(),
                    (x_hat.velocity_world() - x.velocity_world()).norm(),
                    x_hat.attitude().angle_to(&x.attitude()),
                    (x_hat.omega - x.omega).norm(),
                ];
                worst.iter_mut().zip(errors).for_each(|(w, e)| *w = w.max(e));
            }
        }
        assert!(worst.iter().all(|w| *w < 1e-8), "position, velocity, attitude, rate: {worst:?}");
    }

    /// The whole estimator on the process its two filters assume, with the sensors' noise drawn
    /// as `Disturbances` draws it (the attitude's in the body frame, the velocity's in the
    /// world's): each channel's error has its own filter's variance. The two filters' noises and
    /// jerks differ, so filters swapped, or an error taken in the wrong frame, show. The rotation
    /// starts from a tilt and turns about every body axis at once; ten runs of 40 s keep its rate
    /// small (a random walk in α grows it as t^1.5).
    #[test]
    fn each_channel_errs_as_its_filter_says() {
        let (translation, rotation) = ([0.01, 0.02], [0.005, 0.01]);
        let spec = EstimatorSpec { jerk: 3.0, angular_jerk: 0.3 };
        let n = Normal::new(0.0, 1.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let draw = |rng: &mut ChaCha8Rng| Vector3::from_fn(|_, _| n.sample(rng));
        let (mut sums, mut count) = ([0.0f64; 4], 0usize);
        for _ in 0..10 {
            let mut e = Estimator::new(&spec, translation, rotation, DT).unwrap();
            let (lt, lr) = (e.translation, e.rotation);
            let ct = white_jerk(DT, spec.jerk * spec.jerk).cholesky().unwrap().l();
            let cr = white_jerk(DT, spec.angular_jerk * spec.angular_jerk).cholesky().unwrap().l();
            // Rows are axes: [p, v, a] and [θ-step, ω, α].
            let (mut lin, mut ang, mut q) = (Matrix3::<f64>::zeros(), Matrix3::<f64>::zeros(), UnitQuaternion::from_euler_angles(0.5, 0.3, -1.0));
            for k in 0..20_000 {
                let wl = Matrix3::from_columns(&[draw(&mut rng), draw(&mut rng), draw(&mut rng)]);
                let wr = Matrix3::from_columns(&[draw(&mut rng), draw(&mut rng), draw(&mut rng)]);
                lin = lin * lt.f.transpose() + wl * ct.transpose();
                let before = ang.column(0).into_owned();
                ang = ang * lr.f.transpose() + wr * cr.transpose();
                q *= UnitQuaternion::from_scaled_axis(ang.column(0) - before);
                let (p, v, w) = (lin.column(0).into_owned(), lin.column(1).into_owned(), ang.column(1).into_owned());
                let qz = q * UnitQuaternion::from_scaled_axis(draw(&mut rng) * rotation[0]);
                let vz = v + draw(&mut rng) * translation[1];
                let z = State { pose: dq::from_pose(&(p + draw(&mut rng) * translation[0]), &qz), omega: w + draw(&mut rng) * rotation[1], v: qz.inverse_transform_vector(&vz) };
                let x_hat = e.update(&z);
                if k >= 2_000 {
                    let errors = [(x_hat.position() - p), (x_hat.velocity_world() - v), (q.inverse() * x_hat.attitude()).scaled_axis(), (x_hat.omega - w)];
                    sums.iter_mut().zip(errors).for_each(|(s, e)| *s += e.norm_squared() / 3.0);
                    count += 1;
                }
            }
        }
        let (lt, lr) = (AxisFilter::new(DT, 9.0, translation).unwrap(), AxisFilter::new(DT, 0.09, rotation).unwrap());
        let claimed = [lt.covariance[(0, 0)], lt.covariance[(1, 1)], lr.covariance[(0, 0)], lr.covariance[(1, 1)]];
        for ((name, sum), (c, tolerance)) in ["position", "velocity", "attitude", "rate"].iter().zip(sums).zip(claimed.into_iter().zip([0.15, 0.1, 0.15, 0.1])) {
            let m = sum / count as f64;
            assert!((m / c - 1.0).abs() < tolerance, "{name}: measured variance {m:e} against its filter's {c:e}");
        }
    }

    /// A sensor without noise is believed: the estimate is its measurement.
    #[test]
    fn exact_sensors_are_believed() {
        let filter = AxisFilter::new(DT, 9.0, [0.0, 0.0]).unwrap();
        let k = filter.gain;
        assert!((k[(0, 0)] - 1.0).abs() < 1e-9 && (k[(1, 1)] - 1.0).abs() < 1e-9 && k[(0, 1)].abs() < 1e-9 && k[(1, 0)].abs() < 1e-9, "{k}");
        assert!(filter.covariance[(0, 0)] < 1e-15 && filter.covariance[(1, 1)] < 1e-15);
    }

    #[test]
    fn a_jerk_out_of_its_range_is_refused_naming_it() {
        for (spec, field) in [
            (EstimatorSpec { angular_jerk: 0.0, ..Default::default() }, "estimator.angular_jerk"),
            (EstimatorSpec { jerk: 1e200, ..Default::default() }, "estimator.jerk"),
            (EstimatorSpec { jerk: 1e-160, ..Default::default() }, "estimator.jerk"),
            (EstimatorSpec { jerk: f64::NAN, ..Default::default() }, "estimator.jerk"),
        ] {
            let err = Estimator::new(&spec, [0.01, 0.02], [0.0, 0.0], DT).unwrap_err().to_string();
            assert!(err.contains(field) && err.contains("between"), "{err}");
        }
    }
}
