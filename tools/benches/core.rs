//! Per-step costs of the core. The baseline is a bare RK4 step of the dual-quaternion rigid
//! body under a constant wrench (BENCHMARKS.md); `make bench`
//! prints every median with its ratio to it.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use dqmr::allocation::{AllocationOptions, Allocator};
use dqmr::dynamics::{Environment, Multirotor, RigidBody, State};
use dqmr::flight::{self, Job, Keep};
use dqmr::path::{foot_points, ClosestTracker, Path};
use dqmr::reference::{Reference, TimeLaw};
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::{linearize, Vehicle, Wrench};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use std::hint::black_box;

fn flying_state() -> State {
    State::from_pose(&Vector3::new(0.4, -0.2, 1.0), &UnitQuaternion::from_euler_angles(0.08, -0.05, 0.6), Vector3::new(0.2, -0.1, 0.3), Vector3::new(0.5, 0.2, -0.1))
}

/// Eight rotors of the Neo 11's constants on a 0.3 m circle, canted ±25° about their arms.
fn octorotor() -> Vehicle {
    let mut text = String::from("mass = 4.2\ninertia = [0.09, 0.09, 0.17]\nk_f = 1.269e-5\nk_m = 0.016754\nw_max = 1047.2\n");
    let c = 25f64.to_radians();
    for i in 0..8 {
        let (th, sign) = (std::f64::consts::TAU * i as f64 / 8.0, if i % 2 == 0 { 1.0 } else { -1.0 });
        let spin = if i % 2 == 0 { "ccw" } else { "cw" };
        let axis = [sign * c.sin() * th.sin(), -sign * c.sin() * th.cos(), c.cos()];
        text += &format!("[[rotors]]\nposition = [{}, {}, 0.0]\naxis = {axis:?}\nspin = \"{spin}\"\n", 0.3 * th.cos(), 0.3 * th.sin());
    }
    dqmr::vehicle::VehicleSpec::from_toml(&text).unwrap().build().unwrap()
}

fn benches(c: &mut Criterion) {
    let vehicle = Vehicle::preset("neo11-tilted").unwrap();
    let body = RigidBody::of(&vehicle, 9.81);
    let plant = Multirotor::new(vehicle.clone(), 9.81);
    let x = flying_state();
    let hover = vehicle.hover_speeds().unwrap();
    let wrench = Wrench { force: Vector3::new(1.0, -0.5, 34.0), torque: Vector3::new(0.02, -0.01, 0.05) };
    let env = Environment { wind: Vector3::new(2.0, 0.0, 0.0), ..Default::default() };
    let mu = Vector6::new(0.01, -0.02, 0.03, 0.1, -0.05, 0.02);
    let alloc = Allocator::new(&vehicle, AllocationOptions::default());
    let mut saturating = vehicle.hover_wrench(9.81);
    saturating.force.x = 12.0; // beyond the 9.7 N of lateral force the 20° cant gives at hover

    let mut g = c.benchmark_group("step");
    g.bench_function("baseline_rigid_body_rk4", |b| b.iter(|| body.rk4_step(black_box(&x), 1e-3, |_| wrench)));
    g.bench_function("plant_rk4_rotors_drag_wind", |b| b.iter(|| plant.step(black_box(&x), black_box(&hover), &env, 1e-3)));
    g.bench_function("linearize_e_einv_d", |b| b.iter(|| linearize::linearize(&body, black_box(&x))));
    g.bench_function("linearizing_input", |b| b.iter(|| linearize::linearizing_input(&body, black_box(&x), black_box(&mu))));
    g.bench_function("allocation_unsaturated", |b| b.iter(|| alloc.allocate(black_box(&wrench))));
    g.bench_function("allocation_saturated", |b| b.iter(|| alloc.allocate(black_box(&saturating))));
    // Eight rotors at 25° cant: 10 N sideways at hover, where the least-norm split asks a rotor
    // for less than nothing and another split keeps every rotor in [0.02, 0.97] ω_max².
    let octo = octorotor();
    let octo_alloc = Allocator::new(&octo, AllocationOptions::default());
    let mut sideways = octo.wrench(&octo.hover_speeds().unwrap().map(|w| w * w));
    sideways.force.x = 10.0;
    assert!(!octo_alloc.allocate(&sideways).saturated && octo_alloc.allocate(&sideways).iterations > 0);
    g.bench_function("allocation_8_rotors_kept_in_range", |b| b.iter(|| octo_alloc.allocate(black_box(&sideways))));
    g.finish();
}

fn paper() -> Scenario {
    Scenario::from_toml(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml")).unwrap()).unwrap()
}

/// One control step of each controller at t = 20 s of the paper's flight, from a state 5 cm
/// and 2° off the reference, after 100 warm-up steps along the schedule (τ* warm).
fn controller_benches(c: &mut Criterion) {
    let s = paper();
    let r = s.reference();
    let state_at = |t: f64| r.state_near(t, Vector3::new(0.05, -0.02, 0.01), [0.02, -0.03, 0.01]);
    let warmed = |kind| {
        let mut ctl = s.controller(kind).unwrap();
        for k in 0..=100 {
            let t = 19.8 + 0.002 * k as f64;
            ctl.command(t, &state_at(t)).unwrap();
        }
        ctl
    };
    let x = state_at(20.0);
    let mut g = c.benchmark_group("controller");
    for kind in [ControllerKind::Tracking, ControllerKind::Pid, ControllerKind::Regulation, ControllerKind::Recovery, ControllerKind::RecoveryOptimal] {
        let mut ctl = warmed(kind);
        g.bench_function(kind.name(), |b| b.iter(|| ctl.command(black_box(20.0), black_box(&x))));
    }
    // MPCC (warmed up to its solve at t = 20 s): a step between solves (the tail on the last
    // plan), and a step that solves (its sequential QP from the last plan's progress; the clone
    // is in the time, 1% of it).
    let mut mpcc = warmed(ControllerKind::Mpcc);
    g.bench_function("mpcc_between_solves", |b| b.iter(|| mpcc.command(black_box(20.002), black_box(&x))));
    let later = state_at(20.1);
    g.bench_function("mpcc_solve", |b| b.iter_batched(|| mpcc.fork().unwrap(), |mut c| c.command(black_box(20.1), black_box(&later)), BatchSize::SmallInput));
    g.finish();
}

/// MPCC's step times along the paper's flight (hold, catch-up, arrival): each control step of
/// the flight timed again on its own logged state, printed as the median, the 99th percentile
/// and the worst, with the solve rate's budget (a step that solves must finish within the
/// control period for the controller to run at its rate).
fn mpcc_step_times(_: &mut Criterion) {
    // Measured under `cargo bench` only: the tests' run of each bench (without `--bench`) has no
    // use for two more flights.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let s = paper();
    let f = flight::fly(&s, ControllerKind::Mpcc).unwrap();
    let mut ctl = s.controller(ControllerKind::Mpcc).unwrap();
    let mut times: Vec<f64> = f
        .flight
        .log
        .t
        .iter()
        .zip(&f.flight.log.states)
        .map(|(&t, x)| {
            let start = std::time::Instant::now();
            black_box(ctl.command(t, x).unwrap());
            start.elapsed().as_secs_f64()
        })
        .collect();
    let n = times.len();
    times.sort_by(f64::total_cmp);
    let us = |q: f64| 1e6 * times[((n - 1) as f64 * q) as usize];
    eprintln!(
        "mpcc step times over the paper's flight ({n} steps): median {:.1} µs, 99th percentile {:.0} µs, worst {:.0} µs (control period {:.0} µs)",
        us(0.5),
        us(0.99),
        us(1.0),
        1e6 / s.spec().rates.control_hz
    );
}

/// The native closed loop: the first 10 s of the paper's flight without the hold (1 kHz physics,
/// 500 Hz control), λ and Δ included. `make bench` turns the medians into times real time.
fn closed_loop_benches(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml")).unwrap();
    let text = text.replace("duration = 60.0\n", "duration = 10.0\n");
    let text = &text[..text.find("[[disturbances]]").unwrap()];
    let s = Scenario::from_toml(text).unwrap();
    let mut g = c.benchmark_group("closed_loop_10s");
    g.sample_size(10);
    for kind in [ControllerKind::Tracking, ControllerKind::Regulation, ControllerKind::Recovery, ControllerKind::RecoveryOptimal] {
        g.bench_function(kind.name(), |b| b.iter(|| flight::fly(&s, black_box(kind)).unwrap()));
    }
    g.finish();
    // The whole 60 s paper flight with recovery, hold included, metrics only (what a sweep
    // flies), and the same flight on the spiral 100 times longer (only its first 60 s flown):
    // the cost per step must not grow with the path.
    let mut g = c.benchmark_group("paper_flight_60s");
    g.sample_size(10);
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml")).unwrap();
    for (name, text) in [("recovery_40s_path", text.clone()), ("recovery_4000s_path", text.replace("duration = 40.0", "duration = 4000.0"))] {
        let s = Scenario::from_toml(&text).unwrap();
        let job = Job { scenario: &s, controller: ControllerKind::Recovery };
        g.bench_function(name, |b| b.iter(|| job.fly(black_box(Keep::Metrics)).unwrap()));
    }
    g.finish();
}

fn spiral(duration: f64) -> Path {
    Path::from_toml(&format!(
        "shape = \"spiral\"\nr = 1.0\nkappa = 0.05\nzeta = 0.5\nduration = {duration}\n\
         [attitude]\nroll_amp_deg = 5.0\nroll_freq = 0.8\npitch_amp_deg = 5.0\npitch_freq = 0.8\n"
    ))
    .unwrap()
}

/// Reference evaluation and a warm-started closest-point query on the paper's spiral and on
/// one 100 times longer: neither cost may depend on the length.
fn path_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("path");
    // A spline through 20,000 waypoints (a 200 s log at 100 Hz): linear in the waypoints.
    let times: Vec<f64> = (0..20_000).map(|k| k as f64 * 0.01).collect();
    let points: Vec<[f64; 3]> = times.iter().map(|t| [t.cos(), t.sin(), 0.1 * t]).collect();
    g.bench_function("spline_20000_waypoints", |b| b.iter(|| dqmr::path::Spline::new(black_box(&times), &points, None).unwrap()));
    for (name, duration) in [("40s", 40.0), ("4000s", 4000.0)] {
        let path = spiral(duration);
        let reference = Reference::new(path.clone(), TimeLaw::new(5.0, 2.0, 1.0, duration).unwrap());
        let tau = 0.6 * duration;
        g.bench_function(format!("reference_at_{name}"), |b| b.iter(|| reference.at(black_box(tau))));
        let s0 = 0.6 * duration;
        // Each query moves 1 ms of flight along the path, as a 1 kHz log would: 3 cm off the path
        // (on it, the warm-started window search), and 30 cm off (the re-acquire check runs too).
        for (label, offset) in [("closest_tracked", Vector3::new(0.02, -0.01, 0.02)), ("closest_off_path", Vector3::new(0.2, -0.1, 0.2))] {
            let mut tracker = ClosestTracker::new(1.0).unwrap();
            tracker.update(&path, &(path.position(s0) + offset));
            let mut k = 0u64;
            g.bench_function(format!("{label}_{name}"), |b| {
                b.iter(|| {
                    k += 1;
                    let s = s0 + 1e-3 * (k % 1000) as f64;
                    tracker.update(&path, black_box(&(path.position(s) + offset)))
                })
            });
        }
        // The metrics' foot points of a whole 10 s log at 1 kHz (per sample: divide by 10 000),
        // 3 cm off the path and 30 cm off (where every sample also asks the R*-tree for another
        // branch), against the causal tracker on the same log.
        for (label, offset) in [("tracked", Vector3::new(0.02, -0.01, 0.02)), ("off_path", Vector3::new(0.2, -0.1, 0.2))] {
            let t: Vec<f64> = (0..10_000).map(|k| k as f64 * 1e-3).collect();
            let points: Vec<Vector3<f64>> = t.iter().map(|&u| path.position(s0 + u) + offset).collect();
            g.bench_function(format!("foot_points_10k_{label}_{name}"), |b| b.iter(|| foot_points(&path, &t, black_box(&points), s0, 1.0)));
            g.bench_function(format!("tracker_10k_{label}_{name}"), |b| {
                b.iter(|| {
                    let mut tracker = ClosestTracker::new(1.0).unwrap();
                    black_box(&points).iter().map(|p| tracker.update(&path, p).distance).sum::<f64>()
                })
            });
        }
        let far = path.position(s0) + Vector3::new(0.3, 0.2, 1.0);
        g.bench_function(format!("closest_global_{name}"), |b| b.iter(|| path.closest_global(black_box(&far))));
        g.bench_function(format!("arc_length_{name}"), |b| b.iter(|| path.arc_length(black_box(s0))));
    }
    g.finish();
}

/// The TOPP bound on the paper's experiment (docs/topp.md): the constraint grid (925 nodes from
/// s = 3 to 40), one time-optimal profile on it, and the whole catch-up (grid and bisection).
fn topp_benches(c: &mut Criterion) {
    let s = paper();
    let law = *s.reference().time_law();
    let s0 = law.at(9.0).s;
    let topp = s.topp(s0, 40.0, None).unwrap();
    let mut g = c.benchmark_group("topp");
    g.sample_size(20);
    g.bench_function("grid_925", |b| b.iter(|| s.topp(black_box(s0), 40.0, None).unwrap()));
    g.bench_function("profile_925", |b| b.iter(|| topp.profile(black_box(0.0), 0.0).unwrap()));
    g.bench_function("catch_up_on_grid_925", |b| b.iter(|| topp.catch_up(&law, black_box(16.0), 0.0).unwrap()));
    g.bench_function("catch_up_bound", |b| b.iter(|| s.catch_up_bound(black_box(16.0), s0, 0.0, None).unwrap()));
    g.finish();
}

criterion_group!(core, benches, path_benches, controller_benches, closed_loop_benches, topp_benches, mpcc_step_times);
criterion_main!(core);
