//! `Path`, `TimeLaw` and `Reference`: the geometry, its schedule, and the two flown together.

use crate::convert::{matrix, points, quaternions, table, values, Arr, Arr2, VectorPair};
use crate::errors::{core_error, ScenarioError};
use dqmr::path::{ClosestTracker, Path, PathSpec};
use dqmr::reference::{Reference, TimeLaw};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A path: geometry α(s) and attitude profile over s ∈ [0, duration]. Vectorized in s.
#[pyclass(name = "Path", module = "dqmr", frozen)]
pub(crate) struct PyPath {
    pub(crate) inner: Path,
}

#[pymethods]
impl PyPath {
    /// From a dict with the keys of a `[path]` table (see docs/paths.md).
    #[staticmethod]
    fn from_dict(spec: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_toml_str(&table(spec, "path")?.to_string())
    }

    /// From the text of a `[path]` table.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        let spec: PathSpec = toml::from_str(text).map_err(|e| ScenarioError::new_err(format!("path: {e}")))?;
        Ok(PyPath { inner: spec.build().map_err(core_error)? })
    }

    /// End of the parameter range (seconds of nominal flight).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// Total arc length, m.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length()
    }

    /// α(s), (N, 3).
    fn position<'py>(&self, py: Python<'py>, s: Arr<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = values("s", &s)?;
        Ok(matrix(py, s.len(), 3, |i, k| self.inner.position(s[i])[k]))
    }

    /// α and its first three derivatives in s, (N, 4, 3).
    fn position_derivatives<'py>(&self, py: Python<'py>, s: Arr<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let s = values("s", &s)?;
        let jets: Vec<_> = s.iter().map(|&u| self.inner.position_jet(u)).collect();
        Ok(Array3::from_shape_fn((s.len(), 4, 3), |(i, d, k)| [jets[i].value, jets[i].d1, jets[i].d2, jets[i].d3][d][k]).into_pyarray(py))
    }

    /// Attitude [w, x, y, z] (body to world, w >= 0), (N, 4).
    fn attitude<'py>(&self, py: Python<'py>, s: Arr<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = values("s", &s)?;
        let q: Vec<_> = s.iter().map(|&u| *self.inner.attitude(u).quaternion()).collect();
        Ok(matrix(py, s.len(), 4, |i, k| [q[i].w, q[i].i, q[i].j, q[i].k][k]))
    }

    /// The attitude-profile error in degrees, (N,): the angle between each of `attitudes` (N, 4
    /// unit quaternions w x y z, body to world) and the path's attitude at `s` (N,), the
    /// foot points' parameters of a flight (`s_closest`).
    fn attitude_error_deg<'py>(&self, py: Python<'py>, s: Arr<'py>, attitudes: Arr2<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = values("s", &s)?;
        let q = quaternions("attitudes", &attitudes)?;
        if q.len() != s.len() {
            return Err(ScenarioError::new_err(format!("attitudes: expected one per s ({}), got {}", s.len(), q.len())));
        }
        Ok(PyArray1::from_vec(py, s.iter().zip(&q).map(|(&u, q)| self.inner.attitude_error(u, q).to_degrees()).collect()))
    }

    /// y_d(s) = [vec q_r; vec q_d] and its first three derivatives in s, (N, 4, 6).
    fn output_derivatives<'py>(&self, py: Python<'py>, s: Arr<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let s = values("s", &s)?;
        let jets: Vec<_> = s.iter().map(|&u| self.inner.output_jet(u)).collect();
        Ok(Array3::from_shape_fn((s.len(), 4, 6), |(i, d, k)| [jets[i].value, jets[i].d1, jets[i].d2, jets[i].d3][d][k]).into_pyarray(py))
    }

    /// Arc length L(s) from s = 0, m.
    fn arc_length<'py>(&self, py: Python<'py>, s: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = values("s", &s)?;
        Ok(PyArray1::from_vec(py, s.iter().map(|&u| self.inner.arc_length(u)).collect()))
    }

    /// L⁻¹(l), clamped to [0, duration].
    fn parameter_at_length<'py>(&self, py: Python<'py>, l: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let l = values("l", &l)?;
        Ok(PyArray1::from_vec(py, l.iter().map(|&x| self.inner.parameter_at_length(x)).collect()))
    }

    /// Foot points of a sequence of points (N, 3), followed continuously (a window of `window`
    /// units of s around the previous one; global search for the first). Returns (s, distance).
    #[pyo3(signature = (points, window = 1.0))]
    fn closest<'py>(&self, py: Python<'py>, points: Arr2<'py>, window: f64) -> PyResult<VectorPair<'py>> {
        let pts = self::points("points", &points)?;
        let mut tracker = ClosestTracker::new(window).map_err(core_error)?;
        let c: Vec<_> = pts.iter().map(|p| tracker.update(&self.inner, p)).collect();
        Ok((PyArray1::from_vec(py, c.iter().map(|c| c.s).collect()), PyArray1::from_vec(py, c.iter().map(|c| c.distance).collect())))
    }

    /// Foot points of each point (N, 3) over the whole path, independently. Returns (s, distance).
    fn closest_global<'py>(&self, py: Python<'py>, points: Arr2<'py>) -> PyResult<VectorPair<'py>> {
        let pts = self::points("points", &points)?;
        let c: Vec<_> = pts.iter().map(|p| self.inner.closest_global(p)).collect();
        Ok((PyArray1::from_vec(py, c.iter().map(|c| c.s).collect()), PyArray1::from_vec(py, c.iter().map(|c| c.distance).collect())))
    }
}

/// The schedule s = σ(t): hover until t0, ramp for `ramp` s to `speed`, cruise, ramp down, hold.
#[pyclass(name = "TimeLaw", module = "dqmr", frozen)]
pub(crate) struct PyTimeLaw {
    pub(crate) inner: TimeLaw,
}

#[pymethods]
impl PyTimeLaw {
    #[new]
    #[pyo3(signature = (t0, ramp, speed, s_end))]
    fn new(t0: f64, ramp: f64, speed: f64, s_end: f64) -> PyResult<Self> {
        Ok(PyTimeLaw { inner: TimeLaw::new(t0, ramp, speed, s_end).map_err(core_error)? })
    }

    /// When the path's end is reached, s.
    #[getter]
    fn end_time(&self) -> f64 {
        self.inner.end_time()
    }

    /// [σ, σ', σ''] at each time, (N, 3).
    fn at<'py>(&self, py: Python<'py>, t: Arr<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = values("t", &t)?;
        let v: Vec<_> = t.iter().map(|&u| self.inner.at(u)).collect();
        Ok(matrix(py, t.len(), 3, |i, k| [v[i].s, v[i].ds, v[i].dds][k]))
    }
}

/// A path flown on a time law: z_d(τ), μ_d(τ) and the jerk y⃛_d(τ).
#[pyclass(name = "Reference", module = "dqmr", frozen)]
pub(crate) struct PyReference {
    pub(crate) inner: Reference,
}

#[pymethods]
impl PyReference {
    #[new]
    fn new(path: &PyPath, time_law: &PyTimeLaw) -> Self {
        PyReference { inner: Reference::new(path.inner.clone(), time_law.inner) }
    }

    /// dict of `s` (N), `z` (N, 12), `mu` (N, 6) and `jerk` (N, 6) at times `tau`.
    fn at<'py>(&self, py: Python<'py>, tau: Arr<'py>) -> PyResult<Bound<'py, PyDict>> {
        let tau = values("tau", &tau)?;
        let r: Vec<_> = tau.iter().map(|&u| self.inner.at(u)).collect();
        let d = PyDict::new(py);
        d.set_item("s", PyArray1::from_vec(py, r.iter().map(|r| r.s).collect()))?;
        d.set_item("z", matrix(py, r.len(), 12, |i, k| r[i].z[k]))?;
        d.set_item("mu", matrix(py, r.len(), 6, |i, k| r[i].mu[k]))?;
        d.set_item("jerk", matrix(py, r.len(), 6, |i, k| r[i].jerk[k]))?;
        Ok(d)
    }
}
