//! A state estimator between the sensors and the controllers (docs/control.md, "A state
//! estimator"): the steady-state Kalman filter of a body whose acceleration, linear and angular,
//! walks randomly, on measured position, velocity, attitude and body rate.
//!
//! Per world axis the filter's model is `[p, v, a]` with `ȧ` white (spectral density `jerk²`),
//! measured in `p` and `v` with the sensors' noise; per body axis the same with the attitude's
//! small rotation, the rate and the angular acceleration. It needs no model of the vehicle, so it
//! serves every controller, one's own and the Gymnasium environment's alike; what it costs is
//! lag where the acceleration changes faster than the jerk allows (a hold's instant stop).

use crate::dq;
use crate::dynamics::State;
use crate::error::{positive, Error, Result};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// `[estimator]`: the filter's process noise. Present, the controllers see its estimate instead
/// of the noisy measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSpec {
    /// √ of the spectral density of the white jerk the filter allows, per world axis.
    #[schemars(extend("unit" = "m/s^2.5", "exclusiveMinimum" = 0.0))]
    pub jerk: f64,
    /// The same for the body's angular jerk, per body axis.
    #[schemars(extend("unit" = "rad/s^2.5", "exclusiveMinimum" = 0.0))]
    pub angular_jerk: f64,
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
    /// The transition over one step.
    pub f: Matrix3<f64>,
    /// The steady-state gain (after the prediction, on the innovation `[x, ẋ]`).
    pub gain: Matrix3x2<f64>,
    /// The steady-state covariance of the estimate's error after the update.
    pub covariance: Matrix3<f64>,
}

impl AxisFilter {
    /// The filter at `dt`, by iterating the Riccati recursion to its fixed point; an error where
    /// it does not settle (it always does for `q > 0`, `dt > 0`).
    pub fn new(dt: f64, q: f64, sigma: [f64; 2]) -> Result<Self> {
        let f = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let (d2, d3, d4, d5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
        // Q of a white jerk integrated over one step.
        let qm = Matrix3::new(d5 / 20.0, d4 / 8.0, d3 / 6.0, d4 / 8.0, d3 / 3.0, d2 / 2.0, d3 / 6.0, d2 / 2.0, dt) * q;
        let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let r = Matrix2::from_diagonal(&Vector2::new(sigma[0] * sigma[0], sigma[1] * sigma[1]));
        let (mut p, mut last) = (qm, Matrix3x2::zeros());
        for _ in 0..1_000_000 {
            let predicted = f * p * f.transpose() + qm;
            // Q > 0 keeps the prediction, and so S, positive definite.
            let s = (h * predicted * h.transpose() + r).try_inverse().ok_or_else(|| Error::Infeasible("estimator: a singular innovation covariance".into()))?;
            let gain = predicted * h.transpose() * s;
            // Joseph's form: symmetric and positive while the iteration runs.
            let a = Matrix3::identity() - gain * h;
            p = a * predicted * a.transpose() + gain * r * gain.transpose();
            // Relative: the acceleration's gains scale as 1/dt².
            if (gain - last).amax() <= 1e-12 * gain.amax() {
                return Ok(AxisFilter { f, gain, covariance: p });
            }
            last = gain;
        }
        Err(Error::Infeasible(format!("estimator: the Riccati recursion did not settle at dt = {dt} s, q = {q}")))
    }
}

/// The estimator running at the control rate.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimator {
    translation: AxisFilter,
    rotation: AxisFilter,
    /// `[p, v, a]` (world) and `[ω, α]` (body) with the attitude, once started.
    x: Option<(Matrix3<f64>, UnitQuaternion<f64>, Matrix3x2<f64>)>,
}

impl Estimator {
    /// The filter of `spec` updated every `dt` s on sensors whose noise (standard deviations per
    /// axis) is `translation` in position and world velocity and `rotation` in attitude and body
    /// rate; errors name `estimator.jerk` or `estimator.angular_jerk`.
    pub fn new(spec: &EstimatorSpec, translation: [f64; 2], rotation: [f64; 2], dt: f64) -> Result<Self> {
        positive("estimator.jerk", spec.jerk)?;
        positive("estimator.angular_jerk", spec.angular_jerk)?;
        let translation = AxisFilter::new(dt, spec.jerk * spec.jerk, translation)?;
        let rotation = AxisFilter::new(dt, spec.angular_jerk * spec.angular_jerk, rotation)?;
        Ok(Estimator { translation, rotation, x: None })
    }

    /// The estimate after the measurement `z` of this step (the first one is taken as it is).
    pub fn update(&mut self, z: &State) -> State {
        let (pz, qz, vz, wz) = (z.position(), z.attitude(), z.velocity_world(), z.omega);
        let (mut lin, mut q, mut ang) = match self.x {
            None => {
                let lin = Matrix3::from_columns(&[pz, vz, Vector3::zeros()]);
                let ang = Matrix3x2::from_columns(&[wz, Vector3::zeros()]);
                self.x = Some((lin, qz, ang));
                return *z;
            }
            Some(x) => x,
        };
        // Rows are axes, columns the filter's states: predicting is x Fᵀ for every axis at once.
        lin *= self.translation.f.transpose();
        let (t, r) = (&self.translation, &self.rotation);
        let innovation = Matrix3x2::from_columns(&[pz - lin.column(0), vz - lin.column(1)]);
        lin += innovation * t.gain.transpose();
        // The attitude integrates the rate over the step in the body frame; the rotation's filter
        // then runs on `[θ, ω, α]` with θ the small rotation from the prediction.
        let dt = r.f[(0, 1)];
        q *= UnitQuaternion::from_scaled_axis(ang.column(0) * dt + ang.column(1) * (0.5 * dt * dt));
        let w_pred = ang.column(0) + ang.column(1) * dt;
        let theta = (q.inverse() * qz).scaled_axis();
        let innovation = Matrix3x2::from_columns(&[theta, wz - w_pred]);
        let correction = innovation * r.gain.transpose();
        q *= UnitQuaternion::from_scaled_axis(correction.column(0).into_owned());
        ang = Matrix3x2::from_columns(&[w_pred + correction.column(1), ang.column(1) + correction.column(2)]);
        self.x = Some((lin, q, ang));
        State {
            pose: dq::renormalize(&dq::from_pose(&lin.column(0).into_owned(), &q)),
            omega: ang.column(0).into_owned(),
            v: q.inverse_transform_vector(&lin.column(1).into_owned()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// The filter's own claim, checked by simulating the process it assumes: a white jerk
    /// integrated exactly, measured with white noise. The errors' covariance over many steps is
    /// the Riccati's fixed point.
    #[test]
    fn the_errors_have_the_covariance_the_riccati_claims() {
        let (dt, q, sigma) = (0.002, 10.0, [0.01, 0.02]);
        let filter = AxisFilter::new(dt, q, sigma).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = Normal::new(0.0, 1.0).unwrap();
        // The exact discretisation: x_{k+1} = F x_k + w, w ~ N(0, Q); Q's Cholesky factor draws w.
        let (d2, d3, d4, d5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
        let qm = Matrix3::new(d5 / 20.0, d4 / 8.0, d3 / 6.0, d4 / 8.0, d3 / 3.0, d2 / 2.0, d3 / 6.0, d2 / 2.0, dt) * q;
        let l = qm.cholesky().unwrap().l();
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
        for i in 0..3 {
            let (m, c) = (measured[(i, i)], filter.covariance[(i, i)]);
            assert!((m / c - 1.0).abs() < 0.05, "state {i}: measured variance {m:e} against the filter's {c:e}");
        }
        // What the filter is for: the velocity 2.5 times surer than its sensor.
        assert!(filter.covariance[(1, 1)].sqrt() < sigma[1] / 2.5, "{}", filter.covariance[(1, 1)].sqrt());
    }

    /// A motion of constant acceleration and rotation at a constant angular acceleration, measured
    /// exactly, is tracked without lag once the filter has settled: its model holds them exactly.
    #[test]
    fn a_constant_acceleration_and_angular_acceleration_are_followed_without_lag() {
        let dt = 0.002;
        let mut e = Estimator::new(&EstimatorSpec::default(), [0.01, 0.02], [0.005, 0.01], dt).unwrap();
        let (a, alpha, axis) = (Vector3::new(0.3, -0.2, 0.5), 0.4, Vector3::new(1.0, 2.0, -0.5).normalize());
        for k in 0..20_000 {
            let t = k as f64 * dt;
            let q = UnitQuaternion::from_scaled_axis(axis * (0.5 * alpha * t * t));
            let p = Vector3::new(1.0, 2.0, 3.0) + a * (0.5 * t * t);
            let x = State { pose: dq::from_pose(&p, &q), omega: axis * (alpha * t), v: q.inverse_transform_vector(&(a * t)) };
            let x_hat = e.update(&x);
            if k == 19_999 {
                assert!((x_hat.position() - x.position()).norm() < 1e-9, "{}", (x_hat.position() - x.position()).norm());
                assert!((x_hat.velocity_world() - x.velocity_world()).norm() < 1e-8);
                assert!(x_hat.attitude().angle_to(&x.attitude()) < 1e-9, "{}", x_hat.attitude().angle_to(&x.attitude()));
                assert!((x_hat.omega - x.omega).norm() < 1e-8, "{}", (x_hat.omega - x.omega).norm());
            }
        }
    }

    /// A sensor without noise is believed: the estimate is its measurement.
    #[test]
    fn exact_sensors_are_believed() {
        let filter = AxisFilter::new(0.002, 9.0, [0.0, 0.0]).unwrap();
        let k = filter.gain;
        assert!((k[(0, 0)] - 1.0).abs() < 1e-9 && (k[(1, 1)] - 1.0).abs() < 1e-9 && k[(0, 1)].abs() < 1e-9 && k[(1, 0)].abs() < 1e-9, "{k}");
        assert!(filter.covariance[(0, 0)] < 1e-15 && filter.covariance[(1, 1)] < 1e-15);
    }

    #[test]
    fn a_jerk_that_is_not_positive_is_refused_naming_it() {
        let spec = EstimatorSpec { angular_jerk: 0.0, ..Default::default() };
        let err = Estimator::new(&spec, [0.01, 0.02], [0.0, 0.0], 0.002).unwrap_err().to_string();
        assert!(err.contains("estimator.angular_jerk"), "{err}");
    }
}
