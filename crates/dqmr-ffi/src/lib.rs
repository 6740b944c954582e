//! dqmr's controllers and native plant behind a C ABI, for a flight stack's module (a PX4
//! module, a ROS 2 node) or any program that can call C. The header is `include/dqmr.h`,
//! generated from this file by cbindgen (`tests/header.rs` keeps it current); docs/embedded.md
//! says what goes in, in which frames and units, at which rates.
//!
//! Every function returns a [`DqmrStatus`]; on anything but [`DqmrStatus::Ok`] the calling
//! thread's [`dqmr_last_error`] says what went wrong, naming the field or the reason. No call
//! panics or aborts across the boundary: a panic inside is caught, reported as
//! [`DqmrStatus::Panicked`], and the handle it happened in refuses further use. A control step
//! ([`dqmr_controller_command`]) allocates nothing, but for `mpcc`'s, whose QP solver allocates
//! at each solve. The doc comments of the exported items
//! become the header's, so they name things as C does.
//!
//! ```
//! use dqmr_ffi::*;
//! use std::ffi::CString;
//! let toml = CString::new(std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap();
//! let name = CString::new("recovery-optimal").unwrap();
//! let mut c = std::ptr::null_mut();
//! assert_eq!(unsafe { dqmr_controller_new(toml.as_ptr(), name.as_ptr(), &mut c) }, DqmrStatus::Ok);
//! // Hovering where the path starts, as the paper's flight does.
//! let x = DqmrState { position: [1.0, 0.0, 0.0], attitude: [1.0, 0.0, 0.0, 0.0], velocity: [0.0; 3], angular_velocity: [0.0; 3] };
//! let mut cmd = DqmrCommand::default();
//! assert_eq!(unsafe { dqmr_controller_command(c, 0.0, &x, &mut cmd) }, DqmrStatus::Ok);
//! assert_eq!(cmd.rotor_count, 6);
//! assert!(cmd.rotor_speeds[..6].iter().all(|w| *w > 0.0));
//! unsafe { dqmr_controller_free(c) };
//! ```

use dqmr::control::{Command, Controller, Output};
use dqmr::dynamics::State;
use dqmr::flight::{self, Episode};
use dqmr::frames::Px4State;
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr::vehicle::{RotorVector, MAX_ROTORS as CORE_MAX_ROTORS};
use nalgebra::{Quaternion, UnitQuaternion};
use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Most rotors a vehicle may have: the length of `DqmrCommand.rotor_speeds`.
pub const DQMR_MAX_ROTORS: usize = 12;
const _: () = assert!(DQMR_MAX_ROTORS == CORE_MAX_ROTORS);

/// How far from 1 the norm of an attitude quaternion may be (an estimator's float32) before it
/// is refused; within it, the quaternion is normalised.
pub const DQMR_UNIT_TOLERANCE: f64 = 1e-3;

/// What a call did.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DqmrStatus {
    /// It worked.
    Ok = 0,
    /// A pointer argument was null.
    NullArgument = 1,
    /// An argument was out of its domain: text not UTF-8, a state not finite or not a unit
    /// quaternion, a buffer too small, a wrong rotor count.
    InvalidArgument = 2,
    /// The scenario text could not be read, or does not describe a flyable scenario, or names
    /// no such controller.
    InvalidScenario = 3,
    /// The controller could not compute a command for this state (rare: the outputs are read
    /// in charts that re-anchor, so every attitude flies; docs/model.md).
    ControlFailed = 4,
    /// The simulated flight has ended: all its steps flown, or stopped (crashed, diverged).
    FlightEnded = 5,
    /// A bug inside dqmr; the handle it happened in is no longer usable.
    Panicked = 6,
}

/// A state estimate in dqmr's frames: world ENU (x east, y north, z up), body FLU (x forward,
/// y left, z up). `dqmr_state_from_px4` converts PX4's NED/FRD.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DqmrState {
    /// Centre of mass in the world frame, m.
    pub position: [f64; 3],
    /// Body to world, unit quaternion `[w, x, y, z]`.
    pub attitude: [f64; 4],
    /// Velocity of the centre of mass in the body frame, m/s.
    pub velocity: [f64; 3],
    /// Body angular rate in the body frame, rad/s.
    pub angular_velocity: [f64; 3],
}

/// A state estimate as PX4 publishes it: `vehicle_local_position` (x, y, z, vx, vy, vz),
/// `vehicle_attitude.q`, `vehicle_angular_velocity.xyz`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DqmrPx4State {
    /// Position in the local NED frame, m.
    pub position_ned: [f64; 3],
    /// FRD body to NED world, unit quaternion `[w, x, y, z]`.
    pub attitude: [f64; 4],
    /// Velocity in the local NED frame, m/s.
    pub velocity_ned: [f64; 3],
    /// Body rate in FRD, rad/s.
    pub angular_velocity_frd: [f64; 3],
}

/// One control step's output, with what a log wants besides the rotor speeds.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DqmrCommand {
    /// Rotor speed commands, rad/s, within each rotor's limits: the first `rotor_count` entries,
    /// in the order of the scenario's `[[vehicle.rotors]]` (or its preset's: `dqmr vehicle NAME`).
    pub rotor_speeds: [f64; DQMR_MAX_ROTORS],
    /// The vehicle's rotor count.
    pub rotor_count: usize,
    /// The body wrench the controller asked for, `[f_x, f_y, f_z, τ_x, τ_y, τ_z]`, N and N m (FLU).
    pub wrench_requested: [f64; 6],
    /// The body wrench the commanded speeds give, same layout.
    pub wrench_delivered: [f64; 6],
    /// Whether a rotor limit cut the wrench.
    pub saturated: bool,
    /// The linearizing input μ applied (NaN for the PID, which has none).
    pub mu: [f64; 6],
    /// The schedule's time of the reference the error was taken against, s: t for tracking and
    /// the PID, τ_ref (τ* moved towards t by ρ) for regulation and recovery, the time at which
    /// the schedule is where the reference is for recovery-optimal (t0 while it waits to start).
    pub tau: f64,
    /// τ* of maneuver regulation, s (NaN for controllers without it).
    pub tau_star: f64,
    /// ρ of the recovery term (NaN without recovery).
    pub rho: f64,
}

impl Default for DqmrCommand {
    fn default() -> Self {
        DqmrCommand {
            rotor_speeds: [0.0; DQMR_MAX_ROTORS],
            rotor_count: 0,
            wrench_requested: [0.0; 6],
            wrench_delivered: [0.0; 6],
            saturated: false,
            mu: [f64::NAN; 6],
            tau: f64::NAN,
            tau_star: f64::NAN,
            rho: f64::NAN,
        }
    }
}

/// A controller of a scenario (opaque).
pub struct DqmrController {
    inner: Box<dyn Controller>,
    rotors: usize,
    /// The time of the last command, which the next may not precede.
    last_t: f64,
    poisoned: bool,
}

/// A scenario's flight on dqmr's native plant, stepped from outside (opaque): its
/// disturbances, hold, sensor noise (the scenario's seed) and limits.
pub struct DqmrSim {
    inner: Episode,
    rotors: usize,
    period: f64,
    poisoned: bool,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Why a call failed, with its status.
struct Failure(DqmrStatus, String);

type Outcome<T> = Result<T, Failure>;

fn fail<T>(status: DqmrStatus, message: impl Into<String>) -> Outcome<T> {
    Err(Failure(status, message.into()))
}

/// Runs `f`, turning its failure or panic into a status and the thread's last error.
fn guarded(f: impl FnOnce() -> Outcome<()>) -> DqmrStatus {
    let failure = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => return DqmrStatus::Ok,
        Ok(Err(failure)) => failure,
        Err(panic) => {
            let what = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned()).unwrap_or_default();
            Failure(DqmrStatus::Panicked, format!("internal error (please report it): {what}"))
        }
    };
    let message = CString::new(failure.1.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = message);
    failure.0
}

/// A handle that a panic inside leaves unusable: its state may be half updated.
trait Handle {
    fn poisoned(&mut self) -> &mut bool;
}

impl Handle for DqmrController {
    fn poisoned(&mut self) -> &mut bool {
        &mut self.poisoned
    }
}

impl Handle for DqmrSim {
    fn poisoned(&mut self) -> &mut bool {
        &mut self.poisoned
    }
}

/// [`guarded`] on the handle behind `handle`, refused if null or poisoned.
fn on_handle<H: Handle>(handle: *mut H, f: impl FnOnce(&mut H) -> Outcome<()>) -> DqmrStatus {
    let Some(h) = (unsafe { handle.as_mut() }) else {
        return guarded(|| fail(DqmrStatus::NullArgument, "the handle is null"));
    };
    if *h.poisoned() {
        return guarded(|| fail(DqmrStatus::Panicked, "this handle panicked earlier and can no longer be used; create a new one"));
    }
    let status = guarded(|| f(h));
    if status == DqmrStatus::Panicked {
        // SAFETY: `f`, which borrowed the handle, has returned (by unwinding).
        *unsafe { &mut *handle }.poisoned() = true;
    }
    status
}

fn text<'a>(field: &str, p: *const c_char) -> Outcome<&'a str> {
    if p.is_null() {
        return fail(DqmrStatus::NullArgument, format!("{field} is null"));
    }
    unsafe { CStr::from_ptr(p) }.to_str().or_else(|e| fail(DqmrStatus::InvalidArgument, format!("{field}: expected UTF-8 text ({e})")))
}

fn reference<'a, T>(field: &str, p: *const T) -> Outcome<&'a T> {
    unsafe { p.as_ref() }.map_or_else(|| fail(DqmrStatus::NullArgument, format!("{field} is null")), Ok)
}

fn output<'a, T>(field: &str, p: *mut T) -> Outcome<&'a mut T> {
    unsafe { p.as_mut() }.map_or_else(|| fail(DqmrStatus::NullArgument, format!("{field} is null")), Ok)
}

fn scenario(toml: *const c_char) -> Outcome<Scenario> {
    Scenario::from_toml(text("scenario_toml", toml)?).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))
}

fn finite(field: &str, v: &[f64]) -> Outcome<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => fail(DqmrStatus::InvalidArgument, format!("{field}[{i}] = {}: expected a finite number", v[i])),
        None => Ok(()),
    }
}

fn unit(field: &str, q: &[f64; 4]) -> Outcome<UnitQuaternion<f64>> {
    finite(field, q)?;
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    if (raw.norm() - 1.0).abs() > DQMR_UNIT_TOLERANCE {
        return fail(DqmrStatus::InvalidArgument, format!("{field} = {q:?}: expected a unit quaternion [w, x, y, z] (norm {})", raw.norm()));
    }
    Ok(UnitQuaternion::from_quaternion(raw))
}

impl DqmrState {
    fn state(&self) -> Outcome<State> {
        finite("state.position", &self.position)?;
        finite("state.velocity", &self.velocity)?;
        finite("state.angular_velocity", &self.angular_velocity)?;
        let q = unit("state.attitude", &self.attitude)?;
        Ok(State::from_pose(&self.position.into(), &q, self.angular_velocity.into(), self.velocity.into()))
    }

    fn of(x: &State) -> Self {
        let q = x.attitude();
        DqmrState { position: x.position().into(), attitude: [q.w, q.i, q.j, q.k], velocity: x.v.into(), angular_velocity: x.omega.into() }
    }
}

impl DqmrCommand {
    fn set(&mut self, c: &Command, rotors: usize) {
        self.rotor_speeds.copy_from_slice(c.speeds.as_slice());
        self.rotor_count = rotors;
        self.wrench_requested.copy_from_slice(c.allocation.requested.force_first().as_slice());
        self.wrench_delivered.copy_from_slice(c.allocation.delivered.force_first().as_slice());
        self.saturated = c.allocation.saturated;
        self.mu.copy_from_slice(c.mu.as_slice());
        self.tau = c.tau;
        self.tau_star = c.tau_star;
        self.rho = c.rho;
    }
}

/// The calling thread's last error message: empty if no call on this thread has failed. The
/// text stays valid until the next failing call on the same thread.
#[no_mangle]
pub extern "C" fn dqmr_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// dqmr's version, `"MAJOR.MINOR.PATCH"` (static text).
#[no_mangle]
pub extern "C" fn dqmr_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// A PX4 state estimate (NED world, FRD body) in dqmr's frames (ENU world, FLU body).
///
/// # Safety
/// `px4` and `out` must be null or valid pointers.
#[no_mangle]
pub unsafe extern "C" fn dqmr_state_from_px4(px4: *const DqmrPx4State, out: *mut DqmrState) -> DqmrStatus {
    guarded(|| {
        let s = reference("px4", px4)?;
        let out = output("out", out)?;
        finite("px4.position_ned", &s.position_ned)?;
        finite("px4.velocity_ned", &s.velocity_ned)?;
        finite("px4.angular_velocity_frd", &s.angular_velocity_frd)?;
        let attitude = unit("px4.attitude", &s.attitude)?;
        let x = Px4State { position_ned: s.position_ned.into(), attitude, velocity_ned: s.velocity_ned.into(), angular_velocity_frd: s.angular_velocity_frd.into() };
        *out = DqmrState::of(&x.to_state());
        Ok(())
    })
}

/// The controller `controller` (`"tracking"`, `"pid"`, `"regulation"`, `"regulation-30"`,
/// `"recovery"`, `"recovery-paper"`, `"recovery-optimal"`, `"se3"`, `"se3-regulation"`, `"mpcc"`) of the scenario in `scenario_toml`
/// (a whole scenario file's text: `dqmr run` writes one, every default filled in, as
/// `scenario.toml`), its vehicle, path, schedule and gains. A scenario that inherits from
/// another (`base = ...`) is refused: resolve it first. Free it with `dqmr_controller_free`.
///
/// # Safety
/// `scenario_toml` and `controller` must be null or NUL-terminated strings, `out` null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_controller_new(scenario_toml: *const c_char, controller: *const c_char, out: *mut *mut DqmrController) -> DqmrStatus {
    guarded(|| {
        let out = output("out", out)?;
        *out = std::ptr::null_mut();
        let kind = ControllerKind::from_name(text("controller", controller)?).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))?;
        let s = scenario(scenario_toml)?;
        let inner = s.controller(kind).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))?;
        *out = Box::into_raw(Box::new(DqmrController { inner, rotors: s.vehicle().rotors().len(), last_t: f64::NEG_INFINITY, poisoned: false }));
        Ok(())
    })
}

/// The command for state estimate `state` at time `t` (s on the scenario's clock: 0 where the
/// flight starts, the path's motion from the schedule's `t0`), called once per control period
/// at any rate; a `t` before the previous call's is refused (`DQMR_STATUS_INVALID_ARGUMENT`).
/// Allocates nothing.
///
/// # Safety
/// `controller` must be null or from `dqmr_controller_new` and not freed; `state` and `out`
/// null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_controller_command(controller: *mut DqmrController, t: f64, state: *const DqmrState, out: *mut DqmrCommand) -> DqmrStatus {
    on_handle(controller, |c| {
        let x = reference("state", state)?.state()?;
        let out = output("out", out)?;
        if !(t.is_finite() && t >= c.last_t) {
            let previous = if c.last_t.is_finite() { format!(", at or after the previous call's {} s", c.last_t) } else { String::new() };
            return fail(DqmrStatus::InvalidArgument, format!("t = {t}: expected a finite time in s{previous}"));
        }
        let cmd = c.inner.command(t, &x).or_else(|e| fail(DqmrStatus::ControlFailed, format!("at t = {t} s: {e}")))?;
        c.last_t = t;
        out.set(&cmd, c.rotors);
        Ok(())
    })
}

/// The vehicle's rotor count (0 for a null handle).
///
/// # Safety
/// `controller` must be null or from `dqmr_controller_new` and not freed.
#[no_mangle]
pub unsafe extern "C" fn dqmr_controller_rotor_count(controller: *const DqmrController) -> usize {
    unsafe { controller.as_ref() }.map_or(0, |c| c.rotors)
}

/// Frees a controller (null is ignored).
///
/// # Safety
/// `controller` must be null or from `dqmr_controller_new`, freed once.
#[no_mangle]
pub unsafe extern "C" fn dqmr_controller_free(controller: *mut DqmrController) {
    if !controller.is_null() {
        drop(unsafe { Box::from_raw(controller) });
    }
}

/// The flight of the scenario in `scenario_toml` on dqmr's native plant, to fly one's own
/// controller against (or dqmr's, through `dqmr_controller_command`). Free it with
/// `dqmr_sim_free`.
///
/// # Safety
/// `scenario_toml` must be null or a NUL-terminated string, `out` null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_new(scenario_toml: *const c_char, out: *mut *mut DqmrSim) -> DqmrStatus {
    guarded(|| {
        let out = output("out", out)?;
        *out = std::ptr::null_mut();
        let s = scenario(scenario_toml)?;
        let inner = Episode::new(&s, s.spec().seed).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))?;
        *out = Box::into_raw(Box::new(DqmrSim { inner, rotors: s.vehicle().rotors().len(), period: s.rates().control_dt(), poisoned: false }));
        Ok(())
    })
}

/// Control steps of the whole flight (0 for a null handle).
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_length(sim: *const DqmrSim) -> usize {
    unsafe { sim.as_ref() }.map_or(0, |s| s.inner.length())
}

/// The control period, s: how often the controller is called (NaN for a null handle).
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_control_period(sim: *const DqmrSim) -> f64 {
    unsafe { sim.as_ref() }.map_or(f64::NAN, |s| s.period)
}

/// The time of this control step, s (NaN for a null handle).
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_time(sim: *const DqmrSim) -> f64 {
    unsafe { sim.as_ref() }.map_or(f64::NAN, |s| s.inner.time())
}

/// The state estimate of this control step (the scenario's sensor noise on the true state).
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed; `out` null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_estimate(sim: *mut DqmrSim, out: *mut DqmrState) -> DqmrStatus {
    on_handle(sim, |s| {
        *output("out", out)? = DqmrState::of(s.inner.estimate());
        Ok(())
    })
}

/// Flies one control period with the rotors commanded to `rotor_speeds` (`count` entries, the
/// vehicle's rotor count, rad/s, clamped to the rotors' limits). `DQMR_STATUS_FLIGHT_ENDED`
/// when the flight is over or stopped, with the reason.
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed; `rotor_speeds` null or valid for
/// `count` reads.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_step(sim: *mut DqmrSim, rotor_speeds: *const f64, count: usize) -> DqmrStatus {
    on_handle(sim, |s| {
        if rotor_speeds.is_null() {
            return fail(DqmrStatus::NullArgument, "rotor_speeds is null");
        }
        if count != s.rotors {
            return fail(DqmrStatus::InvalidArgument, format!("count = {count}: expected the vehicle's rotor count, {}", s.rotors));
        }
        let given = unsafe { std::slice::from_raw_parts(rotor_speeds, count) };
        finite("rotor_speeds", given)?;
        let mut speeds = RotorVector::zeros();
        speeds.as_mut_slice()[..count].copy_from_slice(given);
        s.inner.step(Output::Speeds(speeds)).map(|_| ()).or_else(|e| fail(DqmrStatus::FlightEnded, e.to_string()))
    })
}

/// The true state now (position, attitude, velocity, rate), for a log.
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new` and not freed; `out` null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_state(sim: *mut DqmrSim, out: *mut DqmrState) -> DqmrStatus {
    on_handle(sim, |s| {
        *output("out", out)? = DqmrState::of(&s.inner.state());
        Ok(())
    })
}

/// Frees a simulated flight (null is ignored).
///
/// # Safety
/// `sim` must be null or from `dqmr_sim_new`, freed once.
#[no_mangle]
pub unsafe extern "C" fn dqmr_sim_free(sim: *mut DqmrSim) {
    if !sim.is_null() {
        drop(unsafe { Box::from_raw(sim) });
    }
}

/// Flies `controller` over the scenario in Rust (what `dqmr run` flies) and writes, per control
/// step, its true state into `states` (null: not wanted) and its commanded rotor speeds into
/// `commands` (a row of the vehicle's rotor count each), at most `capacity` rows; `rows` gets the
/// rows written. A flight that stops early writes the rows it flew and returns
/// `DQMR_STATUS_FLIGHT_ENDED` with the reason. The reference an embedding checks its own loop
/// against.
///
/// # Safety
/// The strings must be null or NUL-terminated, `states` null or valid for `capacity` writes,
/// `commands` null or valid for `capacity` × rotor count writes, `rows` null or valid.
#[no_mangle]
pub unsafe extern "C" fn dqmr_fly(
    scenario_toml: *const c_char,
    controller: *const c_char,
    states: *mut DqmrState,
    commands: *mut f64,
    capacity: usize,
    rows: *mut usize,
) -> DqmrStatus {
    guarded(|| {
        let rows = output("rows", rows)?;
        *rows = 0;
        if commands.is_null() {
            return fail(DqmrStatus::NullArgument, "commands is null");
        }
        let kind = ControllerKind::from_name(text("controller", controller)?).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))?;
        let s = scenario(scenario_toml)?;
        let steps = s.rates().steps(s.duration());
        if capacity < steps {
            return fail(DqmrStatus::InvalidArgument, format!("capacity = {capacity}: expected at least the flight's {steps} control steps"));
        }
        let flown = flight::fly(&s, kind).or_else(|e| fail(DqmrStatus::InvalidScenario, e.to_string()))?;
        let log = &flown.flight.log;
        let n = s.vehicle().rotors().len();
        let out = unsafe { std::slice::from_raw_parts_mut(commands, log.len() * n) };
        for (row, c) in out.chunks_exact_mut(n).zip(&log.commands) {
            row.copy_from_slice(&c.as_slice()[..n]);
        }
        if !states.is_null() {
            let out = unsafe { std::slice::from_raw_parts_mut(states, log.len()) };
            for (o, x) in out.iter_mut().zip(&log.states) {
                *o = DqmrState::of(x);
            }
        }
        *rows = log.len();
        flown.flight.outcome.or_else(|e| fail(DqmrStatus::FlightEnded, e.to_string()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn last_error() -> String {
        unsafe { CStr::from_ptr(dqmr_last_error()) }.to_string_lossy().into_owned()
    }

    fn paper() -> CString {
        CString::new(std::fs::read_to_string("../../scenarios/paper.toml").unwrap()).unwrap()
    }

    struct Panicking;

    impl Controller for Panicking {
        fn command(&mut self, _: f64, _: &State) -> dqmr::Result<Command> {
            panic!("a bug")
        }
    }

    #[test]
    fn a_panic_is_a_status_and_poisons_its_handle() {
        let c = Box::into_raw(Box::new(DqmrController { inner: Box::new(Panicking), rotors: 6, last_t: f64::NEG_INFINITY, poisoned: false }));
        let x = DqmrState { attitude: [1.0, 0.0, 0.0, 0.0], ..Default::default() };
        let mut cmd = DqmrCommand::default();
        assert_eq!(unsafe { dqmr_controller_command(c, 0.0, &x, &mut cmd) }, DqmrStatus::Panicked);
        assert!(last_error().contains("a bug"), "{}", last_error());
        assert_eq!(unsafe { dqmr_controller_command(c, 0.0, &x, &mut cmd) }, DqmrStatus::Panicked);
        assert!(last_error().contains("can no longer be used"), "{}", last_error());
        unsafe { dqmr_controller_free(c) };
    }

    #[test]
    fn a_simulated_flight_refuses_wrong_rotor_counts_and_ends() {
        let text = CString::new("duration = 0.01\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n").unwrap();
        let mut sim = std::ptr::null_mut();
        assert_eq!(unsafe { dqmr_sim_new(text.as_ptr(), &mut sim) }, DqmrStatus::Ok);
        assert_eq!(unsafe { dqmr_sim_length(sim) }, 5);
        assert_eq!(unsafe { dqmr_sim_control_period(sim) }, 0.002);
        let hover = [800.0; 6];
        assert_eq!(unsafe { dqmr_sim_step(sim, hover.as_ptr(), 4) }, DqmrStatus::InvalidArgument);
        assert!(last_error().contains("count = 4") && last_error().contains("6"), "{}", last_error());
        for _ in 0..5 {
            assert_eq!(unsafe { dqmr_sim_step(sim, hover.as_ptr(), 6) }, DqmrStatus::Ok);
        }
        assert!((unsafe { dqmr_sim_time(sim) } - 0.01).abs() < 1e-15);
        assert_eq!(unsafe { dqmr_sim_step(sim, hover.as_ptr(), 6) }, DqmrStatus::FlightEnded);
        assert!(last_error().contains("5 control steps flown"), "{}", last_error());
        unsafe { dqmr_sim_free(sim) };
    }

    #[test]
    fn a_reference_flight_needs_room_for_every_step() {
        let name = CString::new("tracking").unwrap();
        let (mut commands, mut rows) = (vec![0.0; 6 * 100], 7);
        let status = unsafe { dqmr_fly(paper().as_ptr(), name.as_ptr(), std::ptr::null_mut(), commands.as_mut_ptr(), 100, &mut rows) };
        assert_eq!(status, DqmrStatus::InvalidArgument);
        assert!(last_error().contains("capacity = 100") && last_error().contains("30000"), "{}", last_error());
        assert_eq!(rows, 0);
    }

    #[test]
    fn null_handles_are_refused_not_dereferenced() {
        let mut x = DqmrState::default();
        assert_eq!(unsafe { dqmr_sim_estimate(std::ptr::null_mut(), &mut x) }, DqmrStatus::NullArgument);
        assert_eq!(unsafe { dqmr_controller_command(std::ptr::null_mut(), 0.0, &x, &mut DqmrCommand::default()) }, DqmrStatus::NullArgument);
        assert_eq!(unsafe { dqmr_controller_rotor_count(std::ptr::null()) }, 0);
        assert!(unsafe { dqmr_sim_time(std::ptr::null()) }.is_nan());
        let mut out = std::ptr::null_mut();
        let bad = [0xffu8, 0xfe, 0];
        assert_eq!(unsafe { dqmr_sim_new(bad.as_ptr().cast(), &mut out) }, DqmrStatus::InvalidArgument);
        assert!(last_error().contains("UTF-8") && out.is_null(), "{}", last_error());
    }
}
