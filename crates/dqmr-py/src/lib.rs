//! Python bindings of the dqmr core: thin wrappers, numpy in and out, every core error one of
//! dqmr's exceptions ([`errors`]: `ScenarioError`, `InfeasibleError`, `DivergedError`, all
//! `DqmrError` and so `ValueError`) with the core's message (which names the field). No physics
//! lives here; the [`mujoco`] module hands the core's closed loop MuJoCo's own.
//!
//! One file per class or concern: [`convert`] (Python ⇄ Rust values), [`errors`], [`vehicle`],
//! [`path`] (`Path`, `TimeLaw`, `Reference`), [`scenario`], [`controller`] (`FlightController`
//! and controllers of one's own), [`dynamics`], [`metrics`], [`bench`], [`batch`], [`episode`],
//! [`frames`], [`mujoco`], [`topp`].

use pyo3::prelude::*;

mod batch;
mod bench;
mod controller;
mod convert;
mod dynamics;
mod episode;
mod errors;
mod frames;
mod metrics;
mod mujoco;
mod path;
mod scenario;
mod topp;
mod vehicle;

/// The compiled core of dqmr.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<vehicle::PyVehicle>()?;
    m.add_class::<path::PyPath>()?;
    m.add_class::<path::PyTimeLaw>()?;
    m.add_class::<episode::PyEpisodes>()?;
    m.add_class::<path::PyReference>()?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_function(wrap_pyfunction!(bench::bench_controller, m)?)?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<mujoco::MujocoPlant>()?;
    m.add_function(wrap_pyfunction!(metrics::path_errors, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::toml_key_positions, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::scenario_schema, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::flight_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(frames::from_px4, m)?)?;
    m.add_function(wrap_pyfunction!(batch::fly_many, m)?)?;
    for f in [
        wrap_pyfunction!(topp::catch_up_bound, m)?,
        wrap_pyfunction!(topp::max_velocity_curve, m)?,
        wrap_pyfunction!(topp::time_optimal_profile, m)?,
        wrap_pyfunction!(topp::topp_sets, m)?,
    ] {
        m.add_function(f)?;
    }
    m.add_function(wrap_pyfunction!(metrics::settling_time, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::window_stats, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics::linearize, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics::linearizing_input, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics::state_derivative, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics::z_coordinates, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics::state_from_pose, m)?)?;
    m.add("GRAVITY", dqmr::vehicle::GRAVITY)?;
    m.add("PRESETS", dqmr::vehicle::PRESETS)?;
    m.add("OBSERVED", dqmr::flight::OBSERVED)?;
    m.add("STALL_S", dqmr::flight::STALL_S)?;
    m.add("ON_SCHEDULE", dqmr::metrics::ON_SCHEDULE)?;
    m.add("PARTING_FIELDS", dqmr::flight::PARTING_FIELDS)?;
    m.add("MAX_COORDINATE", dqmr::path::MAX_COORDINATE)?;
    m.add("CONTROLLERS", dqmr::scenario::ControllerKind::ALL.map(|k| k.name()))?;
    let observing: Vec<&str> = dqmr::scenario::ControllerKind::ALL.into_iter().filter(|k| k.observes()).map(|k| k.name()).collect();
    m.add("OBSERVING", observing)?;
    Ok(())
}
