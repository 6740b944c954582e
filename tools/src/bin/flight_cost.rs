//! What one flight costs: flies a scenario `N` times with one controller, metrics only (what a
//! sweep flies), and prints the wall time per flight and its ratio to the RK4 baseline of
//! `make bench` (one step of the bare rigid body) timed in the same process, before and after
//! the flights. On a machine whose speed changed 2.5-fold within an hour the ratio moved by
//! ±10% (BENCHMARKS.md, "Measuring").
//!
//! `cargo run --release -p dqmr-tools --bin flight_cost -- [N] [CONTROLLER] [SCENARIO.toml]`
//! (defaults: 10, recovery, the paper's scenario). Its instructions per flight, which a busy
//! or shared machine does not disturb, are the count of two flights less that of one
//! (BENCHMARKS.md, "Measuring"):
//! `valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/flight_cost 2 recovery`.

use dqmr::dynamics::{RigidBody, State};
use dqmr::flight::Job;
use dqmr::flight::Keep;
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::Wrench;
use nalgebra::{UnitQuaternion, Vector3};
use std::hint::black_box;
use std::time::Instant;

/// Seconds per step of the bench's `step/baseline_rigid_body_rk4`, the fastest of five short runs
/// (the same in both of callgrind's runs, so the count of two flights less one leaves it out).
fn baseline(body: &RigidBody) -> f64 {
    let x = State::from_pose(&Vector3::new(0.4, -0.2, 1.0), &UnitQuaternion::from_euler_angles(0.08, -0.05, 0.6), Vector3::new(0.2, -0.1, 0.3), Vector3::new(0.5, 0.2, -0.1));
    let wrench = Wrench { force: Vector3::new(1.0, -0.5, 34.0), torque: Vector3::new(0.02, -0.01, 0.05) };
    let steps = 10_000;
    (0..5)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..steps {
                black_box(body.rk4_step(black_box(&x), 1e-3, |_| wrench));
            }
            start.elapsed().as_secs_f64() / steps as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() -> dqmr::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(10, |a| a.parse().expect("N: a number of flights"));
    let kind = ControllerKind::from_name(&args.next().unwrap_or_else(|| "recovery".into()))?;
    let path = args.next().unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml").into());
    let scenario = Scenario::from_toml(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}")))?;
    let job = Job { scenario: &scenario, controller: kind };
    let body = RigidBody::of(scenario.vehicle(), scenario.spec().gravity);
    let baseline_before = baseline(&body);
    let start = Instant::now();
    for _ in 0..n {
        black_box(job.fly(Keep::Metrics)?);
    }
    let per_flight = start.elapsed().as_secs_f64() / n.max(1) as f64;
    let baseline_step = 0.5 * (baseline_before + baseline(&body));
    println!(
        "{} on {path}: {:.2} ms a flight ({:.0}× real time), {:.0} baseline steps ({:.3} µs each)",
        kind.name(),
        per_flight * 1e3,
        scenario.duration() / per_flight,
        per_flight / baseline_step,
        baseline_step * 1e6
    );
    Ok(())
}
