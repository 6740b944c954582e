//! The paper's metrics (34)–(35) and the statistics a report needs (docs/paths.md).
//!
//! - λ(t) (34): distance from the position to its foot point on the path, `|p − α(s⊥)|`, with
//!   `s⊥` the flight's foot points ([`foot_points`]: continuous along the path, jumping to
//!   another branch only where the vehicle stays on it long enough to pay for the jump).
//! - Δ(t) (35): arc length from the foot point to where the schedule wants the vehicle,
//!   `L(s_d) − L(s⊥)`; signed, positive when behind.
//!
//! ```
//! use dqmr::{metrics, path::Path};
//! use nalgebra::Vector3;
//! let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [10, 0, 0]\nspeed = 1").unwrap();
//! // Half a metre beside the line at x = 2 while the schedule is at x = 3: 1 m behind.
//! let e = metrics::path_errors(&path, &[0.0], &[Vector3::new(2.0, 0.5, 0.0)], &[3.0], 1.0).unwrap();
//! assert!((e.lambda[0] - 0.5).abs() < 1e-12 && (e.delta[0] - 1.0).abs() < 1e-12);
//! ```

use crate::error::{Error, Result};
use crate::path::{foot_points, FootPoints, Path, MAX_COORDINATE};
use crate::reference::TimeLaw;
use crate::sim::Log;
use crate::vehicle::Vehicle;
use nalgebra::Vector3;

/// λ, Δ and the foot points along a flight.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PathErrors {
    /// λ (34), m.
    pub lambda: Vec<f64>,
    /// Δ (35), m, positive when behind schedule.
    pub delta: Vec<f64>,
    /// Foot-point parameters s⊥.
    pub s_closest: Vec<f64>,
    /// Samples where the foot point jumps to another branch ([`foot_points`]).
    pub jumps: Vec<usize>,
}

/// λ and Δ of `positions` sampled at times `t` (non-decreasing) against the scheduled
/// parameters `s_desired`. `window` is the foot-point search window in units of s.
pub fn path_errors(path: &Path, t: &[f64], positions: &[Vector3<f64>], s_desired: &[f64], window: f64) -> Result<PathErrors> {
    for (field, n) in [("t", t.len()), ("s_desired", s_desired.len())] {
        if n != positions.len() {
            return Err(Error::field(field, format!("{n} values"), format!("one per position ({})", positions.len())));
        }
    }
    if let Some(i) = positions.iter().position(|p| !p.iter().all(|x| x.abs() <= MAX_COORDINATE)) {
        return Err(Error::field(format!("positions[{i}]"), format!("{:?}", positions[i].as_slice()), format!("finite coordinates within ±{MAX_COORDINATE:e} m")));
    }
    crate::error::finite("s_desired", s_desired)?;
    crate::error::finite("t", t)?;
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(Error::field(format!("t[{}]", i + 1), t[i + 1], format!("at least t[{i}] = {} (times in order)", t[i])));
    }
    crate::error::positive("window", window)?;
    let FootPoints { feet, jumps } = foot_points(path, t, positions, s_desired.first().copied().unwrap_or(0.0), window);
    Ok(PathErrors {
        lambda: feet.iter().map(|f| f.distance).collect(),
        delta: feet.iter().zip(s_desired).map(|(f, &s_d)| path.arc_length(s_d) - path.arc_length(f.s)).collect(),
        s_closest: feet.iter().map(|f| f.s).collect(),
        jumps,
    })
}

/// RMS, maximum of |x| and mean of a signal over a time window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowStats {
    /// Root mean square.
    pub rms: f64,
    /// Largest |x|.
    pub max_abs: f64,
    /// Mean.
    pub mean: f64,
    /// Samples in the window.
    pub samples: usize,
}

/// Statistics of `x` over the samples with `from <= t <= to`; `None` if there are none.
pub fn window_stats(t: &[f64], x: &[f64], from: f64, to: f64) -> Option<WindowStats> {
    let xs: Vec<f64> = t.iter().zip(x).filter(|(t, _)| **t >= from && **t <= to).map(|(_, x)| *x).collect();
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    Some(WindowStats {
        rms: (xs.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        max_abs: xs.iter().fold(0.0, |m, x| m.max(x.abs())),
        mean: xs.iter().sum::<f64>() / n,
        samples: xs.len(),
    })
}

/// The first time at or after `after` from which |x| stays below `threshold` to the end of the
/// log; `None` if it never settles.
pub fn settling_time(t: &[f64], x: &[f64], threshold: f64, after: f64) -> Option<f64> {
    let last_above = t.iter().zip(x).rposition(|(t, x)| *t >= after && x.abs() >= threshold);
    let first = match last_above {
        Some(i) => i + 1,
        None => t.iter().position(|t| *t >= after)?,
    };
    t.get(first).copied()
}

/// A foot point within this arc length of the end, λ under [`ON_PATH`], completes the path.
pub const END_TOLERANCE: f64 = 0.05;
/// λ under which the vehicle counts as on the path, m.
pub const ON_PATH: f64 = 0.1;
/// |Δ| under which the vehicle counts as back on schedule, m.
pub const ON_SCHEDULE: f64 = 0.1;

/// The numbers a report gives for one flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightMetrics {
    /// Largest λ after the last release (after t0 when nothing is held), m.
    pub lambda_max_after_release_m: f64,
    /// RMS of λ from t0 on, m.
    pub lambda_rms_m: f64,
    /// Largest λ of the flight, m.
    pub lambda_max_m: f64,
    /// Δ at the end of the log, m.
    pub delta_final_m: f64,
    /// Largest delay Δ, m; 0 for a flight never behind its schedule.
    pub delta_max_m: f64,
    /// From the last release until |Δ| stays below [`ON_SCHEDULE`], s.
    pub delta_recovery_time_s: Option<f64>,
    /// The catch-up bound from the flight's state at the last release ([`crate::topp`]): the
    /// earliest the rotors could have had the vehicle back on schedule, s after release. Set by
    /// [`crate::scenario::Scenario::fly_on`] where something is held and the vehicle is then
    /// behind the schedule; `None` here.
    pub catch_up_bound_s: Option<f64>,
    /// When the foot point reaches the path's end with the vehicle on the path, s.
    pub completion_time_s: Option<f64>,
    /// Arc length the foot point jumped forward over, m: the part of the path a vehicle that
    /// cut across to a later branch did not fly (0 for one that followed the path).
    pub path_skipped_m: f64,
    /// Fraction of control steps whose allocation was saturated.
    pub saturated_fraction: f64,
    /// Mean of the total rotor thrust Σ k_f w², N: a proxy of the energy spent.
    pub mean_total_thrust_n: f64,
    /// Slowest rotor speed met, rad/s.
    pub rotor_speed_min_rad_s: f64,
    /// Fastest rotor speed met, rad/s.
    pub rotor_speed_max_rad_s: f64,
}

impl FlightMetrics {
    /// Metrics of a logged flight with its path errors, which must have one row per log row
    /// (as [`path_errors`] of the log gives).
    pub fn compute(log: &Log, errors: &PathErrors, path: &Path, law: &TimeLaw, holds: &[(f64, f64)], vehicle: &Vehicle) -> Self {
        let release = holds.iter().map(|h| h.1).fold(law.t0(), f64::max);
        let t = &log.t;
        let max_from = |x: &[f64], from: f64| t.iter().zip(x).filter(|(t, _)| **t >= from).map(|(_, x)| *x).fold(0.0, f64::max);
        let length = path.length();
        let completion = (0..t.len()).find(|&i| length - path.arc_length(errors.s_closest[i]) < END_TOLERANCE && errors.lambda[i] < ON_PATH).map(|i| t[i]);
        let n = vehicle.n_rotors();
        let thrust: Vec<f64> = log.speeds.iter().map(|w| vehicle.rotors().iter().enumerate().map(|(i, r)| r.k_f * w[i] * w[i]).sum()).collect();
        let speeds = log.speeds.iter().flat_map(|w| w.iter().take(n).copied());
        let (lo, hi) = speeds.fold((f64::INFINITY, 0.0f64), |(lo, hi), w| (lo.min(w), hi.max(w)));
        FlightMetrics {
            lambda_max_after_release_m: max_from(&errors.lambda, release),
            lambda_rms_m: window_stats(t, &errors.lambda, law.t0(), f64::INFINITY).map_or(0.0, |s| s.rms),
            lambda_max_m: max_from(&errors.lambda, f64::NEG_INFINITY),
            delta_final_m: errors.delta.last().copied().unwrap_or(0.0),
            delta_max_m: errors.delta.iter().copied().fold(0.0, f64::max),
            delta_recovery_time_s: settling_time(t, &errors.delta, ON_SCHEDULE, release).map(|s| s - release),
            catch_up_bound_s: None,
            completion_time_s: completion,
            path_skipped_m: errors
                .jumps
                .iter()
                .filter(|&&k| k > 0)
                .map(|&k| path.arc_length(errors.s_closest[k]) - path.arc_length(errors.s_closest[k - 1]))
                .filter(|l| *l > 0.0)
                .sum(),
            saturated_fraction: if log.is_empty() { 0.0 } else { log.saturated.iter().filter(|s| **s).count() as f64 / log.len() as f64 },
            mean_total_thrust_n: if thrust.is_empty() { 0.0 } else { thrust.iter().sum::<f64>() / thrust.len() as f64 },
            rotor_speed_min_rad_s: if lo.is_finite() { lo } else { 0.0 },
            rotor_speed_max_rad_s: hi,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::tests::paper_spiral;

    #[test]
    fn delay_of_a_vehicle_held_still_grows_at_the_path_speed() {
        // A vehicle frozen on the spiral at s = 4 while the schedule moves on: λ = 0 and Δ is
        // the arc length between, which grows at |α'| (closed form of the spiral).
        let path = paper_spiral(40.0);
        let held = path.position(4.0);
        let s_d: Vec<f64> = (0..100).map(|k| 4.0 + 0.07 * k as f64).collect();
        let e = path_errors(&path, &s_d, &vec![held; 100], &s_d, 1.0).unwrap();
        for (k, s) in s_d.iter().enumerate() {
            assert!(e.lambda[k] < 1e-9);
            // |α'| = r sqrt(κ² + ζ²(1 + κs)²), integrated numerically here as an independent check.
            let speed = |u: f64| (0.05f64.powi(2) + 0.25 * (1.0 + 0.05 * u).powi(2)).sqrt();
            let n = 2000;
            let h = (s - 4.0) / n as f64;
            let trapezoid: f64 = (0..n).map(|i| 0.5 * h * (speed(4.0 + i as f64 * h) + speed(4.0 + (i + 1) as f64 * h))).sum();
            assert!((e.delta[k] - trapezoid).abs() < 1e-6, "{} vs {trapezoid}", e.delta[k]);
        }
    }

    #[test]
    fn ahead_of_schedule_is_negative() {
        let path = paper_spiral(40.0);
        let e = path_errors(&path, &[0.0], &[path.position(10.0)], &[8.0], 1.0).unwrap();
        assert!(e.delta[0] < 0.0 && (e.delta[0] + (path.arc_length(10.0) - path.arc_length(8.0))).abs() < 1e-12);
    }

    #[test]
    fn statistics_and_settling() {
        let t: Vec<f64> = (0..=100).map(|k| k as f64 * 0.1).collect();
        let x: Vec<f64> = t.iter().map(|t| (-t).exp()).collect();
        // e^{-t} < 0.01 from t > ln 100 = 4.605: the first sample is 4.7.
        assert!((settling_time(&t, &x, 0.01, 0.0).unwrap() - 4.7).abs() < 1e-12);
        assert_eq!(settling_time(&t, &x, 10.0, 2.0), Some(2.0));
        assert_eq!(settling_time(&t, &x, 1e-9, 0.0), None);
        let s = window_stats(&t, &x, 0.0, 10.0).unwrap();
        assert_eq!((s.samples, s.max_abs), (101, 1.0));
        assert!(window_stats(&t, &x, 20.0, 30.0).is_none());
        let ones = vec![-2.0; 101];
        let s = window_stats(&t, &ones, 1.0, 2.0).unwrap();
        assert!((s.rms - 2.0).abs() < 1e-15 && (s.mean + 2.0).abs() < 1e-15);
    }

    #[test]
    fn mismatched_inputs_are_refused() {
        let path = paper_spiral(10.0);
        let err = |t: &[f64], p: &[Vector3<f64>], s: &[f64], w: f64| path_errors(&path, t, p, s, w).unwrap_err().to_string();
        let origin = [Vector3::zeros()];
        assert!(err(&[0.0], &origin, &[], 1.0).contains("s_desired = 0 values"));
        assert!(err(&[], &origin, &[1.0], 1.0).contains("t = 0 values"));
        assert!(err(&[0.0], &[Vector3::new(f64::NAN, 0.0, 0.0)], &[1.0], 1.0).contains("positions[0]"));
        assert!(err(&[0.0, -1.0], &[origin[0]; 2], &[1.0; 2], 1.0).contains("t[1] = -1"));
        assert!(err(&[0.0], &origin, &[1.0], 0.0).contains("window = 0"));
    }
}
