//! The paper's claims, measured on the simulated paper experiment (scenarios/paper.toml).

use dqmr::flight::{self, FlightResult};
use dqmr::scenario::{ControllerKind, Scenario};
use std::collections::HashMap;
use std::sync::OnceLock;

fn paper_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
}

fn flights() -> &'static HashMap<&'static str, FlightResult> {
    static FLIGHTS: OnceLock<HashMap<&'static str, FlightResult>> = OnceLock::new();
    FLIGHTS.get_or_init(|| {
        let s = Scenario::from_toml(&paper_text()).unwrap();
        s.controllers().iter().map(|k| (k.name(), flight::fly(&s, *k).unwrap())).collect()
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
    // While the vehicle is held its foot point stays, so Δ grows by exactly the arc the
    // schedule runs: L(σ(16 s)) − L(σ(9 s)), from the schedule and the path's arc length alone
    // (4.64 m). The vehicle was already 0.12 m behind when grabbed (regulation's lag from the
    // start, from rotor drag). A hold of the wrong length, a Δ of the wrong sign or a foot
    // point that moves during the hold is off by far more than the 1 mm allowed.
    let f = &flights()["regulation"];
    let at = |time: f64| f.flight.log.t.iter().position(|t| *t >= time).unwrap();
    let (grabbed, released) = (at(9.0), at(15.99));
    let scenario = Scenario::from_toml(&paper_text()).unwrap();
    let (path, law) = (scenario.reference().path(), scenario.reference().time_law());
    let (t9, t16) = (f.flight.log.t[grabbed], f.flight.log.t[released]);
    let ran = path.arc_length(law.at(t16).s) - path.arc_length(law.at(t9).s);
    let grew = f.errors.delta[released] - f.errors.delta[grabbed];
    assert!((grew - ran).abs() < 1e-3 && (4.5..4.8).contains(&ran), "Δ grew {grew} while the schedule ran {ran}");
    assert!((0.0..0.2).contains(&f.errors.delta[grabbed]), "{}", f.errors.delta[grabbed]);
}

#[test]
fn regulation_without_feedforward_never_starts() {
    // (30) drops μ_d: a vehicle at rest on the path has zero error, so zero μ, and stays
    // (docs/control.md). Oracle: the foot point never leaves the start, Δ ends at the whole
    // path's length, and nothing completes.
    let s = Scenario::from_toml(&paper_text()).unwrap();
    let f = flight::fly(&s, dqmr::scenario::ControllerKind::RegulationNoFeedforward).unwrap();
    let moved = f.errors.s_closest.iter().fold(0.0f64, |m, s| m.max(*s));
    assert!(moved < 0.01, "the foot point reached s = {moved}");
    let length = s.reference().path().length();
    assert!((f.errors.delta.last().unwrap() - length).abs() < 0.01 * length && f.metrics.completion_time_s.is_none(), "{:?}", f.metrics);
}

#[test]
fn the_recovery_terms_keep_their_invariants_along_the_flight() {
    // The saturation-aware (31): ρ ∈ [0, 1] and τ* ≤ τ_ref ≤ t at every step after t0 (its
    // definition, docs/control.md), and it does recover: ρ held away from 0 after the release
    // (0.07–0.09 measured, μ_max = 0.4 leaves little room; pure regulation would be 0).
    // (32) as printed: ρ = k_rc |‖μ‖ − μ_max| is not bounded by 1, and τ_ref runs past t,
    // as the docs state; pinned so that a change of either is seen.
    let f = &flights()["recovery"].flight.log;
    let after_t0 = |t: &f64| *t > 5.0 + 1e-3;
    for k in (0..f.t.len()).filter(|&k| after_t0(&f.t[k])) {
        assert!((0.0..=1.0).contains(&f.rho[k]), "ρ = {} at t = {}", f.rho[k], f.t[k]);
        assert!(f.tau_star[k] <= f.tau[k] + 1e-12 && f.tau[k] <= f.t[k] + 1e-12, "τ* {} τ_ref {} t {}", f.tau_star[k], f.tau[k], f.t[k]);
    }
    let released: Vec<f64> = (0..f.t.len()).filter(|&k| f.t[k] > 16.5 && f.t[k] < 30.0).map(|k| f.rho[k]).collect();
    assert!(released.iter().sum::<f64>() / released.len() as f64 > 0.03);
    let p = &flights()["recovery-paper"].flight.log;
    assert!(p.rho.iter().copied().fold(0.0, f64::max) > 1.0);
    assert!((0..p.t.len()).any(|k| p.tau[k] > p.t[k] + 1.0), "(32) as printed no longer runs ahead");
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
    let text = crate::paper_flying(&format!("[\"{controller}\"]"));
    let text = text[..text.find("[[disturbances]]").unwrap()].replace("cant_deg = 20.0\n", &format!("cant_deg = 20.0\n{vehicle_extra}\n"));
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
    let f = flight::fly(&s, ControllerKind::Regulation).unwrap();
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
    let f = flight::fly(&s, ControllerKind::Regulation).unwrap();
    let i = f.flight.log.t.iter().position(|t| *t >= 25.0).unwrap();
    let lag = 25.0 - f.flight.log.tau_star[i];
    assert!((0.5..1.5).contains(&lag), "{lag}");
    assert!(f.metrics.lambda_max_m < 0.05);
}
