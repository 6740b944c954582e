//! The core's integration tests, one binary (one link instead of one a file): each module tests
//! one concept through the public API. flat_memory.rs stays a binary of its own, its global
//! allocator counting every allocation of its process.

mod batch;
mod episode;
mod frames;
mod long_paths;
mod metrics_in_flight;
mod metrics_synthetic;
mod mpcc;
mod paper;
mod pid;
mod recovery;
mod regulation;
mod scenario_format;
mod se3;

/// The bundled paper scenario's text with its controllers set to `controllers` (TOML, e.g.
/// `["se3"]`).
fn paper_flying(controllers: &str) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap();
    let start = text.find("\ncontrollers = [").expect("the paper lists its controllers") + 1;
    let end = start + text[start..].find('\n').unwrap();
    format!("{}controllers = {controllers}{}", &text[..start], &text[end..])
}
