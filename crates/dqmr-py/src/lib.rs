//! Python bindings of the dqmr core: thin wrappers, numpy in and out, every core error a
//! `ValueError` with the core's message (which names the field). No physics lives here; the
//! [`mujoco`] module hands the core's closed loop MuJoCo's own.

use dqmr::allocation::{AllocationWeights, Allocator};
use dqmr::control::{Command, Controller, Output, Tail};
use dqmr::dynamics::{RigidBody, State};
use dqmr::flight::{self, FlightResult};
use dqmr::linearize as lin;
use dqmr::metrics;
use dqmr::path::{ClosestTracker, Path, PathSpec};
use dqmr::reference::{Reference, TimeLaw};
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::vehicle::RotorVector;
use dqmr::{dq, Vehicle, VehicleSpec, Wrench};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::ndarray::Array3;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

mod batch;
mod episode;
mod frames;
mod mujoco;
mod topp;

fn value_error(e: dqmr::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A float array-like argument of `D` dimensions (a list, any numeric dtype, any strides). A
/// value that is not one is a ValueError saying what was expected (PyO3 adds the note "while
/// processing 'x'" naming the argument), instead of numpy's bare "could not convert string to
/// float" or a TypeError "dimensionality mismatch".
struct Floats<'py, D: numpy::ndarray::Dimension>(numpy::PyArrayLike<'py, f64, D, AllowTypeChange>);

impl<'py, D: numpy::ndarray::Dimension> std::ops::Deref for Floats<'py, D> {
    type Target = numpy::PyArrayLike<'py, f64, D, AllowTypeChange>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl<'a, 'py, D: numpy::ndarray::Dimension + 'py> FromPyObject<'a, 'py> for Floats<'py, D> {
    type Error = PyErr;
    fn extract(ob: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        // numpy would drop the imaginary part with only a warning.
        if ob.cast::<numpy::PyUntypedArray>().is_ok_and(|a| numpy::PyArrayDescrMethods::kind(&numpy::PyUntypedArrayMethods::dtype(&*a)) == b'c')
            || ob.is_instance_of::<pyo3::types::PyComplex>()
        {
            return Err(PyValueError::new_err("expected real numbers, got complex ones"));
        }
        numpy::PyArrayLike::extract(ob).map(Floats).map_err(|e| {
            let dims = D::NDIM.map_or("an".to_string(), |n| format!("a {n}-D"));
            PyValueError::new_err(format!("expected {dims} array of numbers ({})", e.value(ob.py()).to_string().replace('\n', " ")))
        })
    }
}

type Arr<'py> = Floats<'py, numpy::ndarray::Ix1>;
type MatrixAndVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);
type VectorPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);
type VectorTriple<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A 1-D float array of exactly `n` finite entries, or a ValueError naming `field`.
fn vector<const N: usize>(field: &str, a: &Arr) -> PyResult<[f64; N]> {
    let s = contiguous(a);
    if s.len() != N {
        return Err(PyValueError::new_err(format!("{field}: expected {N} numbers, got {}", s.len())));
    }
    if !s.iter().all(|x| x.is_finite()) {
        return Err(PyValueError::new_err(format!("{field} = {s:?}: expected finite numbers (no NaN or infinity)")));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&s);
    Ok(out)
}

fn state(x: &Arr) -> PyResult<State> {
    State::from_slice(&vector::<14>("x", x)?).map_err(value_error)
}

fn matrix<'py>(py: Python<'py>, rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows, cols), |(i, j)| f(i, j)).into_pyarray(py)
}

/// Python object → TOML value, so keyword overrides go through the same validation as files.
type Arr2<'py> = Floats<'py, numpy::ndarray::Ix2>;

/// The rows of an (N, 3) array as points, or a ValueError naming `field`.
fn points(field: &str, a: &Arr2) -> PyResult<Vec<Vector3<f64>>> {
    let a = a.as_array();
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!("{field}: expected an (N, 3) array, got shape {:?}", a.shape())));
    }
    let pts: Vec<Vector3<f64>> = a.rows().into_iter().map(|r| Vector3::new(r[0], r[1], r[2])).collect();
    if let Some(i) = pts.iter().position(|p| !p.iter().all(|x| x.abs() <= dqmr::path::MAX_COORDINATE)) {
        return Err(PyValueError::new_err(format!("{field}[{i}] = {:?}: expected finite coordinates within ±{:e} m", pts[i].as_slice(), dqmr::path::MAX_COORDINATE)));
    }
    Ok(pts)
}

/// The entries of a 1-D array, copied only where it is not contiguous (a column `log[:, 0]`).
fn contiguous<'a>(a: &'a Arr) -> Values<'a> {
    match a.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(a.as_array().to_vec()),
    }
}

/// A 1-D array of finite numbers, or a ValueError naming `field`.
fn values<'a>(field: &str, a: &'a Arr) -> PyResult<Values<'a>> {
    let s = contiguous(a);
    if let Some(i) = s.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{field}[{i}] = {}: expected finite numbers", s[i])));
    }
    Ok(s)
}

/// How deep a dict may nest tables and arrays on its way to TOML.
const MAX_DEPTH: usize = 64;

fn to_toml(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // Every level adds a `.key` or `[i]` to the field's name: its count is the depth. No
    // scenario nests beyond a few levels, and a deep one would exhaust the stack.
    if field.matches(['.', '[']).count() > MAX_DEPTH {
        return Err(PyValueError::new_err(format!("{}…: expected tables and arrays nested at most {MAX_DEPTH} deep", &field[..field.len().min(60)])));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let n = obj.extract::<i64>().map_err(|_| PyValueError::new_err(format!("{field} = {obj}: expected an integer of at most 64 bits (|n| < 2⁶³)")))?;
        return Ok(toml::Value::Integer(n));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let value = to_toml(&format!("{field}.{key}"), &v)?;
            t.insert(key, value);
        }
        return Ok(toml::Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || obj.hasattr("tolist")? {
        let list = if obj.hasattr("tolist")? { obj.call_method0("tolist")? } else { obj.clone() };
        if let Ok(items) = list.try_iter() {
            let values = items.enumerate().map(|(i, item)| to_toml(&format!("{field}[{i}]"), &item?)).collect::<PyResult<Vec<_>>>()?;
            return Ok(toml::Value::Array(values));
        }
        return to_toml(field, &list);
    }
    Err(PyValueError::new_err(format!("{field} = {}: expected a number, a string, a boolean, a list or a table (got a {})", obj.repr()?, obj.get_type().name()?)))
}

fn spec_from_table(t: toml::Table) -> PyResult<VehicleSpec> {
    // Through TOML text, so that a type error quotes the offending line (and so names the key).
    VehicleSpec::from_toml(&t.to_string()).map_err(value_error)
}

/// A multirotor: mass, inertia and rotors, with its allocation analysis.
#[pyclass(name = "Vehicle", module = "dqmr", frozen)]
struct PyVehicle {
    inner: Vehicle,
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
            return Err(PyValueError::new_err("vehicle.preset: give the preset as the first argument only"));
        }
        t.insert("preset".into(), toml::Value::String(name.into()));
        Self::from_spec(spec_from_table(t)?)
    }

    /// A vehicle from a TOML file (see docs/vehicles.md for the format).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
        Self::from_toml_str(&text)
    }

    /// A vehicle from TOML text.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Self::from_spec(VehicleSpec::from_toml(text).map_err(value_error)?)
    }

    /// A vehicle from a dict with the fields of a vehicle file.
    #[staticmethod]
    fn from_dict(spec: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_spec(spec_from_table(table(spec, "vehicle")?)?)
    }

    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }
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
    #[getter]
    fn n_rotors(&self) -> usize {
        self.inner.n_rotors()
    }
    /// Numerical rank of the allocation matrix.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.rank()
    }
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
        let w = self.inner.hover_speeds_with_gravity(g).map_err(value_error)?;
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
        Ok(PyArray1::from_slice(py, self.inner.wrench(&w.component_mul(&w)).force_first().as_slice()))
    }

    /// Rotor speeds for the body wrench [f; τ] within the rotor limits. Returns a dict with
    /// `speeds`, `delivered` ([f; τ]), `saturated` and `iterations`.
    #[pyo3(signature = (wrench, force_weight = 1.0, torque_weight = 10.0))]
    fn allocate<'py>(&self, py: Python<'py>, wrench: Arr<'py>, force_weight: f64, torque_weight: f64) -> PyResult<Bound<'py, PyDict>> {
        let w = Wrench::from_force_first(&Vector6::from(vector::<6>("wrench", &wrench)?));
        for (name, x) in [("force_weight", force_weight), ("torque_weight", torque_weight)] {
            if !(x.is_finite() && x > 0.0) {
                return Err(PyValueError::new_err(format!("{name} = {x}: expected a finite number > 0")));
            }
        }
        let out = Allocator::new(&self.inner, AllocationWeights { force: force_weight, torque: torque_weight }).allocate(&w);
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
        Ok(Allocator::new(&self.inner, AllocationWeights::default()).is_attainable(&w))
    }

    fn __repr__(&self) -> String {
        let v = &self.inner;
        format!("Vehicle('{}', mass={} kg, {} rotors, rank {}, smallest singular value {:.3e})", v.name(), v.mass(), v.n_rotors(), v.rank(), v.singular_values()[5])
    }
}

impl PyVehicle {
    fn from_spec(spec: VehicleSpec) -> PyResult<Self> {
        Ok(PyVehicle { inner: spec.build().map_err(value_error)? })
    }

    fn rotor_vector(&self, field: &str, a: &Arr) -> PyResult<dqmr::vehicle::RotorVector> {
        let s = contiguous(a);
        let n = self.inner.n_rotors();
        if s.len() != n || !s.iter().all(|x| x.is_finite()) {
            return Err(PyValueError::new_err(format!("{field} = {s:?}: expected {n} finite numbers, one per rotor")));
        }
        let mut w = dqmr::vehicle::RotorVector::zeros();
        w.as_mut_slice()[..n].copy_from_slice(&s);
        Ok(w)
    }
}

fn body(vehicle: &PyVehicle, g: f64) -> PyResult<RigidBody> {
    if !g.is_finite() || g < 0.0 {
        return Err(PyValueError::new_err(format!("g = {g}: expected a finite number >= 0")));
    }
    Ok(RigidBody::of(&vehicle.inner, g))
}

/// (E, D) of the feedback linearization at state x = [q_r(4), q_d(4), ω(3), v(3)]:
/// ÿ = D + E (u + [0; f_g]) for u = [τ; f].
#[pyfunction]
#[pyo3(signature = (vehicle, x, g = dqmr::vehicle::GRAVITY))]
fn linearize<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, g: f64) -> PyResult<MatrixAndVector<'py>> {
    let l = lin::linearize(&body(vehicle, g)?, &state(&x)?).map_err(value_error)?;
    Ok((matrix(py, 6, 6, |i, k| l.e[(i, k)]), PyArray1::from_slice(py, l.d.as_slice())))
}

/// The linearizing input (20) with the gravity term (25): u = [τ; f] such that ÿ = μ.
#[pyfunction]
#[pyo3(signature = (vehicle, x, mu, g = dqmr::vehicle::GRAVITY))]
fn linearizing_input<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, mu: Arr<'py>, g: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mu = Vector6::from(vector::<6>("mu", &mu)?);
    let u = lin::linearizing_input(&body(vehicle, g)?, &state(&x)?, &mu).map_err(value_error)?;
    Ok(PyArray1::from_slice(py, u.torque_first().as_slice()))
}

/// The model (11)–(13): ẋ for state x under the body wrench u = [τ; f] (gravity added).
#[pyfunction]
#[pyo3(signature = (vehicle, x, u, g = dqmr::vehicle::GRAVITY))]
fn state_derivative<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, u: Arr<'py>, g: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let u = Wrench::from_torque_first(&Vector6::from(vector::<6>("u", &u)?));
    Ok(PyArray1::from_slice(py, body(vehicle, g)?.derivative(&state(&x)?, &u).as_slice()))
}

/// z = [y; ẏ] (12) of a state.
#[pyfunction]
fn z_coordinates<'py>(py: Python<'py>, x: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(PyArray1::from_slice(py, dqmr::outputs::z_coordinates(&state(&x)?).as_slice()))
}

fn attitude(field: &str, q: &Arr) -> PyResult<UnitQuaternion<f64>> {
    let q = dq::from_wxyz(&vector::<4>(field, q)?);
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(PyValueError::new_err(format!("{field} = [{}, {}, {}, {}]: expected a unit quaternion [w, x, y, z] (norm {})", q.w, q.i, q.j, q.k, q.norm())));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// The state x = [q_r, q_d, ω, v] of position p (world), attitude q = [w, x, y, z] (body to
/// world), body rate ω and body-frame velocity v; q_r0 >= 0.
#[pyfunction]
#[pyo3(signature = (position, attitude_wxyz, omega = None, v = None))]
fn state_from_pose<'py>(py: Python<'py>, position: Arr<'py>, attitude_wxyz: Arr<'py>, omega: Option<Arr<'py>>, v: Option<Arr<'py>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = Vector3::from(vector::<3>("position", &position)?);
    let q = attitude("attitude_wxyz", &attitude_wxyz)?;
    let w = omega.map(|a| vector::<3>("omega", &a)).transpose()?.map(Vector3::from).unwrap_or_default();
    let v = v.map(|a| vector::<3>("v", &a)).transpose()?.map(Vector3::from).unwrap_or_default();
    Ok(PyArray1::from_slice(py, State::from_pose(&p, &q, w, v).to_vector().as_slice()))
}

fn table(d: &Bound<'_, PyDict>, field: &str) -> PyResult<toml::Table> {
    match to_toml(field, d.as_any())? {
        toml::Value::Table(t) => Ok(t),
        _ => unreachable!("a dict converts to a table"),
    }
}

/// A path: geometry α(s) and attitude profile over s ∈ [0, duration]. Vectorized in s.
#[pyclass(name = "Path", module = "dqmr", frozen)]
struct PyPath {
    inner: Path,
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
        let spec: PathSpec = toml::from_str(text).map_err(|e| PyValueError::new_err(format!("path: {e}")))?;
        Ok(PyPath { inner: spec.build().map_err(value_error)? })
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
        let mut tracker = ClosestTracker::new(window).map_err(value_error)?;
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
struct PyTimeLaw {
    inner: TimeLaw,
}

#[pymethods]
impl PyTimeLaw {
    #[new]
    #[pyo3(signature = (t0, ramp, speed, s_end))]
    fn new(t0: f64, ramp: f64, speed: f64, s_end: f64) -> PyResult<Self> {
        Ok(PyTimeLaw { inner: TimeLaw::new(t0, ramp, speed, s_end).map_err(value_error)? })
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
struct PyReference {
    inner: Reference,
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

/// λ (34) and Δ (35) of positions (N, 3) at times t (N) against the scheduled parameters
/// s_desired (N):
/// dict of `lambda`, `delta`, `s_closest` and `jumps` (samples where the foot point moves to
/// another branch).
#[pyfunction]
#[pyo3(signature = (path, t, positions, s_desired, window = 1.0))]
fn path_errors<'py>(py: Python<'py>, path: &PyPath, t: Arr<'py>, positions: Arr2<'py>, s_desired: Arr<'py>, window: f64) -> PyResult<Bound<'py, PyDict>> {
    let pts = points("positions", &positions)?;
    let s_d = values("s_desired", &s_desired)?;
    let e = metrics::path_errors(&path.inner, &values("t", &t)?, &pts, &s_d, window).map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("lambda", PyArray1::from_vec(py, e.lambda))?;
    d.set_item("delta", PyArray1::from_vec(py, e.delta))?;
    d.set_item("s_closest", PyArray1::from_vec(py, e.s_closest))?;
    d.set_item("jumps", PyArray1::from_vec(py, e.jumps.iter().map(|&k| k as i64).collect()))?;
    Ok(d)
}

/// Every metric of `Scenario.fly` for a log that came from anywhere: times `t` (s), world
/// `positions` (N, 3, m), and optionally world `velocities` (N, 3, m/s: the catch-up bound),
/// `rotor_speeds` (N, n, rad/s: thrust and speed extremes) and `saturated` (N booleans); a dict
/// of `metrics`, `lambda`, `delta`, `s_closest`, `s_desired`.
#[pyfunction]
#[pyo3(signature = (scenario, t, positions, velocities = None, rotor_speeds = None, saturated = None))]
fn flight_metrics<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    t: Arr<'py>,
    positions: Arr2<'py>,
    velocities: Option<Arr2<'py>>,
    rotor_speeds: Option<Arr2<'py>>,
    saturated: Option<Vec<bool>>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &scenario.inner;
    let t = values("t", &t)?.to_vec();
    let n = t.len();
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(PyValueError::new_err(format!("t[{}] = {}: expected times in order (t[{i}] = {})", i + 1, t[i + 1], t[i])));
    }
    let rows = |field: &str, len: usize| -> PyResult<()> {
        if len != n {
            return Err(PyValueError::new_err(format!("{field}: expected {n} rows, one per time, got {len}")));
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
    let mut log = dqmr::sim::Log { t, ..Default::default() };
    log.states = p.iter().zip(&v).map(|(p, v)| State::from_pose(p, &UnitQuaternion::identity(), Vector3::zeros(), *v)).collect();
    if let Some(w) = &rotor_speeds {
        let w = w.as_array();
        let rotors = s.vehicle().n_rotors();
        if w.ncols() != rotors {
            return Err(PyValueError::new_err(format!("rotor_speeds: expected {rotors} columns, one per rotor, got {}", w.ncols())));
        }
        rows("rotor_speeds", w.nrows())?;
        log.speeds = w.rows().into_iter().map(|r| RotorVector::from_fn(|i, _| r.get(i).copied().unwrap_or(0.0))).collect();
    }
    if let Some(sat) = saturated {
        rows("saturated", sat.len())?;
        log.saturated = sat;
    }
    let (s_desired, errors, m) = flight::measure(s, &log).map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("metrics", metrics_dict(py, &m, None)?)?;
    d.set_item("lambda", PyArray1::from_vec(py, errors.lambda))?;
    d.set_item("delta", PyArray1::from_vec(py, errors.delta))?;
    d.set_item("s_closest", PyArray1::from_vec(py, errors.s_closest))?;
    d.set_item("s_desired", PyArray1::from_vec(py, s_desired))?;
    Ok(d)
}

/// The JSON Schema of a scenario file (dqmr::schema), as JSON text.
#[pyfunction]
fn scenario_schema() -> String {
    dqmr::schema::scenario().to_string()
}

/// `(field path, line, column)` of every key in a TOML text, for errors that point at a line.
#[pyfunction]
fn toml_key_positions(text: &str) -> PyResult<Vec<(String, usize, usize)>> {
    dqmr::spans::key_positions(text).map_err(value_error)
}

type Values<'a> = std::borrow::Cow<'a, [f64]>;

fn same_length<'a>(t: &'a Arr, x: &'a Arr) -> PyResult<(Values<'a>, Values<'a>)> {
    let (t, x) = (values("t", t)?, values("x", x)?);
    if t.len() != x.len() {
        return Err(PyValueError::new_err(format!("x: expected {} values, one per time, got {}", t.len(), x.len())));
    }
    Ok((t, x))
}

/// First time at or after `after` from which |x| stays below `threshold`; None if never.
#[pyfunction]
#[pyo3(signature = (t, x, threshold, after = 0.0))]
fn settling_time(t: Arr<'_>, x: Arr<'_>, threshold: f64, after: f64) -> PyResult<Option<f64>> {
    let (t, x) = same_length(&t, &x)?;
    Ok(metrics::settling_time(&t, &x, threshold, after))
}

/// dict of rms, max_abs, mean and samples of x over from <= t <= to; None if empty.
#[pyfunction]
fn window_stats<'py>(py: Python<'py>, t: Arr<'py>, x: Arr<'py>, from: f64, to: f64) -> PyResult<Option<Bound<'py, PyDict>>> {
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

/// A validated experiment: vehicle, path, schedule, controllers, disturbances.
#[pyclass(name = "Scenario", module = "dqmr", frozen)]
struct PyScenario {
    inner: Scenario,
}

fn flight_dict<'py>(py: Python<'py>, s: &Scenario, r: &FlightResult) -> PyResult<Bound<'py, PyDict>> {
    let log = &r.flight.log;
    let n = s.vehicle().n_rotors();
    let rows = log.len();
    let d = PyDict::new(py);
    d.set_item("controller", &r.controller)?;
    d.set_item("error", r.flight.outcome.as_ref().err().map(|e| e.to_string()))?;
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

fn metrics_dict<'py>(py: Python<'py>, m: &dqmr::metrics::FlightMetrics, error: Option<String>) -> PyResult<Bound<'py, PyDict>> {
    let md = PyDict::new(py);
    md.set_item("lambda_max_after_release_m", m.lambda_max_after_release_m)?;
    md.set_item("lambda_rms_m", m.lambda_rms_m)?;
    md.set_item("lambda_max_m", m.lambda_max_m)?;
    md.set_item("delta_final_m", m.delta_final_m)?;
    md.set_item("delta_max_m", m.delta_max_m)?;
    md.set_item("delta_recovery_time_s", m.delta_recovery_time_s)?;
    md.set_item("catch_up_bound_s", m.catch_up_bound_s)?;
    md.set_item("completion_time_s", m.completion_time_s)?;
    md.set_item("path_skipped_m", m.path_skipped_m)?;
    md.set_item("saturated_fraction", m.saturated_fraction)?;
    md.set_item("mean_total_thrust_n", m.mean_total_thrust_n)?;
    md.set_item("rotor_speed_min_rad_s", m.rotor_speed_min_rad_s)?;
    md.set_item("rotor_speed_max_rad_s", m.rotor_speed_max_rad_s)?;
    md.set_item("error", error)?;
    Ok(md)
}

/// A controller of one's own in Python: an object whose `command(t, x)` returns rotor speeds
/// (an array), or a dict with one of `speeds`, `wrench` (`[f; τ]`, body frame) or `mu` (the
/// linearizing input in the world frame's outputs); dqmr's [`Tail`] completes it. An exception
/// in it stops the flight with its message, the log kept.
struct External {
    object: Py<PyAny>,
    tail: Tail,
    n: usize,
}

impl External {
    fn new(object: &Bound<'_, PyAny>, s: &Scenario) -> PyResult<Self> {
        if !object.hasattr("command")? {
            return Err(PyValueError::new_err(format!(
                "controller = {}: expected a controller name ({}) or an object with command(t, x)",
                object.repr()?,
                ControllerKind::ALL.map(|k| k.name()).join(", ")
            )));
        }
        Ok(External { object: object.clone().unbind(), tail: s.tail(), n: s.vehicle().n_rotors() })
    }

    /// The object's `name`, or its class's.
    fn name_of(object: &Bound<'_, PyAny>) -> PyResult<String> {
        match object.getattr("name") {
            Ok(name) => name.extract(),
            Err(_) => object.get_type().name()?.extract(),
        }
    }

    fn output(&self, result: &Bound<'_, PyAny>) -> PyResult<Output> {
        let vector = |field: &str, v: &Bound<'_, PyAny>, len: usize| -> PyResult<Vec<f64>> {
            let a: Floats<'_, numpy::Ix1> = v.extract().map_err(|e: PyErr| PyValueError::new_err(format!("command(t, x)['{field}']: {}", e.value(v.py()))))?;
            let a = a.as_slice()?.to_vec();
            if a.len() != len {
                return Err(PyValueError::new_err(format!("command(t, x)['{field}']: expected {len} numbers, got {}", a.len())));
            }
            Ok(a)
        };
        let (key, value) = match result.cast::<PyDict>() {
            Err(_) => ("speeds".to_string(), result.clone()),
            Ok(d) => match d.keys().extract::<Vec<String>>()?.as_slice() {
                [k] if episode::Action::NAMES.contains(&k.as_str()) => (k.clone(), d.get_item(k)?.expect("a key of d")),
                keys => {
                    return Err(PyValueError::new_err(format!("command(t, x) = dict with keys {keys:?}: expected one of 'speeds', 'wrench' or 'mu', or an array of rotor speeds")))
                }
            },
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
        })
        .map_err(|e| dqmr::error::Error::Infeasible(format!("the controller's command(t, x) raised {e}")))?;
        self.tail.command(t, x, output)
    }
}

#[pymethods]
impl PyScenario {
    /// From the text of a scenario TOML file.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Ok(PyScenario { inner: Scenario::from_toml(text).map_err(value_error)? })
    }

    /// From a dict with the structure of a scenario file.
    #[staticmethod]
    fn from_dict(spec: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_toml_str(&table(spec, "scenario")?.to_string())
    }

    /// The scenario as TOML with every default written out: what flies.
    fn resolved_toml(&self) -> PyResult<String> {
        toml::to_string(self.inner.spec()).map_err(|e| PyValueError::new_err(format!("scenario: {e}")))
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
        let (name, mut own): (String, Box<dyn Controller>) = match controller.extract::<&str>() {
            Ok(name) => {
                let kind = ControllerKind::from_name(name).map_err(value_error)?;
                (kind.name().to_string(), s.controller(kind).map_err(value_error)?)
            }
            Err(_) => (External::name_of(controller)?, Box::new(External::new(controller, s)?)),
        };
        let result = match plant {
            // MuJoCo's buffers stay with this thread, so the GIL stays held.
            Some(mut p) => {
                if !p.is_for(s.vehicle(), s.spec().gravity) {
                    return Err(PyValueError::new_err("plant: built for another vehicle or gravity than the scenario's"));
                }
                let dt = s.rates().physics_dt;
                if (p.timestep - dt).abs() > 1e-12 * dt {
                    return Err(PyValueError::new_err(format!("plant timestep = {} s: expected the scenario's physics step, {dt} s", p.timestep)));
                }
                let hover = s.vehicle().hover_speeds_with_gravity(s.spec().gravity).map_err(value_error)?;
                p.reset(&s.initial_state(), &hover);
                flight::fly_keeping(s, &name, own.as_mut(), &mut *p, flight::Keep::Full)
            }
            // A controller of the core flies without the GIL; one in Python takes it each step.
            None => py.detach(|| flight::fly_with(s, &name, own.as_mut())),
        }
        .map_err(value_error)?;
        flight_dict(py, s, &result)
    }
}

/// One of a scenario's controllers, to be stepped by an outside plant (the MuJoCo backend):
/// the same Rust controller the native simulator flies.
#[pyclass(name = "FlightController", module = "dqmr")]
struct PyController {
    inner: Box<dyn dqmr::control::Controller>,
    n: usize,
}

#[pymethods]
impl PyController {
    #[new]
    fn new(scenario: &PyScenario, controller: &str) -> PyResult<Self> {
        let kind = ControllerKind::from_name(controller).map_err(value_error)?;
        Ok(PyController { inner: scenario.inner.controller(kind).map_err(value_error)?, n: scenario.inner.vehicle().n_rotors() })
    }

    /// The command for state x = [q_r, q_d, ω, v] at time t: a dict of `speeds` (rad/s), `mu`
    /// (read in the chart `chart_origin`, `chart_attitude` [w, x, y, z]), `tau` (reference time
    /// used), `tau_star`, `rho`, the reference's path parameter `s_ref` and its rate `s_ref_dot`,
    /// `saturated`, and the wrenches `requested` and `delivered` ([f; τ]).
    fn command<'py>(&mut self, py: Python<'py>, t: f64, x: Arr<'py>) -> PyResult<Bound<'py, PyDict>> {
        let x = state(&x)?;
        let c = self.inner.command(t, &x).map_err(value_error)?;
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

/// Median of `samples` timings of `batch` calls of `f`, in ns per call.
fn median_ns(samples: usize, batch: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..samples.max(1))
        .map(|_| {
            let start = std::time::Instant::now();
            for _ in 0..batch {
                f();
            }
            start.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Timings measured here, now, for `dqmr bench`: the baseline (one bare RK4 step of the
/// dual-quaternion rigid body), one control step of `controller` at t = 20 s of the scenario
/// (warm, 5 cm and 2° off the reference), and whole flights of the scenario. Medians in ns,
/// flights in s.
#[pyfunction]
#[pyo3(signature = (scenario, controller, samples = 15, batch = 2000, flights = 3))]
fn bench_controller<'py>(py: Python<'py>, scenario: &PyScenario, controller: &str, samples: usize, batch: usize, flights: usize) -> PyResult<Bound<'py, PyDict>> {
    use std::hint::black_box;
    let s = &scenario.inner;
    let kind = ControllerKind::from_name(controller).map_err(value_error)?;
    let mut ctl = s.controller(kind).map_err(value_error)?;
    let r = s.reference();
    let state_at = |t: f64| r.state_near(t, Vector3::new(0.05, -0.02, 0.01), [0.02, -0.03, 0.01]);
    for k in 0..100 {
        let t = 19.8 + 0.002 * k as f64;
        ctl.command(t, &state_at(t)).map_err(value_error)?;
    }
    let x = state_at(20.0);
    let body = RigidBody::of(s.vehicle(), s.spec().gravity);
    let wrench = Wrench { force: Vector3::new(1.0, -0.5, 34.0), torque: Vector3::new(0.02, -0.01, 0.05) };
    let (baseline, step, flight) = py.detach(|| {
        let baseline = median_ns(samples, batch, || {
            black_box(body.rk4_step(black_box(&x), 1e-3, |_| wrench));
        });
        let step = median_ns(samples, batch, || {
            black_box(ctl.command(black_box(20.0), black_box(&x)).ok());
        });
        let flight = median_ns(flights, 1, || {
            black_box(flight::fly(s, kind).ok());
        }) * 1e-9;
        (baseline, step, flight)
    });
    let d = PyDict::new(py);
    d.set_item("baseline_rk4_ns", baseline)?;
    d.set_item("controller_step_ns", step)?;
    d.set_item("flight_s", flight)?;
    d.set_item("flown_s", s.duration())?;
    Ok(d)
}

/// The compiled core of dqmr.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVehicle>()?;
    m.add_class::<PyPath>()?;
    m.add_class::<PyTimeLaw>()?;
    m.add_class::<episode::PyEpisodes>()?;
    m.add_class::<PyReference>()?;
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(bench_controller, m)?)?;
    m.add_class::<PyController>()?;
    m.add_class::<mujoco::MujocoPlant>()?;
    m.add_function(wrap_pyfunction!(path_errors, m)?)?;
    m.add_function(wrap_pyfunction!(toml_key_positions, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_schema, m)?)?;
    m.add_function(wrap_pyfunction!(flight_metrics, m)?)?;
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
    m.add_function(wrap_pyfunction!(settling_time, m)?)?;
    m.add_function(wrap_pyfunction!(window_stats, m)?)?;
    m.add_function(wrap_pyfunction!(linearize, m)?)?;
    m.add_function(wrap_pyfunction!(linearizing_input, m)?)?;
    m.add_function(wrap_pyfunction!(state_derivative, m)?)?;
    m.add_function(wrap_pyfunction!(z_coordinates, m)?)?;
    m.add_function(wrap_pyfunction!(state_from_pose, m)?)?;
    m.add("GRAVITY", dqmr::vehicle::GRAVITY)?;
    m.add("PRESETS", dqmr::vehicle::PRESETS)?;
    Ok(())
}
