//! Python bindings of the dqmr core: thin wrappers, numpy in and out, every core error a
//! `ValueError` with the core's message (which names the field). No physics lives here.

use dqmr::allocation::{AllocationWeights, Allocator};
use dqmr::control::{Gains, PoseHold};
use dqmr::dynamics::{RigidBody, State};
use dqmr::sim::{self, Rates};
use dqmr::linearize as lin;
use dqmr::{dq, Vehicle, VehicleSpec, Wrench};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

fn value_error(e: dqmr::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

type Arr<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;
type MatrixAndVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// A 1-D float array of exactly `n` finite entries, or a ValueError naming `field`.
fn vector<const N: usize>(field: &str, a: &Arr) -> PyResult<[f64; N]> {
    let s = a.as_slice().map_err(|_| PyValueError::new_err(format!("{field}: expected a contiguous 1-D array")))?;
    if s.len() != N {
        return Err(PyValueError::new_err(format!("{field}: expected {N} numbers, got {}", s.len())));
    }
    if !s.iter().all(|x| x.is_finite()) {
        return Err(PyValueError::new_err(format!("{field} = {s:?}: expected finite numbers (no NaN or infinity)")));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(s);
    Ok(out)
}

fn state(x: &Arr) -> PyResult<State> {
    State::from_slice(&vector::<14>("x", x)?).map_err(value_error)
}

fn matrix<'py>(py: Python<'py>, rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows, cols), |(i, j)| f(i, j)).into_pyarray(py)
}

/// Python object → TOML value, so keyword overrides go through the same validation as files.
fn to_toml(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(obj.extract()?));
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
            let values = items
                .enumerate()
                .map(|(i, item)| to_toml(&format!("{field}[{i}]"), &item?))
                .collect::<PyResult<Vec<_>>>()?;
            return Ok(toml::Value::Array(values));
        }
        return to_toml(field, &list);
    }
    Err(PyValueError::new_err(format!("{field}: cannot use a value of type {}", obj.get_type().name()?)))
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
        let mut t = match overrides {
            Some(d) => match to_toml("vehicle", d.as_any())? {
                toml::Value::Table(t) => t,
                _ => unreachable!("a dict converts to a table"),
            },
            None => toml::Table::new(),
        };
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
        match to_toml("vehicle", spec.as_any())? {
            toml::Value::Table(t) => Self::from_spec(spec_from_table(t)?),
            _ => unreachable!("a dict converts to a table"),
        }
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
        (
            PyArray1::from_vec(py, r.iter().map(|r| r.w_min).collect()),
            PyArray1::from_vec(py, r.iter().map(|r| r.w_max).collect()),
        )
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
        format!(
            "Vehicle('{}', mass={} kg, {} rotors, rank {}, smallest singular value {:.3e})",
            v.name(),
            v.mass(),
            v.n_rotors(),
            v.rank(),
            v.singular_values()[5]
        )
    }
}

impl PyVehicle {
    fn from_spec(spec: VehicleSpec) -> PyResult<Self> {
        Ok(PyVehicle { inner: spec.build().map_err(value_error)? })
    }

    fn rotor_vector(&self, field: &str, a: &Arr) -> PyResult<dqmr::vehicle::RotorVector> {
        let s = a.as_slice().map_err(|_| PyValueError::new_err(format!("{field}: expected a contiguous 1-D array")))?;
        let n = self.inner.n_rotors();
        if s.len() != n || !s.iter().all(|x| x.is_finite()) {
            return Err(PyValueError::new_err(format!("{field} = {s:?}: expected {n} finite numbers, one per rotor")));
        }
        let mut w = dqmr::vehicle::RotorVector::zeros();
        w.as_mut_slice()[..n].copy_from_slice(s);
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
    Ok(PyArray1::from_slice(py, lin::z_coordinates(&state(&x)?).as_slice()))
}

fn attitude(field: &str, q: &Arr) -> PyResult<UnitQuaternion<f64>> {
    let q = dq::from_wxyz(&vector::<4>(field, q)?);
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(PyValueError::new_err(format!(
            "{field} = [{}, {}, {}, {}]: expected a unit quaternion [w, x, y, z] (norm {})",
            q.w, q.i, q.j, q.k, q.norm()
        )));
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

/// Flies the vehicle from x0 to hold a pose with the feedback-linearizing PD law, motors and
/// rotor limits included. Returns the log as numpy arrays and `error` (None, or why it stopped).
#[pyfunction]
#[pyo3(signature = (vehicle, x0, position, attitude_wxyz, kp = 4.0, kd = 4.0, duration = 5.0, physics_dt = 1e-3, physics_per_control = 2, g = dqmr::vehicle::GRAVITY))]
#[allow(clippy::too_many_arguments)]
fn fly_pose_hold<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    x0: Arr<'py>,
    position: Arr<'py>,
    attitude_wxyz: Arr<'py>,
    kp: f64,
    kd: f64,
    duration: f64,
    physics_dt: f64,
    physics_per_control: usize,
    g: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let x0 = state(&x0)?;
    let p = Vector3::from(vector::<3>("position", &position)?);
    let q = attitude("attitude_wxyz", &attitude_wxyz)?;
    if !(duration.is_finite() && duration > 0.0) {
        return Err(PyValueError::new_err(format!("duration = {duration}: expected a finite number of seconds > 0")));
    }
    let rates = Rates::new(physics_dt, physics_per_control).map_err(value_error)?;
    body(vehicle, g)?;
    let gains = Gains::uniform(kp, kd).map_err(value_error)?;
    let mut c = PoseHold::new(&vehicle.inner, g, gains, &p, &q).map_err(value_error)?;
    let flight = py.detach(|| sim::fly(&vehicle.inner, g, x0, &mut c, &rates, duration));
    let n = vehicle.inner.n_rotors();
    let log = &flight.log;
    let rows = log.t.len();
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_slice(py, &log.t))?;
    let xs: Vec<_> = log.states.iter().map(State::to_vector).collect();
    d.set_item("x", matrix(py, rows, 14, |i, k| xs[i][k]))?;
    d.set_item("position", matrix(py, rows, 3, |i, k| log.states[i].position()[k]))?;
    d.set_item("rotor_speeds", matrix(py, rows, n, |i, k| log.speeds[i][k]))?;
    d.set_item("rotor_commands", matrix(py, rows, n, |i, k| log.commands[i][k]))?;
    d.set_item("saturated", PyArray1::from_vec(py, log.saturated.iter().map(|s| *s as u8 as f64).collect()))?;
    d.set_item("error", flight.outcome.err().map(|e| e.to_string()))?;
    Ok(d)
}

/// The compiled core of dqmr.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVehicle>()?;
    m.add_function(wrap_pyfunction!(linearize, m)?)?;
    m.add_function(wrap_pyfunction!(linearizing_input, m)?)?;
    m.add_function(wrap_pyfunction!(state_derivative, m)?)?;
    m.add_function(wrap_pyfunction!(z_coordinates, m)?)?;
    m.add_function(wrap_pyfunction!(state_from_pose, m)?)?;
    m.add_function(wrap_pyfunction!(fly_pose_hold, m)?)?;
    m.add("GRAVITY", dqmr::vehicle::GRAVITY)?;
    Ok(())
}
