//! Maneuver regulation (28)–(30) and the delay-recovery term (31)–(32).
//!
//! Each control step finds `τ* = argmin_τ φ(τ)`, `φ(τ) = ‖z − z_d(τ)‖²_P` (28), by Newton steps
//! from the previous τ* (`φ' = −2 eᵀ P ż_d`, `φ'' = 2 (ż_dᵀ P ż_d − eᵀ P z̈_d)`), kept in a
//! window around it and in the moving part of the schedule `[t0⁺, t_end]` (in the hover stretch
//! every τ is a minimizer). Where `φ'' <= 0` a 16-point grid on the window takes over. The work
//! per step is a few reference samples: it does not grow with the path's length.
//!
//! Staying local is also what keeps τ* on the right loop of a spiral: a global minimization of
//! (28) can jump to the neighbouring loop when the vehicle is pushed off the path.
//!
//! Recovery (31): the reference time becomes `τ_ref = τ* + ρ (t − τ*)`.
//! - [`RecoveryVariant::Paper`], (32) as printed: `ρ = k_rc | ‖μ‖ − μ_max |`, μ from the MR law
//!   at τ*. With ‖μ‖ small, ρ ≈ k_rc μ_max at once, and the absolute value makes ρ grow again
//!   when ‖μ‖ exceeds μ_max: it speeds up exactly when saturated (docs/control.md).
//! - [`RecoveryVariant::SaturationAware`], the default: the target `clamp(k_rc · max(0, μ_max −
//!   ‖μ_prev‖), 0, 1)`, `μ_prev` the μ applied at the previous control step, reached by ρ through
//!   a first-order lag of time constant `rho_time_constant` (0.2 s by default); and
//!   `max(0, t − τ*)`, so `τ_ref ∈ [τ*, t]`: ρ = 0 is pure maneuver regulation, ρ = 1 tracking.
//!   Without the lag (the rule as first designed) ρ flips between 0 and its target every control step
//!   once `t − τ*` is a few seconds: a small ρ then moves τ_ref far ahead, ‖μ‖ jumps above μ_max
//!   and the next ρ is 0 (measured: ‖μ‖ alternating 0.39 / 0.93 at 250 Hz; docs/control.md).

use super::{Command, Controller, Estimator, Gains, Linearizing, Observer, Search};
use crate::allocation::AllocationOptions;
use crate::chart::{Atlas, Chart, Transfer, SAFETY_COS};
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::outputs::ZVector;
use crate::path::JetMemo;
use crate::reference::{PoseJet, Reference, TimeLaw};
use crate::vehicle::Vehicle;
use nalgebra::{SMatrix, UnitQuaternion, Vector3, Vector6};

/// The Lyapunov matrix of `A_c = A − BK`, `A_cᵀ P + P A_c = −I`, which for diagonal gains and
/// `z = [y; ẏ]` is one 2×2 block per channel (docs/control.md):
/// `P2 = [[(1+k_p)/(2k_d) + k_d/(2k_p), 1/(2k_p)], [1/(2k_p), (1+k_p)/(2 k_p k_d)]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LyapunovP {
    /// `P[y_i, y_i]`.
    pub a: Vector6<f64>,
    /// `P[y_i, ẏ_i]`.
    pub b: Vector6<f64>,
    /// `P[ẏ_i, ẏ_i]`.
    pub c: Vector6<f64>,
}

/// The closed-form P of `gains` (see [`LyapunovP`]).
pub fn lyapunov_p(gains: &Gains) -> LyapunovP {
    let (kp, kd) = (gains.kp, gains.kd);
    LyapunovP {
        a: Vector6::from_fn(|i, _| (1.0 + kp[i]) / (2.0 * kd[i]) + kd[i] / (2.0 * kp[i])),
        b: Vector6::from_fn(|i, _| 1.0 / (2.0 * kp[i])),
        c: Vector6::from_fn(|i, _| (1.0 + kp[i]) / (2.0 * kp[i] * kd[i])),
    }
}

impl LyapunovP {
    /// The full 12×12 matrix.
    pub fn matrix(&self) -> SMatrix<f64, 12, 12> {
        let mut p = SMatrix::<f64, 12, 12>::zeros();
        for i in 0..6 {
            p[(i, i)] = self.a[i];
            p[(i, i + 6)] = self.b[i];
            p[(i + 6, i)] = self.b[i];
            p[(i + 6, i + 6)] = self.c[i];
        }
        p
    }

    /// `uᵀ P v`.
    #[inline]
    pub fn dot(&self, u: &ZVector, v: &ZVector) -> f64 {
        (0..6).map(|i| self.a[i] * u[i] * v[i] + self.b[i] * (u[i] * v[i + 6] + u[i + 6] * v[i]) + self.c[i] * u[i + 6] * v[i + 6]).sum()
    }
}

/// Which recovery law (32).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecoveryVariant {
    /// (32) as printed.
    Paper,
    /// ρ from the previously applied μ, clamped to [0, 1] (module docs).
    SaturationAware,
}

/// The recovery term's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recovery {
    /// Which law.
    pub variant: RecoveryVariant,
    /// Recovery gain k_rc, per unit of ‖μ‖.
    pub k_rc: f64,
    /// μ_max, in the units of μ (see [`Regulation::default_mu_max`]).
    pub mu_max: f64,
    /// Time constant of the lag through which the saturation-aware ρ follows its target, s.
    pub rho_time_constant: f64,
}

impl Recovery {
    /// Validated parameters.
    pub fn new(variant: RecoveryVariant, k_rc: f64, mu_max: f64, rho_time_constant: f64) -> Result<Self> {
        crate::error::non_negative("recovery.k_rc", k_rc)?;
        crate::error::positive("recovery.mu_max", mu_max)?;
        crate::error::non_negative("recovery.rho_time_constant", rho_time_constant)?;
        Ok(Recovery { variant, k_rc, mu_max, rho_time_constant })
    }
}

/// How τ* is searched and which law (29) or (30) is applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegulationOptions {
    /// `true`: (29) with the feedforward μ_d(τ*); `false`: (30), without (a vehicle at rest on
    /// the path then never starts).
    pub feedforward: bool,
    /// Half width of the τ* search window around the previous τ*, s.
    pub window: f64,
    /// Newton steps per control step, the first of two or more on the last search's jet carried
    /// to its start ([`crate::path::JetMemo`]).
    pub newton_steps: usize,
}

impl RegulationOptions {
    /// Most Newton steps per control step (`[regulation] newton_steps`).
    pub const MAX_NEWTON_STEPS: usize = 64;

    /// A positive window and 1 to [`Self::MAX_NEWTON_STEPS`] Newton steps, or the field named.
    pub fn validate(&self) -> Result<()> {
        crate::error::positive("regulation.window", self.window)?;
        if !(1..=Self::MAX_NEWTON_STEPS).contains(&self.newton_steps) {
            return Err(Error::field(
                "regulation.newton_steps",
                self.newton_steps,
                format!("from 1 to {} (Newton converges in a few steps; more only cycle between two rounding neighbours)", Self::MAX_NEWTON_STEPS),
            ));
        }
        Ok(())
    }
}

impl Default for RegulationOptions {
    fn default() -> Self {
        RegulationOptions { feedforward: true, window: 0.5, newton_steps: 2 }
    }
}

/// The search's state between steps: τ* at the previous step's time, and its rate there, from
/// which the next search starts (`τ*_prev + rate · Δt`, a first-order guess where the previous
/// τ* alone is a zeroth-order one: Newton then needs one step fewer; docs/control.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Searched {
    t: f64,
    tau_star: f64,
    rate: f64,
}

/// Eq. (28)'s search, warm-started: the local minimum of `phi` (φ, φ', φ'' of τ) within
/// `window` of the previous τ* (`last`), from where it was heading, inside the schedule (kept
/// [`START_OFFSET`] past t0); before t0 the reference is the hover, τ* = t.
pub(crate) fn warm_started(last: Option<Searched>, t: f64, law: &TimeLaw, window: f64, steps: usize, phi: impl FnMut(f64) -> (f64, f64, f64)) -> Searched {
    if t < law.t0() {
        return Searched { t, tau_star: t, rate: 1.0 };
    }
    // A schedule shorter than the offset (an absurd speed) leaves one point to search.
    let (lo_bound, hi_bound) = (law.t0() + START_OFFSET, law.end_time().max(law.t0() + START_OFFSET));
    let last = last.unwrap_or(Searched { t, tau_star: t, rate: 0.0 });
    let prev = last.tau_star.clamp(lo_bound, hi_bound);
    let (lo, hi) = ((prev - window).max(lo_bound), (prev + window).min(hi_bound));
    let tau = super::local_minimum((prev + last.rate * (t - last.t)).clamp(lo, hi), lo, hi, steps, phi);
    let rate = if t > last.t { (tau - last.tau_star) / (t - last.t) } else { last.rate };
    Searched { t, tau_star: tau, rate }
}

impl Searched {
    /// The τ* found.
    pub(crate) fn tau_star(&self) -> f64 {
        self.tau_star
    }
}

/// τ* is kept this far past t0, inside the ramp where σ'' > 0: at t0 itself μ_d = 0 and a
/// vehicle at rest would stay there.
const START_OFFSET: f64 = 1e-6;

/// Maneuver regulation, with or without recovery.
#[derive(Clone, Debug)]
pub struct Regulation {
    tail: Linearizing,
    gains: Gains,
    p: LyapunovP,
    reference: Reference,
    options: RegulationOptions,
    recovery: Option<Recovery>,
    /// Where the search stands: τ* at the previous step.
    searched: Option<Searched>,
    /// The search's last exact evaluation of the path.
    memo: JetMemo,
    /// The reference pose at the reference time used at the previous step, where the chart is
    /// checked first (kept, not evaluated again).
    last_reference: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    atlas: Atlas,
    transfer: Transfer,
    last_mu_norm: f64,
    /// (time, ρ) of the previous step, for the saturation-aware lag.
    last_rho: Option<(f64, f64)>,
    observer: Option<Estimator>,
}

/// Most samples of the schedule [`Regulation::default_mu_max`] probes.
const MU_MAX_SAMPLES: usize = 2000;

impl Regulation {
    /// Maneuver regulation of `reference`, refused unless the vehicle is fully actuated.
    pub fn new(
        vehicle: &Vehicle,
        gravity: f64,
        weights: AllocationOptions,
        gains: Gains,
        reference: Reference,
        options: RegulationOptions,
        recovery: Option<Recovery>,
    ) -> Result<Self> {
        options.validate()?;
        let needed_by = if recovery.is_some() { "maneuver regulation with recovery" } else { "maneuver regulation" };
        Ok(Regulation {
            tail: Linearizing::new(vehicle, gravity, weights, needed_by)?,
            gains,
            p: lyapunov_p(&gains),
            reference,
            options,
            recovery,
            searched: None,
            memo: JetMemo::default(),
            last_reference: None,
            atlas: Atlas::default(),
            transfer: Transfer::default(),
            last_mu_norm: 0.0,
            last_rho: None,
            observer: None,
        })
    }

    /// The same, with a disturbance observer ([`Observer`]).
    pub fn with_observer(self, observer: Option<Observer>) -> Self {
        Regulation { observer: observer.map(Estimator::new), ..self }
    }

    /// The same, starting in `atlas` (its distance; see [`crate::chart`]).
    pub fn with_atlas(self, atlas: Atlas) -> Self {
        Regulation { atlas, ..self }
    }

    /// Eq. (28), warm-started (module docs), with `z` read in `chart`. Before t0 the reference
    /// is the hover: τ* = t.
    pub fn search(&mut self, t: f64, chart: &Chart, z: &ZVector) -> f64 {
        let law = self.reference.time_law();
        // φ(τ) = ‖z − z_d(τ)‖²_P, φ' = −2 eᵀ P ż_d, φ'' = 2 (ż_dᵀ P ż_d − eᵀ P z̈_d).
        let p = &self.p;
        let mut search = Search::new(&mut self.memo, self.reference.path(), self.options.newton_steps);
        let phi = |tau: f64| {
            let timing = law.at(tau);
            search.eval(timing.s, |pose| {
                let r = PoseJet { timing, pose }.in_chart(chart);
                let e = z - r.z;
                let (zd, zdd) = (r.z_rate(), r.z_accel());
                (p.dot(&e, &e), -2.0 * p.dot(&e, &zd), 2.0 * (p.dot(&zd, &zd) - p.dot(&e, &zdd)))
            })
        };
        let searched = warm_started(self.searched, t, law, self.options.window, self.options.newton_steps, phi);
        self.searched = Some(searched);
        searched.tau_star
    }

    /// The reference's jet at `tau` ([`JetMemo::at`]).
    fn jet(&mut self, tau: f64) -> PoseJet {
        let timing = self.reference.time_law().at(tau);
        PoseJet { timing, pose: self.memo.at(self.reference.path(), timing.s) }
    }

    /// A default μ_max from the rotor limits around the nominal trajectory: along the schedule
    /// every 0.5 s (at 2000 even times on a schedule longer than 1000 s), at the state the reference describes, the radius of the largest ball of μ
    /// (centred at 0) that the rotors can deliver exactly, probed along the 12 axis directions
    /// and the 60 diagonal ones `(±e_i ± e_j)/√2` by bisection; the smallest radius met. μ is
    /// read in the chart a controller would use there.
    pub fn default_mu_max(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, reference: &Reference) -> Result<f64> {
        let tail = Linearizing::new(vehicle, gravity, weights, "the default μ_max")?;
        let mut directions: Vec<Vector6<f64>> = Vec::with_capacity(72);
        for i in 0..6 {
            for si in [1.0, -1.0] {
                directions.push(Vector6::ith(i, si));
                for j in i + 1..6 {
                    for sj in [1.0, -1.0] {
                        directions.push((Vector6::ith(i, si) + Vector6::ith(j, sj)) / 2f64.sqrt());
                    }
                }
            }
        }
        let law = reference.time_law();
        // Every 0.5 s, but no more than MU_MAX_SAMPLES samples (a 10⁶ s schedule took 32 s).
        let span = law.end_time() - law.t0();
        let samples = ((span / 0.5).ceil() as usize).min(MU_MAX_SAMPLES);
        let step = (span / samples.max(1) as f64).max(0.5);
        let mut radius = f64::INFINITY;
        let mut atlas = Atlas::default();
        for k in 0..=samples {
            let x = reference.state(law.t0() + START_OFFSET + step * k as f64);
            let pose = (x.position(), x.attitude());
            atlas.update(&pose, &pose);
            for d in &directions {
                radius = radius.min(reach(&tail, atlas.chart(), &x, d, radius)?);
            }
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::Infeasible(format!("the rotors cannot deliver any μ around the nominal trajectory (radius {radius})")));
        }
        Ok(radius)
    }
}

/// Largest c <= cap (doubling, then 30 bisections) with `c d` (read in `chart`) attainable at `x`.
fn reach(tail: &Linearizing, chart: &Chart, x: &State, d: &Vector6<f64>, cap: f64) -> Result<f64> {
    let ok = |c: f64| tail.is_attainable(chart, x, &(d * c));
    let (mut lo, mut hi) = (0.0, 0.5f64.min(cap));
    while ok(hi)? {
        if hi >= cap {
            return Ok(cap);
        }
        lo = hi;
        hi = (hi * 2.0).min(cap);
        if hi > 1e6 {
            return Ok(hi);
        }
    }
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if ok(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(lo)
}

impl Controller for Regulation {
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        if !t.is_finite() {
            return Err(Error::field("t", t, "a finite time"));
        }
        // The chart must hold the vehicle and the reference: checked at the previous step's
        // reference time before the search. On a re-anchoring τ* is searched in both charts, so
        // that the transfer starts from what the old chart would have applied.
        let old = *self.atlas.chart();
        let pose = (x.position(), x.attitude());
        let switched = self.atlas.update(&pose, &self.last_reference.unwrap_or_else(|| self.reference.pose(t)));
        let mut chart = *self.atlas.chart();
        let before = self.searched;
        let in_old = switched.then(|| {
            let z_old = old.z(x);
            let tau_star_old = self.search(t, &old, &z_old);
            self.searched = before;
            (z_old, tau_star_old)
        });
        let mut z = chart.z(x);
        let mut tau_star = self.search(t, &chart, &z);
        let ff = self.options.feedforward;
        // ρ, and whether τ_ref is kept from leading t (the saturation-aware variant).
        let recovery = self.recovery.map(|rc| match rc.variant {
            RecoveryVariant::Paper => {
                let sample = self.jet(tau_star).in_chart(&chart);
                let mu_mr = self.gains.mu(&z, &sample, ff);
                (rc.k_rc * (mu_mr.norm() - rc.mu_max).abs(), false)
            }
            RecoveryVariant::SaturationAware => {
                let target = (rc.k_rc * (rc.mu_max - self.last_mu_norm).max(0.0)).clamp(0.0, 1.0);
                let rho = match self.last_rho {
                    Some((t_prev, rho_prev)) if rc.rho_time_constant > 0.0 => rho_prev + (target - rho_prev) * -(-(t - t_prev) / rc.rho_time_constant).exp_m1(),
                    _ => target,
                };
                self.last_rho = Some((t, rho));
                (rho, true)
            }
        });
        // (31): τ_ref = τ* + ρ (t − τ*).
        let tau_of = |tau_star: f64| match recovery {
            None => tau_star,
            Some((rho, never_leads)) => tau_star + rho * if never_leads { (t - tau_star).max(0.0) } else { t - tau_star },
        };
        let mut tau = tau_of(tau_star);
        let gains = self.gains;
        let law = |chart: &Chart, z: &ZVector, jet: &PoseJet| gains.mu(z, &jet.in_chart(chart), ff);
        let mut from = in_old.map(|(z_old, ts)| (old, law(&old, &z_old, &self.jet(tau_of(ts)))));
        // A reference time that ran far past the chart within the step (a fast τ_ref), or a
        // vehicle far from its origin, re-anchors at once, and τ* is searched again in the new
        // chart (the P-distance is the chart's: its minimizer moves, and the next step would
        // jump to it); anything nearer waits for the next step's check, where τ* is searched in
        // both.
        let mut jet = self.jet(tau);
        let mut reference_pose = self.reference.pose_of(&jet);
        if self.atlas.update_beyond(SAFETY_COS, &pose, &reference_pose) {
            from = Some((chart, law(&chart, &z, &jet)));
            chart = *self.atlas.chart();
            z = chart.z(x);
            tau_star = self.search(t, &chart, &z);
            tau = tau_of(tau_star);
            jet = self.jet(tau);
            reference_pose = self.reference.pose_of(&jet);
        }
        let sample = jet.in_chart(&chart);
        let mut mu = self.gains.mu(&z, &sample, ff);
        let switched = from.is_some();
        if let Some((from_chart, mu_from)) = from {
            self.tail.carry(&mut self.transfer, self.observer.as_mut(), t, (&from_chart, &chart), x, (&mu_from, &mu))?;
        }
        let dd = self.observer.as_mut().map_or(Vector6::zeros(), |o| o.step(t, &z, switched));
        mu += self.transfer.at(t) - dd;
        self.last_reference = Some(reference_pose);
        self.last_mu_norm = mu.norm();
        let mut cmd = self.tail.command(&chart, x, mu, tau, jet.timing)?;
        if let Some(o) = &mut self.observer {
            o.record(t, &mu, &z, &sample.z, cmd.allocation.saturated);
        }
        cmd.tau_star = tau_star;
        cmd.rho = recovery.map_or(f64::NAN, |r| r.0);
        Ok(cmd)
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn closed_form_p_solves_the_lyapunov_equation() {
        let gains = Gains::new(Vector6::new(4.0, 5.0, 6.0, 2.0, 3.0, 9.0), Vector6::new(4.0, 3.0, 2.5, 1.5, 6.0, 7.0)).unwrap();
        let p = lyapunov_p(&gains).matrix();
        let mut ac = SMatrix::<f64, 12, 12>::zeros();
        for i in 0..6 {
            ac[(i, i + 6)] = 1.0;
            ac[(i + 6, i)] = -gains.kp[i];
            ac[(i + 6, i + 6)] = -gains.kd[i];
        }
        let residual = ac.transpose() * p + p * ac + SMatrix::<f64, 12, 12>::identity();
        assert!(residual.norm() < 1e-12);
        // Independent: the general solve (I ⊗ A_cᵀ + A_cᵀ ⊗ I) vec P = −vec I, 144 unknowns.
        let a = DMatrix::from_fn(12, 12, |i, j| ac[(i, j)]);
        let id = DMatrix::<f64>::identity(12, 12);
        let big = id.kronecker(&a.transpose()) + a.transpose().kronecker(&id);
        let rhs = -DMatrix::<f64>::identity(12, 12).reshape_generic(nalgebra::Dyn(144), nalgebra::Const::<1>);
        let vec_p = big.lu().solve(&rhs).unwrap();
        let general = DMatrix::from_column_slice(12, 12, vec_p.as_slice());
        assert!((general - DMatrix::from_fn(12, 12, |i, j| p[(i, j)])).norm() < 1e-10);
        assert!(p.cholesky().is_some(), "P must be positive definite");
        let e = ZVector::from_fn(|i, _| (i as f64 * 0.37).sin());
        assert!((lyapunov_p(&gains).dot(&e, &e) - (e.transpose() * p * e)[0]).abs() < 1e-12);
    }

    #[test]
    fn bad_recovery_parameters_are_refused() {
        assert!(Recovery::new(RecoveryVariant::SaturationAware, 1.0, 0.0, 0.2).unwrap_err().to_string().contains("recovery.mu_max = 0"));
        assert!(Recovery::new(RecoveryVariant::Paper, -1.0, 1.0, 0.0).unwrap_err().to_string().contains("recovery.k_rc = -1"));
    }
}
