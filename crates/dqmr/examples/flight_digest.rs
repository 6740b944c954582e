//! A digest of the paper's flights, to show that a change to the core is exact: every
//! controller's flight of the paper's scenario, without and with 5 mm of sensor noise, as a
//! hash of its states, λ and Δ by the bits, and its metrics in full. Run it before and after a
//! change and compare the two outputs (`cmp`); a difference names the flight and the metric.
//! The hashes are std's `DefaultHasher`, stable within one Rust toolchain only: compare two
//! digests made with the same one.
//!
//! `cargo run --release -p dqmr --example flight_digest > digest.txt`

use dqmr::scenario::{ControllerKind, Scenario};
use std::hash::{DefaultHasher, Hash, Hasher};

fn digest(values: impl IntoIterator<Item = f64>) -> u64 {
    let mut h = DefaultHasher::new();
    values.into_iter().for_each(|v| v.to_bits().hash(&mut h));
    h.finish()
}

fn main() -> dqmr::Result<()> {
    let paper = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).expect("the bundled scenario");
    let noisy = format!("{paper}\n[sensor_noise]\nposition = 0.005\n");
    for (name, text) in [("paper", paper), ("noisy", noisy)] {
        let scenario = Scenario::from_toml(&text)?;
        for kind in ControllerKind::ALL {
            let r = scenario.fly(kind)?;
            let states = digest(r.flight.log.states.iter().flat_map(|x| {
                let v = x.to_vector();
                (0..v.len()).map(move |i| v[i])
            }));
            let (lambda, delta) = (digest(r.errors.lambda.iter().copied()), digest(r.errors.delta.iter().copied()));
            println!("{name} {}: states {states:016x} λ {lambda:016x} Δ {delta:016x}", kind.name());
            println!("{name} {}: {:?}", kind.name(), r.metrics);
        }
    }
    Ok(())
}
