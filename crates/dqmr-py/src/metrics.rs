//! The paper's metrics of any log: path errors, every metric of a flight, settling times and
//! window statistics.

use crate::convert::{points, quaternions, values, Arr, Arr2, Values, PLANS};
use crate::errors::{core_error, ScenarioError};
use crate::path::PyPath;
use crate::scenario::PyScenario;
use dqmr::dynamics::State;
use dqmr::metrics;
use dqmr::vehicle::RotorVector;
use nalgebra::{UnitQuaternion, Vector3};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// λ (34) and Δ (35) of positions (N, 3) at times t (N) against the scheduled parameters
/// s_desired (N):
/// dict of `lambda`, `delta`, `s_closest` and `jumps` (samples where the foot point moves to
/// another branch).
#[pyfunction]
#[pyo3(signature = (path, t, positions, s_desired, window = 1.0))]
pub(crate) fn path_errors<'py>(py: Python<'py>, path: &PyPath, t: Arr<'py>, positions: Arr2<'py>, s_desired: Arr<'py>, window: f64) -> PyResult<Bound<'py, PyDict>> {
    let pts = points("positions", &positions)?;
    let s_d = values("s_desired", &s_desired)?;
    let e = metrics::path_errors(&path.inner, &values("t", &t)?, &pts, &s_d, window).map_err(core_error)?;
    let d = PyDict::new(py);
    d.set_item("lambda", PyArray1::from_vec(py, e.lambda))?;
    d.set_item("delta", PyArray1::from_vec(py, e.delta))?;
    d.set_item("s_closest", PyArray1::from_vec(py, e.s_closest))?;
    d.set_item("jumps", PyArray1::from_vec(py, e.jumps.iter().map(|&k| k as i64).collect()))?;
    Ok(d)
}

/// Every metric of `Scenario.fly` for a log that came from anywhere: times `t` (s), world
/// `positions` (N, 3, m), and optionally world `velocities` (N, 3, m/s: the catch-up bound),
/// `rotor_speeds` (N, n, rad/s: thrust and speed extremes), `saturated` (N booleans) and `plan`
/// (N codes of the governor's plan, the logs' column: `beyond_margin_s`, `below_pace_s`) and
/// `attitudes` (N, 4 unit quaternions w x y z, body to world: the attitude errors; identity where
/// not given); a dict of `metrics`, `lambda`, `delta`, `s_closest`, `s_desired`.
#[pyfunction]
#[pyo3(signature = (scenario, t, positions, velocities = None, rotor_speeds = None, saturated = None, plan = None, attitudes = None))]
#[allow(clippy::too_many_arguments)] // the Python signature's keywords, each optional
pub(crate) fn flight_metrics<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    t: Arr<'py>,
    positions: Arr2<'py>,
    velocities: Option<Arr2<'py>>,
    rotor_speeds: Option<Arr2<'py>>,
    saturated: Option<Vec<bool>>,
    plan: Option<Vec<u8>>,
    attitudes: Option<Arr2<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &scenario.inner;
    let t = values("t", &t)?.to_vec();
    let n = t.len();
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(ScenarioError::new_err(format!("t[{}] = {}: expected times in order (t[{i}] = {})", i + 1, t[i + 1], t[i])));
    }
    let rows = |field: &str, len: usize| -> PyResult<()> {
        if len != n {
            return Err(ScenarioError::new_err(format!("{field}: expected {n} rows, one per time, got {len}")));
        }
        Ok(())
    };
    let p = points("positions", &positions)?;
    rows("positions", p.len())?;
    let v = match &velocities {
        Some(v) => points("velocities", v)?,
        None => vec![Vector3::repeat(f64::NAN); n],
    };
    rows("velocities", v.len())?;
    let q = match &attitudes {
        Some(q) => quaternions("attitudes", q)?,
        None => vec![UnitQuaternion::identity(); n],
    };
    rows("attitudes", q.len())?;
    let mut log = dqmr::sim::Log { t, ..Default::default() };
    log.states = p.iter().zip(&v).zip(&q).map(|((p, v), q)| State::from_pose(p, q, Vector3::zeros(), *v)).collect();
    if let Some(w) = &rotor_speeds {
        let w = w.as_array();
        let rotors = s.vehicle().n_rotors();
        if w.ncols() != rotors {
            return Err(ScenarioError::new_err(format!("rotor_speeds: expected {rotors} columns, one per rotor, got {}", w.ncols())));
        }
        rows("rotor_speeds", w.nrows())?;
        log.speeds = w.rows().into_iter().map(|r| RotorVector::from_fn(|i, _| r.get(i).copied().unwrap_or(0.0))).collect();
    }
    if let Some(sat) = saturated {
        rows("saturated", sat.len())?;
        log.saturated = sat;
    }
    if let Some(plan) = plan {
        rows("plan", plan.len())?;
        log.plan = plan
            .iter()
            .enumerate()
            .map(|(i, &code)| {
                PLANS
                    .get(code as usize)
                    .copied()
                    .ok_or_else(|| ScenarioError::new_err(format!("plan[{i}] = {code}: expected 0 (within the margin), 1 (beyond it) or 2 (below the pace)")))
            })
            .collect::<PyResult<_>>()?;
    }
    let (s_desired, errors, m) = dqmr::flight::measure(s, &log).map_err(core_error)?;
    let d = PyDict::new(py);
    d.set_item("metrics", metrics_dict(py, &m, None)?)?;
    d.set_item("lambda", PyArray1::from_vec(py, errors.lambda))?;
    d.set_item("delta", PyArray1::from_vec(py, errors.delta))?;
    d.set_item("s_closest", PyArray1::from_vec(py, errors.s_closest))?;
    d.set_item("s_desired", PyArray1::from_vec(py, s_desired))?;
    Ok(d)
}

fn same_length<'a>(t: &'a Arr, x: &'a Arr) -> PyResult<(Values<'a>, Values<'a>)> {
    let (t, x) = (values("t", t)?, values("x", x)?);
    if t.len() != x.len() {
        return Err(ScenarioError::new_err(format!("x: expected {} values, one per time, got {}", t.len(), x.len())));
    }
    Ok((t, x))
}

/// First time at or after `after` from which |x| stays below `threshold`; None if never.
#[pyfunction]
#[pyo3(signature = (t, x, threshold, after = 0.0))]
pub(crate) fn settling_time(t: Arr<'_>, x: Arr<'_>, threshold: f64, after: f64) -> PyResult<Option<f64>> {
    let (t, x) = same_length(&t, &x)?;
    Ok(metrics::settling_time(&t, &x, threshold, after))
}

/// dict of rms, max_abs, mean and samples of x over from <= t <= to; None if empty.
#[pyfunction]
pub(crate) fn window_stats<'py>(py: Python<'py>, t: Arr<'py>, x: Arr<'py>, from: f64, to: f64) -> PyResult<Option<Bound<'py, PyDict>>> {
    let (t, x) = same_length(&t, &x)?;
    metrics::window_stats(&t, &x, from, to)
        .map(|s| {
            let d = PyDict::new(py);
            d.set_item("rms", s.rms)?;
            d.set_item("max_abs", s.max_abs)?;
            d.set_item("mean", s.mean)?;
            d.set_item("samples", s.samples)?;
            Ok(d)
        })
        .transpose()
}

pub(crate) fn metrics_dict<'py>(py: Python<'py>, m: &dqmr::metrics::FlightMetrics, error: Option<String>) -> PyResult<Bound<'py, PyDict>> {
    let md = pythonize::pythonize(py, m)?.cast_into::<PyDict>()?;
    md.set_item("error", error)?;
    Ok(md)
}
