//! The paper's metrics (34)–(35) and the statistics a report needs (DESIGN §7).
//!
//! - λ(t) (34): distance from the position to its foot point on the path, `|p − α(s⊥)|`, with
//!   `s⊥` followed by a [`ClosestTracker`] (windowed, continuous along the flight).
//! - Δ(t) (35): arc length from the foot point to where the schedule wants the vehicle,
//!   `L(s_d) − L(s⊥)`; signed, positive when behind.
//!
//! ```
//! use dqmr::{metrics, path::Path};
//! use nalgebra::Vector3;
//! let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [10, 0, 0]\nspeed = 1").unwrap();
//! // Half a metre beside the line at x = 2 while the schedule is at x = 3: 1 m behind.
//! let e = metrics::path_errors(&path, &[Vector3::new(2.0, 0.5, 0.0)], &[3.0], 1.0).unwrap();
//! assert!((e.lambda[0] - 0.5).abs() < 1e-12 && (e.delta[0] - 1.0).abs() < 1e-12);
//! ```

use crate::error::{Error, Result};
use crate::path::{ClosestTracker, Path};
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
}

/// λ and Δ of `positions` against the scheduled parameters `s_desired`, in order of time.
/// `window` is the tracker's search window in units of s.
pub fn path_errors(path: &Path, positions: &[Vector3<f64>], s_desired: &[f64], window: f64) -> Result<PathErrors> {
    if positions.len() != s_desired.len() {
        return Err(Error::field("s_desired", format!("{} values", s_desired.len()), format!("one per position ({})", positions.len())));
    }
    if let Some(i) = positions.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::field(format!("positions[{i}]"), format!("{:?}", positions[i].as_slice()), "finite coordinates"));
    }
    crate::error::finite("s_desired", s_desired)?;
    let mut tracker = ClosestTracker::new(window)?;
    let mut out = PathErrors::default();
    for (p, &s_d) in positions.iter().zip(s_desired) {
        let c = tracker.update(path, p);
        out.lambda.push(c.distance);
        out.delta.push(path.arc_length(s_d) - path.arc_length(c.s));
        out.s_closest.push(c.s);
    }
    Ok(out)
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
        let e = path_errors(&path, &vec![held; 100], &s_d, 1.0).unwrap();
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
        let e = path_errors(&path, &[path.position(10.0)], &[8.0], 1.0).unwrap();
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
        assert!(path_errors(&path, &[Vector3::zeros()], &[], 1.0).unwrap_err().to_string().contains("one per position"));
        assert!(path_errors(&path, &[Vector3::new(f64::NAN, 0.0, 0.0)], &[1.0], 1.0).unwrap_err().to_string().contains("positions[0]"));
        assert!(path_errors(&path, &[Vector3::zeros()], &[1.0], 0.0).unwrap_err().to_string().contains("closest.window = 0"));
    }
}
