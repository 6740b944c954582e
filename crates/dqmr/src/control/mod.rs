//! Controllers: state estimate and time in, rotor-speed commands out (docs/control.md).
//!
//! The feedback-linearizing ones share the linear law `μ = μ_d − K_p e_y − K_d ė_y`
//! (`e = z − z_d`, diagonal gains, the sign convention `A_c = A − BK`, so each channel obeys
//! `ë + k_d ė + k_p e = 0`, stable exactly when `k_p, k_d > 0`) and the tail μ → wrench (20) +
//! (25) → allocation, with the outputs read in a chart that an [`Atlas`] re-anchors so that
//! every attitude can be flown ([`crate::chart`]). They differ in the reference time:
//!
//! - [`Tracking`]: `τ = t` (Observation 1);
//! - [`Regulation`]: `τ = τ*`, the minimizer (28) of `‖z − z_d(τ)‖²_P`, with μ_d (29) or
//!   without (30); optionally with a [`Recovery`] term (31)–(32) that moves the reference time
//!   from τ* toward t;
//! - [`RecoveryOptimal`]: the reference on the path at `s_r`, whose progress `(s_r, ṡ_r)` is a
//!   state of the controller, governed by the time-optimal path parameterization
//!   ([`Progress`], [`crate::topp`]) and leashed to the vehicle's own path point;
//! - [`Mpcc`]: model predictive contouring control, the field's baseline for time-optimal path
//!   following: the path parameter a state, contouring and lag error traded against progress
//!   over a horizon within the rotor limits, a QP on the linearized outputs;
//! - [`Pid`]: the cascaded PID baseline, reference at `τ = t`, no linearization.

pub mod external;
mod mpcc;
mod observer;
mod optimal;
mod pid;
mod progress;
mod rates;
mod regulation;
mod se3;

pub use external::{Output, Tail};
pub use mpcc::{Mpcc, MpccOptions, CAP_RESERVE as MPCC_CAP_RESERVE};
pub use observer::Observer;
pub use optimal::RecoveryOptimal;
pub use pid::{Pid, PidGains};
pub use progress::{Progress, ProgressOptions};
pub use rates::RateLoop;
pub use regulation::{lyapunov_p, LyapunovP, Recovery, RecoveryVariant, Regulation, RegulationOptions};
pub use se3::{Se3, Se3Gains};

use crate::allocation::{Allocation, AllocationOptions, Allocator};
use crate::chart::{Atlas, Chart, Transfer};
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::jet::Jet;
use crate::linearize;
use crate::outputs::ZVector;
use crate::path::{JetMemo, Path};
use crate::reference::{PoseJet, Reference, ReferenceSample, Timing};
use crate::vehicle::{RotorVector, Vehicle, Wrench};
use nalgebra::{DualQuaternion, Vector6};
use observer::Estimator;

/// Diagonal PD gains on the six output channels `[vec q_r; vec q_d]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K_p, 1/s².
    pub kp: Vector6<f64>,
    /// K_d, 1/s.
    pub kd: Vector6<f64>,
}

impl Gains {
    /// The same `k_p`, `k_d` on every channel; refused unless both are finite and positive.
    pub fn uniform(kp: f64, kd: f64) -> Result<Self> {
        Self::new(Vector6::repeat(kp), Vector6::repeat(kd))
    }

    /// Per-channel gains; refused unless every closed-loop channel is stable (k_p, k_d > 0).
    pub fn new(kp: Vector6<f64>, kd: Vector6<f64>) -> Result<Self> {
        for i in 0..6 {
            if !(kp[i].is_finite() && kp[i] > 0.0) {
                return Err(Error::field(format!("gains.kp[{i}]"), kp[i], "a finite number > 0 (s² + k_d s + k_p is stable only then)"));
            }
            if !(kd[i].is_finite() && kd[i] > 0.0) {
                return Err(Error::field(format!("gains.kd[{i}]"), kd[i], "a finite number > 0 (s² + k_d s + k_p is stable only then)"));
            }
        }
        Ok(Gains { kp, kd })
    }

    /// The linear law `μ = μ_d − K_p e_y − K_d ė_y` against a reference sample.
    #[inline]
    pub fn mu(&self, z: &ZVector, r: &ReferenceSample, feedforward: bool) -> Vector6<f64> {
        let e = z - r.z;
        let ff = if feedforward { r.mu } else { Vector6::zeros() };
        ff - self.kp.component_mul(&e.fixed_rows::<6>(0)) - self.kd.component_mul(&e.fixed_rows::<6>(6))
    }
}

/// What a controller returns each control step, with what a researcher wants to log.
#[derive(Clone, Copy, Debug)]
pub struct Command {
    /// Rotor speed commands, rad/s.
    pub speeds: RotorVector,
    /// The new input μ applied (NaN for the PID, which has none).
    pub mu: Vector6<f64>,
    /// The allocation that turned the wrench into speeds.
    pub allocation: Allocation,
    /// Reference time used for the error: t, τ* or τ_ref (the schedule's time of the reference
    /// point for [`RecoveryOptimal`]).
    pub tau: f64,
    /// The reference's path parameter and its rates: `σ(τ)` and its derivatives for the
    /// schedule-driven controllers, the progress state `(s_r, ṡ_r, s̈_r)` for [`RecoveryOptimal`].
    pub progress: Timing,
    /// τ* of (28), NaN for controllers without it.
    pub tau_star: f64,
    /// ρ of (32), NaN without recovery.
    pub rho: f64,
    /// The chart μ is read in (the world frame: the paper's outputs; see [`crate::chart`]).
    /// The PID, which has no outputs, reports the world frame.
    pub chart: Chart,
    /// Where the time-optimal governor planned the reference's progress ([`Plan`]).
    pub plan: Plan,
}

/// Where [`RecoveryOptimal`]'s governor planned a step's progress ([`Progress`]): within the
/// `[topp]` margin, beyond it because the margin less the reserve could not keep the schedule's
/// pace there (the whole rotor range less the reserve could), or below the schedule's pace
/// because not even that range could (docs/control.md, "Recovery in wind"). Controllers without
/// a governor plan within.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Plan {
    /// Within the margin.
    #[default]
    Margin,
    /// Beyond the margin, at the schedule's pace.
    BeyondMargin,
    /// Below the schedule's pace, within the whole rotor range.
    BelowPace,
}

impl Command {
    /// The command of `allocation`'s speeds with `mu` (NaN for none), reference time `tau` at
    /// `progress`, read in `chart`: no τ* and no ρ (the controllers without maneuver
    /// regulation's search and recovery).
    pub fn of(allocation: Allocation, mu: Vector6<f64>, tau: f64, progress: Timing, chart: Chart) -> Self {
        Command { speeds: allocation.speeds, mu, allocation, tau, progress, tau_star: f64::NAN, rho: f64::NAN, chart, plan: Plan::Margin }
    }
}

/// Anything that flies the vehicle.
pub trait Controller: Send + Sync {
    /// Rotor speed commands for state estimate `x` at time `t`.
    fn command(&mut self, t: f64, x: &State) -> Result<Command>;

    /// A copy of this controller as it stands mid-flight, to fly on from here as another flight
    /// ([`crate::flight::batch`]: flights that share their start); `None`, the default, where it cannot
    /// be copied.
    fn fork(&self) -> Option<Box<dyn Controller>> {
        None
    }
}

/// The common tail of the feedback-linearizing controllers: μ → wrench (20) + (25) → speeds.
#[derive(Clone, Debug)]
pub struct Linearizing {
    body: RigidBody,
    allocator: Allocator,
}

impl Linearizing {
    /// For `vehicle` under gravity `g`; refused unless the vehicle is fully actuated.
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, needed_by: &str) -> Result<Self> {
        vehicle.require_full_actuation(needed_by)?;
        Ok(Linearizing { body: RigidBody::of(vehicle, gravity), allocator: Allocator::new(vehicle, weights) })
    }

    /// The linearizing wrench for `mu` (read in `chart`) at `x`.
    #[inline]
    pub fn wrench(&self, chart: &Chart, x: &State, mu: &Vector6<f64>) -> Result<Wrench> {
        linearize::linearizing_input_in(&self.body, chart, x, mu)
    }

    /// Whether `mu` (read in `chart`) can be delivered exactly at `x` within the rotor limits.
    pub fn is_attainable(&self, chart: &Chart, x: &State, mu: &Vector6<f64>) -> Result<bool> {
        Ok(self.allocator.is_attainable(&self.wrench(chart, x, mu)?))
    }

    /// The μ in chart `to` that asks for the same wrench at `x` as `mu` in chart `from`:
    /// `E_to (u + [0; f_g]) + D_to` ([`crate::chart::Transfer`]).
    pub fn equivalent_mu(&self, from: &Chart, to: &Chart, x: &State, mu: &Vector6<f64>) -> Result<Vector6<f64>> {
        let u = self.wrench(from, x, mu)?;
        let lin = linearize::linearize_in(&self.body, to, x)?;
        Ok(lin.e * Wrench { force: u.force + self.body.gravity_body(&x.pose), ..u }.torque_first() + lin.d)
    }

    /// An output-acceleration offset `d` read in chart `from` (what a disturbance adds to ÿ),
    /// read in chart `to`: the same wrench, `E_to E_from⁻¹ d` (the linear part of
    /// [`Linearizing::equivalent_mu`]). Zero where `from` is singular at `x`.
    fn equivalent_disturbance(&self, from: &Chart, to: &Chart, x: &State, d: &Vector6<f64>) -> Result<Vector6<f64>> {
        match (self.equivalent_mu(from, to, x, d), self.equivalent_mu(from, to, x, &Vector6::zeros())) {
            (Ok(a), Ok(b)) => Ok(a - b),
            (Err(Error::Singular { .. }), _) | (_, Err(Error::Singular { .. })) => Ok(Vector6::zeros()),
            (Err(e), _) | (_, Err(e)) => Err(e),
        }
    }

    /// On a step where the chart changed from `old` to `new`, replaces `transfer` by the one that
    /// keeps the wrench continuous: `law_old` is the law in the old chart (the old transfer is
    /// added here, it was being applied) and `law_new` the law in the new one, both without the
    /// observer's estimate, which is carried into the new chart as the same wrench. No transfer
    /// where the old chart is singular at `x` (a first step far from the world frame): there is
    /// no wrench to be continuous with.
    fn carry(
        &self,
        transfer: &mut Transfer,
        observer: Option<&mut Estimator>,
        t: f64,
        (old, new): (&Chart, &Chart),
        x: &State,
        (law_old, law_new): (&Vector6<f64>, &Vector6<f64>),
    ) -> Result<()> {
        let d_old = observer.as_ref().map_or(Vector6::zeros(), |o| o.estimate());
        let d_new = self.equivalent_disturbance(old, new, x, &d_old)?;
        if let Some(o) = observer {
            o.reanchor(d_new);
        }
        *transfer = match self.equivalent_mu(old, new, x, &(law_old - d_old + transfer.at(t))) {
            Ok(mu) => Transfer::new(t, mu - (law_new - d_new)),
            Err(Error::Singular { .. }) => Transfer::default(),
            Err(e) => return Err(e),
        };
        Ok(())
    }

    /// Speeds that realize `mu` (read in `chart`) at `x` as closely as the rotors allow, for the
    /// reference at time `tau` and path progress `progress`.
    #[inline]
    pub fn command(&self, chart: &Chart, x: &State, mu: Vector6<f64>, tau: f64, progress: Timing) -> Result<Command> {
        if !(tau.is_finite() && mu.iter().all(|m| m.is_finite())) {
            return Err(Error::NotFinite(format!("μ = {:?} at τ = {tau}", mu.as_slice())));
        }
        let allocation = self.allocator.allocate(&self.wrench(chart, x, &mu)?);
        let (mu, allocation) = if allocation.saturated { self.scaled(chart, x, mu, allocation)? } else { (mu, allocation) };
        Ok(Command::of(allocation, mu, tau, progress, *chart))
    }

    /// Where the rotors cannot deliver `mu`, the largest `α mu` (α in [0, 1] to 2⁻¹²,
    /// [`Allocator::reach`]) that they can: `μ = 0`, zero output acceleration, is the wrench
    /// that holds the current motion against gravity, and between it and the law's μ the law
    /// keeps its direction instead of the allocation's least squares giving away thrust
    /// (docs/control.md). Where even `μ = 0` is out of reach (upside down), the least-squares
    /// allocation of `mu` stands. The allocation reports the law's request and `saturated`.
    fn scaled(&self, chart: &Chart, x: &State, mu: Vector6<f64>, saturated: Allocation) -> Result<(Vector6<f64>, Allocation)> {
        // The linearizing wrench is affine in μ: one more evaluation, at μ = 0, gives it along
        // the whole segment.
        let (w0, w1) = (self.wrench(chart, x, &Vector6::zeros())?.force_first(), saturated.requested.force_first());
        let Some(alpha) = self.allocator.reach(&w0, &w1) else {
            return Ok((mu, saturated));
        };
        let allocation = self.allocator.allocate(&Wrench::from_force_first(&(w0 + (w1 - w0) * alpha)));
        Ok((mu * alpha, Allocation { requested: saturated.requested, saturated: true, ..allocation }))
    }
}

/// The PD law with feedforward on a reference pose jet, in an atlas of charts with bumpless
/// transfer at each re-anchoring, optionally with a disturbance observer: what tracking and the
/// time-optimal recovery share.
#[derive(Clone, Debug)]
struct ChartedPd {
    tail: Linearizing,
    gains: Gains,
    atlas: Atlas,
    transfer: Transfer,
    observer: Option<Estimator>,
}

impl ChartedPd {
    fn new(tail: Linearizing, gains: Gains, observer: Option<Observer>) -> Self {
        ChartedPd { tail, gains, atlas: Atlas::default(), transfer: Transfer::default(), observer: observer.map(Estimator::new) }
    }

    /// The command for the reference `jet` (at schedule time `tau`), the chart checked on the
    /// step's own pose; `following` is false where the vehicle is known not to follow the
    /// reference (the observer's estimate then stops). Also the reference's own μ_d, in the
    /// command's chart.
    #[inline]
    fn command(&mut self, t: f64, x: &State, jet: &PoseJet, tau: f64, following: bool) -> Result<(Command, Vector6<f64>)> {
        let old = *self.atlas.chart();
        let switched = self.atlas.update(&(x.position(), x.attitude()), &jet.pose());
        let chart = *self.atlas.chart();
        if switched {
            let law = |chart: &Chart| self.gains.mu(&chart.z(x), &jet.in_chart(chart), true);
            let laws = (law(&old), law(&chart));
            self.tail.carry(&mut self.transfer, self.observer.as_mut(), t, (&old, &chart), x, (&laws.0, &laws.1))?;
        }
        let (z, r) = (chart.z(x), jet.in_chart(&chart));
        let d = self.observer.as_mut().map_or(Vector6::zeros(), |o| o.step(t, &z, switched));
        let mu = self.gains.mu(&z, &r, true) - d + self.transfer.at(t);
        let cmd = self.tail.command(&chart, x, mu, tau, jet.timing)?;
        if let Some(o) = &mut self.observer {
            o.record(t, &mu, &z, &r.z, cmd.allocation.saturated || !following);
        }
        Ok((cmd, r.mu))
    }
}

/// How far along s (path parameter) the first Newton step of a warm-started search may run on the
/// previous search's last jet carried to its start: that jet's curvature is then off by
/// `Δs² q⁗ / 2`, which moves the step's end by about 1e-9 s, and the exact step after it
/// corrects that to rounding (docs/control.md).
const PREDICTION_REACH: f64 = 0.01;

/// The path jets of one warm-started search on φ (τ* of regulation, the vehicle's path point of
/// recovery-optimal): the first on the last search's jet carried to it ([`JetMemo`]) where that
/// is within [`PREDICTION_REACH`], more Newton steps follow and φ'' > 0 there; the others
/// evaluated, and remembered for the next search.
pub(crate) struct Search<'a> {
    memo: &'a mut JetMemo,
    path: &'a Path,
    predict: bool,
}

impl<'a> Search<'a> {
    /// A search of `steps` Newton steps on `path`, from `memo`.
    pub(crate) fn new(memo: &'a mut JetMemo, path: &'a Path, steps: usize) -> Self {
        Search { memo, path, predict: steps > 1 }
    }

    /// `f` (φ, φ', φ'') on the path's pose jet at `s`.
    pub(crate) fn eval(&mut self, s: f64, f: impl Fn(Jet<DualQuaternion<f64>>) -> (f64, f64, f64)) -> (f64, f64, f64) {
        if std::mem::take(&mut self.predict) {
            if let Some(v) = self.memo.near(s, PREDICTION_REACH).map(&f).filter(|v| v.2 > 0.0) {
                return v;
            }
        }
        f(self.memo.evaluate(self.path, s))
    }
}

/// A local minimum of φ on `[lo, hi]` from `start`, with `f(x) = (φ, φ', φ'')`: Newton steps
/// while `φ'' > 0`, and where it is not (a saddle, a maximum) the best of 17 grid points. At a
/// bound where φ is flat (`φ' = φ'' = 0`: a reference at rest at the end of its schedule) the
/// bound itself, unless the grid point next to it is lower: one evaluation instead of 17 at
/// every step the vehicle waits there.
pub(crate) fn local_minimum(start: f64, lo: f64, hi: f64, steps: usize, mut f: impl FnMut(f64) -> (f64, f64, f64)) -> f64 {
    let mut x = start;
    for _ in 0..steps {
        let (phi, g, h) = f(x);
        if h.is_nan() || h <= 0.0 {
            let next_to = if x >= hi { hi - (hi - lo) / 16.0 } else { lo + (hi - lo) / 16.0 };
            if g == 0.0 && h == 0.0 && (x >= hi || x <= lo) && f(next_to).0 >= phi {
                return x;
            }
            let grid = (0..=16).map(|k| lo + (hi - lo) * k as f64 / 16.0);
            return grid.map(|x| (x, f(x).0)).fold((lo, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b }).0;
        }
        let next = (x - g / h).max(lo).min(hi);
        let done = (next - x).abs() < 1e-12;
        x = next;
        if done {
            break;
        }
    }
    x
}

/// Observation 1: PD trajectory tracking with feedforward, reference at `τ = t`.
#[derive(Clone, Debug)]
pub struct Tracking {
    pd: ChartedPd,
    reference: Reference,
    /// The reference's last jets (the same one at every step where the schedule rests).
    memo: JetMemo,
}

impl Tracking {
    /// Tracks `reference` on `vehicle` (refused unless fully actuated).
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: Gains, reference: Reference) -> Result<Self> {
        Ok(Tracking { pd: ChartedPd::new(Linearizing::new(vehicle, gravity, weights, "trajectory tracking")?, gains, None), reference, memo: JetMemo::default() })
    }

    /// The same, starting in `atlas` (its distance; see [`crate::chart`]).
    pub fn with_atlas(mut self, atlas: Atlas) -> Self {
        self.pd.atlas = atlas;
        self
    }

    /// The same, with a disturbance observer ([`Observer`]).
    pub fn with_observer(mut self, observer: Option<Observer>) -> Self {
        self.pd.observer = observer.map(Estimator::new);
        self
    }
}

impl Controller for Tracking {
    #[inline]
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        let timing = self.reference.time_law().at(t);
        let jet = PoseJet { timing, pose: self.memo.pose_jet(self.reference.path(), timing.s) };
        self.pd.command(t, x, &jet, t, true).map(|(cmd, _)| cmd)
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn a_flat_bound_is_kept_only_where_it_is_the_lower_side() {
        // φ = (1 − x)³ on the left of 1 and flat beyond, searched on [0, 1] from 1: φ' = φ'' = 0
        // there and φ rises inward, so the bound is the minimum; with φ falling inward
        // (−(1 − x)³) the grid finds the far end, φ's minimum on the interval.
        let rising = |x: f64| ((1.0 - x).powi(3), -3.0 * (1.0 - x).powi(2), 6.0 * (1.0 - x));
        assert_eq!(local_minimum(1.0, 0.0, 1.0, 3, rising), 1.0);
        let falling = |x: f64| (-(1.0 - x).powi(3), 3.0 * (1.0 - x).powi(2), -6.0 * (1.0 - x));
        assert_eq!(local_minimum(1.0, 0.0, 1.0, 3, falling), 0.0);
        // Away from the bounds a flat point is no minimum of its own: the grid decides.
        let saddle = |x: f64| ((x - 0.5).powi(3), 3.0 * (x - 0.5).powi(2), 6.0 * (x - 0.5));
        assert_eq!(local_minimum(0.5, 0.0, 1.0, 3, saddle), 0.0);
    }

    #[test]
    fn an_unattainable_mu_is_scaled_along_itself_to_the_rotors_reach() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let tail = Linearizing::new(&v, 9.81, Default::default(), "test").unwrap();
        let x = State::from_pose(&Vector3::new(0.3, -0.2, 1.0), &UnitQuaternion::from_euler_angles(0.05, -0.03, 0.4), Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.5, 0.2, 0.0));
        let chart = Chart::world();
        // 3 m/s² sideways and a yaw kick: far beyond the 20° cant's lateral authority.
        let wanted = Vector6::new(0.0, 0.0, 2.0, 1.5, 0.5, 0.0);
        assert!(!tail.is_attainable(&chart, &x, &wanted).unwrap());
        let cmd = tail.command(&chart, &x, wanted, 0.0, Timing { s: 0.0, ds: 0.0, dds: 0.0 }).unwrap();
        let alpha = cmd.mu.dot(&wanted) / wanted.norm_squared();
        assert!((cmd.mu - wanted * alpha).norm() < 1e-12 && alpha > 0.0 && alpha < 1.0, "{alpha}");
        // The largest such: delivered exactly, and a little more is not.
        assert!(tail.is_attainable(&chart, &x, &cmd.mu).unwrap());
        assert!(!tail.is_attainable(&chart, &x, &(wanted * (alpha + 1e-3))).unwrap());
        let exact = tail.wrench(&chart, &x, &cmd.mu).unwrap();
        assert!((cmd.allocation.delivered.force_first() - exact.force_first()).norm() < 1e-6);
        // The report keeps the law's request and says the command was limited.
        assert!(cmd.allocation.saturated);
        assert!((cmd.allocation.requested.force_first() - tail.wrench(&chart, &x, &wanted).unwrap().force_first()).norm() < 1e-12);
    }
}
