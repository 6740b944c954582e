//! Geometric tracking on SE(3) (`se3`): a quadrotor and a coplanar hexarotor fly the paper's
//! experiment, the law's step responses against its linearization, and what it refuses.

use dqmr::allocation::AllocationOptions;
use dqmr::control::Se3;
use dqmr::flight;
use dqmr::scenario::{ControllerKind, Scenario};

fn paper_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap()
}

/// The paper's scenario as text on `vehicle` (TOML keys of `[vehicle]`), flown by se3; without
/// its hold where not `held`.
fn text(vehicle: &str, held: bool) -> String {
    let text = crate::paper_flying("[\"se3\"]").replace("preset = \"neo11-tilted\"\ncant_deg = 20.0", vehicle);
    if held {
        text
    } else {
        text[..text.find("[[disturbances]]").unwrap()].to_string()
    }
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml(text).unwrap_or_else(|e| panic!("{e}"))
}

const CRAZYFLIE: &str = "preset = \"crazyflie\"";

#[test]
fn a_small_step_follows_the_linearized_cascade() {
    // A Crazyflie with instantaneous motors and no rotor drag, 5 mm off its hovering reference
    // (the schedule starts at 100 s). Along z the thrust acts at once: e(t) = e₀ (1 + 2t) e^{−2t}
    // for the double pole at −2/s. Along x the force turns the attitude first; to first order
    // ẍ = g θ, θ̈ = −k_R (θ − θ_c) − k_Ω θ̇ with θ_c = −(k_x x + k_v ẋ)/g, integrated here by RK4.
    let vehicle = "preset = \"crazyflie\"\ntau_up = 0.0\ntau_down = 0.0\ndrag = 0.0";
    let (e0, g) = (0.005, 9.81);
    let (k_x, k_v, k_r, k_w) = (4.0, 4.0, 64.0, 16.0);
    for axis in [0usize, 2] {
        let mut offset = [0.0; 3];
        offset[axis] = e0;
        let s = scenario(&text(vehicle, false).replace("t0 = 5.0", "t0 = 100.0").replace("duration = 60.0", &format!("duration = 3.0\nstart_offset = {offset:?}")));
        let f = flight::fly(&s, ControllerKind::Se3).unwrap();
        let home = s.reference().path().position(0.0);
        // The linear cascade, by RK4 at 0.1 ms.
        let rhs = |y: [f64; 4]| {
            let theta_c = -(k_x * y[0] + k_v * y[1]) / g;
            [y[1], g * y[2], y[3], -k_r * (y[2] - theta_c) - k_w * y[3]]
        };
        let (mut y, mut t, h) = ([e0, 0.0, 0.0, 0.0], 0.0, 1e-4);
        for (k, t_log) in f.flight.log.t.iter().enumerate().step_by(50) {
            while t < *t_log - 1e-12 {
                let add = |a: [f64; 4], b: [f64; 4], c: f64| [a[0] + b[0] * c, a[1] + b[1] * c, a[2] + b[2] * c, a[3] + b[3] * c];
                let (k1, k2) = (rhs(y), rhs(add(y, rhs(y), h / 2.0)));
                let k3 = rhs(add(y, k2, h / 2.0));
                let k4 = rhs(add(y, k3, h));
                y = add(add(add(add(y, k1, h / 6.0), k2, h / 3.0), k3, h / 3.0), k4, h / 6.0);
                t += h;
            }
            let expected = if axis == 2 { e0 * (1.0 + 2.0 * t_log) * (-2.0 * t_log).exp() } else { y[0] };
            let got = f.flight.log.states[k].position()[axis] - home[axis];
            assert!((got - expected).abs() < 0.01 * e0, "axis {axis}, t = {t_log}: {got} vs {expected}");
        }
    }
}

#[test]
fn a_quadrotor_and_a_coplanar_hexarotor_fly_the_papers_experiment() {
    // The spiral and the 7 s hold: each arrives, keeps within 0.6 m of the path after the
    // release (it tracks σ(t), and cuts across to catch up, as PD tracking does: 0.39 m on
    // the tilted hexarotor), and the Crazyflie never saturates.
    for (vehicle, saturation) in [(CRAZYFLIE, 0.0), ("preset = \"hex-coplanar\"", 0.1)] {
        let f = flight::fly(&scenario(&text(vehicle, true)), ControllerKind::Se3).unwrap();
        let m = &f.metrics;
        assert!(m.completion_time_s.is_some() && m.lambda_max_after_release_m < 0.6, "{vehicle}: {m:?}");
        assert!(m.saturated_fraction <= saturation, "{vehicle}: {m:?}");
    }
}

#[test]
fn the_law_per_unit_mass_flies_a_30_g_and_a_3_kg_airframe_alike() {
    // Gains per unit of mass and inertia make the closed loop the same on any airframe the rotors
    // keep up with: the Crazyflie (30 g) and the tilted hexarotor (3.4 kg, its sideways force
    // unused) on the calm spiral, λ to within 0.5 mm of each other (4.5 cm at most).
    let lambda = |vehicle: &str| flight::fly(&scenario(&text(vehicle, false)), ControllerKind::Se3).unwrap().metrics.lambda_max_m;
    let (quad, hexa) = (lambda(CRAZYFLIE), lambda("preset = \"neo11-tilted\""));
    assert!((quad - hexa).abs() < 5e-4 && quad < 0.05, "{quad} vs {hexa}");
}

#[test]
fn what_a_vehicle_cannot_do_is_refused_with_the_reason() {
    // The linearizing controllers need all six directions; SE(3) tracking needs a yaw torque,
    // which flat rotors without drag torque cannot make; the observer has no outputs to watch.
    let e = scenario(&text(CRAZYFLIE, true)).controller(ControllerKind::Tracking).err().unwrap().to_string();
    assert!(e.contains("rank 4"), "{e}");
    let e = Scenario::from_toml(&text("preset = \"crazyflie\"\nk_m = 0.0", true)).err().unwrap().to_string();
    assert!(e.contains("vehicle.rotors") && e.contains("a yaw torque") && e.contains("SE(3) tracking"), "{e}");
    let e = Scenario::from_toml(&format!("{}\n[observer]\ncontrollers = [\"se3\"]\n", paper_text())).err().unwrap().to_string();
    assert!(e.contains("observer.controllers = se3"), "{e}");
}

#[test]
fn maneuver_regulation_on_se3_waits_on_the_path() {
    // se3-regulation on the Crazyflie through the paper's hold: the reference waits for the
    // vehicle instead of running on, so λ after the release stays a tenth of se3's, and the
    // delay grows as the fully actuated regulation's does (Δ max within 1% of regulation's on
    // the tilted hexarotor, 12.3 m). Its τ* is the minimum of φ within the window around the
    // previous one, checked against a scan every 1e-4 s at 30 steps of the flight.
    let s = scenario(&text(CRAZYFLIE, true).replace("controllers = [\"se3\"]", "controllers = [\"se3\", \"se3-regulation\"]"));
    let f = flight::fly(&s, ControllerKind::Se3Regulation).unwrap();
    let (m, se3) = (&f.metrics, flight::fly(&s, ControllerKind::Se3).unwrap().metrics);
    assert!(m.lambda_max_after_release_m < 0.1 * se3.lambda_max_after_release_m && m.completion_time_s.is_some(), "{m:?}");
    let regulation = flight::fly(&Scenario::from_toml(&paper_text()).unwrap(), ControllerKind::Regulation).unwrap().metrics;
    assert!((m.delta_max_m - regulation.delta_max_m).abs() < 0.01 * regulation.delta_max_m, "{} vs {}", m.delta_max_m, regulation.delta_max_m);
    let law = Se3::new(s.vehicle(), s.spec().gravity, AllocationOptions::default(), s.spec().se3, s.reference().clone()).unwrap();
    let (log, window, t0) = (&f.flight.log, s.spec().regulation.window, s.reference().time_law().t0());
    let steps: Vec<usize> = (1..log.len()).step_by(log.len() / 30).filter(|&k| log.t[k] > t0 + window).collect();
    for k in steps {
        let (x, prev) = (&log.states[k], log.tau_star[k - 1]);
        let scan = (0..=10_000).map(|i| prev - window + 2.0 * window * i as f64 / 10_000.0);
        let best = scan.map(|tau| (tau, law.distance(tau, x).0)).fold((f64::NAN, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
        assert!((log.tau_star[k] - best.0).abs() < 2e-4, "t = {}: τ* {} vs the scan's {}", log.t[k], log.tau_star[k], best.0);
    }
}
