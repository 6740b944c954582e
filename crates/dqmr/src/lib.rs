//! # dqmr
//!
//! Dual-quaternion modelling, feedback linearization and maneuver regulation of fully actuated
//! multirotors, after "Dual Quaternion Delay Compensating Maneuver Regulation for Fully Actuated
//! UAVs". Equation numbers in these docs are the paper's; `docs/` in the repository records
//! where the paper is read differently and why, with the measurements.
//!
//! - [`dq`]: quaternion and dual-quaternion algebra (sec. 2).
//! - [`vehicle`]: tilted multirotors, allocation matrix, presets, feasibility.
//! - [`allocation`]: wrench to rotor speeds under the rotor limits.
//! - [`motor`]: first-order motor lag.
//! - [`dynamics`]: the rigid-body model (11)–(13) and its RK4 integration.
//! - [`outputs`]: the paper's outputs y (18) and coordinates z = [y; ẏ].
//! - [`jet`]: a value and its first three derivatives along a parameter.
//! - [`linearize`]: E(x), D(x) and the linearizing input (20) + (25).
//! - [`chart`]: the outputs read relative to an anchor frame, re-anchored so every attitude flies.
//! - [`path`]: geometries, attitude profiles, arc length, closest point.
//! - [`mod@reference`]: time law and the desired trajectory z_d, μ_d.
//! - [`metrics`]: λ (34), Δ (35) and report statistics.
//! - [`control`]: the PD law on the linearized outputs and the controllers built on it.
//! - [`disturbance`]: holds, wind, gusts, turbulence, pulses and sensor noise.
//! - [`sim`]: the closed loop over a plant, and its log.
//! - [`frames`]: PX4's NED/FRD frames and dqmr's ENU/FLU.
//! - [`scenario`]: a whole experiment from one TOML file, and the parts it builds.
//! - [`flight`]: a scenario's parts flown and measured: whole, stepped from outside, or many at once.
//! - [`pool`]: the thread pools batches run on.
//! - [`topp`]: time-optimal path parameterization (TOPP-RA) and the catch-up bound.
#![warn(missing_docs)]

pub mod allocation;
pub mod chart;
pub mod control;
pub mod disturbance;
pub mod dq;
pub mod dynamics;
pub mod error;
pub mod estimator;
pub mod flight;
pub mod frames;
pub mod jet;
pub mod linearize;
pub mod metrics;
pub mod motor;
pub mod outputs;
pub mod path;
pub mod pool;
mod recent;
pub mod reference;
pub mod scenario;
pub mod schema;
pub mod sim;
pub mod spans;
pub mod topp;
pub mod vehicle;

pub use error::{Error, Result};
pub use vehicle::{Vehicle, VehicleSpec, Wrench};
