//! The TOPP bound of a scenario (docs/topp.md): catch-up, maximum-velocity curve, time-optimal
//! profiles and the TOPP-RA sets, as dicts of numbers and numpy arrays.

use crate::errors::core_error;
use crate::scenario::PyScenario;
use dqmr::topp::{Interval, Profile, RotorMargin};
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn margin(m: Option<(f64, f64)>) -> PyResult<Option<RotorMargin>> {
    m.map(|(lo, hi)| RotorMargin::new("margin", lo, hi)).transpose().map_err(core_error)
}

fn profile_dict<'py>(py: Python<'py>, p: &Profile) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("s", PyArray1::from_slice(py, &p.s))?;
    d.set_item("s_dot", PyArray1::from_slice(py, &p.s_dot))?;
    d.set_item("s_ddot", PyArray1::from_slice(py, &p.s_ddot))?;
    d.set_item("t", PyArray1::from_slice(py, &p.t))?;
    d.set_item("duration", p.duration)?;
    Ok(d)
}

/// Intervals of ṡ² as an (N, 2) array, NaN where empty.
fn sets<'py>(py: Python<'py>, sets: &[Option<Interval>]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((sets.len(), 2), |(i, k)| sets[i].map_or(f64::NAN, |x| if k == 0 { x.lo } else { x.hi })).into_pyarray(py)
}

/// The earliest time the vehicle, at `(s, s_dot)` at time `t`, can be on the schedule with the
/// schedule's speed: `time` and `after` converged in the grid, the grid's own `grid_after`,
/// `s`, `s_dot` of the meeting, `schedule_feasible`, and the grid's time-optimal `profile`
/// there (times from `t`).
#[pyfunction]
#[pyo3(signature = (scenario, t, s, s_dot, margin = None))]
pub(crate) fn catch_up_bound<'py>(py: Python<'py>, scenario: &PyScenario, t: f64, s: f64, s_dot: f64, margin: Option<(f64, f64)>) -> PyResult<Bound<'py, PyDict>> {
    let m = self::margin(margin)?;
    let (c, after) = py.detach(|| scenario.inner.catch_up_bound(t, s, s_dot, m)).map_err(core_error)?;
    let d = PyDict::new(py);
    d.set_item("time", t + after)?;
    d.set_item("after", after)?;
    d.set_item("grid_after", c.time - t)?;
    d.set_item("s", c.s)?;
    d.set_item("s_dot", c.s_dot)?;
    d.set_item("schedule_feasible", c.schedule_feasible)?;
    d.set_item("profile", profile_dict(py, &c.profile)?)?;
    Ok(d)
}

/// The maximum-velocity curve on the scenario's grid between `s0` and `s1`: `s`, `s_dot_max`.
#[pyfunction]
#[pyo3(signature = (scenario, s0, s1, margin = None))]
pub(crate) fn max_velocity_curve<'py>(py: Python<'py>, scenario: &PyScenario, s0: f64, s1: f64, margin: Option<(f64, f64)>) -> PyResult<Bound<'py, PyDict>> {
    let topp = scenario.inner.topp(s0, s1, self::margin(margin)?).map_err(core_error)?;
    let d = PyDict::new(py);
    d.set_item("s", PyArray1::from_slice(py, topp.grid()))?;
    d.set_item("s_dot_max", PyArray1::from_vec(py, topp.max_velocity_curve().map_err(core_error)?))?;
    Ok(d)
}

/// The time-optimal profile from `(s0, s_dot0)` to `(s1, s_dot1)`: `s`, `s_dot`, `s_ddot` (per
/// interval), `t`, `duration`.
#[pyfunction]
#[pyo3(signature = (scenario, s0, s_dot0, s1, s_dot1, margin = None))]
pub(crate) fn time_optimal_profile<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    s0: f64,
    s_dot0: f64,
    s1: f64,
    s_dot1: f64,
    margin: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let topp = scenario.inner.topp(s0, s1, self::margin(margin)?).map_err(core_error)?;
    profile_dict(py, &topp.profile(s_dot0, s_dot1).map_err(core_error)?)
}

/// The TOPP-RA sets between `s0` and `s1`, in ṡ²: `controllable` to `s_dot1` at `s1` and
/// `reachable` from `s_dot0` at `s0`, each (N, 2) `[lo, hi]` (NaN where empty), and `s`.
#[pyfunction]
#[pyo3(signature = (scenario, s0, s_dot0, s1, s_dot1, margin = None))]
pub(crate) fn topp_sets<'py>(py: Python<'py>, scenario: &PyScenario, s0: f64, s_dot0: f64, s1: f64, s_dot1: f64, margin: Option<(f64, f64)>) -> PyResult<Bound<'py, PyDict>> {
    let topp = scenario.inner.topp(s0, s1, self::margin(margin)?).map_err(core_error)?;
    let (x0, x1) = (s_dot0 * s_dot0, s_dot1 * s_dot1);
    let d = PyDict::new(py);
    d.set_item("s", PyArray1::from_slice(py, topp.grid()))?;
    d.set_item("controllable", sets(py, &topp.controllable_sets(Interval { lo: x1, hi: x1 })))?;
    d.set_item("reachable", sets(py, &topp.reachable_sets(Interval { lo: x0, hi: x0 })))?;
    Ok(d)
}
