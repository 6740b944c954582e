//! The closed loop: controller at the control rate on the (possibly noisy) state estimate,
//! motors, disturbances and rigid body at the physics rate, and a log of everything.
//! The loop is written once over a [`Plant`]: the native model here, MuJoCo in the Python
//! package's backend.
//!
//! A hold freezes the pose and zeroes the twist for its window while the controller and the
//! motors keep running, as in the paper's experiment; on release the vehicle starts from rest
//! where it was held.

use crate::chart::Chart;
use crate::control::{Command, Controller, Plan};
use crate::disturbance::Disturbances;
use crate::dq::DualQuaternion;
use crate::dynamics::{Environment, Multirotor, State};
use crate::error::{positive, Error, Result};
use crate::motor::Motors;
use crate::reference::Timing;
use crate::vehicle::{RotorVector, Vehicle, Wrench};
use nalgebra::{Vector3, Vector6};
use std::sync::Arc;

/// Physics and control rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Physics (RK4) step, s.
    pub physics_dt: f64,
    /// Physics steps per control step.
    pub physics_per_control: usize,
}

impl Default for Rates {
    /// 1 kHz physics, 500 Hz control.
    fn default() -> Self {
        Rates { physics_dt: 1e-3, physics_per_control: 2 }
    }
}

impl Rates {
    /// Validated rates.
    pub fn new(physics_dt: f64, physics_per_control: usize) -> Result<Self> {
        positive("rates.physics_dt", physics_dt)?;
        if physics_per_control == 0 {
            return Err(Error::field("rates.physics_per_control", 0, "an integer >= 1"));
        }
        Ok(Rates { physics_dt, physics_per_control })
    }

    /// From rates in Hz; the control rate must divide the physics rate.
    pub fn from_hz(physics_hz: f64, control_hz: f64) -> Result<Self> {
        positive("rates.physics_hz", physics_hz)?;
        positive("rates.control_hz", control_hz)?;
        let ratio = physics_hz / control_hz;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-9 {
            return Err(Error::field("rates.control_hz", control_hz, format!("a divisor of physics_hz = {physics_hz}")));
        }
        Self::new(1.0 / physics_hz, ratio.round() as usize)
    }

    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        self.physics_dt * self.physics_per_control as f64
    }

    /// Control steps in `duration` seconds.
    pub fn steps(&self, duration: f64) -> usize {
        (duration / self.control_dt()).round() as usize
    }

    /// How many control steps from the first have every physics step start before `t`: as far
    /// as two flights whose disturbances agree until `t` are one flight (`usize::MAX` for an
    /// infinite `t`).
    ///
    /// ```
    /// let rates = dqmr::sim::Rates::from_hz(1000.0, 500.0).unwrap();
    /// // Step 5 runs physics from 10 ms and from 11 ms: steps 0 to 4 start before 10.5 ms.
    /// assert_eq!((rates.steps_before(0.0105), rates.steps_before(0.0115), rates.steps_before(0.0)), (5, 6, 0));
    /// ```
    pub fn steps_before(&self, t: f64) -> usize {
        if t == f64::INFINITY {
            return usize::MAX;
        }
        // The time of the last physics step of control step k, as the loop computes it.
        let last = |k: usize| k as f64 * self.control_dt() + (self.physics_per_control - 1) as f64 * self.physics_dt;
        let mut k = (t.max(0.0) / self.control_dt()) as usize;
        while k > 0 && last(k - 1) >= t {
            k -= 1;
        }
        while last(k) < t {
            k += 1;
        }
        k
    }
}

/// One row per control step.
#[derive(Clone, Debug, Default)]
pub struct Log {
    /// Time, s.
    pub t: Vec<f64>,
    /// True state at the start of the control step.
    pub states: Vec<State>,
    /// Actual rotor speeds then, rad/s.
    pub speeds: Vec<RotorVector>,
    /// Commanded rotor speeds, rad/s.
    pub commands: Vec<RotorVector>,
    /// Whether the allocation hit a rotor limit.
    pub saturated: Vec<bool>,
    /// Where the time-optimal governor planned the step ([`crate::control::Plan`]; empty for a
    /// log flown elsewhere).
    pub plan: Vec<Plan>,
    /// μ applied (NaN for the PID).
    pub mu: Vec<Vector6<f64>>,
    /// Reference time used (t, τ* or τ_ref).
    pub tau: Vec<f64>,
    /// The reference's path parameter and its rates ([`crate::control::Command::progress`]).
    pub progress: Vec<Timing>,
    /// τ* (NaN without maneuver regulation).
    pub tau_star: Vec<f64>,
    /// ρ (NaN without recovery).
    pub rho: Vec<f64>,
    /// Wrench the controller asked for.
    pub requested: Vec<Wrench>,
    /// Wrench the commanded speeds give (`A w_cmd²`).
    pub delivered: Vec<Wrench>,
    /// Whether the vehicle was held.
    pub held: Vec<bool>,
    /// The chart μ was read in ([`crate::chart`]).
    pub chart: Vec<Chart>,
}

impl Log {
    /// An empty log with room for `rows` (about 700 bytes a row).
    pub fn with_capacity(rows: usize) -> Self {
        Log {
            t: Vec::with_capacity(rows),
            states: Vec::with_capacity(rows),
            speeds: Vec::with_capacity(rows),
            commands: Vec::with_capacity(rows),
            saturated: Vec::with_capacity(rows),
            plan: Vec::with_capacity(rows),
            mu: Vec::with_capacity(rows),
            tau: Vec::with_capacity(rows),
            progress: Vec::with_capacity(rows),
            tau_star: Vec::with_capacity(rows),
            rho: Vec::with_capacity(rows),
            requested: Vec::with_capacity(rows),
            delivered: Vec::with_capacity(rows),
            held: Vec::with_capacity(rows),
            chart: Vec::with_capacity(rows),
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Whether nothing was logged.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Keeps rows 0, `every`, 2 `every`, ... (`every` at least 1).
    pub fn decimate(&mut self, every: usize) {
        keep_every(&mut self.t, every);
        keep_every(&mut self.states, every);
        keep_every(&mut self.speeds, every);
        keep_every(&mut self.commands, every);
        keep_every(&mut self.saturated, every);
        keep_every(&mut self.plan, every);
        keep_every(&mut self.mu, every);
        keep_every(&mut self.tau, every);
        keep_every(&mut self.progress, every);
        keep_every(&mut self.tau_star, every);
        keep_every(&mut self.rho, every);
        keep_every(&mut self.requested, every);
        keep_every(&mut self.delivered, every);
        keep_every(&mut self.held, every);
        keep_every(&mut self.chart, every);
    }
}

/// Keeps elements 0, `n`, 2`n`, ... of `v` (`n` at least 1).
pub(crate) fn keep_every<T>(v: &mut Vec<T>, n: usize) {
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        (i - 1) % n.max(1) == 0
    });
}

/// A finished (or stopped) flight: the log up to the end or the failure, and why it stopped.
#[derive(Clone, Debug)]
pub struct Flight {
    /// Everything logged.
    pub log: Log,
    /// `Ok` when the full duration was flown.
    pub outcome: Result<()>,
}

/// What the closed loop flies: a vehicle's true state and rotors, stepped at the physics rate.
/// The native model is [`NativePlant`]; the MuJoCo backend is another implementation, so both
/// share this loop, its disturbances, noise, hold and log.
///
/// A plant of one's own, here the native one with a steady 1 N push along world x that the
/// controller does not know of:
///
/// ```
/// use dqmr::control::{Gains, Tracking};
/// use dqmr::dynamics::{Environment, State};
/// use dqmr::path::Path;
/// use dqmr::reference::{Reference, TimeLaw};
/// use dqmr::sim::{fly_on, Limits, NativePlant, Plant, Rates};
/// use dqmr::{disturbance::Disturbances, vehicle::RotorVector, Vehicle};
/// use nalgebra::Vector3;
///
/// struct Pushed(NativePlant);
/// impl Plant for Pushed {
///     fn state(&self) -> State { self.0.state() }
///     fn speeds(&self) -> RotorVector { self.0.speeds() }
///     fn step(&mut self, cmd: &RotorVector, env: &Environment, held: bool, dt: f64) -> dqmr::Result<()> {
///         let env = Environment { force: env.force + Vector3::x(), ..*env };
///         self.0.step(cmd, &env, held, dt)
///     }
/// }
///
/// let v = Vehicle::preset("neo11-tilted")?;
/// let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [1, 0, 0]\nspeed = 1.0")?;
/// let hover = Reference::new(path, TimeLaw::new(1e6, 1.0, 1.0, 1.0)?); // starts moving at 10⁶ s
/// let mut pd = Tracking::new(&v, 9.81, Default::default(), Gains::uniform(4.0, 4.0)?, hover)?;
/// let mut plant = Pushed(NativePlant::new(&v, 9.81, State::at_rest(Vector3::zeros())));
/// let flight = fly_on(&mut plant, &mut pd, &Rates::default(), 10.0, &mut Disturbances::none(), &Limits::none());
/// flight.outcome?;
/// // PD without integral action settles where k_p e balances the push: e = F / (m k_p).
/// let e = flight.log.states.last().unwrap().position().x;
/// assert!((e - 1.0 / (v.mass() * 4.0)).abs() < 1e-3, "{e}");
/// # Ok::<(), dqmr::Error>(())
/// ```
pub trait Plant {
    /// The true state now.
    fn state(&self) -> State;
    /// The actual rotor speeds now, rad/s.
    fn speeds(&self) -> RotorVector;
    /// Advances by `dt` with the rotors commanded to `command` (rad/s) under `env`. While
    /// `held`, the pose stays where it was when the hold began and the twist is zero. An error
    /// says why the plant cannot go on: the flight stops there, keeping its log, as
    /// [`Error::Diverged`] at the step's time (the loop stamps it).
    fn step(&mut self, command: &RotorVector, env: &Environment, held: bool, dt: f64) -> Result<()>;
}

/// The native plant: [`Multirotor`] integrated by RK4, behind first-order [`Motors`].
#[derive(Clone, Debug)]
pub struct NativePlant {
    model: Multirotor,
    motors: Motors,
    x: State,
    frozen: Option<DualQuaternion<f64>>,
}

impl NativePlant {
    /// `vehicle` at `x0`, motors at the hover speeds (zero if it cannot hover).
    pub fn new(vehicle: &Vehicle, gravity: f64, x0: State) -> Self {
        Self::sharing(Arc::new(vehicle.clone()), gravity, x0)
    }

    /// [`NativePlant::new`] on a vehicle shared with other plants (a scenario's episodes).
    pub fn sharing(vehicle: Arc<Vehicle>, gravity: f64, x0: State) -> Self {
        let motors = Motors::at(vehicle.hover_speeds_with_gravity(gravity).unwrap_or_else(|_| RotorVector::zeros()));
        NativePlant { model: Multirotor::new(vehicle, gravity), motors, x: x0, frozen: None }
    }
}

impl Plant for NativePlant {
    fn state(&self) -> State {
        self.x
    }

    fn speeds(&self) -> RotorVector {
        *self.motors.speeds()
    }

    fn step(&mut self, command: &RotorVector, env: &Environment, held: bool, dt: f64) -> Result<()> {
        self.motors.step(&self.model.vehicle, command, dt);
        if held {
            let pose = *self.frozen.get_or_insert(self.x.pose);
            self.x = State { pose, omega: Default::default(), v: Default::default() };
        } else {
            self.frozen = None;
            self.x = self.model.step(&self.x, self.motors.speeds(), env, dt);
        }
        Ok(())
    }
}

/// Flies `controller` on the native plant from `x0` for `duration` seconds, motors starting at
/// the hover speeds.
pub fn fly(vehicle: &Vehicle, gravity: f64, x0: State, controller: &mut dyn Controller, rates: &Rates, duration: f64, disturbances: &mut Disturbances) -> Flight {
    fly_on(&mut NativePlant::new(vehicle, gravity, x0), controller, rates, duration, disturbances, &Limits::none())
}

/// Where a flight counts as crashed: it stops there with the reason, keeping its log
/// ([`crate::scenario`]'s `[limits]` sets them from the path).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// The ground plane's height (world z, m), if any.
    pub ground_z: Option<f64>,
    /// A box the vehicle must stay in (world, m): its lower and upper corners.
    pub region: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Largest angle between the body z axis and world up, rad (π: none).
    pub max_tilt: f64,
}

impl Limits {
    /// No limit at all.
    pub fn none() -> Self {
        Limits { ground_z: None, region: None, max_tilt: std::f64::consts::PI }
    }

    /// Why `x` is out of the limits, if it is.
    pub fn violation(&self, x: &State) -> Option<String> {
        let p = x.position();
        if let Some(z) = self.ground_z.filter(|z| p.z < *z) {
            return Some(format!("hit the ground at z = {z} m (position {:.3?})", p.as_slice()));
        }
        if let Some((lo, hi)) = self.region.filter(|(lo, hi)| (0..3).any(|i| p[i] < lo[i] || p[i] > hi[i])) {
            return Some(format!("flew out of the region {:.2?}..{:.2?} m around the path (position {:.3?})", lo.as_slice(), hi.as_slice(), p.as_slice()));
        }
        let up = (x.attitude() * Vector3::z()).z;
        // Upright within any limit of 90° or more: no acos at every control step.
        if up >= 0.0 && self.max_tilt >= std::f64::consts::FRAC_PI_2 {
            return None;
        }
        let tilt = up.clamp(-1.0, 1.0).acos();
        (tilt > self.max_tilt).then(|| format!("tilted {:.1}° from upright, beyond {:.1}°", tilt.to_degrees(), self.max_tilt.to_degrees()))
    }
}

/// The closed loop one control step at a time, for a controller outside the loop (a
/// reinforcement-learning agent, an environment's `step`): [`Stepper::observe`] the state
/// estimate, then [`Stepper::advance`] the plant under a rotor command to the next control step.
/// [`fly_on`] is this loop with a [`Controller`] and a log.
pub struct Stepper<'a> {
    plant: &'a mut dyn Plant,
    disturbances: &'a mut Disturbances,
    rates: Rates,
    limits: Limits,
    k: usize,
}

impl<'a> Stepper<'a> {
    /// At time 0 on `plant` (which starts where the flight starts).
    pub fn new(plant: &'a mut dyn Plant, disturbances: &'a mut Disturbances, rates: &Rates, limits: &Limits) -> Self {
        Self::resume(plant, disturbances, rates, limits, 0)
    }

    /// At control step `k` of a flight whose plant and disturbances are kept elsewhere between
    /// steps ([`crate::flight::Episode`]).
    pub fn resume(plant: &'a mut dyn Plant, disturbances: &'a mut Disturbances, rates: &Rates, limits: &Limits, k: usize) -> Self {
        Stepper { plant, disturbances, rates: *rates, limits: *limits, k }
    }

    /// The control step's time, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.rates.control_dt()
    }

    /// The true state now.
    pub fn state(&self) -> State {
        self.plant.state()
    }

    /// The plant, read only.
    pub fn plant(&self) -> &dyn Plant {
        self.plant
    }

    /// Whether the vehicle is held now.
    pub fn held(&self) -> bool {
        self.disturbances.held(self.time())
    }

    /// The state estimate the controller gets now (sensor noise drawn), or why the flight ends
    /// here: the true state out of the limits ([`Error::Crashed`]).
    pub fn observe(&mut self) -> Result<State> {
        let (t, x) = (self.time(), self.plant.state());
        if let Some(reason) = self.limits.violation(&x) {
            return Err(Error::Crashed { t, reason });
        }
        Ok(self.disturbances.measure(&x))
    }

    /// The plant over one control period under `speeds` (rad/s) and the disturbances; an error
    /// is where and why it cannot go on.
    pub fn advance(&mut self, speeds: &RotorVector) -> Result<()> {
        let t = self.time();
        for j in 0..self.rates.physics_per_control {
            let tp = t + j as f64 * self.rates.physics_dt;
            let env = self.disturbances.environment(tp);
            if let Err(e) = self.plant.step(speeds, &env, self.disturbances.held(tp), self.rates.physics_dt) {
                let reason = match e {
                    Error::Diverged { reason, .. } => reason,
                    other => other.to_string(),
                };
                return Err(Error::Diverged { t: tp, reason });
            }
        }
        self.k += 1;
        if !self.plant.state().to_vector().iter().all(|v| v.is_finite()) {
            return Err(Error::Diverged { t: self.time(), reason: "state is not finite".into() });
        }
        Ok(())
    }
}

/// Flies `controller` on `plant` for `duration` seconds: the controller at the control rate on
/// the measured state, the plant at the physics rate under the disturbances, stopped with the
/// reason where the true state leaves `limits`.
pub fn fly_on(plant: &mut dyn Plant, controller: &mut dyn Controller, rates: &Rates, duration: f64, disturbances: &mut Disturbances, limits: &Limits) -> Flight {
    let mut log = Log::with_capacity(rates.steps(duration));
    let outcome = fly_recording(&mut log, plant, controller, rates, duration, disturbances, limits);
    Flight { log, outcome }
}

/// Where the closed loop writes each control step: a [`Log`], or a meter that measures the
/// flight without keeping it (`dqmr::metrics::Meter`).
pub trait Recorder {
    /// The control step at `t`: the loop before the plant advances, and the command.
    fn record(&mut self, t: f64, loop_: &Stepper, cmd: &Command);
}

impl Recorder for Log {
    fn record(&mut self, t: f64, loop_: &Stepper, cmd: &Command) {
        self.t.push(t);
        self.states.push(loop_.state());
        self.speeds.push(loop_.plant().speeds());
        self.saturated.push(cmd.allocation.saturated);
        self.plan.push(cmd.plan);
        self.commands.push(cmd.speeds);
        self.mu.push(cmd.mu);
        self.tau.push(cmd.tau);
        self.progress.push(cmd.progress);
        self.tau_star.push(cmd.tau_star);
        self.rho.push(cmd.rho);
        self.requested.push(cmd.allocation.requested);
        self.delivered.push(cmd.allocation.delivered);
        self.held.push(loop_.held());
        self.chart.push(cmd.chart);
    }
}

/// [`fly_on`] recorded into `recorder`; `Ok` when the full duration was flown.
pub fn fly_recording(
    recorder: &mut impl Recorder,
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    rates: &Rates,
    duration: f64,
    disturbances: &mut Disturbances,
    limits: &Limits,
) -> Result<()> {
    fly_steps(recorder, plant, controller, rates, 0..rates.steps(duration), disturbances, limits)
}

/// Control steps `steps` of a flight whose earlier steps (if any) `plant`, `controller` and
/// `disturbances` have flown, recorded into `recorder`: [`fly_recording`] in parts.
pub fn fly_steps(
    recorder: &mut impl Recorder,
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    rates: &Rates,
    steps: std::ops::Range<usize>,
    disturbances: &mut Disturbances,
    limits: &Limits,
) -> Result<()> {
    let mut loop_ = Stepper::resume(plant, disturbances, rates, limits, steps.start);
    for _ in steps {
        let t = loop_.time();
        let estimate = loop_.observe()?;
        let cmd = controller.command(t, &estimate).map_err(|e| Error::Diverged { t, reason: e.to_string() })?;
        // μ is NaN by design for controllers without one (the PID); the linearizing ones check it.
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(cmd.speeds.as_slice()) && finite(cmd.allocation.requested.force_first().as_slice())) {
            let reason =
                format!("the controller's command is not finite (wrench {:?}, rotor speeds {:?})", cmd.allocation.requested.force_first().as_slice(), cmd.speeds.as_slice());
            return Err(Error::Diverged { t, reason });
        }
        recorder.record(t, &loop_, &cmd);
        loop_.advance(&cmd.speeds)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::AllocationOptions;
    use crate::control::{Command, Gains, Pid, PidGains, Regulation, RegulationOptions, Tracking};
    use crate::disturbance::{Disturbance, SensorNoise};
    use crate::linearize;
    use crate::path::Path;
    use crate::reference::{Reference, TimeLaw};
    use crate::vehicle::VehicleSpec;
    use nalgebra::{UnitQuaternion, Vector3};

    /// Hover at `p` with yaw `yaw` for as long as any test flies (the motion starts at 1e6 s).
    fn hover_reference(p: [f64; 3], yaw_deg: f64) -> Reference {
        let text = format!("shape = \"segment\"\nstart = {p:?}\nend = [{}, {}, {}]\nspeed = 1.0\n[attitude]\nyaw_deg = {yaw_deg}", p[0] + 1.0, p[1], p[2]);
        Reference::new(Path::from_toml(&text).unwrap(), TimeLaw::new(1e6, 1.0, 1.0, 1.0).unwrap())
    }

    fn tracking(v: &Vehicle, r: Reference) -> Tracking {
        Tracking::new(v, 9.81, AllocationOptions::default(), Gains::uniform(4.0, 4.0).unwrap(), r).unwrap()
    }

    #[test]
    fn ideal_plant_follows_the_designed_error_dynamics() {
        // No motor lag, no limits within reach, no rotor drag: the output error obeys
        // ë + k_d ė + k_p e = 0, from rest e(t) = e0 (1 + √k_p t) e^{−√k_p t} (k_d = 2√k_p).
        let spec = VehicleSpec {
            preset: Some("neo11-tilted".into()),
            motor: crate::vehicle::MotorSpec { tau_up: Some(0.0), tau_down: Some(0.0), drag: Some(0.0), w_max: Some(1e5), ..Default::default() },
            ..Default::default()
        };
        let v = spec.build().unwrap();
        let r = hover_reference([0.0, 0.0, 0.0], 12.0);
        let y_d = r.at(0.0).z.fixed_rows::<6>(0).into_owned();
        let mut c = tracking(&v, r);
        let x0 = State::at_rest(Vector3::new(0.4, -0.2, 0.1));
        let rates = Rates { physics_dt: 1e-4, physics_per_control: 1 };
        let flight = fly(&v, 9.81, x0, &mut c, &rates, 3.0, &mut Disturbances::none());
        flight.outcome.unwrap();
        assert!(!flight.log.saturated.iter().any(|s| *s));
        let e0 = crate::outputs::output(&x0.pose) - y_d;
        let mut worst: f64 = 0.0;
        for (t, x) in flight.log.t.iter().zip(&flight.log.states) {
            let e = crate::outputs::output(&x.pose) - y_d;
            let decay = (1.0 + 2.0 * t) * (-2.0 * t).exp();
            worst = worst.max((e - e0 * decay).amax());
        }
        // The zero-order hold of μ over 0.1 ms bounds the mismatch to O(dt) of the error scale.
        assert!(worst < 1e-4 * e0.amax(), "worst deviation {worst:e} of {:e}", e0.amax());
    }

    #[test]
    fn zero_error_hover_commands_the_hover_speeds() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let hover = State::at_rest(Vector3::zeros());
        let w = v.hover_speeds().unwrap();
        let r = hover_reference([0.0, 0.0, 0.0], 0.0);
        let mut controllers: Vec<Box<dyn Controller>> = vec![
            Box::new(tracking(&v, r.clone())),
            Box::new(Regulation::new(&v, 9.81, AllocationOptions::default(), Gains::uniform(4.0, 4.0).unwrap(), r.clone(), RegulationOptions::default(), None).unwrap()),
            Box::new(Pid::new(&v, 9.81, AllocationOptions::default(), PidGains::default(), r).unwrap()),
        ];
        for c in &mut controllers {
            let cmd = c.command(0.0, &hover).unwrap();
            assert!((cmd.speeds - w).amax() < 1e-9, "{:?}", cmd.speeds);
        }
    }

    #[test]
    fn hold_freezes_the_pose_while_the_controller_runs() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        // A reference that moves during the hold, so that the commands change while held.
        let moving = || {
            let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [5, 0, 0]\nspeed = 0.5").unwrap();
            Reference::new(path, TimeLaw::new(0.2, 0.5, 1.0, 10.0).unwrap())
        };
        let mut c = tracking(&v, moving());
        let x0 = State::at_rest(Vector3::new(0.3, 0.0, 0.0));
        let mut d = Disturbances::new(vec![Disturbance::Hold { start: 0.5, duration: 1.0 }], SensorNoise::default(), 3.0, 1e-3, 0).unwrap();
        let flight = fly(&v, 9.81, x0, &mut c, &Rates::default(), 3.0, &mut d);
        let log = &flight.log;
        let during: Vec<usize> = (0..log.len()).filter(|&i| log.t[i] > 0.51 && log.t[i] < 1.49).collect();
        let frozen = log.states[during[0]];
        // Oracle for "the controller keeps running": a second tracking controller, fed the
        // frozen state at the same times, commands exactly what was logged, and those commands
        // change over the hold (the reference moves on).
        let mut replay = tracking(&v, moving());
        for &i in &during {
            assert!(log.held[i]);
            assert_eq!(log.states[i].pose, frozen.pose);
            assert_eq!((log.states[i].omega, log.states[i].v), (Vector3::zeros(), Vector3::zeros()));
            assert_eq!(log.commands[i], replay.command(log.t[i], &frozen).unwrap().speeds, "t = {}", log.t[i]);
        }
        let (first, last) = (log.commands[during[0]], log.commands[*during.last().unwrap()]);
        assert!((first - last).norm() > 1.0, "the commands did not change while held: {}", (first - last).norm());
        // Released, it flies on after the reference.
        assert!(log.states.last().unwrap().position().x > 0.5);
    }

    /// Flies like `inner` until `t_fail`, then reports the attitude singularity.
    struct FailsAt {
        inner: Tracking,
        t_fail: f64,
    }

    impl Controller for FailsAt {
        fn command(&mut self, t: f64, x: &State) -> Result<Command> {
            if t >= self.t_fail {
                return Err(Error::Singular { q_r0: 0.0, limit: linearize::MIN_QR0 });
            }
            self.inner.command(t, x)
        }
    }

    /// Flies like `inner`, then from `t_nan` commands a NaN rotor speed without an error.
    struct NanAt {
        inner: Tracking,
        t_nan: f64,
    }

    impl Controller for NanAt {
        fn command(&mut self, t: f64, x: &State) -> Result<Command> {
            let mut c = self.inner.command(t, x)?;
            if t >= self.t_nan {
                c.speeds[2] = f64::NAN;
            }
            Ok(c)
        }
    }

    #[test]
    fn a_non_finite_command_stops_the_flight_before_it_is_logged() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let mut c = NanAt { inner: tracking(&v, hover_reference([0.0, 0.0, 0.0], 0.0)), t_nan: 0.3 };
        let rates = Rates { physics_dt: 1e-3, physics_per_control: 1 };
        let flight = fly(&v, 9.81, State::at_rest(Vector3::zeros()), &mut c, &rates, 1.0, &mut Disturbances::none());
        let err = flight.outcome.unwrap_err().to_string();
        assert!(err.contains("t = 0.3000") && err.contains("command is not finite"), "{err}");
        assert_eq!(flight.log.len(), 300);
        assert!(flight.log.commands.iter().all(|w| w.iter().all(|x| x.is_finite())));
    }

    #[test]
    fn a_failing_controller_stops_the_flight_and_keeps_the_log() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let mut c = FailsAt { inner: tracking(&v, hover_reference([0.0, 0.0, 0.0], 0.0)), t_fail: 0.5 };
        let rates = Rates { physics_dt: 1e-3, physics_per_control: 1 };
        let flight = fly(&v, 9.81, State::at_rest(Vector3::zeros()), &mut c, &rates, 1.0, &mut Disturbances::none());
        let err = flight.outcome.unwrap_err().to_string();
        assert!(err.contains("t = 0.5000") && err.contains("singularity"), "{err}");
        assert_eq!(flight.log.len(), 500);
    }

    #[test]
    fn a_half_turn_is_no_singularity_but_a_non_finite_state_is_refused_at_once() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let mut c = tracking(&v, hover_reference([0.0, 0.0, 0.0], 0.0));
        // Upside down, a hair from the world frame's singular point: the controller reads its
        // outputs in a chart where the vehicle is far from its own, and commands finite speeds.
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI - 1e-9);
        let x0 = State::from_pose(&Vector3::zeros(), &q, Vector3::zeros(), Vector3::zeros());
        let cmd = c.command(0.0, &x0).unwrap();
        assert!(cmd.speeds.iter().all(|w| w.is_finite()));
        assert!(cmd.chart.cos_half_angle(&q) >= crate::chart::REANCHOR_COS);
        let mut nan = x0;
        nan.pose.real.w = f64::NAN;
        let flight = fly(&v, 9.81, nan, &mut c, &Rates::default(), 1.0, &mut Disturbances::none());
        let err = flight.outcome.unwrap_err().to_string();
        assert!(err.contains("t = 0.0000") && err.contains("not finite"), "{err}");
        assert!(flight.log.is_empty());
    }

    #[test]
    fn controllers_refuse_what_they_cannot_fly() {
        let flat = Vehicle::preset("hex-coplanar").unwrap();
        let r = hover_reference([0.0, 0.0, 0.0], 0.0);
        let g = Gains::uniform(4.0, 4.0).unwrap();
        let w = AllocationOptions::default();
        let msg = |e: Error| e.to_string();
        assert!(msg(Tracking::new(&flat, 9.81, w, g, r.clone()).unwrap_err()).contains("not fully actuated"));
        assert!(msg(Regulation::new(&flat, 9.81, w, g, r.clone(), RegulationOptions::default(), None).unwrap_err()).contains("maneuver regulation"));
        assert!(msg(Pid::new(&flat, 9.81, w, PidGains::default(), r.clone()).unwrap_err()).contains("PID"));
        assert!(msg(Gains::uniform(-1.0, 2.0).unwrap_err()).contains("gains.kp[0] = -1"));
        let unstable = PidGains { position: [4.0, 20.0, 4.0], ..Default::default() };
        let v = Vehicle::preset("neo11-tilted").unwrap();
        assert!(msg(Pid::new(&v, 9.81, w, unstable, r).unwrap_err()).contains("pid.position.ki = 20"));
        assert!(Rates::from_hz(1000.0, 300.0).unwrap_err().to_string().contains("rates.control_hz = 300"));
    }

    /// The native plant, recording what the loop asks of it.
    struct Recording {
        inner: NativePlant,
        calls: Vec<(bool, Vector3<f64>, f64)>,
    }

    impl Plant for Recording {
        fn state(&self) -> State {
            self.inner.state()
        }
        fn speeds(&self) -> RotorVector {
            self.inner.speeds()
        }
        fn step(&mut self, command: &RotorVector, env: &Environment, held: bool, dt: f64) -> Result<()> {
            self.calls.push((held, env.force, dt));
            self.inner.step(command, env, held, dt)
        }
    }

    #[test]
    fn any_plant_gets_every_physics_step_with_its_hold_and_forces() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let list = vec![Disturbance::Hold { start: 0.5, duration: 0.25 }, Disturbance::Pulse { start: 1.0, duration: 0.1, force: [2.0, 0.0, 0.0], torque: [0.0; 3] }];
        let rates = Rates { physics_dt: 1e-3, physics_per_control: 4 };
        let x0 = State::at_rest(Vector3::new(0.1, 0.0, 0.0));
        let run = |plant: &mut dyn Plant| {
            let mut c = tracking(&v, hover_reference([0.0, 0.0, 0.0], 0.0));
            let mut d = Disturbances::new(list.clone(), SensorNoise::default(), 2.0, rates.physics_dt, 0).unwrap();
            fly_on(plant, &mut c, &rates, 2.0, &mut d, &Limits::none())
        };
        let mut rec = Recording { inner: NativePlant::new(&v, 9.81, x0), calls: vec![] };
        let recorded = run(&mut rec);
        assert_eq!(rec.calls.len(), 2000);
        for (k, (held, force, dt)) in rec.calls.iter().enumerate() {
            let t = k as f64 * 1e-3;
            assert_eq!(*held, (0.5..0.75).contains(&(t + 1e-9)), "t = {t}");
            assert_eq!(force.x != 0.0, (1.0..1.1).contains(&(t + 1e-9)), "t = {t}");
            assert_eq!(*dt, 1e-3);
        }
        // Recording changes nothing: the same flight as the native plant alone.
        let plain = run(&mut NativePlant::new(&v, 9.81, x0));
        assert_eq!(recorded.log.states, plain.log.states);
    }

    #[test]
    fn sensor_noise_reaches_the_controller_only() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let noise = SensorNoise { position: 0.01, ..Default::default() };
        let run = |seed| {
            let mut c = tracking(&v, hover_reference([0.0, 0.0, 0.0], 0.0));
            let mut d = Disturbances::new(vec![], noise, 2.0, 1e-3, seed).unwrap();
            fly(&v, 9.81, State::at_rest(Vector3::zeros()), &mut c, &Rates::default(), 2.0, &mut d).log
        };
        let (a, b, c) = (run(1), run(1), run(2));
        assert_eq!(a.states.last().unwrap().position(), b.states.last().unwrap().position());
        assert!(a.states.last().unwrap().position() != c.states.last().unwrap().position());
        // The true state moves a little (the controller reacts to noise), but stays near.
        assert!(a.states.iter().all(|x| x.position().norm() < 0.05));
        // And it is the true state that is logged: it moves by at most its speed times the
        // control period from one row to the next (0.1 mm here), where a noisy log would jump
        // by the noise, 1 cm.
        let steps = a.states.windows(2).map(|w| (w[1].position() - w[0].position()).norm()).fold(0.0, f64::max);
        assert!(steps < 1e-3, "largest step of the logged position {steps} m");
    }
}

#[cfg(test)]
mod limit_tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn limits_name_the_ground_the_region_and_the_tilt() {
        let limits = Limits { ground_z: Some(-2.0), region: Some((Vector3::repeat(-10.0), Vector3::repeat(10.0))), max_tilt: 60f64.to_radians() };
        let at = |p: Vector3<f64>, roll_deg: f64| State::from_pose(&p, &UnitQuaternion::from_euler_angles(roll_deg.to_radians(), 0.0, 0.3), Vector3::zeros(), Vector3::zeros());
        assert_eq!(limits.violation(&at(Vector3::new(1.0, 2.0, -1.9), 59.0)), None);
        assert!(limits.violation(&at(Vector3::new(1.0, 2.0, -2.1), 0.0)).unwrap().contains("hit the ground at z = -2"));
        assert!(limits.violation(&at(Vector3::new(10.5, 0.0, 0.0), 0.0)).unwrap().contains("flew out of the region"));
        // The tilt is the body z axis from world up, whatever the heading: 61° of roll is over 60°.
        assert!(limits.violation(&at(Vector3::zeros(), 61.0)).unwrap().contains("tilted 61.0°"));
        assert!(limits.violation(&at(Vector3::zeros(), 179.0)).unwrap().contains("tilted 179.0°"));
        assert_eq!(Limits::none().violation(&at(Vector3::new(1e6, 0.0, -1e6), 179.0)), None);
        // The default 90°, on either side (upright states skip the angle).
        let square = Limits { max_tilt: 90f64.to_radians(), ..Limits::none() };
        assert_eq!(square.violation(&at(Vector3::zeros(), 89.9)), None);
        assert!(square.violation(&at(Vector3::zeros(), 90.1)).unwrap().contains("tilted 90.1°"));
    }
}
