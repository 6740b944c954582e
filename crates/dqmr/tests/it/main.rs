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
