//! What one flight costs: flies a scenario `N` times with one controller, metrics only (what a
//! sweep flies), and prints the wall time per flight.
//!
//! `cargo run --release -p dqmr --example flight_cost -- [N] [CONTROLLER] [SCENARIO.toml]`
//! (defaults: 10, recovery, the paper's scenario). Its instructions per flight, which a busy
//! or shared machine does not disturb, are the count of two flights less that of one
//! (BENCHMARKS.md, "Measuring"):
//! `valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/flight_cost 2 recovery`.

use dqmr::batch::Job;
use dqmr::scenario::{ControllerKind, Keep, Scenario};
use std::time::Instant;

fn main() -> dqmr::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(10, |a| a.parse().expect("N: a number of flights"));
    let kind = ControllerKind::from_name(&args.next().unwrap_or_else(|| "recovery".into()))?;
    let path = args.next().unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml").into());
    let scenario = Scenario::from_toml(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}")))?;
    let job = Job { scenario: &scenario, controller: kind };
    let start = Instant::now();
    for _ in 0..n {
        std::hint::black_box(job.fly(Keep::Metrics)?);
    }
    let per_flight = start.elapsed().as_secs_f64() / n.max(1) as f64;
    println!("{} on {path}: {:.2} ms a flight ({:.0}× real time)", kind.name(), per_flight * 1e3, scenario.duration() / per_flight);
    Ok(())
}
