//! A path of any length measures a flight as a short one does: the `[topp]` grid keeps its
//! density past 100 s of path and is laid over a window ahead of the release, so the bound is
//! that of the stretch the catch-up needs (docs/topp.md, "Long paths"); a path that goes round
//! many times (a circle, a figure eight) is indexed and tabled by one lap, so its foot points and
//! arc lengths are those of the short path, at its cost (docs/paths.md).

use dqmr::flight;
use dqmr::scenario::{ControllerKind, Scenario};

/// The paper's scenario on a figure eight (one eight every 21 s) of `duration` s of path, a 5 s
/// hold from 9 s, a 1.4 m/s wind, 30 s of flight.
fn figure_eight(duration: f64) -> Scenario {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap();
    let (head, rest) = text.split_once("[path]").unwrap();
    let tail = &rest[rest.find("[timing]").unwrap()..];
    let tail = &tail[..tail.find("[[disturbances]]").unwrap()];
    let path = format!("[path]\nshape = \"lemniscate\"\na = 2.0\nzeta = 0.3\nduration = {duration}\n[path.attitude]\nyaw = \"tangent\"\n\n");
    let disturbances = "[[disturbances]]\nkind = \"hold\"\nstart = 9.0\nduration = 5.0\n[[disturbances]]\nkind = \"wind\"\nvelocity = [1.4, 0.0, 0.0]\n";
    let text = format!("{}{path}{tail}{disturbances}", head.replace("duration = 60.0", "duration = 30.0"));
    Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_bound_does_not_depend_on_how_long_the_path_goes_on() {
    // One flight (its first 30 s do not see the path's end) on paths of 100, 1,000 and
    // 4,000 s: the longer two lay the same grid ahead of the release (the bits agree), the
    // 100 s path its own over its remaining 90 s, within 0.1% of them (0.03%). Before, the grid's
    // intervals were spread over the whole path: 5.38, 16.7 and 161.7 s for 1e3, 1e4, 1e5 s.
    let bound = |duration: f64| flight::fly(&figure_eight(duration), ControllerKind::Regulation).unwrap().metrics.catch_up_bound_s.unwrap();
    let (hundred, thousand, four_thousand) = (bound(100.0), bound(1000.0), bound(4000.0));
    assert_eq!(thousand, four_thousand);
    assert!((hundred - thousand).abs() < 1e-3 * thousand, "{hundred} vs {thousand}");
    assert!((4.0..6.0).contains(&thousand), "{thousand}");
}

#[test]
fn a_catch_up_past_the_first_window_is_the_whole_grids() {
    // Held 200 s at s = 3 on a 2,000 s path: the catch-up meets the schedule some 350 s of path
    // on, past the first two windows (100 and 200 s). Its time is the one TOPP over the whole
    // rest of the path gives, at the same density, to the grids' spacing.
    let scenario = figure_eight(2000.0);
    let (t, s) = (209.0, scenario.reference().time_law().at(9.0).s);
    let (windowed, _) = scenario.catch_up_bound(t, s, 0.0, None).unwrap();
    let end = scenario.reference().path().duration();
    let whole = scenario.topp(s, end, None).unwrap().catch_up(scenario.reference().time_law(), t, 0.0).unwrap();
    assert!(windowed.s - s > 200.0, "met at s = {}", windowed.s);
    assert!((windowed.time - whole.time).abs() < 1e-4 * (whole.time - t), "{} vs {}", windowed.time, whole.time);
}

#[test]
fn a_flight_measures_the_same_on_the_thousandth_lap_as_on_the_fiftieth() {
    // PD tracking cuts across the figure eight after the hold (λ up to 0.73 m, its foot points
    // ask the whole path): on paths of 1,000 s and 10⁶ s (48 and 47,746 eights) every metric is
    // the same to the bit. Before, the 10⁶ s path took over 300 s to measure (every lap's chords
    // were near every query) and its Newton tolerance grew with the path's duration.
    let metrics = |duration: f64| flight::fly(&figure_eight(duration), ControllerKind::Tracking).unwrap().metrics;
    let (short, long) = (metrics(1000.0), metrics(1e6));
    assert!(short.lambda_max_m > 0.5, "{short:?}");
    assert_eq!(short, long);
}
