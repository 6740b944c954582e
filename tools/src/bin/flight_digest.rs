//! A digest of the paper's flights, to show that a change to the core is exact: every
//! controller's flight of the paper's scenario, without and with 5 mm of sensor noise, as a
//! hash of its states, λ and Δ by the bits, and its metrics in full. Run it before and after a
//! change and compare the two outputs (`cmp`); a difference names the flight and the metric.
//! The hashes are std's `DefaultHasher`, stable within one Rust toolchain only: compare two
//! digests made with the same one.
//!
//! `cargo run --release -p dqmr-tools --bin flight_digest [SCENARIO.toml ...] > digest.txt`: the
//! paper's scenario, or each self-contained scenario named (`dqmr.Scenario.load(F).resolved_toml()`
//! resolves one that has a `base`), each also with the noise.

use dqmr::flight;
use dqmr::scenario::{ControllerKind, Scenario};
use std::hash::{DefaultHasher, Hash, Hasher};

fn digest(values: impl IntoIterator<Item = f64>) -> u64 {
    let mut h = DefaultHasher::new();
    values.into_iter().for_each(|v| v.to_bits().hash(&mut h));
    h.finish()
}

fn main() -> dqmr::Result<()> {
    let files: Vec<String> = std::env::args().skip(1).collect();
    let scenarios: Vec<(String, String)> = if files.is_empty() {
        vec![("paper".into(), std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml")).expect("the bundled scenario"))]
    } else {
        files.iter().map(|f| (f.rsplit('/').next().unwrap_or(f).trim_end_matches(".toml").to_string(), std::fs::read_to_string(f).expect("a readable scenario file"))).collect()
    };
    for (stem, text) in scenarios {
        let mut table: toml::Table = toml::from_str(&text).expect("a TOML scenario");
        let noise = table.entry("sensor_noise").or_insert_with(|| toml::Table::new().into());
        noise.as_table_mut().expect("[sensor_noise] a table").insert("position".into(), 0.005.into());
        let noisy = toml::to_string(&table).expect("a TOML table");
        for (name, text) in [(stem.clone(), text), (format!("{stem}+noise"), noisy)] {
            let scenario = Scenario::from_toml(&text)?;
            for kind in ControllerKind::ALL {
                let r = flight::fly(&scenario, kind)?;
                let states = digest(r.flight.log.states.iter().flat_map(|x| {
                    let v = x.to_vector();
                    (0..v.len()).map(move |i| v[i])
                }));
                let (lambda, delta) = (digest(r.errors.lambda.iter().copied()), digest(r.errors.delta.iter().copied()));
                println!("{name} {}: states {states:016x} λ {lambda:016x} Δ {delta:016x}", kind.name());
                println!("{name} {}: {:?}", kind.name(), r.metrics);
            }
        }
    }
    Ok(())
}
