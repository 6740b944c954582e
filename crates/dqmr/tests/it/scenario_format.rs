//! The scenario format read back from what the core writes: a resolved spec (every default
//! written out) is a scenario file of its own, parsed to the same spec, for every kind of table
//! the format has.

use dqmr::scenario::{ControllerKind, Scenario};

fn paper() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
}

fn round_trip(text: &str) {
    let s = Scenario::from_toml(text).unwrap();
    let written = toml::to_string(s.spec()).unwrap();
    let again = Scenario::from_toml(&written).unwrap_or_else(|e| panic!("{e}\n{written}"));
    assert_eq!(again.spec(), s.spec(), "{written}");
    assert_eq!(again.duration(), s.duration());
}

#[test]
fn the_paper_and_its_variants_read_back_what_they_write() {
    let paper = paper();
    round_trip(&paper);
    round_trip(&paper.replace("cant_deg = 20.0", "cant_deg = 20.0\ninertia = \"rotors\""));
    round_trip(&paper.replace("cant_deg = 20.0", "cant_deg = 20.0\ninertia = [[0.06, 0.001, 0.0], [0.001, 0.07, 0.0], [0.0, 0.0, 0.12]]"));
    let extra = "\n[[disturbances]]\nkind = \"wind\"\nvelocity = [1.0, 0.0, 0.0]\n\
                 [[disturbances]]\nkind = \"gust\"\nstart = 20.0\nduration = 2.0\npeak = [0.0, 2.0, 0.0]\n\
                 [[disturbances]]\nkind = \"turbulence\"\nsigma = 0.5\nlength = 20.0\nairspeed = 2.0\n\
                 [[disturbances]]\nkind = \"pulse\"\nstart = 30.0\nduration = 0.5\ntorque = [0.0, 0.0, 0.1]\n\
                 [sensor_noise]\nposition = 0.001\n";
    round_trip(&(paper.clone() + extra));
}

#[test]
fn the_smallest_scenario_and_a_spline_of_rotors_read_back_what_they_write() {
    round_trip("[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 2.0\nzeta = 0.5\nduration = 20.0\n");
    let rotors: String = (0..6)
        .map(|i| {
            let a = (30.0 + 60.0 * i as f64).to_radians();
            let (spin, sign) = if i % 2 == 0 { ("ccw", 1.0) } else { ("cw", -1.0) };
            let tilt = 0.35 * sign;
            format!(
                "[[vehicle.rotors]]\nposition = [{}, {}, 0.0]\naxis = [{}, {}, {}]\nspin = \"{spin}\"\n",
                0.29 * a.cos(),
                0.29 * a.sin(),
                tilt * a.sin(),
                -tilt * a.cos(),
                (1.0 - tilt * tilt).sqrt()
            )
        })
        .collect();
    round_trip(&format!(
        "[vehicle]\nmass = 3.42\ninertia = [0.0609, 0.0688, 0.1297]\nk_f = 1.269e-5\nk_m = 0.016754\nw_max = 1047.2\nw_min = 0.0\n\
         tau_up = 0.0182\ntau_down = 0.0182\ndrag = 0.0\n{rotors}\
         [path]\nshape = \"spline\"\nwaypoints = [[0.0, 0.0, 0.0, 1.0, 0.0], [2.0, 1.0, 0.0, 1.0, 10.0], [4.0, 2.0, 1.0, 1.0, 20.0]]\n\
         [path.attitude]\nyaw = \"waypoints\"\n"
    ));
}

#[test]
fn a_default_duration_is_the_schedule_plus_every_hold_plus_the_settling_time() {
    let text = "[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 2.0\nzeta = 0.5\nduration = 20.0\n\
                [[disturbances]]\nkind = \"hold\"\nstart = 9.0\nduration = 3.0\n";
    let s = Scenario::from_toml(text).unwrap();
    // t0 5 s, ramps of 2 s up and down (1 s of path each lost), 20 s of path, 3 s held.
    assert!((s.duration() - (5.0 + 1.0 + 20.0 + 1.0 + 3.0 + dqmr::scenario::SETTLE_S)).abs() < 1e-12);
    assert_eq!(s.spec().duration, Some(s.duration()));
}

/// The integer knobs' bounds, as the schema states them: the largest value flies, one more is
/// refused naming the field and the range.
#[test]
fn integer_knobs_are_bounded_where_the_schema_says() {
    let schema = dqmr::schema::scenario();
    for (table, spec, key, max, controller) in [
        ("topp", "ToppSpec", "intervals", dqmr::scenario::ToppSpec::MAX_INTERVALS, "tracking"),
        ("regulation", "RegulationSpec", "newton_steps", dqmr::control::RegulationOptions::MAX_NEWTON_STEPS, "regulation"),
    ] {
        assert_eq!(schema["$defs"][spec]["properties"][key]["maximum"].as_u64(), Some(max as u64), "{table}.{key} in the schema");
        let with = |n: usize| {
            format!(
                "controllers = [\"{controller}\"]\nduration = 1.0\n[vehicle]\npreset = \"neo11-tilted\"\n\
                 [path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n[{table}]\n{key} = {n}\n"
            )
        };
        let flown = Scenario::from_toml(&with(max)).unwrap_or_else(|e| panic!("{table}.{key} = {max}: {e}"));
        assert!(dqmr::flight::fly(&flown, flown.controllers()[0]).unwrap().flight.outcome.is_ok());
        let e = Scenario::from_toml(&with(max + 1)).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{table}.{key} = {}: expected from ", max + 1)) && e.contains(&max.to_string()), "{e}");
    }
}

/// A path far from the origin is refused before anything flies, naming the point where it is one
/// (`center`, `start`, `end`) and the box where the shape's size takes it there.
#[test]
fn a_path_beyond_a_thousand_kilometres_is_refused_naming_why() {
    let circle = |center: &str, radius: &str| {
        format!("duration = 1.0\ncontrollers = [\"tracking\"]\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = {radius}\nzeta = 0.5\nduration = 5.0\ncenter = {center}\n")
    };
    let e = Scenario::from_toml(&circle("[1e300, 0.0, 1.0]", "1.0")).unwrap_err().to_string();
    assert!(e.starts_with("path.center[0] = 1e300: expected a coordinate within ±1e6 m"), "{e}");
    let e = Scenario::from_toml(&circle("[0.0, 0.0, 1.0]", "2e6")).unwrap_err().to_string();
    assert!(e.starts_with("path = a box from ") && e.contains("expected a path within ±1e6 m of the origin"), "{e}");
    let segment = "duration = 1.0\ncontrollers = [\"tracking\"]\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"segment\"\nstart = [0.0, 0.0, 1.0]\nend = [0.0, -2e6, 1.0]\nspeed = 1.0\n";
    let e = Scenario::from_toml(segment).unwrap_err().to_string();
    assert!(e.starts_with("path.end[1] = -2e6: expected a coordinate within ±1e6 m"), "{e}");
    // Just inside: it builds and flies.
    let near = Scenario::from_toml(&circle("[9.9e5, 0.0, 1.0]", "1.0")).unwrap();
    assert!(dqmr::flight::fly(&near, ControllerKind::Tracking).unwrap().flight.outcome.is_ok());
}

#[test]
fn a_table_given_as_a_file_name_is_refused_saying_how_to_resolve_it() {
    // `vehicle = "my.toml"` is the Python loader's to read; the core (and the C ABI, which reads
    // scenarios through it) says so, with the call that resolves it.
    let text = "vehicle = \"my.toml\"\n[path]\nshape = \"circle\"\nradius = 1\nzeta = 0.5\nduration = 5\n";
    let err = Scenario::from_toml(text).unwrap_err().to_string();
    assert!(err.starts_with("vehicle = \"my.toml\": expected a table [vehicle] (a file name is read by the Python package: resolve it first with"), "{err}");
    assert!(err.contains("dqmr.Scenario.load(FILE).resolved_toml()"), "{err}");
    // Not a file name: just the table expected.
    let err = Scenario::from_toml(&text.replace("\"my.toml\"", "3")).unwrap_err().to_string();
    assert_eq!(err, "vehicle = 3: expected a table [vehicle]");
}
