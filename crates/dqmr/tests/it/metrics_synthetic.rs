//! The report's numbers ([`FlightMetrics::compute`]) on hand-built logs whose metrics are known
//! by construction, plus closed-form cases of `window_stats` and `settling_time` that the unit
//! tests in metrics.rs leave out (inclusive window ends, a non-constant signal, a signal that
//! dips below the threshold and comes back, |x| exactly at the threshold).
//!
//! Every log has 100 rows at t = k/10 s (k/10 is exact where the tests put their boundaries) on
//! the 10 m segment along x flown at 1 m/s, so the arc length is L(s) = s.

use dqmr::dynamics::State;
use dqmr::metrics::{self, FlightMetrics, PathErrors, END_TOLERANCE, ON_PATH, ON_SCHEDULE};
use dqmr::path::Path;
use dqmr::reference::{TimeLaw, Timing};
use dqmr::sim::Log;
use dqmr::vehicle::RotorVector;
use dqmr::{chart::Chart, Vehicle, Wrench};
use nalgebra::{Vector3, Vector6};

const ROWS: usize = 100;
/// When the schedule starts moving.
const T0: f64 = 2.0;
/// RotorS Neo 11 thrust coefficient, N s² (docs/vehicles.md).
const K_F: f64 = 1.269e-5;

fn time(k: usize) -> f64 {
    k as f64 / 10.0
}

fn path() -> Path {
    Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [10, 0, 0]\nspeed = 1").unwrap()
}

fn vehicle() -> Vehicle {
    Vehicle::preset("neo11-tilted").unwrap()
}

/// A flight to edit: hovering rotors, nothing saturated, on the path and on schedule, the foot
/// point short of the end (s = t ≤ 9.9, 0.1 m from it) so nothing completes unless asked.
struct Synthetic {
    log: Log,
    errors: PathErrors,
}

impl Synthetic {
    fn new() -> Self {
        let mut speeds = RotorVector::zeros();
        speeds.rows_mut(0, 6).fill(500.0);
        let rest = State::at_rest(Vector3::zeros());
        let timing = Timing { s: 0.0, ds: 0.0, dds: 0.0 };
        let log = Log {
            t: (0..ROWS).map(time).collect(),
            states: vec![rest; ROWS],
            speeds: vec![speeds; ROWS],
            commands: vec![speeds; ROWS],
            saturated: vec![false; ROWS],
            plan: Vec::new(),
            mu: vec![Vector6::zeros(); ROWS],
            tau: (0..ROWS).map(time).collect(),
            progress: vec![timing; ROWS],
            tau_star: vec![f64::NAN; ROWS],
            rho: vec![f64::NAN; ROWS],
            requested: vec![Wrench::default(); ROWS],
            delivered: vec![Wrench::default(); ROWS],
            held: vec![false; ROWS],
            chart: vec![Chart::world(); ROWS],
        };
        let errors = PathErrors { lambda: vec![0.0; ROWS], delta: vec![0.0; ROWS], s_closest: (0..ROWS).map(time).collect(), jumps: Vec::new() };
        Synthetic { log, errors }
    }

    fn metrics(&self, holds: &[(f64, f64)]) -> FlightMetrics {
        let law = TimeLaw::new(T0, 1.0, 1.0, 10.0).unwrap();
        FlightMetrics::compute(&self.log, &self.errors, &path(), &law, holds, &vehicle(), None)
    }

    /// Sets `x[k] = f(t_k)` for every row.
    fn set(x: &mut [f64], f: impl Fn(f64) -> f64) {
        for (k, x) in x.iter_mut().enumerate() {
            *x = f(time(k));
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn saturated_fraction_counts_rows() {
    // Oracle: 37 of the 100 rows saturated.
    let mut s = Synthetic::new();
    s.log.saturated[10..47].fill(true);
    assert!(close(s.metrics(&[]).saturated_fraction, 0.37));
}

#[test]
fn thrust_and_rotor_speeds_count_the_vehicles_rotors_only() {
    let v = vehicle();
    assert!(v.n_rotors() == 6 && v.rotors().iter().all(|r| r.k_f == K_F));
    let mut s = Synthetic::new();
    for (k, w) in s.log.speeds.iter_mut().enumerate() {
        w.rows_mut(0, 6).fill(if k < 50 { 400.0 } else { 600.0 });
        // Slots past the sixth rotor are no rotor: a huge value and zeros (the default) there
        // would set the maximum, the minimum and the thrust if they were read.
        w[6] = 1e9;
    }
    s.log.speeds[10][2] = 123.0;
    s.log.speeds[70][5] = 987.0;
    let m = s.metrics(&[]);
    // Oracle: Σ k_f w² summed by hand over the six rotors and averaged over the 100 rows,
    // k_f (50·6·400² + 50·6·600² − 400² + 123² − 600² + 987²) / 100 = k_f · 1 564 692.98.
    assert!((m.mean_total_thrust_n - 19.855_953_916_2).abs() < 1e-9, "{}", m.mean_total_thrust_n);
    assert_eq!((m.rotor_speed_min_rad_s, m.rotor_speed_max_rad_s), (123.0, 987.0));
}

#[test]
fn lambda_rms_is_taken_from_t0_on() {
    // Oracle: 5 m off the path while hovering before t0 (excluded), then 0.3 and 0.4 in turn
    // (40 each from t = 2.0 on): RMS √((0.09 + 0.16)/2) = √0.125, not the mean 0.35, nor the
    // 2.25 the whole flight would give. The largest λ of the flight is the 5 m.
    let mut s = Synthetic::new();
    for (k, l) in s.errors.lambda.iter_mut().enumerate() {
        *l = if time(k) < T0 {
            5.0
        } else if k % 2 == 0 {
            0.3
        } else {
            0.4
        };
    }
    let m = s.metrics(&[]);
    assert!(close(m.lambda_rms_m, 0.125f64.sqrt()), "{}", m.lambda_rms_m);
    assert!(close(m.lambda_max_m, 5.0));
}

#[test]
fn lambda_max_after_release_starts_at_the_last_hold_end() {
    // λ = 0.2, except 20 at t = 1.2 (hovering before t0), 9 at t = 4.5 (held) and 0.6 at 7.3.
    // Oracle: the largest λ from the latest hold end (5 s; neither first nor last in the list,
    // which is not in order) is 0.6; without a hold, or with one over before t0, it is taken
    // from t0 and meets the 9, not the 20.
    let mut s = Synthetic::new();
    Synthetic::set(&mut s.errors.lambda, |t| match (t * 10.0).round() as i64 {
        12 => 20.0,
        45 => 9.0,
        73 => 0.6,
        _ => 0.2,
    });
    assert!(close(s.metrics(&[(1.0, 1.5), (3.0, 5.0), (0.2, 0.4)]).lambda_max_after_release_m, 0.6));
    assert!(close(s.metrics(&[]).lambda_max_after_release_m, 9.0));
    assert!(close(s.metrics(&[(0.5, 1.0)]).lambda_max_after_release_m, 9.0));
}

#[test]
fn delta_recovery_is_the_final_settling_after_release() {
    // Held over [3, 5): Δ grows at 1 m/s, then after release 2.5 m behind until 6.0, a dip to
    // 0.05 (below ON_SCHEDULE) over [6.0, 6.5), 3 m *ahead* over [6.5, 7.2) (|Δ| counts), and
    // 0.02 from 7.2 on. Oracle: |Δ| stays below 0.1 m from 7.2 s, 2.2 s after the release,
    // not 1.0 s (the first dip); the largest (signed) Δ is the 2.5, the last one 0.02.
    assert_eq!(ON_SCHEDULE, 0.1);
    let mut s = Synthetic::new();
    Synthetic::set(&mut s.errors.delta, |t| match t {
        t if t < 3.0 => 0.0,
        t if t < 5.0 => t - 3.0,
        t if t < 6.0 => 2.5,
        t if t < 6.5 => 0.05,
        t if t < 7.2 => -3.0,
        _ => 0.02,
    });
    let m = s.metrics(&[(3.0, 5.0)]);
    assert!(close(m.delta_recovery_time_s.unwrap(), 2.2), "{:?}", m.delta_recovery_time_s);
    // The first meeting is the dip, 1.0 s after the release.
    assert!(close(m.delta_first_on_schedule_s.unwrap(), 1.0), "{:?}", m.delta_first_on_schedule_s);
    assert!(close(m.delta_max_m, 2.5) && close(m.delta_final_m, 0.02), "{m:?}");
    // The lead after the release is the 3 m ahead; one before it does not count.
    assert!(close(m.ahead_max_after_release_m, 3.0), "{m:?}");
    let mut early = Synthetic::new();
    Synthetic::set(&mut early.errors.delta, |t| if t < 3.0 { -4.0 } else { 0.0 });
    assert_eq!(early.metrics(&[(3.0, 5.0)]).ahead_max_after_release_m, 0.0);
    // Still behind at the last row: never recovered.
    *s.errors.delta.last_mut().unwrap() = 0.3;
    let m = s.metrics(&[(3.0, 5.0)]);
    assert_eq!(m.delta_recovery_time_s, None);
    assert!(close(m.delta_first_on_schedule_s.unwrap(), 1.0), "met, then behind again at the end");
    assert!(close(m.delta_final_m, 0.3));
    // Never behind at all: back on schedule at the release itself, 0 s (counted from the
    // release, not from t0, which would make it −3 s).
    let never = Synthetic::new().metrics(&[(3.0, 5.0)]);
    assert_eq!((never.delta_recovery_time_s, never.delta_first_on_schedule_s), (Some(0.0), Some(0.0)));
}

#[test]
fn completion_needs_the_end_and_the_path_at_once() {
    // The foot point runs at 1.25 m/s (s = 9.75 at t = 7.8, λ = 0.05 all along), then:
    //   t = 7.9        s = 9.94  λ = 0.05     on the path but 0.06 m from the end;
    //   t = 8.0..8.3   s = 9.97  λ = 0.4      at the end, off the path;
    //   t = 8.4        s = 9.98  λ = ON_PATH  at the end, λ not *under* ON_PATH;
    //   t = 8.5 on     s = 9.99  λ = 0.05     at the end and on the path.
    // Oracle: the first row meeting both conditions is t = 8.5.
    assert_eq!((END_TOLERANCE, ON_PATH), (0.05, 0.1));
    let mut s = Synthetic::new();
    for k in 0..ROWS {
        let (foot, lambda) = match k {
            0..=78 => (1.25 * time(k), 0.05),
            79 => (9.94, 0.05),
            80..=83 => (9.97, 0.4),
            84 => (9.98, ON_PATH),
            _ => (9.99, 0.05),
        };
        (s.errors.s_closest[k], s.errors.lambda[k]) = (foot, lambda);
    }
    assert!(close(s.metrics(&[]).completion_time_s.unwrap(), 8.5));
    // The default flight ends 0.1 m short of the end: never completed.
    assert_eq!(Synthetic::new().metrics(&[]).completion_time_s, None);
}

#[test]
fn path_skipped_sums_forward_jumps_only() {
    // Foot points at 0.5 m/s, a listed jump forward at row 30 (from s = 1.45 to 6.0), a listed
    // jump back at row 60 (from 7.45 to 3.0), and an unlisted 2 m step at row 80.
    // Oracle: only the forward jump counts, 6.0 − 1.45 = 4.55 m (L(s) = s on this segment).
    let mut s = Synthetic::new();
    for (k, foot) in s.errors.s_closest.iter_mut().enumerate() {
        let k = k as f64;
        *foot = match k {
            k if k < 30.0 => k / 20.0,
            k if k < 60.0 => 6.0 + (k - 30.0) / 20.0,
            k if k < 80.0 => 3.0 + (k - 60.0) / 20.0,
            k => 6.0 + (k - 80.0) / 20.0,
        };
    }
    s.errors.jumps = vec![30, 60];
    assert!(close(s.metrics(&[]).path_skipped_m, 4.55), "{}", s.metrics(&[]).path_skipped_m);
}

#[test]
fn an_empty_log_gives_zeros() {
    // Nothing logged (a flight that failed before its first row): the report's zeros and
    // nothing reached, rather than NaN or a panic.
    let empty = Synthetic { log: Log::default(), errors: PathErrors::default() };
    let m = empty.metrics(&[(3.0, 5.0)]);
    assert_eq!((m.saturated_fraction, m.mean_total_thrust_n, m.rotor_speed_min_rad_s, m.rotor_speed_max_rad_s), (0.0, 0.0, 0.0, 0.0));
    assert_eq!((m.lambda_rms_m, m.lambda_max_m, m.delta_final_m, m.path_skipped_m), (0.0, 0.0, 0.0, 0.0));
    assert_eq!((m.delta_recovery_time_s, m.completion_time_s), (None, None));
}

#[test]
fn window_stats_of_a_ramp_include_both_window_ends() {
    // x = t − 1 at t = 0, 0.1, …, 3; the window [0, 1] holds the 11 samples x = −1, −0.9, …, 0.
    // Oracle: mean −0.5, max |x| = 1, RMS √(Σ_{j=0}^{10} (j/10)² / 11) = √(3.85/11) = √0.35.
    let t: Vec<f64> = (0..=30).map(time).collect();
    let x: Vec<f64> = t.iter().map(|t| t - 1.0).collect();
    let s = metrics::window_stats(&t, &x, 0.0, 1.0).unwrap();
    assert_eq!(s.samples, 11);
    assert!(close(s.mean, -0.5) && close(s.max_abs, 1.0) && close(s.rms, 0.35f64.sqrt()), "{s:?}");
    // A window between two samples holds none.
    assert!(metrics::window_stats(&t, &x, 0.05, 0.08).is_none());
}

#[test]
fn window_stats_of_whole_periods_of_a_sine() {
    // x = sin 2πt at t = k/100; over [1, 3] the 201 samples are two whole periods (Σ sin² = 100,
    // Σ sin = 0 over 200 equally spaced samples) plus sin 6π = 0 at t = 3.
    // Oracle: RMS √(100/201), mean 0, max |x| = 1 (at t = 1.25, 1.75, …).
    let t: Vec<f64> = (0..=400).map(|k| k as f64 / 100.0).collect();
    let x: Vec<f64> = t.iter().map(|t| (std::f64::consts::TAU * t).sin()).collect();
    let s = metrics::window_stats(&t, &x, 1.0, 3.0).unwrap();
    assert_eq!(s.samples, 201);
    assert!(close(s.rms, (100.0f64 / 201.0).sqrt()) && s.mean.abs() < 1e-12 && close(s.max_abs, 1.0), "{s:?}");
}

#[test]
fn settling_time_waits_for_the_last_crossing() {
    // |x| = 1 before 1 s, 0.05 over [1, 1.5), 0.2 over [1.5, 2), 0.01 after, except exactly
    // the threshold 0.1 at t = 3.0, which is not *below* it.
    // Oracle: below 0.1 for good from 3.1 (not 1.0, the first dip, nor 2.0); asked from 3.05
    // the answer is still 3.1, and from 3.5 it is 3.5, the first sample there.
    let t: Vec<f64> = (0..=50).map(time).collect();
    let x: Vec<f64> = t
        .iter()
        .map(|&t| match t {
            t if t < 1.0 => -1.0,
            t if t < 1.5 => 0.05,
            t if t < 2.0 => -0.2,
            3.0 => 0.1,
            _ => 0.01,
        })
        .collect();
    assert!(close(metrics::settling_time(&t, &x, 0.1, 0.0).unwrap(), 3.1));
    assert!(close(metrics::settling_time(&t, &x, 0.1, 3.05).unwrap(), 3.1));
    assert!(close(metrics::settling_time(&t, &x, 0.1, 3.5).unwrap(), 3.5));
    // With a threshold above 0.1 the t = 3.0 sample is below it, and the 0.2 bump sets it.
    assert!(close(metrics::settling_time(&t, &x, 0.15, 0.0).unwrap(), 2.0));
}
