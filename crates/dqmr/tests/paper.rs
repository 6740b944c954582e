//! The paper's claims, measured on the simulated paper experiment (scenarios/paper.toml).

use dqmr::scenario::{ControllerKind, FlightResult, Scenario};
use std::collections::HashMap;
use std::sync::OnceLock;

fn paper_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
}

fn flights() -> &'static HashMap<&'static str, FlightResult> {
    static FLIGHTS: OnceLock<HashMap<&'static str, FlightResult>> = OnceLock::new();
    FLIGHTS.get_or_init(|| {
        let s = Scenario::from_toml(&paper_text()).unwrap();
        s.controllers().iter().map(|k| (k.name(), s.fly(*k).unwrap())).collect()
    })
}

/// When the schedule reaches the end of the path.
fn nominal_end() -> f64 {
    Scenario::from_toml(&paper_text()).unwrap().reference().time_law().end_time()
}

#[test]
fn every_controller_flies_the_whole_experiment() {
    for (name, f) in flights() {
        assert!(f.flight.outcome.is_ok(), "{name}: {:?}", f.flight.outcome);
        assert_eq!(f.flight.log.len(), 30_000, "{name}");
    }
}

#[test]
fn tracking_returns_to_schedule_but_cuts_across_the_path() {
    let (tr, mr) = (&flights()["tracking"].metrics, &flights()["regulation"].metrics);
    assert!(tr.delta_recovery_time_s.unwrap() < 5.0, "{tr:?}");
    assert!((tr.completion_time_s.unwrap() - nominal_end()).abs() < 0.5);
    assert!(tr.lambda_max_after_release_m > 10.0 * mr.lambda_max_after_release_m, "{tr:?} vs {mr:?}");
}

#[test]
fn regulation_stays_on_the_path_and_keeps_the_delay() {
    let mr = &flights()["regulation"].metrics;
    assert!(mr.lambda_max_after_release_m < 0.05, "{mr:?}");
    // About the 7 s hold late, plus the restart from rest.
    let late = mr.completion_time_s.unwrap() - nominal_end();
    assert!((7.0..11.0).contains(&late), "{late}");
    // Before release the delay Δ grows at the path speed × the time held.
    let f = &flights()["regulation"];
    let i = f.flight.log.t.iter().position(|t| *t >= 15.99).unwrap();
    let path = Scenario::from_toml(&paper_text()).unwrap().reference().path().clone();
    let expected = path.arc_length(f.s_desired[i]) - path.arc_length(f.errors.s_closest[i]);
    assert!((f.errors.delta[i] - expected).abs() < 1e-9 && f.errors.delta[i] > 4.0, "{}", f.errors.delta[i]);
}

#[test]
fn recovery_catches_up_while_staying_near_the_path() {
    let (rc, mr, tr) = (&flights()["recovery"].metrics, &flights()["regulation"].metrics, &flights()["tracking"].metrics);
    let late = rc.completion_time_s.unwrap() - nominal_end();
    let mr_late = mr.completion_time_s.unwrap() - nominal_end();
    assert!(late < 0.25 * mr_late, "recovery {late} s late, regulation {mr_late} s");
    assert!(rc.delta_final_m.abs() < 0.01);
    assert!(rc.delta_max_m < 0.5 * mr.delta_max_m);
    assert!(rc.lambda_max_after_release_m < 10.0 * mr.lambda_max_after_release_m, "{rc:?}");
    assert!(rc.lambda_max_after_release_m < 0.5 * tr.lambda_max_after_release_m);
}

#[test]
fn printed_recovery_runs_ahead_of_schedule() {
    // (32) as printed gives ρ > 1 whenever ‖μ‖ is far from μ_max: τ_ref runs past t, the vehicle
    // is pulled ahead of the schedule and off the path (docs/control.md).
    let f = &flights()["recovery-paper"];
    let max_rho = f.flight.log.rho.iter().copied().fold(0.0, f64::max);
    assert!(max_rho > 1.0, "{max_rho}");
    assert!(f.errors.delta.iter().any(|d| *d < -1.0), "never ahead");
    assert!(f.metrics.lambda_max_after_release_m > flights()["recovery"].metrics.lambda_max_after_release_m);
}

#[test]
fn optimal_recovery_is_back_on_schedule_near_the_bound_on_the_path_and_on_time() {
    // The promise of the paper's recovery, made exact: back on schedule within 1.25 times the
    // TOPP bound from the flight's own state at release, within twice regulation's λ, at the
    // end when the schedule is, and never saturated after the release.
    let f = &flights()["recovery-optimal"];
    let (ro, mr) = (&f.metrics, &flights()["regulation"].metrics);
    let (bound, back) = (ro.catch_up_bound_s.unwrap(), ro.delta_recovery_time_s.unwrap());
    assert!(back <= 1.25 * bound && bound > 8.0, "back {back} s, bound {bound} s");
    assert!(ro.lambda_max_after_release_m <= 2.0 * mr.lambda_max_after_release_m, "{ro:?}");
    let log = &f.flight.log;
    let after: Vec<bool> = log.t.iter().zip(&log.saturated).filter(|(t, _)| **t >= 16.0).map(|(_, s)| *s).collect();
    assert!(after.iter().all(|s| !s), "saturated {} steps after release", after.iter().filter(|s| **s).count());
    // The schedule's own arrival, by the metric's criterion (foot point within END_TOLERANCE of
    // the end): when σ(t) gets there.
    let s = Scenario::from_toml(&paper_text()).unwrap();
    let (path, law) = (s.reference().path(), s.reference().time_law());
    let arrival = log.t.iter().copied().find(|t| path.length() - path.arc_length(law.at(*t).s) < dqmr::metrics::END_TOLERANCE).unwrap();
    assert!((ro.completion_time_s.unwrap() - arrival).abs() < 0.2, "{:?} vs {arrival}", ro.completion_time_s);
    assert!(ro.delta_final_m.abs() < 0.01);
}

/// The paper scenario without its hold, flown by `controller` alone, with `vehicle_extra` lines
/// added to its `[vehicle]` table.
fn undisturbed(controller: &str, vehicle_extra: &str) -> Scenario {
    let text = paper_text();
    let text = &text[..text.find("[[disturbances]]").unwrap()];
    let text = text
        .replace(r#"controllers = ["tracking", "pid", "regulation", "recovery", "recovery-paper", "recovery-optimal"]"#, &format!("controllers = [\"{controller}\"]"))
        .replace("cant_deg = 20.0\n", &format!("cant_deg = 20.0\n{vehicle_extra}\n"));
    Scenario::from_toml(&text).unwrap()
}

fn tau_star_lag(f: &FlightResult, from: f64, to: f64) -> f64 {
    let log = &f.flight.log;
    log.t.iter().zip(&log.tau_star).filter(|(t, _)| **t > from && **t < to).map(|(t, ts)| (t - ts).abs()).fold(0.0, f64::max)
}

#[test]
fn undisturbed_regulation_keeps_tau_star_at_t_on_an_ideal_plant() {
    // No rotor drag, no motor lag: τ* follows t to within two control periods (the zero-order
    // hold of the 500 Hz control is the only non-ideality left) from start to end of the path.
    let s = undisturbed("regulation", "drag = 0.0\ntau_up = 0.0\ntau_down = 0.0");
    let f = s.fly(ControllerKind::Regulation).unwrap();
    let lag = tau_star_lag(&f, 5.0, s.reference().time_law().end_time());
    assert!(lag < 2.0 * s.rates().control_dt(), "τ* strays {lag} s from t");
    assert!(f.metrics.lambda_max_m < 1e-3, "{:?}", f.metrics);
}

#[test]
fn rotor_drag_makes_regulation_drift_behind() {
    // With RotorS' rotor drag, unknown to the controller, MR absorbs the along-path force deficit
    // into τ*: the vehicle falls steadily behind (the paper's "slight delay ... caused by non
    // idealities"), about 5% of the elapsed time, while staying on the path.
    let s = undisturbed("regulation", "");
    let f = s.fly(ControllerKind::Regulation).unwrap();
    let i = f.flight.log.t.iter().position(|t| *t >= 25.0).unwrap();
    let lag = 25.0 - f.flight.log.tau_star[i];
    assert!((0.5..1.5).contains(&lag), "{lag}");
    assert!(f.metrics.lambda_max_m < 0.05);
}
