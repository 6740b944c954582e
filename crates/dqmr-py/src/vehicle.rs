//! `Vehicle`: a multirotor from a preset, a file or a dict, with its allocation analysis.

use crate::convert::{contiguous, matrix, table, vector, Arr, VectorPair, VectorTriple};
use crate::errors::{core_error, io_error, ScenarioError};
use dqmr::allocation::{AllocationOptions, Allocator};
use dqmr::{Vehicle, VehicleSpec, Wrench};
use nalgebra::Vector6;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn spec_from_table(t: toml::Table) -> PyResult<VehicleSpec> {
    // Through TOML text, so that a type error quotes the offending line (and so names the key).
    VehicleSpec::from_toml(&t.to_string()).map_err(core_error)
}

/// A multirotor: mass, inertia and rotors, with its allocation analysis.
#[pyclass(name = "Vehicle", module = "dqmr", frozen)]
pub(crate) struct PyVehicle {
    pub(crate) inner: Vehicle,
}

#[pymethods]
impl PyVehicle {
    /// A preset ('neo11', 'neo11-tilted', 'hex-coplanar'), with any vehicle field overridden by
    /// keyword: cant_deg, arm_length, mass, inertia, k_f, k_m, w_min, w_max, tau_up, tau_down, drag.
    #[staticmethod]
    #[pyo3(signature = (name, **overrides))]
    fn preset(name: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut t = overrides.map(|d| table(d, "vehicle")).transpose()?.unwrap_or_default();
        if t.contains_key("preset") {
            return Err(ScenarioError::new_err("vehicle.preset: give the preset as the first argument only"));
        }
        t.insert("preset".into(), toml::Value::String(name.into()));
        Self::from_spec(spec_from_table(t)?)
    }

    /// A vehicle from a TOML file (see docs/vehicles.md for the format).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| io_error(&path, e))?;
        Self::from_toml_str(&text)
    }

    /// A vehicle from TOML text.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Self::from_spec(VehicleSpec::from_toml(text).map_err(core_error)?)
    }

    /// A vehicle from a dict with the fields of a vehicle file.
    #[staticmethod]
    fn from_dict(spec: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_spec(spec_from_table(table(spec, "vehicle")?)?)
    }

    /// The vehicle's name (its preset's, or the file's).
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }
    /// Mass, kg.
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }
    /// Inertia about the CoM, body frame, kg m² (3×3).
    #[getter]
    fn inertia<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let j = self.inner.inertia();
        matrix(py, 3, 3, |i, k| j[(i, k)])
    }
    /// Number of rotors.
    #[getter]
    fn n_rotors(&self) -> usize {
        self.inner.n_rotors()
    }
    /// Numerical rank of the allocation matrix.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    /// Whether the rotors make any body wrench: an allocation matrix of rank 6.
    #[getter]
    fn is_fully_actuated(&self) -> bool {
        self.inner.is_fully_actuated()
    }
    /// Singular values of the allocation matrix, largest first.
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.singular_values())
    }
    /// Rotor hub positions, body frame, m (n×3).
    #[getter]
    fn rotor_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r = self.inner.rotors();
        matrix(py, r.len(), 3, |i, k| r[i].position[k])
    }
    /// Rotor thrust axes, body frame, unit (n×3).
    #[getter]
    fn rotor_axes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r = self.inner.rotors();
        matrix(py, r.len(), 3, |i, k| r[i].axis[k])
    }
    /// Spin of each rotor: +1 ccw, −1 cw.
    #[getter]
    fn spins<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let s: Vec<f64> = self.inner.rotors().iter().map(|r| r.spin.sign()).collect();
        PyArray1::from_vec(py, s)
    }
    /// Lowest and highest rotor speed of each rotor, rad/s, as (w_min, w_max).
    #[getter]
    fn speed_limits<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let r = self.inner.rotors();
        (PyArray1::from_vec(py, r.iter().map(|r| r.w_min).collect()), PyArray1::from_vec(py, r.iter().map(|r| r.w_max).collect()))
    }

    /// Per-rotor (k_f, k_m, tau_up) arrays: thrust coefficient N s², drag ratio m, motor time
    /// constant s.
    #[getter]
    fn rotor_constants<'py>(&self, py: Python<'py>) -> VectorTriple<'py> {
        let r = self.inner.rotors();
        (
            PyArray1::from_vec(py, r.iter().map(|r| r.k_f).collect()),
            PyArray1::from_vec(py, r.iter().map(|r| r.k_m).collect()),
            PyArray1::from_vec(py, r.iter().map(|r| r.tau_up).collect()),
        )
    }

    /// Per-rotor motor time constants (spin-up tau_up, spin-down tau_down), s.
    #[getter]
    fn motor_time_constants<'py>(&self, py: Python<'py>) -> VectorPair<'py> {
        let r = self.inner.rotors();
        (PyArray1::from_vec(py, r.iter().map(|r| r.tau_up).collect()), PyArray1::from_vec(py, r.iter().map(|r| r.tau_down).collect()))
    }

    /// Per-rotor drag coefficient against the air, N/(rad/s · m/s).
    #[getter]
    fn rotor_drag<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.rotors().iter().map(|r| r.drag).collect())
    }

    /// The 6×n allocation matrix A, rows [f; τ]: wrench = A @ speeds**2.
    fn allocation_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let a = self.inner.allocation_matrix();
        matrix(py, 6, self.inner.n_rotors(), |i, k| a[(i, k)])
    }

    /// Rotor speeds (rad/s) that hover level under gravity g.
    #[pyo3(signature = (g = dqmr::vehicle::GRAVITY))]
    fn hover_speeds<'py>(&self, py: Python<'py>, g: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = self.inner.hover_speeds_with_gravity(g).map_err(core_error)?;
        Ok(PyArray1::from_slice(py, &w.as_slice()[..self.inner.n_rotors()]))
    }

    /// Horizontal body force (N) available at level hover with zero torque, in every direction
    /// (the worst of `directions` headings; a linear program per heading).
    #[pyo3(signature = (directions = 72))]
    fn max_lateral_force(&self, directions: usize) -> f64 {
        self.inner.max_lateral_force(directions)
    }

    /// Horizontal body force (N) available at level hover with zero torque along `heading` (rad).
    #[pyo3(signature = (heading, g = dqmr::vehicle::GRAVITY))]
    fn lateral_force(&self, heading: f64, g: f64) -> f64 {
        self.inner.lateral_force(heading, g)
    }

    /// Largest roll or pitch (rad) that can be held still at hover.
    #[pyo3(signature = (directions = 72))]
    fn max_hover_tilt(&self, directions: usize) -> f64 {
        self.inner.max_hover_tilt(directions)
    }

    /// Body wrench [f; τ] of rotor speeds (rad/s): A @ speeds**2.
    fn wrench<'py>(&self, py: Python<'py>, speeds: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = self.rotor_vector("speeds", &speeds)?;
        let wrench = self.inner.wrench(&w.component_mul(&w)).force_first();
        let n = self.inner.n_rotors();
        Ok(PyArray1::from_slice(py, crate::convert::finite_result("wrench", wrench.as_slice(), || format!("speeds = {:?}", &w.as_slice()[..n]))?))
    }

    /// Rotor speeds for the body wrench [f; τ] within the rotor limits, the weights of its force
    /// and torque errors where it cannot be met (default: the core's, `[allocation]`'s). Returns
    /// a dict with `speeds`, `delivered` ([f; τ]), `saturated` and `iterations`.
    #[pyo3(signature = (wrench, force_weight = None, torque_weight = None))]
    fn allocate<'py>(&self, py: Python<'py>, wrench: Arr<'py>, force_weight: Option<f64>, torque_weight: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let w = Wrench::from_force_first(&Vector6::from(vector::<6>("wrench", &wrench)?));
        let defaults = AllocationOptions::default();
        let (force_weight, torque_weight) = (force_weight.unwrap_or(defaults.force), torque_weight.unwrap_or(defaults.torque));
        for (name, x) in [("force_weight", force_weight), ("torque_weight", torque_weight)] {
            if !(x.is_finite() && x > 0.0) {
                return Err(ScenarioError::new_err(format!("{name} = {x}: expected a finite number > 0")));
            }
        }
        let out = Allocator::new(&self.inner, AllocationOptions { force: force_weight, torque: torque_weight, ..defaults }).allocate(&w);
        let d = PyDict::new(py);
        d.set_item("speeds", PyArray1::from_slice(py, &out.speeds.as_slice()[..self.inner.n_rotors()]))?;
        d.set_item("delivered", PyArray1::from_slice(py, out.delivered.force_first().as_slice()))?;
        d.set_item("saturated", out.saturated)?;
        d.set_item("iterations", out.iterations)?;
        Ok(d)
    }

    /// Whether the rotors can produce the body wrench [f; τ] exactly within their limits.
    fn is_attainable(&self, wrench: Arr<'_>) -> PyResult<bool> {
        let w = Wrench::from_force_first(&Vector6::from(vector::<6>("wrench", &wrench)?));
        Ok(Allocator::new(&self.inner, AllocationOptions::default()).is_attainable(&w))
    }

    fn __repr__(&self) -> String {
        let v = &self.inner;
        format!("Vehicle('{}', mass={} kg, {} rotors, rank {}, smallest singular value {:.3e})", v.name(), v.mass(), v.n_rotors(), v.rank(), v.singular_values()[5])
    }
}

impl PyVehicle {
    fn from_spec(spec: VehicleSpec) -> PyResult<Self> {
        Ok(PyVehicle { inner: spec.build().map_err(core_error)? })
    }

    fn rotor_vector(&self, field: &str, a: &Arr) -> PyResult<dqmr::vehicle::RotorVector> {
        let s = contiguous(a);
        let n = self.inner.n_rotors();
        if s.len() != n || !s.iter().all(|x| x.is_finite()) {
            return Err(ScenarioError::new_err(format!("{field} = {s:?}: expected {n} finite numbers, one per rotor")));
        }
        let mut w = dqmr::vehicle::RotorVector::zeros();
        w.as_mut_slice()[..n].copy_from_slice(&s);
        Ok(w)
    }
}
