//! A flight measured as it flies (`Keep::Metrics`, `dqmr::metrics::Meter`) reports what the
//! whole log's measure reports, to the bit, for every controller: on the paper's spiral with its
//! hold (the catch-up bound from the state at the release included) and on a figure eight
//! flown twice, whose crossings keep several foot-point tracks alive.

use dqmr::flight::{self, Keep};
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::sim::NativePlant;

fn both_ways(s: &Scenario, kind: ControllerKind) {
    let full = flight::fly(s, kind).unwrap();
    let mut c = s.controller(kind).unwrap();
    let mut plant = NativePlant::new(s.vehicle(), s.spec().gravity, s.initial_state());
    let lean = flight::fly_keeping(s, kind.name(), c.as_mut(), &mut plant, Keep::Metrics).unwrap();
    assert!(lean.flight.log.is_empty() && lean.errors.lambda.is_empty());
    assert_eq!(lean.flight.outcome.is_ok(), full.flight.outcome.is_ok());
    assert_eq!(lean.metrics, full.metrics, "{}", kind.name());
}

#[test]
fn the_paper_measured_in_flight_is_the_logs_measure() {
    let s = Scenario::from_toml(&std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap();
    for kind in ControllerKind::DEFAULT {
        both_ways(&s, kind);
    }
    assert!(flight::fly(&s, ControllerKind::Recovery).unwrap().metrics.catch_up_bound_s.is_some());
}

/// A figure eight flown twice with the heading along it, held 4 s just before the first
/// crossing (s = π/ζ ≈ 10.5, reached at t ≈ 12.5 s).
const EIGHT: &str = "duration = 30.0\n[vehicle]\npreset = \"neo11-tilted\"\n[timing]\nt0 = 1.0\nramp = 2.0\n\
    [path]\nshape = \"lemniscate\"\na = 2.0\nzeta = 0.3\nduration = 41.89\n[path.attitude]\nyaw = \"tangent\"\n\
    [[disturbances]]\nkind = \"hold\"\nstart = 12.3\nduration = 4.0\n";

#[test]
fn a_figure_eight_held_at_a_crossing_measured_in_flight_is_the_logs_measure() {
    let s = Scenario::from_toml(EIGHT).unwrap();
    let full = flight::fly(&s, ControllerKind::Tracking).unwrap();
    // The hold lies where the foot point has another branch near: the case the eager search
    // must wait in.
    let held_at_crossing = full.flight.log.t.iter().zip(&full.errors.s_closest).any(|(t, s)| (12.3..16.3).contains(t) && (s - std::f64::consts::PI / 0.3).abs() < 0.3);
    assert!(held_at_crossing);
    for kind in [ControllerKind::Tracking, ControllerKind::Regulation, ControllerKind::Recovery] {
        both_ways(&s, kind);
    }
}
