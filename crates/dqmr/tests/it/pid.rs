//! Behaviour of the cascaded PID baseline (`control::Pid`), the controller every comparison of
//! the paper is made against: integral action against a steady push, the integral clamps, and
//! conditional integration (the integrals frozen while the allocation saturates).
//!
//! Every flight here holds a hover reference at the origin, yaw 0 (a segment whose motion starts
//! at 10⁶ s), so the desired motion is `p_d = 0, v_d = a_d = 0, q_d = 1, ω_d = ω̇_d = 0` and the
//! PID's law (pid.rs) reduces to
//!
//! ```text
//! f = Rᵀ m (−k_p p − k_d v + k_i I_p + g e_z),     I_p = clamp(∫ −p dt, ±L_p)
//! τ = J (k_pR e_R − k_dR ω + k_iR I_R) + ω × Jω,   I_R = clamp(∫ e_R dt, ±L_R),  e_R = 2 vec(q⁻¹)
//! ```
//!
//! The integrals are private, but the log keeps the wrench the controller asked for and the
//! (exact, noise-free) state it saw, so each step's integrals are read back by solving these two
//! lines for `I_p`, `I_R` ([`position_integral`], [`attitude_integral`]).

use dqmr::allocation::{AllocationOptions, Allocator};
use dqmr::chart::Chart;
use dqmr::control::{Command, Controller, Gains, Pid, PidGains, Tracking};
use dqmr::disturbance::{Disturbance, Disturbances, SensorNoise};
use dqmr::dynamics::State;
use dqmr::path::Path;
use dqmr::reference::{Reference, TimeLaw};
use dqmr::sim::{fly, Flight, Log, Rates};
use dqmr::{Vehicle, Wrench};
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};

const G: f64 = 9.81;

fn vehicle() -> Vehicle {
    Vehicle::preset("neo11-tilted").unwrap()
}

/// Hover at the origin, yaw 0, for as long as any test flies.
fn hover() -> Reference {
    let text = "shape = \"segment\"\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nspeed = 1.0";
    Reference::new(Path::from_toml(text).unwrap(), TimeLaw::new(1e6, 1.0, 1.0, 1.0).unwrap())
}

fn pid(v: &Vehicle) -> Pid {
    Pid::new(v, G, AllocationOptions::default(), PidGains::default(), hover()).unwrap()
}

/// The PD tracking controller the other comparisons use, k_p = k_d = 4 on every channel.
fn pd(v: &Vehicle) -> Tracking {
    Tracking::new(v, G, AllocationOptions::default(), Gains::uniform(4.0, 4.0).unwrap(), hover()).unwrap()
}

/// Flies `c` from rest at the origin for `duration` s (1 kHz physics, 500 Hz control) under one
/// pulse: `force` (world, N) and `torque` (body, N m) over `[start, start + len)`.
fn pushed(c: &mut dyn Controller, v: &Vehicle, duration: f64, (start, len): (f64, f64), force: [f64; 3], torque: [f64; 3]) -> Flight {
    let rates = Rates::default();
    let pulse = Disturbance::Pulse { start, duration: len, force, torque };
    let mut d = Disturbances::new(vec![pulse], SensorNoise::default(), duration, rates.physics_dt, 0).unwrap();
    let flight = fly(v, G, State::at_rest(Vector3::zeros()), c, &rates, duration, &mut d);
    flight.outcome.as_ref().unwrap();
    flight
}

/// `I_p` the PID used at log row `k`: the force line of the law solved for it.
fn position_integral(log: &Log, k: usize, mass: f64, gains: &PidGains) -> Vector3<f64> {
    let x = &log.states[k];
    let [kp, ki, kd] = gains.position;
    (x.attitude() * log.requested[k].force / mass - Vector3::z() * G + x.position() * kp + x.velocity_world() * kd) / ki
}

/// The PID's attitude error at `x` against `q_d = 1`: `2 vec(q⁻¹)`, sign chosen for w >= 0.
fn attitude_error(x: &State) -> Vector3<f64> {
    let q_err = x.attitude().inverse();
    q_err.imag() * if q_err.w < 0.0 { -2.0 } else { 2.0 }
}

/// `I_R` the PID used at log row `k`: the torque line of the law solved for it.
fn attitude_integral(log: &Log, k: usize, v: &Vehicle, gains: &PidGains) -> Vector3<f64> {
    let x = &log.states[k];
    let [kp, ki, kd] = gains.attitude;
    let j = v.inertia();
    let alpha = j.try_inverse().unwrap() * (log.requested[k].torque - x.omega.cross(&(j * x.omega)));
    (alpha - attitude_error(x) * kp + x.omega * kd) / ki
}

/// Steps whose allocation saturated.
fn saturated(log: &Log) -> usize {
    log.saturated.iter().filter(|s| **s).count()
}

/// 1. A steady push: the PD keeps the offset of its linear analysis, the PID's integral removes it.
///
/// Oracle. Feedback-linearized, the PD's position channel is `ÿ = μ + F/m` with
/// `μ = −k_p e − k_d ė`: at rest `e = F/(m k_p)`, downstream of the push (along +x). Nothing
/// else acts at rest (rotor drag goes with the air speed across the rotors, zero at rest; the
/// motor lag with the change of speed), so after 30 s, 60 time constants of the slowest PD mode
/// (double pole at −2), the offset is that number to rounding: measured 0.0730994152047 m
/// against 0.0730994152047 m (7e-14 relative). The tolerance, 1e-6 of it, is rounding plus
/// margin; a factor 2, a sign, or a `k_d` instead of `k_p` would be off by 100 % or more.
///
/// The PID has `k_i ∫e`: at rest `k_p e + k_i I = F/m` with `İ = e = 0`, so `e = 0` and
/// `I = −F/(m k_i)`, provided that is within the clamp (1 N: 0.292 of L_p = 0.5 m s; 3 N would
/// not be, see test 2). Its slowest mode is the root −0.382 of `s³ + 4s² + 4s + 1 =
/// (s + 1)(s² + 3s + 1)`: after 30 s it has decayed by e^−11.5 ≈ 1e-5, so the offset left is
/// about 1e-5 of the initial transient. Measured 1.21e-6 m, 1.7e-5 of the PD's offset; the bound
/// is 1e-3 of it (tighter than the 5 % asked, still 60× what is measured).
#[test]
fn a_steady_push_leaves_the_pd_its_offset_f_over_m_kp_and_the_pid_none() {
    let v = vehicle();
    let f = 1.0;
    let m = v.mass();
    let kp = 4.0;
    assert!(f < 0.5 * v.lateral_force(0.0, G), "the push must be well within the rotors' reach");
    let expected = f / (m * kp);

    let pd_flight = pushed(&mut pd(&v), &v, 30.0, (0.0, 30.0), [f, 0.0, 0.0], [0.0; 3]);
    assert_eq!(saturated(&pd_flight.log), 0);
    let p = pd_flight.log.states.last().unwrap().position();
    assert!((p.x - expected).abs() < 1e-6 * expected, "PD offset {} m, F/(m k_p) = {expected} m", p.x);
    assert!(p.y.abs() < 1e-9 && p.z.abs() < 1e-9, "{p:?}");

    let gains = PidGains::default();
    let pid_flight = pushed(&mut pid(&v), &v, 30.0, (0.0, 30.0), [f, 0.0, 0.0], [0.0; 3]);
    let log = &pid_flight.log;
    assert_eq!(saturated(log), 0);
    let p = log.states.last().unwrap().position();
    assert!(p.norm() < 1e-3 * expected, "PID offset {p:?} m, PD's {expected} m");
    // It is the integral that holds the push: I_p = −F/(m k_i), inside the clamp (the reader is
    // checked on the first row, where the integral is zero by construction).
    assert!(position_integral(log, 0, m, &gains).norm() < 1e-12);
    let i = position_integral(log, log.len() - 1, m, &gains);
    let needed = -f / (m * gains.position[1]);
    assert!(needed.abs() < gains.position_integral_limit);
    assert!((i.x - needed).abs() < 1e-3 * needed.abs(), "I_p = {i:?}, needed {needed}");
}

/// 2. The integrals stop at their clamps, and the offset left is the clamped loop's.
///
/// Oracle, position. A 3 N push (half the 6.1 N lateral reach, so never saturated) needs
/// `I_p = −F/(m k_i) = −0.877 m s`, beyond L_p = 0.5. Clamped at −L_p the loop is a PD with a
/// constant `−k_i L_p` (k_p = k_d = 4, double pole at −2), at rest at
/// `e = (F/m − k_i L_p)/k_p = 0.0943 m`: measured 0.094298245610 against 0.094298245614 m. The
/// tolerance 1e-6 m separates it from the unclamped PID's 0, the PD's 0.219 m, and a clamp
/// taken as `L_p/k_i` or `L_p k_i²` (the same as `k_i L_p` only because k_i = 1, so the test
/// also runs with k_i = 0.5: residual 0.157 m, which those readings move by 0.03 m or more).
///
/// Oracle, attitude. A 0.05 N m torque about body x needs `I_R = −τ/(J_xx k_iR) = −0.41 rad s`,
/// beyond L_R = 0.2: the attitude error settles at `e_R,x = −(τ/J_xx − k_iR L_R)/k_pR =
/// −0.0263 rad` (measured to 1e-13).
///
/// Throughout each flight, every component of each integral read back from the log stays within
/// its clamp (to rounding, 1e-9).
#[test]
fn the_integrals_stop_at_their_clamps_and_leave_the_clamped_loops_offset() {
    let v = vehicle();
    let m = v.mass();
    let f = 3.0;
    assert!(f < 0.5 * v.lateral_force(0.0, G));
    for ki in [1.0, 0.5] {
        let gains = PidGains { position: [4.0, ki, 4.0], ..Default::default() };
        let (kp, lp) = (gains.position[0], gains.position_integral_limit);
        assert!(f / (m * ki) > lp, "the push must need more than the clamp");
        let mut c = Pid::new(&v, G, AllocationOptions::default(), gains, hover()).unwrap();
        let flight = pushed(&mut c, &v, 30.0, (0.0, 30.0), [f, 0.0, 0.0], [0.0; 3]);
        let log = &flight.log;
        assert_eq!(saturated(log), 0, "the clamp, not the freeze, must be what stops the integral");
        let worst = (0..log.len()).map(|k| position_integral(log, k, m, &gains).amax()).fold(0.0, f64::max);
        assert!(worst <= lp + 1e-9, "|I_p| reached {worst}, clamp {lp}");
        let last = log.len() - 1;
        let i = position_integral(log, last, m, &gains);
        assert!((i.x + lp).abs() < 1e-9, "k_i = {ki}: I_p,x = {} at the end, clamp −{lp}", i.x);
        let residual = (f / m - ki * lp) / kp;
        let e = log.states[last].position().x;
        assert!((e - residual).abs() < 1e-6, "k_i = {ki}: offset {e} m, clamped-loop analysis {residual} m");
    }

    let gains = PidGains::default();
    let [kpr, kir, _] = gains.attitude;
    let lr = gains.attitude_integral_limit;
    let jxx = v.inertia()[(0, 0)];
    let tau = 0.05;
    assert!(tau / (jxx * kir) > lr, "the torque must need more than the clamp");
    let flight = pushed(&mut pid(&v), &v, 30.0, (0.0, 30.0), [0.0; 3], [tau, 0.0, 0.0]);
    let log = &flight.log;
    assert_eq!(saturated(log), 0);
    let worst = (0..log.len()).map(|k| attitude_integral(log, k, &v, &gains).amax()).fold(0.0, f64::max);
    assert!(worst <= lr + 1e-9, "|I_R| reached {worst}, clamp {lr}");
    let last = log.len() - 1;
    assert!((attitude_integral(log, last, &v, &gains).x + lr).abs() < 1e-9);
    let e_r = attitude_error(&log.states[last]);
    let residual = -(tau / jxx - kir * lr) / kpr;
    assert!((e_r.x - residual).abs() < 1e-6, "e_R,x = {} rad, clamped-loop analysis {residual} rad", e_r.x);
    assert!(log.states[last].position().norm() < 1e-6, "a pure torque moves the vehicle: {:?}", log.states[last].position());
}

/// The PID's law transcribed from pid.rs, with conditional integration switchable: the library
/// has no switch, so this is "the same PID, integrating while saturated" when `freeze` is false.
/// With `freeze` it must fly exactly the library's flight (checked), so a difference between the
/// two settings is the freeze and nothing else.
struct TranscribedPid {
    mass: f64,
    inertia: Matrix3<f64>,
    allocator: Allocator,
    gains: PidGains,
    reference: Reference,
    integral_p: Vector3<f64>,
    integral_r: Vector3<f64>,
    last: Option<(f64, bool)>,
    freeze: bool,
}

impl TranscribedPid {
    fn new(v: &Vehicle, freeze: bool) -> Self {
        TranscribedPid {
            mass: v.mass(),
            inertia: *v.inertia(),
            allocator: Allocator::new(v, AllocationOptions::default()),
            gains: PidGains::default(),
            reference: hover(),
            integral_p: Vector3::zeros(),
            integral_r: Vector3::zeros(),
            last: None,
            freeze,
        }
    }
}

impl Controller for TranscribedPid {
    fn command(&mut self, t: f64, x: &State) -> dqmr::Result<Command> {
        let d = self.reference.motion(t);
        let q = x.attitude();
        let e_p = d.position - x.position();
        let e_v = d.velocity - x.velocity_world();
        let q_err: UnitQuaternion<f64> = q.inverse() * d.attitude;
        let e_r = q_err.imag() * if q_err.w < 0.0 { -2.0 } else { 2.0 };
        if let Some((t_prev, saturated)) = self.last {
            if !(self.freeze && saturated) {
                let dt = t - t_prev;
                let (lp, lr) = (self.gains.position_integral_limit, self.gains.attitude_integral_limit);
                self.integral_p = (self.integral_p + e_p * dt).map(|v| v.clamp(-lp, lp));
                self.integral_r = (self.integral_r + e_r * dt).map(|v| v.clamp(-lr, lr));
            }
        }
        let [kp, ki, kd] = self.gains.position;
        let a = d.acceleration + e_p * kp + self.integral_p * ki + e_v * kd + Vector3::z() * G;
        let force = q.inverse_transform_vector(&(a * self.mass));
        let [kpr, kir, kdr] = self.gains.attitude;
        let alpha = e_r * kpr + self.integral_r * kir + (q_err * d.omega - x.omega) * kdr + q_err * d.omega_dot;
        let j = &self.inertia;
        let torque = j * alpha + x.omega.cross(&(j * x.omega));
        let allocation = self.allocator.allocate(&Wrench { force, torque });
        self.last = Some((t, allocation.saturated));
        Ok(Command {
            speeds: allocation.speeds,
            mu: Vector6::repeat(f64::NAN),
            allocation,
            tau: t,
            progress: self.reference.time_law().at(t),
            tau_star: f64::NAN,
            rho: f64::NAN,
            chart: Chart::world(),
            plan: Default::default(),
        })
    }
}

/// 3. The integrals freeze while the allocation saturates, and what that saves after release.
///
/// The flight: 8 N along x for 1 s from t = 1 s (the rotors reach 6.1 N sideways), plus
/// 0.02 N m about body x so that the attitude integral moves too. The vehicle drifts ~0.38 m;
/// the allocation saturates in one stretch from t = 1.52 s to 2.06 s (271 steps), then the PID
/// flies back.
///
/// Oracles.
/// - The law, step by step (integrals read back from the log): across a step that follows a
///   saturated command both integrals are unchanged (to 1e-10); across any other they move by
///   `e dt` and are clamped. Not vacuous: integrating, they would have moved by Σ|e| dt =
///   0.148 m s (position) and 0.010 rad s (attitude) over the frozen steps.
/// - A transcription of the law with the freeze on flies the library's flight to 1e-12 (so
///   the transcription is faithful); with the freeze off it is the same PID integrating through
///   the saturation.
/// - Integral at the end of the saturation: frozen, it equals its value at the onset
///   (−0.0345 m s); integrating, it is that plus the `Σ e dt` the freeze withheld, −0.148 m s,
///   summed by hand from the frozen flight's own errors: −0.1827 predicted, −0.1827 measured
///   (the two flights differ slightly while saturated; required within 2 %).
/// - Position after release: the withheld integral is a pull of `k_i ΔI` toward −x which, held,
///   would move the rest point by `k_i |ΔI|/k_p` = 3.7 cm; it unwinds as the vehicle overshoots,
///   so the extra overshoot is somewhat less: measured 7.65 cm frozen against 10.10 cm
///   integrating (2.45 cm more). Required: at least half the 3.7 cm. Both stay under the clamp's
///   own bound `k_i L_p/k_p` = 12.5 cm (the most the integral can offset a PD whose step
///   response, double pole at −2, does not overshoot). Larger or longer pushes make the return
///   itself wind the integral up to the clamp, and the freeze then changes the overshoot by
///   less than 0.1 mm (10 N for 1.5 s: 10.20 cm either way): the clamp, not the freeze, is
///   what bounds it there.
#[test]
fn the_integrals_freeze_while_the_allocation_saturates() {
    let v = vehicle();
    let m = v.mass();
    let gains = PidGains::default();
    let [kp, ki, _] = gains.position;
    let (force, torque, window) = ([8.0, 0.0, 0.0], [0.02, 0.0, 0.0], (1.0, 1.0));
    assert!(force[0] > 1.2 * v.lateral_force(0.0, G), "the push must be beyond the rotors' reach");
    let duration = 8.0;
    let real = pushed(&mut pid(&v), &v, duration, window, force, torque);
    let log = &real.log;

    // The law, step by step.
    let frozen_steps = (1..log.len()).filter(|&k| log.saturated[k - 1]).count();
    assert!(frozen_steps > 200, "only {frozen_steps} steps after a saturated one: the push no longer saturates");
    let (lp, lr) = (gains.position_integral_limit, gains.attitude_integral_limit);
    for k in 1..log.len() {
        let (ip0, ip1) = (position_integral(log, k - 1, m, &gains), position_integral(log, k, m, &gains));
        let (ir0, ir1) = (attitude_integral(log, k - 1, &v, &gains), attitude_integral(log, k, &v, &gains));
        let dt = log.t[k] - log.t[k - 1];
        let (ip, ir) = if log.saturated[k - 1] {
            (ip0, ir0)
        } else {
            let x = &log.states[k];
            ((ip0 - x.position() * dt).map(|v| v.clamp(-lp, lp)), (ir0 + attitude_error(x) * dt).map(|v| v.clamp(-lr, lr)))
        };
        assert!(
            (ip1 - ip).amax() < 1e-10 && (ir1 - ir).amax() < 1e-10,
            "t = {}: saturated before: {}, I_p {ip1:?} expected {ip:?}, I_R {ir1:?} expected {ir:?}",
            log.t[k],
            log.saturated[k - 1]
        );
    }
    // Both checks bite: integrating, each integral would have moved by far more than 1e-10
    // across the frozen steps.
    let dt = Rates::default().control_dt();
    let withheld_p: f64 = (1..log.len()).filter(|&k| log.saturated[k - 1]).map(|k| log.states[k].position().x.abs() * dt).sum();
    let withheld_r: f64 = (1..log.len()).filter(|&k| log.saturated[k - 1]).map(|k| attitude_error(&log.states[k]).x.abs() * dt).sum();
    assert!(withheld_p > 0.05 && withheld_r > 1e-3, "the freeze withheld only Σ|e_p| dt = {withheld_p}, Σ|e_R| dt = {withheld_r}");

    // The transcription reproduces the library with the freeze on.
    let same = pushed(&mut TranscribedPid::new(&v, true), &v, duration, window, force, torque);
    let worst = log.states.iter().zip(&same.log.states).map(|(a, b)| (a.to_vector() - b.to_vector()).amax()).fold(0.0, f64::max);
    assert!(worst < 1e-12 && same.log.saturated == log.saturated, "the transcription is off by {worst:e}");
    let unfrozen = pushed(&mut TranscribedPid::new(&v, false), &v, duration, window, force, torque);
    let free = &unfrozen.log;

    // The integral at the end of the saturation.
    let onset = log.saturated.iter().position(|s| *s).unwrap();
    let end = log.saturated.iter().rposition(|s| *s).unwrap() + 1;
    assert!((onset..end).all(|k| log.saturated[k]), "one saturated stretch expected");
    let at_onset = position_integral(log, onset, m, &gains).x;
    let frozen = position_integral(log, end, m, &gains).x;
    assert!((frozen - at_onset).abs() < 1e-10, "I_p,x {frozen} at the end of the saturation, {at_onset} at its onset");
    let withheld: f64 = (onset + 1..=end).map(|k| -log.states[k].position().x * (log.t[k] - log.t[k - 1])).sum();
    let predicted = (at_onset + withheld).clamp(-lp, lp);
    let integrating = position_integral(free, end, m, &gains).x;
    assert!((integrating - predicted).abs() < 0.02 * predicted.abs(), "integrating through: I_p,x {integrating}, predicted {predicted}");
    assert!(integrating < 3.0 * frozen, "integrating {integrating} vs frozen {frozen}: the freeze saved little");

    // Position after release: the overshoot past the hover point (toward −x).
    let release = log.t.iter().position(|t| *t >= window.0 + window.1).unwrap();
    let overshoot = |l: &Log| {
        let (k, x) = (release..l.len()).map(|k| (k, l.states[k].position().x)).fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        assert!(l.t[k] < duration - 1.0, "the overshoot peaks at {} s, at the end of the flight", l.t[k]);
        -x
    };
    let (x_frozen, x_free) = (overshoot(log), overshoot(free));
    let bound = ki * lp / kp;
    let saved = ki * withheld.abs() / kp;
    assert!(x_frozen > 0.0 && x_free < bound, "overshoot {x_frozen} m frozen, {x_free} m integrating, clamp bound {bound} m");
    assert!(x_free - x_frozen > 0.5 * saved, "overshoot {x_frozen} m frozen, {x_free} m integrating: the freeze should save about {saved} m");
}

/// 4. A time that is not finite is refused with the field named, and leaves the PID as it was.
///
/// Oracle: the next command after the refusal equals, to the bit, that of a copy which never
/// saw the bad time (a NaN reaching the integrals, or the previous time being overwritten,
/// would change it: the integral steps by `e (t − t_prev)`).
#[test]
fn a_non_finite_time_is_refused_and_changes_nothing() {
    let v = vehicle();
    let x = State::from_pose(&Vector3::new(0.2, -0.1, 0.05), &UnitQuaternion::from_euler_angles(0.03, -0.02, 0.1), Vector3::zeros(), Vector3::zeros());
    let mut c = pid(&v);
    c.command(0.0, &x).unwrap();
    let mut untouched = c.clone();
    for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = c.command(t, &x).unwrap_err().to_string();
        assert!(err.contains(&format!("t = {t}")) && err.contains("finite time"), "{err}");
    }
    // A time before the previous one would un-integrate the error: refused too.
    let err = c.command(-0.1, &x).unwrap_err().to_string();
    assert!(err.contains("t = -0.1") && err.contains("at or after the previous one, 0"), "{err}");
    let (a, b) = (c.command(0.5, &x).unwrap(), untouched.command(0.5, &x).unwrap());
    assert_eq!(a.speeds, b.speeds);
    assert_eq!(a.allocation.requested, b.allocation.requested);
    // And the step did integrate over the 0.5 s since t = 0: the comparison is not vacuous.
    let fresh = pid(&v).command(0.5, &x).unwrap();
    assert!((a.allocation.requested.force - fresh.allocation.requested.force).norm() > 1e-3);
}
