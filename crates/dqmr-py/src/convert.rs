//! Python ⇄ Rust conversions: array-likes in (checked, with the argument named), numpy arrays
//! out, dicts to TOML.

use crate::errors::{core_error, ScenarioError};
use dqmr::control::Plan;
use dqmr::dq;
use dqmr::dynamics::State;
use nalgebra::{UnitQuaternion, Vector3};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A float array-like argument of `D` dimensions (a list, any numeric dtype, any strides). A
/// value that is not one is a ValueError saying what was expected (PyO3 adds the note "while
/// processing 'x'" naming the argument), instead of numpy's bare "could not convert string to
/// float" or a TypeError "dimensionality mismatch".
pub(crate) struct Floats<'py, D: numpy::ndarray::Dimension>(numpy::PyArrayLike<'py, f64, D, AllowTypeChange>);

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
            return Err(ScenarioError::new_err("expected real numbers, got complex ones"));
        }
        numpy::PyArrayLike::extract(ob).map(Floats).map_err(|e| {
            let dims = D::NDIM.map_or("an".to_string(), |n| format!("a {n}-D"));
            ScenarioError::new_err(format!("expected {dims} array of numbers ({})", e.value(ob.py()).to_string().replace('\n', " ")))
        })
    }
}

pub(crate) type Arr<'py> = Floats<'py, numpy::ndarray::Ix1>;
pub(crate) type Arr2<'py> = Floats<'py, numpy::ndarray::Ix2>;
pub(crate) type MatrixAndVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);
pub(crate) type VectorPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);
pub(crate) type VectorTriple<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);
pub(crate) type Values<'a> = std::borrow::Cow<'a, [f64]>;

/// A 1-D float array of exactly `n` finite entries, or a ValueError naming `field`.
pub(crate) fn vector<const N: usize>(field: &str, a: &Arr) -> PyResult<[f64; N]> {
    let s = contiguous(a);
    if s.len() != N {
        return Err(ScenarioError::new_err(format!("{field}: expected {N} numbers, got {}", s.len())));
    }
    if !s.iter().all(|x| x.is_finite()) {
        return Err(ScenarioError::new_err(format!("{field} = {s:?}: expected finite numbers (no NaN or infinity)")));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&s);
    Ok(out)
}

pub(crate) fn state(x: &Arr) -> PyResult<State> {
    State::from_slice(&vector::<14>("x", x)?).map_err(core_error)
}

/// A unit quaternion [w, x, y, z], or a ValueError naming `field`.
pub(crate) fn attitude(field: &str, q: &Arr) -> PyResult<UnitQuaternion<f64>> {
    let q = dq::from_wxyz(&vector::<4>(field, q)?);
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(ScenarioError::new_err(format!("{field} = [{}, {}, {}, {}]: expected a unit quaternion [w, x, y, z] (norm {})", q.w, q.i, q.j, q.k, q.norm())));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// `values`, computed by `what` from finite inputs, or a DivergedError saying which of them took
/// it out of the floats (`inputs`: the arguments, named): a huge finite input (ω = 1e300, rotor
/// speeds of 1e200) squares past them.
pub(crate) fn finite_result<'a>(what: &str, values: &'a [f64], inputs: impl FnOnce() -> String) -> PyResult<&'a [f64]> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(crate::errors::DivergedError::new_err(format!("{what} is not finite for {}: expected inputs whose squares are finite numbers", inputs())))
    }
}

pub(crate) fn matrix<'py>(py: Python<'py>, rows: usize, cols: usize, f: impl Fn(usize, usize) -> f64) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows, cols), |(i, j)| f(i, j)).into_pyarray(py)
}

/// The rows of an (N, 3) array as points, or a ValueError naming `field`.
pub(crate) fn points(field: &str, a: &Arr2) -> PyResult<Vec<Vector3<f64>>> {
    let a = a.as_array();
    if a.ncols() != 3 {
        return Err(ScenarioError::new_err(format!("{field}: expected an (N, 3) array, got shape {:?}", a.shape())));
    }
    let pts: Vec<Vector3<f64>> = a.rows().into_iter().map(|r| Vector3::new(r[0], r[1], r[2])).collect();
    if let Some(i) = pts.iter().position(|p| !p.iter().all(|x| x.abs() <= dqmr::path::MAX_COORDINATE)) {
        return Err(ScenarioError::new_err(format!("{field}[{i}] = {:?}: expected finite coordinates within ±{:e} m", pts[i].as_slice(), dqmr::path::MAX_COORDINATE)));
    }
    Ok(pts)
}

/// The rows of an (N, 4) array as unit quaternions [w, x, y, z] (normalized: a log's float32
/// rounding), or a ValueError naming `field` and the row.
pub(crate) fn quaternions(field: &str, a: &Arr2) -> PyResult<Vec<UnitQuaternion<f64>>> {
    let a = a.as_array();
    if a.ncols() != 4 {
        return Err(ScenarioError::new_err(format!("{field}: expected an (N, 4) array of quaternions w, x, y, z, got shape {:?}", a.shape())));
    }
    a.rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            let q = nalgebra::Quaternion::new(r[0], r[1], r[2], r[3]);
            if !(q.coords.iter().all(|x| x.is_finite()) && (q.norm() - 1.0).abs() < 1e-3) {
                return Err(ScenarioError::new_err(format!("{field}[{i}] = {:?}: expected a unit quaternion [w, x, y, z]", r.to_vec())));
            }
            Ok(UnitQuaternion::from_quaternion(q))
        })
        .collect()
}

/// The entries of a 1-D array, copied only where it is not contiguous (a column `log[:, 0]`).
pub(crate) fn contiguous<'a>(a: &'a Arr) -> Values<'a> {
    match a.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(a.as_array().to_vec()),
    }
}

/// A 1-D array of finite numbers, or a ValueError naming `field`.
pub(crate) fn values<'a>(field: &str, a: &'a Arr) -> PyResult<Values<'a>> {
    let s = contiguous(a);
    if let Some(i) = s.iter().position(|x| !x.is_finite()) {
        return Err(ScenarioError::new_err(format!("{field}[{i}] = {}: expected finite numbers", s[i])));
    }
    Ok(s)
}

/// How deep a dict may nest tables and arrays on its way to TOML.
const MAX_DEPTH: usize = 64;

/// Python object → TOML value, so keyword overrides go through the same validation as files.
pub(crate) fn to_toml(field: &str, obj: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // Every level adds a `.key` or `[i]` to the field's name: its count is the depth. No
    // scenario nests beyond a few levels, and a deep one would exhaust the stack.
    if field.matches(['.', '[']).count() > MAX_DEPTH {
        return Err(ScenarioError::new_err(format!("{}…: expected tables and arrays nested at most {MAX_DEPTH} deep", &field[..field.len().min(60)])));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let n = obj.extract::<i64>().map_err(|_| ScenarioError::new_err(format!("{field} = {obj}: expected an integer of at most 64 bits (|n| < 2⁶³)")))?;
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
    Err(ScenarioError::new_err(format!("{field} = {}: expected a number, a string, a boolean, a list or a table (got a {})", obj.repr()?, obj.get_type().name()?)))
}

/// A dict as the TOML table `field`.
pub(crate) fn table(d: &Bound<'_, PyDict>, field: &str) -> PyResult<toml::Table> {
    match to_toml(field, d.as_any())? {
        toml::Value::Table(t) => Ok(t),
        _ => unreachable!("a dict converts to a table"),
    }
}

/// The flight dicts' and logs' `plan` column: a step's [`Plan`] by its code, 0 within the margin,
/// 1 beyond it at the schedule's pace, 2 below the pace.
pub(crate) const PLANS: [Plan; 3] = [Plan::Margin, Plan::BeyondMargin, Plan::BelowPace];

/// The code of `plan` in [`PLANS`].
pub(crate) fn plan_code(plan: Plan) -> u8 {
    match plan {
        Plan::Margin => 0,
        Plan::BeyondMargin => 1,
        Plan::BelowPace => 2,
    }
}
