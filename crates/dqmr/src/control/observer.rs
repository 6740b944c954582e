//! A disturbance observer on the outputs (docs/control.md, "Disturbance rejection").
//!
//! Under the model `ÿ = μ` exactly; what the model leaves out (rotor drag, wind, a mass or
//! inertia error, motor lag) makes it `ÿ = μ + d`. Per channel the observer
//! `v̂' = μ + d̂ + 2ω (ẏ − v̂)`, `d̂' = ω² (ẏ − v̂)` estimates d with both poles at `−ω` (the
//! bandwidth), and the law applies `μ − d̂`. Unlike integral action on the world-frame outputs,
//! it follows a disturbance that turns with the vehicle (drag along a spiral) as fast as its
//! bandwidth. While the allocation saturates, while the vehicle stands still as the reference
//! moves, or where the controller says it is not following (held), the estimate stops learning
//! and lets go; it stays within `±limit`. At a re-anchoring d̂ is carried into the new chart as
//! the same wrench: `E_new E_old⁻¹ d̂`.

use crate::error::Result;
use crate::outputs::ZVector;
use nalgebra::Vector6;

/// The observer's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observer {
    /// ω, rad/s.
    pub bandwidth: f64,
    /// Bound on each channel of d̂, in units of μ.
    pub limit: f64,
}

impl Observer {
    /// Refused unless `bandwidth > 0` and `limit >= 0`; errors name `observer.bandwidth` and
    /// `observer.limit`.
    pub fn new(bandwidth: f64, limit: f64) -> Result<Self> {
        crate::error::positive("observer.bandwidth", bandwidth)?;
        crate::error::non_negative("observer.limit", limit)?;
        Ok(Observer { bandwidth, limit })
    }
}

/// Time constant with which d̂ lets go while the estimate is stopped, s: what it learnt in the
/// instant before (a hold's stop, taken for a disturbance before the controller notices) is
/// gone before the vehicle moves again, and a true disturbance is learnt again in `2/ω`.
const RELEASE: f64 = 0.5;

/// The observer running: `(v̂, d̂)`, and of the previous step its time, the μ applied, and
/// whether the estimate was to stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Estimator {
    observer: Observer,
    v: Vector6<f64>,
    d: Vector6<f64>,
    last: Option<(f64, Vector6<f64>, bool)>,
}

impl Estimator {
    pub(super) fn new(observer: Observer) -> Self {
        Estimator { observer, v: Vector6::zeros(), d: Vector6::zeros(), last: None }
    }

    /// d̂ now.
    pub(super) fn estimate(&self) -> Vector6<f64> {
        self.d
    }

    /// At a re-anchoring: d̂ read in the new chart, `d` (the same wrench; see
    /// `Linearizing::carry`).
    pub(super) fn reanchor(&mut self, d: Vector6<f64>) {
        self.d = d;
    }

    /// d̂ after the step to `t` on the measured `z = [y; ẏ]` (read in the step's chart). A new
    /// chart reads ẏ in new coordinates: v̂ starts again there (`switched`), d̂ carries over.
    pub(super) fn step(&mut self, t: f64, z: &ZVector, switched: bool) -> Vector6<f64> {
        let y_dot: Vector6<f64> = z.fixed_rows::<6>(6).into_owned();
        let Observer { bandwidth: w, limit } = self.observer;
        match self.last {
            Some((t_prev, mu, frozen)) if !switched => {
                let dt = t - t_prev;
                let innovation = y_dot - self.v;
                self.v += (mu + self.d + innovation * (2.0 * w)) * dt;
                self.d = if frozen { self.d * (-dt / RELEASE).exp() } else { (self.d + innovation * (w * w * dt)).map(|d| d.clamp(-limit, limit)) };
            }
            _ => self.v = y_dot,
        }
        self.d
    }

    /// The μ applied at `t` with the measured `z` and the reference's `z_d`, and whether the
    /// controller stops the estimate until the next step (`frozen`: saturated, or held as the
    /// controller sees it). It stops too where the vehicle stands still while the reference
    /// moves (`‖ẏ‖` under a tenth of `‖ẏ_d‖`): held, whatever holds it is no disturbance to learn.
    pub(super) fn record(&mut self, t: f64, mu: &Vector6<f64>, z: &ZVector, z_d: &ZVector, frozen: bool) {
        let stalled = z.fixed_rows::<6>(6).norm() < 0.1 * z_d.fixed_rows::<6>(6).norm();
        self.last = Some((t, *mu, frozen || stalled));
    }
}
