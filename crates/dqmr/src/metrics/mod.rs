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

use crate::control::Plan;
use crate::error::{Error, Result};
use crate::path::{foot_points, FootPoints, Path, MAX_COORDINATE};
use crate::reference::TimeLaw;
use crate::sim::Log;
use crate::vehicle::{RotorVector, Vehicle};
use nalgebra::Vector3;

mod meter;
pub use meter::{Measured, Meter, Release};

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
    let max_abs = xs.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    // In units of the largest |x|, so that neither the squares nor the sum overflow for a
    // finite signal (a square of 1e155 is not a finite number).
    let scale = if max_abs > 0.0 && max_abs.is_finite() { max_abs } else { 1.0 };
    Some(WindowStats {
        rms: scale * (xs.iter().map(|x| (x / scale).powi(2)).sum::<f64>() / n).sqrt(),
        max_abs,
        mean: scale * (xs.iter().map(|x| x / scale).sum::<f64>() / n),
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

/// A flight's catch-up bound, s after its release, and the rotor range it holds in
/// ([`FlightMetrics::catch_up_bound_lo`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// s after the release.
    pub after_s: f64,
    /// Fractions of ω_max², `[lo, hi]`.
    pub margin: [f64; 2],
}

/// The numbers a report gives for one flight. Its field names are the metrics' names wherever
/// they appear (metrics.json, the Python dicts, sweeps' tables), through its `Serialize`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FlightMetrics {
    /// Largest λ after the release ([`FlightMetrics::release_time_s`]), m.
    pub lambda_max_after_release_m: f64,
    /// RMS of λ from t0 on, m.
    pub lambda_rms_m: f64,
    /// Largest λ of the flight, m.
    pub lambda_max_m: f64,
    /// Δ at the end of the log, m.
    pub delta_final_m: f64,
    /// Largest delay Δ, m; 0 for a flight never behind its schedule.
    pub delta_max_m: f64,
    /// Largest lead on the schedule after the release, `−Δ`, m; 0 for a flight never ahead of
    /// it then. A flight that ran ahead by more than [`ON_SCHEDULE`] was not caught up with its
    /// schedule but overtook it: its time back on schedule is the time it took to fall back.
    pub ahead_max_after_release_m: f64,
    /// The release, from which "after the release" counts: the first sample from the end of
    /// the last hold, pulse or gust (from t0 without one) at which the vehicle does not move
    /// backwards along the path, s; `None` for a log that ends before.
    pub release_time_s: Option<f64>,
    /// From the release until |Δ| stays below [`ON_SCHEDULE`], s.
    pub delta_recovery_time_s: Option<f64>,
    /// From the release until |Δ| first comes below [`ON_SCHEDULE`], s: the meeting with the
    /// schedule that the catch-up bound times. Sooner than `delta_recovery_time_s` where the
    /// flight fell behind again (a stretch whose pace the rotors cannot keep, a gust).
    pub delta_first_on_schedule_s: Option<f64>,
    /// The catch-up bound from the flight's state at its release ([`crate::topp`]), in the
    /// scenario's steady wind and converged in the grid: the earliest the rotors could have had
    /// the vehicle back on schedule within `catch_up_bound_lo..=catch_up_bound_hi`, s after the release; `None`
    /// where nothing sets the vehicle back, it is not behind the schedule then, or no catch-up
    /// exists even within the rotors' whole range (`Scenario::bound_after`).
    pub catch_up_bound_s: Option<f64>,
    /// The lower end of the rotor range of `catch_up_bound_s`, a fraction of ω_max²: the
    /// `[topp]` margin's, or where no catch-up within the margin exists from the flight's state
    /// (a strong wind), that of the first wider range that has one: `recovery_optimal.rotor_range`,
    /// then `[0, 1]` (two numbers, not a pair: every metric is one number, a column of a sweep).
    pub catch_up_bound_lo: Option<f64>,
    /// The upper end of that range.
    pub catch_up_bound_hi: Option<f64>,
    /// When the foot point reaches the path's end with the vehicle on the path, s.
    pub completion_time_s: Option<f64>,
    /// The longest time after the release that the vehicle, [`ON_SCHEDULE`] or more behind its
    /// schedule and short of the path's end, moved less than [`ON_SCHEDULE`] along the path, s:
    /// a flight that stopped making progress (0 for one that kept moving).
    pub stalled_s: f64,
    /// Time the time-optimal governor planned beyond the `[topp]` margin because the margin,
    /// less the governor's reserve, could not keep the schedule's pace there, s
    /// ([`Plan::BeyondMargin`]; 0 for the other controllers and for logs without the plan).
    pub beyond_margin_s: f64,
    /// Time it planned below the schedule's pace because not even the whole rotor range could
    /// keep it, s ([`Plan::BelowPace`]).
    pub below_pace_s: f64,
    /// Arc length the foot point jumped forward over, m: the part of the path a vehicle that
    /// cut across to a later branch did not fly (0 for one that followed the path).
    pub path_skipped_m: f64,
    /// Largest angle between the vehicle's attitude and the path's at the foot point, from t0
    /// on, degrees: how far the flight left the attitude profile (a quadrotor, whose attitude is
    /// its force direction, cannot hold it while it accelerates).
    pub attitude_error_max_deg: f64,
    /// Its root mean square from t0 on, degrees.
    pub attitude_error_rms_deg: f64,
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
    /// (as [`path_errors`] of the log gives), and its catch-up bound (computed from the state
    /// at the last release, or `None`).
    #[allow(clippy::too_many_arguments)]
    pub fn compute(log: &Log, errors: &PathErrors, path: &Path, law: &TimeLaw, setbacks: &[(f64, f64)], vehicle: &Vehicle, bound: Option<Bound>) -> Self {
        let mut summary = Summary::new(path, law, setbacks, vehicle);
        let mut jumps = errors.jumps.iter().peekable();
        for (k, t) in log.t.iter().enumerate() {
            while jumps.next_if(|&&j| j < k).is_some() {}
            let jump = jumps.next_if(|&&j| j == k).is_some();
            let forward = || moving_on(path, errors.s_closest[k], &log.states[k].velocity_world());
            summary.path_sample(*t, errors.lambda[k], errors.delta[k], path.arc_length(errors.s_closest[k]), jump, forward);
            summary.attitude_sample(*t, path.attitude_error(errors.s_closest[k], &log.states[k].attitude()));
        }
        log.speeds.iter().for_each(|w| summary.rotors(w));
        log.t.iter().zip(&log.plan).for_each(|(t, plan)| summary.plan(*t, *plan));
        summary.saturated += log.saturated.iter().filter(|s| **s).count();
        summary.finish(log.len(), bound)
    }
}

/// The report's numbers accumulated one sample at a time, in the order of the samples, for a
/// whole log ([`FlightMetrics::compute`]) and for a flight measured as it flies ([`Meter`]).
/// Sums run in the same order either way, so both give the same numbers to the bit.
#[derive(Clone, Debug)]
struct Summary {
    length: f64,
    t0: f64,
    /// The end of the last setback (`t0` without one), and the release: the first sample from
    /// then on at which the vehicle does not move backwards along the path.
    setback_end: f64,
    release: Option<f64>,
    lambda_max_after_release: f64,
    lambda_squares: f64,
    lambda_samples: usize,
    lambda_max: f64,
    delta_last: f64,
    delta_max: f64,
    ahead_max_after_release: f64,
    /// The first sample after the last one off schedule since the release, and whether the
    /// next sample on schedule starts a new candidate.
    settled: Option<f64>,
    unsettled: bool,
    /// The first sample on schedule since the release.
    met: Option<f64>,
    completion: Option<f64>,
    /// Where and when the foot point was last [`ON_SCHEDULE`] along the path from the previous
    /// such point (behind the schedule, after the release), and the longest time since one.
    progress_mark: Option<(f64, f64)>,
    stalled: f64,
    /// The time of the previous row's plan, and the time planned beyond the margin and below
    /// the pace.
    plan_t: Option<f64>,
    beyond_margin: f64,
    below_pace: f64,
    skipped: f64,
    /// Largest attitude error, its sum of squares and samples (from t0), rad.
    attitude_max: f64,
    attitude_squares: f64,
    attitude_samples: usize,
    /// `L(s⊥)` of the previous sample.
    previous_arc: Option<f64>,
    k_f: RotorVector,
    n_rotors: usize,
    thrust: f64,
    thrust_rows: usize,
    speed_range: (f64, f64),
    saturated: usize,
}

impl Summary {
    fn new(path: &Path, law: &TimeLaw, setbacks: &[(f64, f64)], vehicle: &Vehicle) -> Self {
        let mut k_f = RotorVector::zeros();
        vehicle.rotors().iter().enumerate().for_each(|(i, r)| k_f[i] = r.k_f);
        Summary {
            length: path.length(),
            t0: law.t0(),
            setback_end: counted_from(last_release(setbacks), law.t0()),
            release: None,
            lambda_max_after_release: 0.0,
            lambda_squares: 0.0,
            lambda_samples: 0,
            lambda_max: 0.0,
            delta_last: 0.0,
            delta_max: 0.0,
            ahead_max_after_release: 0.0,
            settled: None,
            unsettled: true,
            met: None,
            completion: None,
            progress_mark: None,
            stalled: 0.0,
            plan_t: None,
            beyond_margin: 0.0,
            below_pace: 0.0,
            skipped: 0.0,
            attitude_max: 0.0,
            attitude_squares: 0.0,
            attitude_samples: 0,
            previous_arc: None,
            k_f,
            n_rotors: vehicle.n_rotors(),
            thrust: 0.0,
            thrust_rows: 0,
            speed_range: (f64::INFINITY, 0.0),
            saturated: 0,
        }
    }

    /// One sample's λ, Δ, the arc length `L(s⊥)` of its foot point, whether the foot point
    /// jumped there, and whether the vehicle is not moving backwards along the path (asked only
    /// until the release).
    fn path_sample(&mut self, t: f64, lambda: f64, delta: f64, arc: f64, jump: bool, forward: impl FnOnce() -> bool) {
        if self.release.is_none() && t >= self.setback_end && forward() {
            self.release = Some(t);
        }
        if self.release.is_some() {
            self.lambda_max_after_release = self.lambda_max_after_release.max(lambda);
            self.ahead_max_after_release = self.ahead_max_after_release.max(-delta);
            // `settling_time`, one sample at a time.
            if delta.abs() >= ON_SCHEDULE {
                (self.settled, self.unsettled) = (None, true);
            } else if self.unsettled {
                (self.settled, self.unsettled) = (Some(t), false);
                self.met.get_or_insert(t);
            }
        }
        if t >= self.t0 {
            self.lambda_squares += lambda * lambda;
            self.lambda_samples += 1;
        }
        self.lambda_max = self.lambda_max.max(lambda);
        self.delta_last = delta;
        self.delta_max = self.delta_max.max(delta);
        if self.completion.is_none() && self.length - arc < END_TOLERANCE && lambda < ON_PATH {
            self.completion = Some(t);
        }
        // A stall: behind the schedule, short of the end, not moving along the path.
        match self.progress_mark {
            _ if self.release.is_none() || self.completion.is_some() || delta < ON_SCHEDULE => self.progress_mark = None,
            Some((t_mark, arc_mark)) if (arc - arc_mark).abs() < ON_SCHEDULE => self.stalled = self.stalled.max(t - t_mark),
            _ => self.progress_mark = Some((t, arc)),
        }
        if let Some(previous) = self.previous_arc.filter(|_| jump) {
            self.skipped += (arc - previous).max(0.0);
        }
        self.previous_arc = Some(arc);
    }

    /// One sample's attitude error, rad (counted from t0, as λ's rms is).
    fn attitude_sample(&mut self, t: f64, error: f64) {
        if t >= self.t0 {
            self.attitude_max = self.attitude_max.max(error);
            self.attitude_squares += error * error;
            self.attitude_samples += 1;
        }
    }

    /// One row's plan at time `t`, counted over the step since the previous row.
    fn plan(&mut self, t: f64, plan: Plan) {
        let dt = self.plan_t.map_or(0.0, |last| t - last);
        self.plan_t = Some(t);
        match plan {
            Plan::Margin => {}
            Plan::BeyondMargin => self.beyond_margin += dt,
            Plan::BelowPace => self.below_pace += dt,
        }
    }

    /// One row of rotor speeds.
    fn rotors(&mut self, w: &RotorVector) {
        self.thrust += (0..self.n_rotors).map(|i| self.k_f[i] * w[i] * w[i]).sum::<f64>();
        self.thrust_rows += 1;
        let (lo, hi) = &mut self.speed_range;
        w.iter().take(self.n_rotors).for_each(|w| (*lo, *hi) = (lo.min(*w), hi.max(*w)));
    }

    fn finish(&self, rows: usize, bound: Option<Bound>) -> FlightMetrics {
        let (lo, hi) = self.speed_range;
        FlightMetrics {
            lambda_max_after_release_m: self.lambda_max_after_release,
            lambda_rms_m: if self.lambda_samples == 0 { 0.0 } else { (self.lambda_squares / self.lambda_samples as f64).sqrt() },
            lambda_max_m: self.lambda_max,
            delta_final_m: self.delta_last,
            delta_max_m: self.delta_max,
            ahead_max_after_release_m: self.ahead_max_after_release,
            release_time_s: self.release,
            delta_recovery_time_s: self.settled.zip(self.release).map(|(s, r)| s - r),
            delta_first_on_schedule_s: self.met.zip(self.release).map(|(s, r)| s - r),
            catch_up_bound_s: bound.map(|b| b.after_s),
            catch_up_bound_lo: bound.map(|b| b.margin[0]),
            catch_up_bound_hi: bound.map(|b| b.margin[1]),
            completion_time_s: self.completion,
            stalled_s: self.stalled,
            beyond_margin_s: self.beyond_margin,
            below_pace_s: self.below_pace,
            path_skipped_m: self.skipped,
            attitude_error_max_deg: self.attitude_max.to_degrees(),
            attitude_error_rms_deg: if self.attitude_samples == 0 { 0.0 } else { (self.attitude_squares / self.attitude_samples as f64).sqrt().to_degrees() },
            saturated_fraction: if rows == 0 { 0.0 } else { self.saturated as f64 / rows as f64 },
            mean_total_thrust_n: if self.thrust_rows == 0 { 0.0 } else { self.thrust / self.thrust_rows as f64 },
            rotor_speed_min_rad_s: if lo.is_finite() { lo } else { 0.0 },
            rotor_speed_max_rad_s: hi,
        }
    }
}

/// The window of `windows` that ends last (the first of those ending together), if any.
pub(crate) fn last_window(windows: &[(f64, f64)]) -> Option<(f64, f64)> {
    windows.iter().copied().reduce(|a, b| if b.1 > a.1 { b } else { a })
}

/// The end of the last of the `setbacks` (holds, pulses, gusts), if any: the release.
pub(crate) fn last_release(setbacks: &[(f64, f64)]) -> Option<f64> {
    last_window(setbacks).map(|h| h.1)
}

/// From when "after the release" counts, s: the release, or the schedule's start `t0` where
/// nothing sets the vehicle back or the release comes before it.
pub(crate) fn counted_from(release: Option<f64>, t0: f64) -> f64 {
    release.map_or(t0, |r| r.max(t0))
}

/// Whether `velocity` does not run backwards along the path at `s`, `velocity · p'(s) >= 0`
/// (a velocity not known, not finite, counts as forward).
pub(crate) fn moving_on(path: &Path, s: f64, velocity: &Vector3<f64>) -> bool {
    let along = velocity.dot(&path.position_jet(s).d1);
    along >= 0.0 || along.is_nan()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::State;
    use crate::path::tests::paper_spiral;
    use nalgebra::Vector3;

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
        // A signal whose squares are not finite numbers still has a finite RMS: |x|/√3, mean x/3.
        let huge = window_stats(&[0.0, 1.0, 2.0], &[0.0, 0.0, 1.34e154], 0.0, 2.0).unwrap();
        assert!((huge.rms / (1.34e154 / 3f64.sqrt()) - 1.0).abs() < 1e-15 && (huge.mean / (1.34e154 / 3.0) - 1.0).abs() < 1e-15, "{huge:?}");
    }

    #[test]
    fn a_meter_refuses_a_bad_sample_naming_it() {
        let path = paper_spiral(10.0);
        let (law, vehicle) = (TimeLaw::new(1.0, 1.0, 1.0, 10.0).unwrap(), Vehicle::preset("neo11").unwrap());
        let fly = |bad: usize, x_bad: State, t_bad: f64| {
            let mut meter = Meter::new(&path, &law, &[], &vehicle, 1.0);
            for k in 0..5 {
                let (t, x) = if k == bad { (t_bad, x_bad) } else { (k as f64, State::at_rest(path.position(0.0))) };
                meter.record(t, &x, &RotorVector::zeros(), false, Plan::Margin);
            }
            meter.finish().map(|m| m.with_bound(None)).map_err(|e| e.to_string())
        };
        let at_rest = State::at_rest(path.position(0.0));
        assert!(fly(9, at_rest, 0.0).is_ok());
        let err = fly(3, State::at_rest(Vector3::new(f64::NAN, 0.0, 0.0)), 3.0).unwrap_err();
        assert!(err.contains("positions[3]"), "{err}");
        // Time going back (sample 2 at 0.5 s after sample 1 at 1 s), though sample 1 is decided.
        let err = fly(2, at_rest, 0.5).unwrap_err();
        assert!(err.contains("t[2] = 0.5"), "{err}");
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
