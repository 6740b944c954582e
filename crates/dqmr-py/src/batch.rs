//! `fly_many`: a batch of flights on a thread pool with the GIL released (`dqmr::flight::batch`).

use crate::errors::{core_error, ScenarioError};
use crate::metrics::metrics_dict;
use crate::scenario::{flight_dict, PyScenario};
use dqmr::flight::{self, Job, Keep};
use dqmr::scenario::ControllerKind;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyString};

/// `keep`: "metrics", "full", or n (every n-th row).
fn keep_of(keep: &Bound<'_, PyAny>) -> PyResult<Keep> {
    let expected =
        || ScenarioError::new_err(format!("keep = {}: expected 'metrics', 'full' or a row step n >= 1 (every n-th row)", keep.repr().map_or("?".into(), |r| r.to_string())));
    if keep.is_instance_of::<PyString>() {
        return match keep.extract::<&str>()? {
            "metrics" => Ok(Keep::Metrics),
            "full" => Ok(Keep::Full),
            _ => Err(expected()),
        };
    }
    // A bool is an int to Python, and no row step.
    match (keep.is_instance_of::<PyInt>() && !keep.is_instance_of::<PyBool>()).then(|| keep.extract::<usize>()) {
        Some(Ok(n)) if n >= 1 => Ok(Keep::Every(n)),
        _ => Err(expected()),
    }
}

/// Flies `controllers[i]` (a name) on `scenarios[i]` for every i, natively, on `threads` threads
/// (0: one per core) without the GIL; one dict per flight in order: `controller`, `error` and
/// `metrics` (None where the flight could not start), `seconds` (its wall-clock time), with the log's arrays as `Scenario.fly`
/// gives them unless `keep` is "metrics".
#[pyfunction]
#[pyo3(signature = (scenarios, controllers, keep, threads = 0))]
pub(crate) fn fly_many<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, PyScenario>>,
    controllers: Vec<String>,
    keep: &Bound<'py, PyAny>,
    threads: usize,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    if controllers.len() != scenarios.len() {
        return Err(ScenarioError::new_err(format!("controllers: {} names for {} scenarios: expected one per scenario", controllers.len(), scenarios.len())));
    }
    let keep = keep_of(keep)?;
    let jobs = scenarios
        .iter()
        .zip(&controllers)
        .enumerate()
        .map(|(i, (s, c))| {
            let controller = ControllerKind::from_name(c).map_err(|e| ScenarioError::new_err(format!("controllers[{i}]: {e}")))?;
            Ok(Job { scenario: &s.inner, controller })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let pool = dqmr::pool::shared_pool(threads).map_err(core_error)?;
    let flights = py.detach(|| flight::fly_many(&jobs, keep, &pool));
    flights
        .iter()
        .zip(&jobs)
        .map(|(flight, job)| match flight {
            Ok(r) if keep != Keep::Metrics => flight_dict(py, job.scenario, r),
            Ok(r) => {
                let d = PyDict::new(py);
                let error = r.flight.outcome.as_ref().err().map(|e| e.to_string());
                d.set_item("controller", &r.controller)?;
                d.set_item("error", error.clone())?;
                d.set_item("status", r.status().name())?;
                d.set_item("metrics", metrics_dict(py, &r.metrics, error)?)?;
                d.set_item("seconds", r.seconds)?;
                Ok(d)
            }
            Err(e) => {
                let d = PyDict::new(py);
                d.set_item("controller", job.controller.name())?;
                d.set_item("error", e.to_string())?;
                // Not flown: a request the vehicle cannot serve, or another refusal.
                d.set_item("status", if matches!(e, dqmr::Error::Infeasible(_)) { "infeasible" } else { "error" })?;
                d.set_item("metrics", py.None())?;
                d.set_item("seconds", 0.0)?;
                Ok(d)
            }
        })
        .collect()
}
