//! PX4's NED/FRD frames to dqmr's ENU/FLU for whole logs ([`dqmr::frames`]).

use crate::convert::{points, Arr2};
use crate::errors::ScenarioError;
use dqmr::frames;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// How far from 1 a logged quaternion's norm may be (PX4 logs float32) before it is refused;
/// NaN is refused too.
const UNIT_TOLERANCE: f64 = 1e-3;

fn rows3<'py>(py: Python<'py>, v: &[Vector3<f64>]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((v.len(), 3), |(i, k)| v[i][k]).into_pyarray(py)
}

/// Positions (N, 3, NED, m), attitudes (N, 4, w x y z, FRD body to NED) and optionally
/// velocities (N, 3, NED, m/s) as dqmr's: `positions` and `velocities` in ENU, `attitudes`
/// FLU body to ENU (w x y z).
#[pyfunction]
#[pyo3(signature = (positions_ned, attitudes_ned_frd, velocities_ned = None))]
pub(crate) fn from_px4<'py>(py: Python<'py>, positions_ned: Arr2<'py>, attitudes_ned_frd: Arr2<'py>, velocities_ned: Option<Arr2<'py>>) -> PyResult<Bound<'py, PyDict>> {
    let p = points("positions_ned", &positions_ned)?;
    let q = attitudes_ned_frd.as_array();
    if q.ncols() != 4 || q.nrows() != p.len() {
        return Err(ScenarioError::new_err(format!("attitudes_ned_frd: expected an ({}, 4) array (w, x, y, z per position), got shape {:?}", p.len(), q.shape())));
    }
    let mut attitudes = Array2::zeros((p.len(), 4));
    for (i, r) in q.rows().into_iter().enumerate() {
        let raw = Quaternion::new(r[0], r[1], r[2], r[3]);
        if (raw.norm() - 1.0).abs().partial_cmp(&UNIT_TOLERANCE) != Some(std::cmp::Ordering::Less) {
            return Err(ScenarioError::new_err(format!("attitudes_ned_frd[{i}] = {:?}: expected a unit quaternion [w, x, y, z] (norm {})", r.to_vec(), raw.norm())));
        }
        let dq = frames::attitude_from_ned_frd(&UnitQuaternion::from_quaternion(raw));
        attitudes.row_mut(i).assign(&numpy::ndarray::arr1(&[dq.w, dq.i, dq.j, dq.k]));
    }
    let d = PyDict::new(py);
    d.set_item("positions", rows3(py, &p.iter().map(frames::ned_to_enu).collect::<Vec<_>>()))?;
    d.set_item("attitudes", attitudes.into_pyarray(py))?;
    let velocities = match velocities_ned {
        Some(v) => {
            let v = points("velocities_ned", &v)?;
            if v.len() != p.len() {
                return Err(ScenarioError::new_err(format!("velocities_ned: expected {} rows (one per position), got {}", p.len(), v.len())));
            }
            Some(rows3(py, &v.iter().map(frames::ned_to_enu).collect::<Vec<_>>()))
        }
        None => None,
    };
    d.set_item("velocities", velocities)?;
    Ok(d)
}
