//! `Scenario`: a validated experiment, its schedule, and its flights as dicts of numpy arrays.

use crate::controller::External;
use crate::convert::{matrix, plan_code, table, values, Arr};
use crate::errors::{core_error, ScenarioError};
use crate::metrics::metrics_dict;
use crate::mujoco;
use crate::path::{PyPath, PyTimeLaw};
use crate::vehicle::PyVehicle;
use dqmr::control::Controller;
use dqmr::dq;
use dqmr::flight::{self, FlightResult};
use dqmr::scenario::{ControllerKind, Scenario};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The JSON Schema of a scenario file (dqmr::schema), as JSON text.
#[pyfunction]
pub(crate) fn scenario_schema() -> String {
    dqmr::schema::scenario().to_string()
}

/// `(field path, line, column)` of every key in a TOML text, for errors that point at a line.
#[pyfunction]
pub(crate) fn toml_key_positions(text: &str) -> PyResult<Vec<(String, usize, usize)>> {
    dqmr::spans::key_positions(text).map_err(core_error)
}

/// A validated experiment: vehicle, path, schedule, controllers, disturbances.
#[pyclass(name = "Scenario", module = "dqmr", frozen)]
pub(crate) struct PyScenario {
    pub(crate) inner: Scenario,
}

pub(crate) fn flight_dict<'py>(py: Python<'py>, s: &Scenario, r: &FlightResult) -> PyResult<Bound<'py, PyDict>> {
    let log = &r.flight.log;
    let n = s.vehicle().n_rotors();
    let rows = log.len();
    let d = PyDict::new(py);
    d.set_item("controller", &r.controller)?;
    d.set_item("error", r.flight.outcome.as_ref().err().map(|e| e.to_string()))?;
    d.set_item("status", r.status().name())?;
    d.set_item("t", PyArray1::from_slice(py, &log.t))?;
    d.set_item("position", matrix(py, rows, 3, |i, k| log.states[i].position()[k]))?;
    d.set_item(
        "attitude",
        matrix(py, rows, 4, |i, k| {
            let q = log.states[i].attitude();
            [q.w, q.i, q.j, q.k][k]
        }),
    )?;
    d.set_item("velocity", matrix(py, rows, 3, |i, k| log.states[i].velocity_world()[k]))?;
    d.set_item("omega", matrix(py, rows, 3, |i, k| log.states[i].omega[k]))?;
    d.set_item("x", matrix(py, rows, 14, |i, k| log.states[i].to_vector()[k]))?;
    d.set_item("tau", PyArray1::from_slice(py, &log.tau))?;
    d.set_item("tau_star", PyArray1::from_slice(py, &log.tau_star))?;
    d.set_item("rho", PyArray1::from_slice(py, &log.rho))?;
    d.set_item("s_ref", PyArray1::from_vec(py, log.progress.iter().map(|p| p.s).collect()))?;
    d.set_item("s_ref_dot", PyArray1::from_vec(py, log.progress.iter().map(|p| p.ds).collect()))?;
    d.set_item("s_ref_ddot", PyArray1::from_vec(py, log.progress.iter().map(|p| p.dds).collect()))?;
    d.set_item("mu", matrix(py, rows, 6, |i, k| log.mu[i][k]))?;
    d.set_item("chart_origin", matrix(py, rows, 3, |i, k| log.chart[i].origin()[k]))?;
    d.set_item("chart_attitude", matrix(py, rows, 4, |i, k| dq::to_wxyz(log.chart[i].attitude().quaternion())[k]))?;
    d.set_item("wrench_requested", matrix(py, rows, 6, |i, k| log.requested[i].force_first()[k]))?;
    d.set_item("wrench_delivered", matrix(py, rows, 6, |i, k| log.delivered[i].force_first()[k]))?;
    d.set_item("rotor_speeds", matrix(py, rows, n, |i, k| log.speeds[i][k]))?;
    d.set_item("rotor_commands", matrix(py, rows, n, |i, k| log.commands[i][k]))?;
    d.set_item("saturated", PyArray1::from_vec(py, log.saturated.clone()))?;
    d.set_item("plan", PyArray1::from_vec(py, log.plan.iter().map(|p| plan_code(*p)).collect()))?;
    d.set_item("held", PyArray1::from_vec(py, log.held.clone()))?;
    d.set_item("s_desired", PyArray1::from_slice(py, &r.s_desired))?;
    d.set_item("s_closest", PyArray1::from_slice(py, &r.errors.s_closest))?;
    d.set_item("lambda", PyArray1::from_slice(py, &r.errors.lambda))?;
    d.set_item("delta", PyArray1::from_slice(py, &r.errors.delta))?;
    let error = r.flight.outcome.as_ref().err().map(|e| e.to_string());
    let md = metrics_dict(py, &r.metrics, error)?;
    d.set_item("metrics", md)?;
    d.set_item("seconds", r.seconds)?;
    Ok(d)
}

#[pymethods]
impl PyScenario {
    /// From the text of a scenario TOML file.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Ok(PyScenario { inner: Scenario::from_toml(text).map_err(core_error)? })
    }

    /// From a dict with the structure of a scenario file.
    #[staticmethod]
    fn from_dict(spec: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_toml_str(&table(spec, "scenario")?.to_string())
    }

    /// The scenario as TOML with every default written out: what flies.
    fn resolved_toml(&self) -> PyResult<String> {
        toml::to_string(self.inner.spec()).map_err(|e| ScenarioError::new_err(format!("scenario: {e}")))
    }

    /// Names of the controllers to fly, in order.
    #[getter]
    fn controllers(&self) -> Vec<&'static str> {
        self.inner.controllers().iter().map(|k| k.name()).collect()
    }

    /// The rotor range (lo, hi) of the TOPP bound, fractions of ω_max² (`[topp] margin`).
    #[getter]
    fn topp_margin(&self) -> (f64, f64) {
        let m = self.inner.topp_margin();
        (m.lo, m.hi)
    }

    /// μ_max in use (given or derived from the rotor limits), None without recovery.
    #[getter]
    fn mu_max(&self) -> Option<f64> {
        self.inner.mu_max()
    }

    /// Flight duration, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// Gravity, m/s².
    #[getter]
    fn gravity(&self) -> f64 {
        self.inner.spec().gravity
    }

    /// Physics step, s.
    #[getter]
    fn physics_dt(&self) -> f64 {
        self.inner.rates().physics_dt
    }

    /// Control period, s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.rates().control_dt()
    }

    /// The schedule σ(t) along the path.
    #[getter]
    fn time_law(&self) -> PyTimeLaw {
        PyTimeLaw { inner: *self.inner.reference().time_law() }
    }

    /// When the schedule reaches the path's end, s.
    #[getter]
    fn nominal_end_time(&self) -> f64 {
        self.inner.reference().time_law().end_time()
    }

    /// Start of motion t0, s.
    #[getter]
    fn t0(&self) -> f64 {
        self.inner.reference().time_law().t0()
    }

    /// The schedule σ(t): the path parameter the reference asks for at each time in `t`.
    fn s_desired<'py>(&self, py: Python<'py>, t: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let law = self.inner.reference().time_law();
        Ok(PyArray1::from_vec(py, values("t", &t)?.iter().map(|t| law.at(*t).s).collect()))
    }

    /// Hold windows [(start, end)], s.
    #[getter]
    fn hold_windows(&self) -> Vec<(f64, f64)> {
        self.inner.hold_windows()
    }

    /// The hold that ends last, (start, end) s, the one a flight is released from; None
    /// without a hold.
    #[getter]
    fn last_hold(&self) -> Option<(f64, f64)> {
        self.inner.last_hold()
    }

    /// From when the metrics count "after the release", s: the last hold's end, or t0 where
    /// nothing is held.
    #[getter]
    fn after_release(&self) -> f64 {
        self.inner.after_release()
    }

    /// The start, as [position (3), attitude wxyz (4)].
    fn initial_pose<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let x = self.inner.initial_state();
        let (p, q) = (x.position(), x.attitude());
        PyArray1::from_vec(py, vec![p.x, p.y, p.z, q.w, q.i, q.j, q.k])
    }

    /// The scenario's path.
    #[getter]
    fn path(&self) -> PyPath {
        PyPath { inner: self.inner.reference().path().clone() }
    }

    /// The scenario's vehicle.
    #[getter]
    fn vehicle(&self) -> PyVehicle {
        PyVehicle { inner: self.inner.vehicle().clone() }
    }

    /// Flies one controller, by name or an object of one's own with `command(t, x)` (see
    /// `External`), on the native plant, or on `plant` (a `MujocoPlant`); the log as numpy
    /// arrays, `metrics`, and `error` (None, or why the flight stopped: the log then ends there).
    #[pyo3(signature = (controller, plant = None))]
    fn fly<'py>(&self, py: Python<'py>, controller: &Bound<'py, PyAny>, plant: Option<PyRefMut<'py, mujoco::MujocoPlant>>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner;
        let (name, mut builtin, mut external) = match controller.extract::<&str>() {
            Ok(name) => {
                let kind = ControllerKind::from_name(name).map_err(core_error)?;
                (kind.name().to_string(), Some(s.controller(kind).map_err(core_error)?), None)
            }
            Err(_) => (External::name_of(controller)?, None, Some(External::new(controller, s)?)),
        };
        let own: &mut dyn Controller = match (&mut builtin, &mut external) {
            (Some(c), _) => c.as_mut(),
            (None, e) => e.as_mut().expect("a controller of one's own"),
        };
        let result = match plant {
            // MuJoCo's buffers stay with this thread, so the GIL stays held.
            Some(mut p) => {
                if !p.is_for(s.vehicle(), s.spec().gravity) {
                    return Err(ScenarioError::new_err("plant: built for another vehicle or gravity than the scenario's"));
                }
                let dt = s.rates().physics_dt;
                if (p.timestep - dt).abs() > 1e-12 * dt {
                    return Err(ScenarioError::new_err(format!("plant timestep = {} s: expected the scenario's physics step, {dt} s", p.timestep)));
                }
                let hover = s.vehicle().hover_speeds_with_gravity(s.spec().gravity).map_err(core_error)?;
                p.reset(&s.initial_state(), &hover);
                flight::fly_keeping(s, &name, own, &mut *p, flight::Keep::Full)
            }
            // A controller of the core flies without the GIL; one in Python takes it each step.
            None => py.detach(|| flight::fly_with(s, &name, own)),
        };
        // Ctrl-C in a controller of one's own stops its flight, then whatever flies it.
        if let Some(interrupt) = external.as_mut().and_then(External::interrupt) {
            return Err(interrupt);
        }
        flight_dict(py, s, &result.map_err(core_error)?)
    }
}
