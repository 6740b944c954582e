//! MuJoCo as a [`Plant`] of the core's closed loop, so that a MuJoCo flight runs the same loop,
//! disturbances, noise and log as a native one, without a Python call per step.
//!
//! MuJoCo itself is the `mujoco` Python package's: its `MjModel`/`MjData` (whose numpy views
//! point into MuJoCo's own buffers) and its `mj_step`, called through the C ABI at the address
//! the package's shared library gives (see `python/dqmr/mujoco_backend.py`). The generated model
//! carries the rotors (thrust and drag torque as actuators with first-order dynamics); what the
//! core adds here is everything else that acts on the vehicle, rotor drag against the air and
//! the disturbances' force and torque, as `xfrc_applied` on the body, and the hold as the weld.

use crate::errors::ScenarioError;
use dqmr::dynamics::{Environment, Multirotor, State};
use dqmr::sim::Plant;
use dqmr::vehicle::{RotorVector, Vehicle};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::ffi::c_void;

type StepFn = unsafe extern "C" fn(*const c_void, *mut c_void);

/// Raw views of the MuJoCo buffers the loop reads and writes.
struct Buffers {
    qpos: *mut f64,
    qvel: *mut f64,
    act: Option<*mut f64>,
    ctrl: *mut f64,
    xfrc: *mut f64,
    eq_active: *mut bool,
    eq_data: *mut f64,
    /// For each rotor that spins up and down at different rates: its index, its filter's time
    /// constant (`actuator_dynprm[i][0]`, set before each step) and its `[tau_up, tau_down]`.
    lags: Vec<(usize, *mut f64, [f64; 2])>,
    /// MuJoCo's count of "NaN, Inf or huge value in QACC": it then resets the simulation.
    bad_qacc: *const i32,
}

/// A vehicle in MuJoCo. Holds the Python model and data (and so MuJoCo's buffers) alive.
#[pyclass(name = "MujocoPlant", module = "dqmr", unsendable)]
pub struct MujocoPlant {
    _objects: (Py<PyAny>, Py<PyAny>),
    model: *const c_void,
    data: *mut c_void,
    mj_step: StepFn,
    buf: Buffers,
    air: Multirotor,
    k_f: RotorVector,
    n: usize,
    /// MuJoCo's fixed step, s.
    pub timestep: f64,
}

/// The buffer of `owner.name` (row `row` of it, if given), contiguous and at least `len` long.
fn buffer<T: numpy::Element>(owner: &Bound<'_, PyAny>, name: &str, row: Option<usize>, len: usize) -> PyResult<*mut T> {
    let mut a = owner.getattr(name)?;
    if let Some(r) = row {
        a = a.get_item(r)?;
    }
    let a = a.cast_into::<PyArray1<T>>().map_err(|e| ScenarioError::new_err(format!("MuJoCo {name}: {e}")))?;
    if !a.is_contiguous() || a.len() < len {
        return Err(ScenarioError::new_err(format!("MuJoCo {name}: expected a contiguous array of at least {len}, got {:?}", a.shape())));
    }
    Ok(a.data())
}

/// Where MuJoCo counts the warning `name` (`data.warning.number` is a strided view).
fn warning_count(data: &Bound<'_, PyAny>, name: &str) -> PyResult<*const i32> {
    let index: usize = data.py().import("mujoco")?.getattr("mjtWarning")?.getattr(name)?.extract()?;
    let numbers = data.getattr("warning")?.getattr("number")?.cast_into::<PyArray1<i32>>().map_err(|e| ScenarioError::new_err(format!("MuJoCo warning.number: {e}")))?;
    if numbers.len() <= index {
        return Err(ScenarioError::new_err(format!("MuJoCo warning.number: {} entries, expected more than {index}", numbers.len())));
    }
    Ok(numbers.data().cast::<u8>().wrapping_offset(numbers.strides()[0] * index as isize).cast::<i32>())
}

#[pymethods]
impl MujocoPlant {
    /// `model` and `data` of the model `mujoco_backend.mjcf(vehicle)` generated, and the address
    /// of MuJoCo's `mj_step` in the library that `mujoco` loaded. Internal: build it through
    /// `mujoco_backend.Plant`, which passes the right address (any other is undefined behaviour).
    #[new]
    fn new(vehicle: &crate::vehicle::PyVehicle, gravity: f64, model: Bound<'_, PyAny>, data: Bound<'_, PyAny>, mj_step: usize) -> PyResult<Self> {
        let v: &Vehicle = &vehicle.inner;
        let n = v.n_rotors();
        let id = |kind: &str, name: &str| -> PyResult<usize> { model.call_method1(kind, (name,))?.getattr("id")?.extract() };
        let (body, hold) = (id("body", "vehicle")?, id("equality", "hold")?);
        let nu: usize = model.getattr("nu")?.extract()?;
        let na: usize = model.getattr("na")?.extract()?;
        if nu != n || (na != 0 && na != n) {
            return Err(ScenarioError::new_err(format!("MuJoCo model: {nu} actuators and {na} actuator states, expected {n} (one per rotor)")));
        }
        if mj_step == 0 {
            return Err(ScenarioError::new_err("mj_step: a null address"));
        }
        let buf = Buffers {
            qpos: buffer(&data, "qpos", None, 7)?,
            qvel: buffer(&data, "qvel", None, 6)?,
            act: if na > 0 { Some(buffer(&data, "act", None, n)?) } else { None },
            ctrl: buffer(&data, "ctrl", None, n)?,
            xfrc: buffer(&data, "xfrc_applied", Some(body), 6)?,
            eq_active: buffer::<bool>(&data, "eq_active", None, hold + 1)?.wrapping_add(hold),
            eq_data: buffer(&model, "eq_data", Some(hold), 10)?,
            lags: (0..n)
                .filter(|&i| na > 0 && v.rotors()[i].tau_up != v.rotors()[i].tau_down)
                .map(|i| Ok((i, buffer(&model, "actuator_dynprm", Some(i), 1)?, [v.rotors()[i].tau_up, v.rotors()[i].tau_down])))
                .collect::<PyResult<_>>()?,
            bad_qacc: warning_count(&data, "mjWARN_BADQACC")?,
        };
        let model_ptr = model.getattr("_address")?.extract::<usize>()? as *const c_void;
        let data_ptr = data.getattr("_address")?.extract::<usize>()? as *mut c_void;
        // SAFETY: the caller passes the address of `mj_step(const mjModel*, mjData*)`.
        let mj_step = unsafe { std::mem::transmute::<usize, StepFn>(mj_step) };
        let timestep: f64 = model.getattr("opt")?.getattr("timestep")?.extract()?;
        let mut k_f = RotorVector::zeros();
        for (i, r) in v.rotors().iter().enumerate() {
            k_f[i] = r.k_f;
        }
        Ok(MujocoPlant { _objects: (model.unbind(), data.unbind()), model: model_ptr, data: data_ptr, mj_step, buf, air: Multirotor::new(v.clone(), gravity), k_f, n, timestep })
    }
}

impl MujocoPlant {
    /// Whether this plant was built for `vehicle` under `gravity`.
    pub fn is_for(&self, vehicle: &Vehicle, gravity: f64) -> bool {
        let own = &self.air.vehicle;
        own.mass() == vehicle.mass() && own.inertia() == vehicle.inertia() && own.rotors() == vehicle.rotors() && self.air.body.gravity == gravity
    }

    /// At rest at `x`, actuator states at the thrusts of `speeds`, no hold.
    pub fn reset(&mut self, x: &State, speeds: &RotorVector) {
        let (p, q) = (x.position(), x.attitude());
        let (v, w) = (x.velocity_world(), x.omega);
        // SAFETY (here and below): the buffers belong to `_objects`, which this plant keeps alive,
        // and have the lengths checked in `new`.
        unsafe {
            for (k, value) in [p.x, p.y, p.z, q.w, q.i, q.j, q.k].into_iter().enumerate() {
                *self.buf.qpos.add(k) = value;
            }
            for (k, value) in [v.x, v.y, v.z, w.x, w.y, w.z].into_iter().enumerate() {
                *self.buf.qvel.add(k) = value;
            }
            for i in 0..self.n {
                let thrust = self.k_f[i] * speeds[i] * speeds[i];
                *self.buf.ctrl.add(i) = thrust;
                if let Some(act) = self.buf.act {
                    *act.add(i) = thrust;
                }
            }
            *self.buf.eq_active = false;
        }
    }

    fn attitude(&self) -> UnitQuaternion<f64> {
        let q = unsafe { std::slice::from_raw_parts(self.buf.qpos.add(3), 4) };
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
    }

    /// Thrust of actuator `i` (its filter state, or its control without dynamics), N.
    fn thrust(&self, i: usize) -> f64 {
        unsafe { *self.buf.act.unwrap_or(self.buf.ctrl).add(i) }
    }

    /// Switches the weld on, keeping the current pose (its relpose is the world seen from the
    /// body, the inverse of the body pose), or off.
    fn hold(&mut self, on: bool) {
        unsafe {
            if on && !*self.buf.eq_active {
                let inv = self.attitude().inverse();
                let p = Vector3::from_column_slice(std::slice::from_raw_parts(self.buf.qpos, 3));
                let rel = inv * -p;
                for (k, value) in [rel.x, rel.y, rel.z, inv.w, inv.i, inv.j, inv.k].into_iter().enumerate() {
                    *self.buf.eq_data.add(3 + k) = value;
                }
                std::ptr::write_bytes(self.buf.qvel, 0, 6);
            }
            *self.buf.eq_active = on;
        }
    }
}

impl Plant for MujocoPlant {
    /// x from the free joint: MuJoCo's linear velocity is in the world frame, its angular one in
    /// the body frame.
    fn state(&self) -> State {
        let (qpos, qvel) = unsafe { (std::slice::from_raw_parts(self.buf.qpos, 7), std::slice::from_raw_parts(self.buf.qvel, 6)) };
        let q = self.attitude();
        let p = Vector3::from_column_slice(&qpos[..3]);
        let v_world = Vector3::from_column_slice(&qvel[..3]);
        State::from_pose(&p, &q, Vector3::from_column_slice(&qvel[3..]), q.inverse_transform_vector(&v_world))
    }

    /// Speeds of the actuators' thrusts, `w = √(T / k_f)`.
    fn speeds(&self) -> RotorVector {
        let mut w = RotorVector::zeros();
        for i in 0..self.n {
            w[i] = (self.thrust(i).max(0.0) / self.k_f[i]).sqrt();
        }
        w
    }

    /// Rotor drag and `env` are evaluated once per step, at its start (MuJoCo holds
    /// `xfrc_applied` over a step; the native RK4 re-evaluates them at each stage).
    fn step(&mut self, command: &RotorVector, env: &Environment, held: bool, _dt: f64) -> dqmr::Result<()> {
        self.hold(held);
        let x = self.state();
        let extra = self.air.air_and_external(&x, &self.speeds(), env);
        let q = self.attitude();
        let (f, tau) = (q * extra.force, q * extra.torque);
        unsafe {
            for (i, r) in self.air.vehicle.rotors().iter().enumerate() {
                let w = if command[i].is_nan() { r.w_min } else { command[i].clamp(r.w_min, r.w_max) };
                *self.buf.ctrl.add(i) = self.k_f[i] * w * w;
            }
            // A rotor asked for more thrust than it makes spins up (tau_up), else down, as the
            // native motor's lag switches on the sign of w_cmd − w over each step.
            for &(i, tau, [up, down]) in &self.buf.lags {
                *tau = if *self.buf.ctrl.add(i) > self.thrust(i) { up } else { down };
            }
            for (k, value) in [f.x, f.y, f.z, tau.x, tau.y, tau.z].into_iter().enumerate() {
                *self.buf.xfrc.add(k) = value;
            }
            let bad = *self.buf.bad_qacc;
            (self.mj_step)(self.model, self.data);
            if *self.buf.bad_qacc != bad {
                return Err(dqmr::Error::Diverged { t: f64::NAN, reason: "MuJoCo found NaN, Inf or a huge value in the accelerations and reset its simulation".into() });
            }
        }
        Ok(())
    }
}
