//! Time-optimal recovery where real flights are: the paper's spiral and hold in steady wind from
//! every heading of the compass, on eight and twelve rotors, after a push and after two holds
//! (docs/control.md, "Recovery in wind, on many rotors, after a push", has the measured table).
//!
//! Each case is flown by `recovery-optimal` and by maneuver regulation with the same disturbance
//! observer, and held to the targets: back on schedule no sooner than the catch-up bound from
//! the flight's own state at its release (the bound in the scenario's wind) and within 1.25× of
//! it; λ after the release at most twice regulation's; under 0.5% of the control steps after the
//! release saturated; at the path's end when the schedule is.

use dqmr::control::Plan;
use dqmr::flight::{self, FlightResult};
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::topp::{Interval, RotorMargin};
use std::f64::consts::TAU;

fn paper_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
}

/// The paper's scenario with the observer on both controllers, its hold replaced by
/// `disturbances` (TOML) where given.
fn scenario(disturbances: Option<&str>) -> Scenario {
    let mut text = paper_text();
    if let Some(d) = disturbances {
        text.truncate(text.find("[[disturbances]]").unwrap());
        text += d;
    }
    observed(text)
}

fn observed(text: String) -> Scenario {
    Scenario::from_toml(&(text + "\n[observer]\ncontrollers = [\"regulation\", \"recovery-optimal\"]\n")).unwrap_or_else(|e| panic!("{e}"))
}

/// The paper's scenario on `n` rotors of `mass` kg on a 0.3 m circle canted ±25° about their
/// arms, spins alternating, with the Neo 11's rotor constants, the observer on both controllers.
fn with_airframe(n: usize, mass: f64) -> Scenario {
    let keys = format!("mass = {mass}\ninertia = [0.09, 0.09, 0.17]\nk_f = 1.269e-5\nk_m = 0.016754\nw_max = 1047.2\ntau_up = 0.0182\ntau_down = 0.0182\ndrag = 2.0673e-4\n");
    let mut rotors = String::new();
    let c = 25f64.to_radians();
    for i in 0..n {
        let (th, sign) = (TAU * i as f64 / n as f64, if i % 2 == 0 { 1.0 } else { -1.0 });
        let spin = if i % 2 == 0 { "ccw" } else { "cw" };
        rotors += &format!(
            "[[vehicle.rotors]]\nposition = [{}, {}, 0.0]\naxis = [{}, {}, {}]\nspin = \"{spin}\"\n",
            0.3 * th.cos(),
            0.3 * th.sin(),
            sign * c.sin() * th.sin(),
            -sign * c.sin() * th.cos(),
            c.cos()
        );
    }
    // The rotors' tables follow every key of [vehicle]: they go where [path] starts.
    observed(paper_text().replace("preset = \"neo11-tilted\"\ncant_deg = 20.0\n", &keys).replace("\n[path]\n", &format!("\n{rotors}\n[path]\n")))
}

const HOLD: &str = "[[disturbances]]\nkind = \"hold\"\nstart = 9.0\nduration = 7.0\n";

/// Both controllers' flights of `s`.
fn fly(s: &Scenario) -> (FlightResult, FlightResult) {
    let [mr, ro] = [ControllerKind::Regulation, ControllerKind::RecoveryOptimal].map(|k| flight::fly(s, k).unwrap());
    (mr, ro)
}

/// Fraction of the control steps from the release on whose allocation saturated.
fn saturated_after_release(s: &Scenario, f: &FlightResult) -> f64 {
    let release = s.after_release();
    let after: Vec<bool> = f.flight.log.t.iter().zip(&f.flight.log.saturated).filter(|(t, _)| **t >= release).map(|(_, s)| *s).collect();
    after.iter().filter(|s| **s).count() as f64 / after.len() as f64
}

/// The targets (module docs), naming the case where one is missed.
fn assert_targets(case: &str, s: &Scenario, (mr, ro): &(FlightResult, FlightResult)) {
    assert!(ro.flight.outcome.is_ok() && mr.flight.outcome.is_ok(), "{case}: {:?} {:?}", ro.flight.outcome, mr.flight.outcome);
    let m = &ro.metrics;
    let (back, bound) = (m.delta_recovery_time_s.unwrap(), m.catch_up_bound_s.unwrap());
    assert!(back >= bound && back <= 1.25 * bound, "{case}: back on schedule {back:.2} s after the release, bound {bound:.2} s");
    let (lambda, regulation) = (m.lambda_max_after_release_m, mr.metrics.lambda_max_after_release_m);
    assert!(lambda <= 2.0 * regulation, "{case}: λ after the release {lambda:.4} m, regulation's {regulation:.4} m");
    let saturated = saturated_after_release(s, ro);
    assert!(saturated < 0.005, "{case}: {:.2}% of the steps after the release saturated", 100.0 * saturated);
    let end = s.reference().time_law().end_time();
    let done = m.completion_time_s.unwrap();
    assert!(done <= end + 0.05, "{case}: at the end at {done:.2} s, the schedule at {end:.2} s");
    assert!(m.stalled_s < 1.0, "{case}: stalled {:.2} s", m.stalled_s);
}

#[test]
fn recovers_in_a_steady_wind_from_every_heading() {
    for heading in (0..360).step_by(45) {
        let a = (heading as f64).to_radians();
        let wind = format!("[[disturbances]]\nkind = \"wind\"\nvelocity = [{}, {}, 0.0]\n", 1.5 * a.cos(), 1.5 * a.sin());
        let s = scenario(Some(&(HOLD.to_string() + &wind)));
        assert_targets(&format!("wind from {heading}°"), &s, &fly(&s));
    }
}

#[test]
fn recovers_on_eight_and_twelve_rotors() {
    for (n, mass) in [(8, 4.2), (12, 4.8)] {
        let s = with_airframe(n, mass);
        assert_eq!(s.vehicle().n_rotors(), n);
        assert_targets(&format!("{n} rotors"), &s, &fly(&s));
    }
}

#[test]
fn recovers_after_a_push_and_after_two_holds() {
    // 8 N against the motion for 1 s at t = 9 s, no hold: the release is the pulse's end, or
    // the first sample after it at which the vehicle no longer moves backwards.
    let paper = scenario(None);
    let (path, law) = (paper.reference().path(), paper.reference().time_law());
    let tangent = path.position_jet(law.at(9.0).s).d1.normalize();
    let push = format!("[[disturbances]]\nkind = \"pulse\"\nstart = 9.0\nduration = 1.0\nforce = [{}, {}, {}]\n", -8.0 * tangent.x, -8.0 * tangent.y, -8.0 * tangent.z);
    let s = scenario(Some(&push));
    let flights = fly(&s);
    assert!(s.release_time() == Some(10.0));
    let release = flights.1.flight.log.t.iter().position(|t| *t >= 10.0).unwrap();
    // Pushed back: still moving backwards when the push ends, so the release comes later.
    assert!(flights.1.flight.log.states[release].velocity_world().dot(&tangent) < 0.0);
    assert_targets("a push", &s, &flights);
    let two = "[[disturbances]]\nkind = \"hold\"\nstart = 9.0\nduration = 4.0\n[[disturbances]]\nkind = \"hold\"\nstart = 20.0\nduration = 3.0\n";
    let s = scenario(Some(two));
    assert_targets("two holds", &s, &fly(&s));
}

#[test]
fn a_wind_no_rotor_range_can_fly_the_path_in_is_refused_naming_it() {
    // 3 m/s toward +x −y: at s = 10 the spiral's pose needs a rotor below zero even at rest.
    let d = 3.0 / 2f64.sqrt();
    let wind = format!("[[disturbances]]\nkind = \"wind\"\nvelocity = [{d}, {}, 0.0]\n", -d);
    let mut text = paper_text();
    text += &wind;
    let Err(e) = Scenario::from_toml(&text).map(|_| ()) else { panic!("flown") };
    let e = e.to_string();
    assert!(e.contains("recovery-optimal: at s = 10") && e.contains("not even the rotors' whole range") && e.contains("steady wind of [2.12"), "{e}");
}

#[test]
fn where_the_margin_cannot_keep_the_pace_the_flight_says_so() {
    // Wind from 315°: the governor plans beyond the margin, and below the schedule's pace, on
    // stretches of the path. Recomputed from the scenario's own TOPP sets (the margin less the
    // reserve, and the whole rotor range less the reserve, to rest at the end), each step's plan
    // is where the reference was: beyond the margin exactly where the margin's cap is under the
    // schedule's pace σ'², below the pace where the whole range's is too. The metrics are the
    // log's time on each.
    let a = 315f64.to_radians();
    let wind = format!("[[disturbances]]\nkind = \"wind\"\nvelocity = [{}, {}, 0.0]\n", 1.5 * a.cos(), 1.5 * a.sin());
    let s = scenario(Some(&(HOLD.to_string() + &wind)));
    let f = flight::fly(&s, ControllerKind::RecoveryOptimal).unwrap();
    let (log, law, end) = (&f.flight.log, s.reference().time_law(), s.reference().path().duration());
    let reserve = s.spec().recovery_optimal.reserve;
    let [lo, hi] = s.spec().recovery_optimal.rotor_range;
    let cap = |margin: RotorMargin| {
        let topp = s.topp(0.0, end, Some(margin)).unwrap();
        let k: Vec<f64> = topp.controllable_sets(Interval { lo: 0.0, hi: 0.0 }).iter().map(|k| k.map_or(0.0, |k| k.hi)).collect();
        (topp.grid().to_vec(), k)
    };
    let (margin, whole) = (cap(s.topp_margin().reserve(reserve)), cap(RotorMargin { lo, hi }.reserve(reserve)));
    let at = |(grid, k): &(Vec<f64>, Vec<f64>), s: f64| {
        let i = grid.partition_point(|g| *g <= s).clamp(1, grid.len() - 1) - 1;
        k[i] + (k[i + 1] - k[i]) * (s - grid[i]) / (grid[i + 1] - grid[i])
    };
    let (mut beyond, mut below, mut checked) = (0.0, 0.0, 0);
    for i in 1..log.len() {
        let dt = log.t[i] - log.t[i - 1];
        match log.plan[i] {
            Plan::Margin => {}
            Plan::BeyondMargin => beyond += dt,
            Plan::BelowPace => below += dt,
        }
        // The plan is decided from the state before the step's advance; away from the edges
        // of a stretch (where the cap crosses σ'² within a step) it must agree.
        let (s_r, pace) = (log.progress[i].s, law.at(log.t[i]).ds.max(0.0));
        let (k_margin, k_whole) = (at(&margin, s_r) - pace * pace, at(&whole, s_r) - pace * pace);
        let expected = match (k_margin, k_whole) {
            (m, _) if m > 0.02 => Some(Plan::Margin),
            (m, w) if m < -0.02 && w > 0.02 => Some(Plan::BeyondMargin),
            (m, w) if m < -0.02 && w < -0.02 => Some(Plan::BelowPace),
            _ => None,
        };
        if let Some(expected) = expected {
            assert_eq!(log.plan[i], expected, "t = {}: s_r = {s_r}, K_margin − σ'² = {k_margin}, K_whole − σ'² = {k_whole}", log.t[i]);
            checked += 1;
        }
    }
    assert!(beyond > 0.5 && below > 1.0, "beyond {beyond} s, below {below} s");
    assert!(checked > 20_000, "{checked} steps of 30 000 checked");
    assert!((f.metrics.beyond_margin_s - beyond).abs() < 1e-9 && (f.metrics.below_pace_s - below).abs() < 1e-9);
}

/// 3 m/s toward `(sx, sy)`, a 5 s hold, two gusts during the catch-up and sensor noise, which
/// the `[estimator]` filters (tools/recovery_table.py's strong-wind rows): released at the
/// second gust's end, 20 s.
fn strong_wind(sx: f64, sy: f64) -> Scenario {
    observed(strong_wind_text(sx, sy) + "[estimator]\n")
}

/// [`strong_wind`] without its estimator: the controllers see the sensors' noise as it is.
fn strong_wind_unfiltered(sx: f64, sy: f64) -> Scenario {
    observed(strong_wind_text(sx, sy))
}

fn strong_wind_text(sx: f64, sy: f64) -> String {
    let d = 3.0 / 2f64.sqrt();
    let mut text = paper_text();
    text.truncate(text.find("[[disturbances]]").unwrap());
    text += "[[disturbances]]\nkind = \"hold\"\nstart = 9.0\nduration = 5.0\n";
    text += &format!("[[disturbances]]\nkind = \"wind\"\nvelocity = [{}, {}, 0.0]\n", sx * d, sy * d);
    text += &format!("[[disturbances]]\nkind = \"gust\"\nstart = 15.0\nduration = 2.0\npeak = [{}, {}, 0.0]\n", 2.0 * sx, sy);
    text += &format!("[[disturbances]]\nkind = \"gust\"\nstart = 18.0\nduration = 2.0\npeak = [{sx}, {}, 0.0]\n", 2.0 * sy);
    text += "[sensor_noise]\nposition = 0.01\nattitude = 0.005\nvelocity = 0.02\nrate = 0.01\n";
    text
}

#[test]
fn in_strong_wind_with_noise_and_its_estimator_the_targets_hold() {
    // Toward +x +y and −x −y the targets hold with the estimator. Without it the noise alone
    // saturates the rotors: every rotor's command jitters by 0.025 ω_max² (0.020 of it the PD's
    // k_d on 2 cm/s of velocity noise), and in this wind the catch-up runs a rotor near its floor.
    for (sx, sy) in [(1.0, 1.0), (-1.0, -1.0)] {
        let s = strong_wind(sx, sy);
        assert_targets(&format!("3 m/s toward ({sx}, {sy})"), &s, &fly(&s));
    }
    let raw = strong_wind_unfiltered(-1.0, -1.0);
    let saturated = saturated_after_release(&raw, &flight::fly(&raw, ControllerKind::RecoveryOptimal).unwrap());
    assert!(saturated > 0.01, "without the estimator {:.2}% saturated", 100.0 * saturated);
}

#[test]
fn a_release_the_margin_cannot_brake_from_is_bounded_in_the_governors_range() {
    // Toward −x −y the vehicle is blown along, at its release, faster than the [topp] margin
    // could brake from in that wind, so no catch-up within the margin exists from its state.
    // The bound is the next range's of the ladder, recovery_optimal.rotor_range, TOPP's own
    // answer from that state, and the flight is back within 1.25× of it.
    let s = strong_wind(-1.0, -1.0);
    let f = flight::fly(&s, ControllerKind::RecoveryOptimal).unwrap();
    let m = &f.metrics;
    let [lo, hi] = s.spec().recovery_optimal.rotor_range;
    assert_eq!((m.catch_up_bound_lo, m.catch_up_bound_hi), (Some(lo), Some(hi)));
    // The release's state, as the metric takes it: the foot point and its speed along the path.
    let release = m.release_time_s.unwrap();
    let i = f.flight.log.t.iter().position(|t| *t >= release).unwrap();
    let (s_foot, v) = (f.errors.s_closest[i], f.flight.log.states[i].velocity_world());
    let tangent = s.reference().path().position_jet(s_foot).d1;
    let s_dot = (v.dot(&tangent) / tangent.norm_squared()).max(0.0);
    assert!(s.catch_up_bound(release, s_foot, s_dot, None).is_err(), "a catch-up within the margin");
    let (_, after) = s.catch_up_bound(release, s_foot, s_dot, Some(RotorMargin { lo, hi })).unwrap();
    let (back, bound) = (m.delta_recovery_time_s.unwrap(), m.catch_up_bound_s.unwrap());
    assert!((bound - after).abs() < 1e-12, "metric {bound}, TOPP {after}");
    assert!(back >= bound && back <= 1.25 * bound, "back on schedule {back:.2} s after the release, bound {bound:.2} s");
}

#[test]
fn where_not_even_the_whole_rotor_range_keeps_the_pace_the_flight_meets_its_schedule_and_falls_behind_there() {
    // Toward −x +y the catch-up meets the schedule within 1.25× the bound (the margin's own),
    // and then, where the spiral's pace needs more than every rotor gives in that wind (s ≈ 29
    // to 31), falls behind again: back on schedule for good only after that stretch, with the
    // time planned below the pace said.
    let s = strong_wind(-1.0, 1.0);
    let f = flight::fly(&s, ControllerKind::RecoveryOptimal).unwrap();
    let saturated = saturated_after_release(&s, &f);
    assert!(saturated < 0.005, "{:.2}% of the steps after the release saturated", 100.0 * saturated);
    let m = f.metrics;
    let [lo, hi] = s.spec().topp.margin;
    assert_eq!((m.catch_up_bound_lo, m.catch_up_bound_hi), (Some(lo), Some(hi)));
    let (first, back, bound) = (m.delta_first_on_schedule_s.unwrap(), m.delta_recovery_time_s.unwrap(), m.catch_up_bound_s.unwrap());
    assert!(first >= bound && first <= 1.25 * bound, "first on schedule {first:.2} s after the release, bound {bound:.2} s");
    assert!(back > first + 5.0 && m.below_pace_s > 1.0, "back {back:.2} s, below the pace {:.2} s", m.below_pace_s);
}

#[test]
fn mpcc_flies_the_strong_wind_it_would_crash_in_at_its_own_ranges_speed_cap() {
    // Toward −x −y, capped at its QP's own range's controllable sets, MPCC flew into the first
    // gust at that range's edge and hit the ground at 17.7 s; capped within the range less
    // mpcc::CAP_RESERVE it flies to the end, on time, near the path (the noise seen as it is).
    let s = strong_wind_unfiltered(-1.0, -1.0);
    let f = flight::fly(&s, ControllerKind::Mpcc).unwrap();
    assert!(f.flight.outcome.is_ok(), "{:?}", f.flight.outcome);
    let (done, end) = (f.metrics.completion_time_s.unwrap(), s.reference().time_law().end_time());
    assert!(done <= end + 0.05, "at the end at {done:.2} s, the schedule at {end:.2} s");
    assert!(f.metrics.lambda_max_after_release_m < 0.05, "λ after the release {}", f.metrics.lambda_max_after_release_m);
}
