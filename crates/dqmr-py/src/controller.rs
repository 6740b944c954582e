//! Controllers across the boundary: one of one's own in Python flown by the core (`External`),
//! and one of the core's stepped by an outside plant (`FlightController`).

use crate::convert::{state, Arr, Floats};
use crate::episode;
use crate::errors::{core_error, ScenarioError};
use crate::scenario::PyScenario;
use dqmr::control::{Command, Controller, Output, Tail};
use dqmr::dq;
use dqmr::dynamics::State;
use dqmr::scenario::{ControllerKind, Scenario};
use numpy::PyArray1;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A controller of one's own in Python: an object whose `command(t, x)` returns rotor speeds
/// (an array), or a dict with one of `speeds`, `wrench` (`[f; τ]`, body frame), `thrust_rates`
/// (`[T, ω_d]`, body frame) or `mu` (the linearizing input in the world frame's outputs); dqmr's [`Tail`] completes it. An exception
/// in it stops the flight with its message, the log kept; a KeyboardInterrupt (or any other
/// BaseException that is no Exception) stops it too, and is raised again once it has stopped
/// ([`External::interrupt`]).
pub(crate) struct External {
    object: Py<PyAny>,
    tail: Tail,
    n: usize,
    interrupt: Option<PyErr>,
}

impl External {
    pub(crate) fn new(object: &Bound<'_, PyAny>, s: &Scenario) -> PyResult<Self> {
        if !object.hasattr("command")? {
            return Err(ScenarioError::new_err(format!(
                "controller = {}: expected a controller name ({}) or an object with command(t, x)",
                object.repr()?,
                ControllerKind::ALL.map(|k| k.name()).join(", ")
            )));
        }
        Ok(External { object: object.clone().unbind(), tail: s.tail(), n: s.vehicle().n_rotors(), interrupt: None })
    }

    /// The KeyboardInterrupt (or SystemExit, ...) that stopped the flight, to raise again.
    pub(crate) fn interrupt(&mut self) -> Option<PyErr> {
        self.interrupt.take()
    }

    /// The object's `name`, or its class's; a `name` that is not a str is refused.
    pub(crate) fn name_of(object: &Bound<'_, PyAny>) -> PyResult<String> {
        match object.getattr("name") {
            Ok(name) => name.extract().map_err(|_| {
                ScenarioError::new_err(format!(
                    "controller {}: name = {}: expected a str",
                    object.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
                    name.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                ))
            }),
            Err(_) => object.get_type().name()?.extract(),
        }
    }

    fn output(&self, result: &Bound<'_, PyAny>) -> PyResult<Output> {
        let vector = |field: &str, v: &Bound<'_, PyAny>, len: usize| -> PyResult<Vec<f64>> {
            let a: Floats<'_, numpy::Ix1> = v.extract().map_err(|e: PyErr| ScenarioError::new_err(format!("command(t, x)['{field}']: {}", e.value(v.py()))))?;
            // Any layout (a column of a 2-D array is a strided view): read element by element.
            let a: Vec<f64> = a.as_array().iter().copied().collect();
            if a.len() != len {
                return Err(ScenarioError::new_err(format!("command(t, x)['{field}']: expected {len} numbers, got {}", a.len())));
            }
            Ok(a)
        };
        let (key, value) = match result.cast::<PyDict>() {
            Err(_) => ("speeds".to_string(), result.clone()),
            Ok(d) => {
                let keys: Vec<String> = d.keys().iter().map(|k| k.repr().map_or_else(|_| "?".into(), |r| r.to_string())).collect();
                match d.keys().extract::<Vec<String>>().ok().as_deref() {
                    Some([k]) if episode::Action::NAMES.contains(&k.as_str()) => (k.clone(), d.get_item(k)?.expect("a key of d")),
                    _ => {
                        return Err(ScenarioError::new_err(format!(
                            "command(t, x) = dict with keys [{}]: expected one key, {}, or an array of rotor speeds",
                            keys.join(", "),
                            episode::Action::expected()
                        )))
                    }
                }
            }
        };
        let action = episode::Action::of(&key)?;
        Ok(action.output(&vector(&key, &value, action.width(self.n))?))
    }
}

impl Controller for External {
    fn command(&mut self, t: f64, x: &State) -> dqmr::error::Result<Command> {
        let output = Python::attach(|py| {
            let state = PyArray1::from_slice(py, x.to_vector().as_slice());
            let result = self.object.bind(py).call_method1("command", (t, state))?;
            self.output(&result)
        });
        let output = output.map_err(|e| {
            let message = format!("the controller's command(t, x) raised {e}");
            if !Python::attach(|py| e.is_instance_of::<PyException>(py)) {
                self.interrupt = Some(e);
            }
            dqmr::error::Error::Infeasible(message)
        })?;
        self.tail.command(t, x, output)
    }
}

/// One of a scenario's controllers, to be stepped by an outside plant (the MuJoCo backend):
/// the same Rust controller the native simulator flies.
#[pyclass(name = "FlightController", module = "dqmr")]
pub(crate) struct PyController {
    pub(crate) inner: Box<dyn dqmr::control::Controller>,
    n: usize,
}

#[pymethods]
impl PyController {
    #[new]
    fn new(scenario: &PyScenario, controller: &str) -> PyResult<Self> {
        let kind = ControllerKind::from_name(controller).map_err(core_error)?;
        Ok(PyController { inner: scenario.inner.controller(kind).map_err(core_error)?, n: scenario.inner.vehicle().n_rotors() })
    }

    /// The command for state x = [q_r, q_d, ω, v] at time t: a dict of `speeds` (rad/s), `mu`
    /// (read in the chart `chart_origin`, `chart_attitude` [w, x, y, z]), `tau` (reference time
    /// used), `tau_star`, `rho`, the reference's path parameter `s_ref` and its rate `s_ref_dot`,
    /// `saturated`, and the wrenches `requested` and `delivered` ([f; τ]).
    fn command<'py>(&mut self, py: Python<'py>, t: f64, x: Arr<'py>) -> PyResult<Bound<'py, PyDict>> {
        let x = state(&x)?;
        let c = self.inner.command(t, &x).map_err(core_error)?;
        let d = PyDict::new(py);
        d.set_item("speeds", PyArray1::from_slice(py, &c.speeds.as_slice()[..self.n]))?;
        d.set_item("mu", PyArray1::from_slice(py, c.mu.as_slice()))?;
        d.set_item("chart_origin", PyArray1::from_slice(py, c.chart.origin().as_slice()))?;
        d.set_item("chart_attitude", PyArray1::from_slice(py, dq::to_wxyz(c.chart.attitude().quaternion()).as_slice()))?;
        d.set_item("tau", c.tau)?;
        d.set_item("tau_star", c.tau_star)?;
        d.set_item("rho", c.rho)?;
        d.set_item("s_ref", c.progress.s)?;
        d.set_item("s_ref_dot", c.progress.ds)?;
        d.set_item("saturated", c.allocation.saturated)?;
        d.set_item("requested", PyArray1::from_slice(py, c.allocation.requested.force_first().as_slice()))?;
        d.set_item("delivered", PyArray1::from_slice(py, c.allocation.delivered.force_first().as_slice()))?;
        Ok(d)
    }
}
