//! The model and its feedback linearization at a state: `linearize`, `linearizing_input`,
//! `state_derivative`, `z_coordinates`, `state_from_pose`.

use crate::convert::{attitude, finite_result, matrix, state, vector, Arr, MatrixAndVector};
use crate::errors::{core_error, ScenarioError};
use crate::vehicle::PyVehicle;
use dqmr::dynamics::{RigidBody, State};
use dqmr::linearize as lin;
use dqmr::Wrench;
use nalgebra::{Vector3, Vector6};
use numpy::PyArray1;
use pyo3::prelude::*;

/// The rates and gravity of a state, for an error about what they made.
fn described(x: &State, g: f64) -> String {
    format!("ω = {:?}, v = {:?}, g = {g}", x.omega.as_slice(), x.v.as_slice())
}

fn body(vehicle: &PyVehicle, g: f64) -> PyResult<RigidBody> {
    if !g.is_finite() || g < 0.0 {
        return Err(ScenarioError::new_err(format!("g = {g}: expected a finite number >= 0")));
    }
    Ok(RigidBody::of(&vehicle.inner, g))
}

/// (E, D) of the feedback linearization at state x = [q_r(4), q_d(4), ω(3), v(3)]:
/// ÿ = D + E (u + [0; f_g]) for u = [τ; f].
#[pyfunction]
#[pyo3(signature = (vehicle, x, g = dqmr::vehicle::GRAVITY))]
pub(crate) fn linearize<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, g: f64) -> PyResult<MatrixAndVector<'py>> {
    let x = state(&x)?;
    let l = lin::linearize(&body(vehicle, g)?, &x).map_err(core_error)?;
    finite_result("linearize: (E, D)", l.e.as_slice().iter().chain(l.d.as_slice()).copied().collect::<Vec<_>>().as_slice(), || described(&x, g))?;
    Ok((matrix(py, 6, 6, |i, k| l.e[(i, k)]), PyArray1::from_slice(py, l.d.as_slice())))
}

/// The linearizing input (20) with the gravity term (25): u = [τ; f] such that ÿ = μ.
#[pyfunction]
#[pyo3(signature = (vehicle, x, mu, g = dqmr::vehicle::GRAVITY))]
pub(crate) fn linearizing_input<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, mu: Arr<'py>, g: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mu = Vector6::from(vector::<6>("mu", &mu)?);
    let x = state(&x)?;
    let u = lin::linearizing_input(&body(vehicle, g)?, &x, &mu).map_err(core_error)?;
    let u = u.torque_first();
    Ok(PyArray1::from_slice(py, finite_result("linearizing_input: u", u.as_slice(), || format!("{}, mu = {:?}", described(&x, g), mu.as_slice()))?))
}

/// The model (11)–(13): ẋ for state x under the body wrench u = [τ; f] (gravity added).
#[pyfunction]
#[pyo3(signature = (vehicle, x, u, g = dqmr::vehicle::GRAVITY))]
pub(crate) fn state_derivative<'py>(py: Python<'py>, vehicle: &PyVehicle, x: Arr<'py>, u: Arr<'py>, g: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let u = Wrench::from_torque_first(&Vector6::from(vector::<6>("u", &u)?));
    let x = state(&x)?;
    let dx = body(vehicle, g)?.derivative(&x, &u);
    Ok(PyArray1::from_slice(py, finite_result("state_derivative: ẋ", dx.as_slice(), || format!("{}, u = {:?}", described(&x, g), u.torque_first().as_slice()))?))
}

/// z = [y; ẏ] (12) of a state.
#[pyfunction]
pub(crate) fn z_coordinates<'py>(py: Python<'py>, x: Arr<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(PyArray1::from_slice(py, dqmr::outputs::z_coordinates(&state(&x)?).as_slice()))
}

/// The state x = [q_r, q_d, ω, v] of position p (world), attitude q = [w, x, y, z] (body to
/// world), body rate ω and body-frame velocity v; q_r0 >= 0.
#[pyfunction]
#[pyo3(signature = (position, attitude_wxyz, omega = None, v = None))]
pub(crate) fn state_from_pose<'py>(
    py: Python<'py>,
    position: Arr<'py>,
    attitude_wxyz: Arr<'py>,
    omega: Option<Arr<'py>>,
    v: Option<Arr<'py>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = Vector3::from(vector::<3>("position", &position)?);
    let q = attitude("attitude_wxyz", &attitude_wxyz)?;
    let w = omega.map(|a| vector::<3>("omega", &a)).transpose()?.map(Vector3::from).unwrap_or_default();
    let v = v.map(|a| vector::<3>("v", &a)).transpose()?.map(Vector3::from).unwrap_or_default();
    Ok(PyArray1::from_slice(py, State::from_pose(&p, &q, w, v).to_vector().as_slice()))
}
