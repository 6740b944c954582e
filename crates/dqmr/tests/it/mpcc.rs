//! Model predictive contouring control on the paper's experiment: on schedule it follows the
//! schedule, a held vehicle does not let its progress run off, after the release it catches up
//! within the rotor range it plans in, and it arrives on time (docs/control.md, "Model
//! predictive contouring control", has the measured tables).

use dqmr::control::MPCC_CAP_RESERVE;
use dqmr::flight;
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::topp::{Interval, RotorMargin};

fn paper() -> Scenario {
    Scenario::from_toml(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()).unwrap()
}

#[test]
fn mpcc_catches_up_within_its_rotor_range_and_arrives_on_time() {
    let s = paper();
    let f = flight::fly(&s, ControllerKind::Mpcc).unwrap();
    f.flight.outcome.as_ref().unwrap();
    let log = &f.flight.log;
    let options = s.spec().mpcc;
    let (lo, hi) = (options.rotor_range[0], options.rotor_range[1]);
    let w_max2: Vec<f64> = s.vehicle().rotors().iter().map(|r| r.w_max * r.w_max).collect();
    // At each solve the command is the plan's first step, whose rotors the QP kept in its range:
    // the allocation, a solver of its own, finds the same split (six rotors have one).
    let period = 1.0 / options.rate;
    let mut solves = 0;
    for (i, &t) in log.t.iter().enumerate() {
        if ((t / period).round() * period - t).abs() > 1e-9 {
            continue;
        }
        solves += 1;
        // (to the QP's tolerance, 1e-6 of its scaled rows)
        for (k, w2) in w_max2.iter().enumerate() {
            let x = log.commands[i][k].powi(2) / w2;
            assert!(x >= lo - 1e-4 && x <= hi + 1e-4, "t = {t}: rotor {k} at {x:.6} of ω_max², planned in [{lo}, {hi}]");
        }
    }
    assert!(solves as f64 >= 0.99 * log.t[log.t.len() - 1] * options.rate, "{solves} solves");
    let at = |t: f64| log.t.iter().position(|x| *x >= t).unwrap();
    // On schedule before the hold: as close to it as PD tracking, whose reference is the schedule.
    let tracking = flight::fly(&s, ControllerKind::Tracking).unwrap();
    let before = |f: &flight::FlightResult| (at(7.0)..at(9.0)).map(|i| f.errors.delta[i].abs()).fold(0.0, f64::max);
    assert!(before(&f) < 2.0 * before(&tracking) + 1e-3, "Δ before the hold {}, tracking's {}", before(&f), before(&tracking));
    // Held (9 s to 16 s): the reference's lead over the vehicle's own path point settles and stays.
    let lead = |t: f64| log.progress[at(t)].s - f.errors.s_closest[at(t)];
    assert!((lead(15.9) - lead(12.0)).abs() < 1e-2 && lead(15.9) < 0.5, "lead {} then {}", lead(12.0), lead(15.9));
    // After it: back on schedule within 1.25× the catch-up bound from its own released state,
    // at most twice as far from the path as maneuver regulation, and at the end when the
    // schedule is.
    let m = &f.metrics;
    let (back, bound) = (m.delta_recovery_time_s.unwrap(), m.catch_up_bound_s.unwrap());
    assert!(back <= 1.25 * bound, "back on schedule {back:.2} s, bound {bound:.2} s");
    let regulation = flight::fly(&s, ControllerKind::Regulation).unwrap().metrics.lambda_max_after_release_m;
    assert!(m.lambda_max_after_release_m <= 2.0 * regulation, "λ after the release {}, regulation's {regulation}", m.lambda_max_after_release_m);
    // The reference's path speed within the TOPP speed cap (the controllable sets to rest at the
    // end within the QP's rotor range less mpcc's reserve), which the QP holds at its
    // linearization points: to 2%, and 5 mm/s where √K_hi falls steeply to the end's rest,
    // between them.
    let range = RotorMargin { lo, hi }.reserve(MPCC_CAP_RESERVE);
    let topp = s.topp(0.0, s.reference().path().duration(), Some(range)).unwrap();
    let grid = topp.grid();
    let cap: Vec<f64> = topp.controllable_sets(Interval { lo: 0.0, hi: 0.0 }).iter().map(|k| k.unwrap().hi.sqrt()).collect();
    let cap_at = |x: f64| {
        let i = grid.partition_point(|g| *g <= x).clamp(1, grid.len() - 1) - 1;
        cap[i] + (cap[i + 1] - cap[i]) * ((x - grid[i]) / (grid[i + 1] - grid[i])).clamp(0.0, 1.0)
    };
    for (t, p) in log.t.iter().zip(&log.progress) {
        let cap = cap_at(p.s).min(options.max_pace);
        assert!(p.ds <= 1.02 * cap + 5e-3, "at t = {t}, s = {}: the reference at ṡ = {}, the speed cap {cap}", p.s, p.ds);
    }
    assert!(m.delta_final_m.abs() < 1e-3, "Δ at the end {}", m.delta_final_m);
    let released = log.t.iter().zip(&log.saturated).filter(|(t, _)| **t >= s.after_release()).collect::<Vec<_>>();
    let saturated = released.iter().filter(|(_, s)| **s).count() as f64 / released.len() as f64;
    assert!(saturated < 0.005, "{:.2}% saturated after the release", 100.0 * saturated);
}
