//! Model predictive contouring control (`mpcc`; Lam, Manzie & Good, "Model predictive
//! contouring control", CDC 2010; Romero, Sun, Foehn & Scaramuzza, "Model Predictive Contouring
//! Control for Time-Optimal Quadrotor Flight", T-RO 2022): the path parameter is a state of the
//! controller, and over a horizon an optimizer trades the distance to the path against progress
//! along it, within the rotors' limits (docs/control.md, "Model predictive contouring control").
//!
//! The feedback linearization makes the vehicle six double integrators, `ÿ = a` with
//! `a = μ + d` (d the observer's estimate), and the path parameter is a seventh, `s̈ = v`. Over
//! `N` steps of `h` under zero-order hold (exact for these dynamics) the controller solves the QP
//!
//! ```text
//! minimize  Σ_k h [ q_l e_l² + q_c ‖e_c‖² + q_a ‖e_r‖² + q_v ‖ẏ_k − y_d'(s̄_k) ṡ_k‖²_W
//!                   + r_a ‖a_k‖² + r_v v_k² − ρ s_k + ρ_ξ ξ_k + r_a ξ_k² ]
//! subject to  A ŵ_k = E⁻¹ (a_k − d − D) − [0; f_g],   lo ≤ ŵ_k ≤ hi      (w² = ŵ ω_max²)
//!             0 ≤ ṡ_k ≤ ṡ_max,   s_k ≤ σ(t + k h) + ξ_k,   ξ_k ≥ 0,   |s_k − s̄_k| ≤ δ
//! ```
//!
//! (and a weight of 1e-6 keeping more than six rotors' split toward the middle of their range).
//! The errors are in metres: the position read off the outputs, `p(y) = 2 vec(q_d ⊗ q_r*)`, is
//! linearized about the path's pose at the previous solution's `s̄_k`,
//! `e_p = J (y_k − y_d(s̄_k)) − p_d'(s̄_k) (s_k − s̄_k)`, and split along the path's tangent
//! `p_d'` (the lag `e_l`) and across it (the contouring error `e_c`); the attitude's,
//! `e_r = vec q_r − vec q_r,d`, is linearized the same way. The rotors enter through the
//! allocation itself (one `ŵ` per rotor, so every split counts, on any rotor count), with `E⁻¹`,
//! `D` and the body-frame gravity `f_g` of the measured state at the first step (the one
//! applied) and of the path's pose and velocity at the previous solution's progress after it.
//!
//! Progress is rewarded (`ρ`, on being far along at every step) and capped at the schedule: the
//! reference never runs ahead of `σ(t)`, so on schedule it follows the schedule, and behind it
//! the optimizer catches up as far as the rotors allow. The cap is soft (`ξ`, priced `ρ_ξ` far
//! above `ρ`) so that every QP is feasible; `a` is free and six rotors span every wrench, so the
//! rotor rows always are. A held vehicle does not let `s` run off: the optimizer sees the held
//! state and the lag price holds `s` a steady lead ahead of it.
//!
//! Each solve is a sequential QP: linearized about the last prediction's progress, solved, and
//! linearized again about the solution's until its `s` moves less than 1e-3, each QP's `s`
//! within `δ` of its linearization point. The QPs are solved at `rate` by clarabel, an
//! interior-point solver (it does not warm-start from a previous iterate, so what carries over
//! from one solve to the next is the linearization point). Between solves the linearizing tail
//! runs at the control rate on the solution's own prediction,
//! `μ = a_j − d + K_p (y_j(t) − y) + K_d (ẏ_j(t) − ẏ)`, which at the solve instant is the
//! optimizer's `a_0 − d` exactly.

use super::observer::Estimator;
use super::{Command, Controller, Gains, Linearizing, Observer};
use crate::allocation::AllocationOptions;
use crate::chart::{Atlas, Chart};
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::linearize;
use crate::outputs::ZVector;
use crate::path::JetMemo;
use crate::reference::{PoseJet, Reference, Timing};
use crate::topp::{Interval, Topp};
use crate::vehicle::Vehicle;
use nalgebra::Vector6;
use qp::{Formulation, Linearized, Map, Problem};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

mod qp;

/// The `[mpcc]` table of a scenario (every key optional): horizon, rate and the cost's weights.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MpccOptions {
    /// Steps N of the horizon.
    #[schemars(extend("minimum" = 2, "maximum" = 200))]
    pub horizon: usize,
    /// Length h of each step.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub step: f64,
    /// Most QPs per solve: the path linearized again about each solution's own s.
    #[schemars(extend("minimum" = 1, "maximum" = 20))]
    pub iterations: usize,
    /// Solves per second; between them the tail follows the last solution.
    #[schemars(extend("unit" = "Hz", "exclusiveMinimum" = 0.0))]
    pub rate: f64,
    /// q_c: weight of the contouring error (across the path).
    #[schemars(extend("unit" = "1/s", "minimum" = 0.0))]
    pub contour: f64,
    /// q_l: weight of the lag error (along the path).
    #[schemars(extend("unit" = "1/s", "exclusiveMinimum" = 0.0))]
    pub lag: f64,
    /// q_a: weight of the attitude's difference from the path's at the reference (on top of the
    /// contouring and lag error, which also measure it).
    #[schemars(extend("unit" = "1/s", "minimum" = 0.0))]
    pub attitude: f64,
    /// q_v: weight of the velocity's difference from the path's at the reference's pace.
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub velocity: f64,
    /// r_a: weight of the output acceleration.
    #[schemars(extend("unit" = "s³", "exclusiveMinimum" = 0.0))]
    pub effort: f64,
    /// r_v: weight of the path parameter's acceleration s̈.
    #[schemars(extend("unit" = "s³", "exclusiveMinimum" = 0.0))]
    pub smoothness: f64,
    /// ρ: reward of progress, per unit of path speed.
    #[schemars(extend("unit" = "1", "minimum" = 0.0))]
    pub progress: f64,
    /// ṡ_max: the fastest the reference may move along the path, path parameter per second.
    #[schemars(extend("unit" = "1", "exclusiveMinimum" = 0.0))]
    pub max_pace: f64,
    /// `[lo, hi]`, fractions of ω_max²: the rotor range the optimizer plans within.
    pub rotor_range: [f64; 2],
}

impl Default for MpccOptions {
    /// Tuned on the paper's experiment (docs/control.md, "Model predictive contouring control"):
    /// a 2 s horizon in steps of 0.1 s solved at 10 Hz, and weights per unit of effort that put
    /// the position loop's bandwidth near `(q_c / r_a)^¼ ≈ 5.6` rad/s, a third of the motors'
    /// (18 ms), and hold the attitude four times harder than the path's position.
    fn default() -> Self {
        MpccOptions {
            horizon: 20,
            step: 0.1,
            rate: 10.0,
            iterations: 5,
            contour: 1000.0,
            lag: 30.0,
            attitude: 4000.0,
            velocity: 20.0,
            effort: 1.0,
            smoothness: 0.1,
            progress: 2.0,
            max_pace: 3.0,
            rotor_range: [0.05, 0.9],
        }
    }
}

impl MpccOptions {
    /// Most steps of a horizon.
    pub const MAX_HORIZON: usize = 200;

    /// Refused unless every field is in its range (the schema's), naming it under `[mpcc]`.
    pub fn validate(&self) -> Result<()> {
        if !(2..=Self::MAX_HORIZON).contains(&self.horizon) {
            return Err(Error::field("mpcc.horizon", self.horizon, format!("from 2 to {} steps", Self::MAX_HORIZON)));
        }
        crate::error::positive("mpcc.step", self.step)?;
        crate::error::positive("mpcc.rate", self.rate)?;
        if !(1..=20).contains(&self.iterations) {
            return Err(Error::field("mpcc.iterations", self.iterations, "from 1 to 20 QPs per solve"));
        }
        crate::error::non_negative("mpcc.contour", self.contour)?;
        crate::error::positive("mpcc.lag", self.lag)?;
        crate::error::non_negative("mpcc.attitude", self.attitude)?;
        crate::error::non_negative("mpcc.velocity", self.velocity)?;
        crate::error::positive("mpcc.effort", self.effort)?;
        crate::error::positive("mpcc.smoothness", self.smoothness)?;
        crate::error::non_negative("mpcc.progress", self.progress)?;
        crate::error::positive("mpcc.max_pace", self.max_pace)?;
        crate::topp::RotorMargin::new("mpcc.rotor_range", self.rotor_range[0], self.rotor_range[1]).map(|_| ())
    }
}

/// How far (path parameter) the solution's s may move from the point the path was linearized
/// about before the sequential QP stops.
const SQP_TOLERANCE: f64 = 1e-3;

/// Largest `|vec q_r|` of a path pose the horizon reads in the current chart (`sin 75°`: 150°
/// from the anchor): beyond it the outputs' Jacobians grow like `1/q_r0`.
const MAX_READ: f64 = 0.966;

/// One step of a solution: the state at its start and the input over it.
#[derive(Clone, Copy, Debug)]
struct Stage {
    y: Vector6<f64>,
    y_dot: Vector6<f64>,
    s: f64,
    s_dot: f64,
    a: Vector6<f64>,
    v: f64,
}

impl Stage {
    /// The state `dt` into the stage under its constant input.
    fn at(&self, dt: f64) -> Stage {
        let h2 = 0.5 * dt * dt;
        Stage { y: self.y + self.y_dot * dt + self.a * h2, y_dot: self.y_dot + self.a * dt, s: self.s + self.s_dot * dt + self.v * h2, s_dot: self.s_dot + self.v * dt, ..*self }
    }
}

/// The last solution: its time and stages.
#[derive(Clone, Debug)]
struct Prediction {
    t: f64,
    h: f64,
    stages: Vec<Stage>,
}

impl Prediction {
    /// The predicted state at time `t` (past the horizon, its last stage carried on).
    fn at(&self, t: f64) -> Stage {
        let tau = (t - self.t).max(0.0);
        let j = ((tau / self.h) as usize).min(self.stages.len() - 1);
        self.stages[j].at(tau - j as f64 * self.h)
    }
}

/// The model predictive contouring controller (module docs).
#[derive(Clone, Debug)]
pub struct Mpcc {
    tail: Linearizing,
    gains: Gains,
    /// The QP each solve is made of.
    qp: Formulation,
    reference: Reference,
    atlas: Atlas,
    observer: Option<Estimator>,
    body: RigidBody,
    prediction: Option<Prediction>,
    /// When the last QP was solved.
    solved_at: f64,
    memo: JetMemo,
    speed_cap: Option<SpeedCap>,
}

/// How much narrower at both ends than the QP's rotor range the range of the speed cap is
/// ([`Mpcc::with_speed_cap`]), a fraction of ω_max²: room for the feedback and what the steady
/// wind's plan leaves out (in 3 m/s with gusts, the plan at the QP's own range's cap lost the
/// vehicle in the first gust toward (−1, −1); docs/control.md).
pub const CAP_RESERVE: f64 = 0.02;

/// The TOPP speed cap ([`Mpcc::with_speed_cap`]): `√K_hi` at each node of its grid, shared by
/// clones.
#[derive(Clone, Debug)]
struct SpeedCap {
    grid: Arc<[f64]>,
    s_dot: Arc<[f64]>,
}

impl Mpcc {
    /// The controller for `reference` on `vehicle` (refused unless fully actuated), with the PD
    /// `gains` of the tail and a disturbance `observer`.
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: Gains, observer: Option<Observer>, reference: Reference, options: MpccOptions) -> Result<Self> {
        options.validate()?;
        let tail = Linearizing::new(vehicle, gravity, weights, "model predictive contouring control")?;
        Ok(Mpcc {
            tail,
            gains,
            qp: Formulation::new(vehicle, options, super::lyapunov_p(&gains).a),
            reference,
            atlas: Atlas::default(),
            observer: observer.map(Estimator::new),
            body: RigidBody::of(vehicle, gravity),
            prediction: None,
            solved_at: f64::NEG_INFINITY,
            memo: JetMemo::default(),
            speed_cap: None,
        })
    }

    /// The same, its horizon's path speed capped by the controllable sets of `planned` (TOPP on
    /// the QP's rotor range less [`CAP_RESERVE`]) to rest at the path's end, `√K_hi`: the speed from which the vehicle
    /// can still brake along the path within that range for whatever lies ahead. A horizon of 2 s
    /// does not see far enough to brake for the dip of lateral authority on the paper's spiral
    /// (s ≈ 10): without the cap the plan enters it too fast and leaves the path there by 8 cm
    /// (docs/control.md, "Model predictive contouring control"). Where the range cannot hold the
    /// path somewhere at any speed (a strong wind), the backward pass gives no speed before that
    /// point either: the horizon is then left uncapped, as without this, rather than held still.
    pub fn with_speed_cap(mut self, planned: &Topp) -> Self {
        let sets = planned.controllable_sets(Interval { lo: 0.0, hi: 0.0 });
        if sets.iter().any(Option::is_none) {
            return self;
        }
        let s_dot = sets.iter().flatten().map(|k| k.hi.max(0.0).sqrt()).collect();
        self.speed_cap = Some(SpeedCap { grid: planned.grid().into(), s_dot });
        self
    }

    /// The largest path speed at `s`: `max_pace`, or the speed cap there where lower (linear
    /// between its nodes).
    fn pace_at(&self, s: f64) -> f64 {
        let max = self.qp.options.max_pace;
        let Some(SpeedCap { grid, s_dot: caps }) = &self.speed_cap else { return max };
        let i = grid.partition_point(|g| *g <= s).clamp(1, grid.len() - 1) - 1;
        let theta = ((s - grid[i]) / (grid[i + 1] - grid[i])).clamp(0.0, 1.0);
        max.min(caps[i] + theta * (caps[i + 1] - caps[i]))
    }

    /// The same, starting in `atlas` (its distance; see [`crate::chart`]).
    pub fn with_atlas(mut self, atlas: Atlas) -> Self {
        self.atlas = atlas;
        self
    }

    /// Solves the QP at `t` from the outputs `z` read in `chart`, with the disturbance estimate
    /// `d`, and keeps its prediction. A solve that does not converge keeps the previous one.
    fn solve(&mut self, t: f64, chart: &Chart, x: &State, z: &ZVector, d: Vector6<f64>) -> Result<()> {
        let o = self.qp.options;
        let law = *self.reference.time_law();
        let s_end = law.at(law.end_time()).s;
        let (s0, s_dot0) = match &self.prediction {
            Some(p) => {
                let now = p.at(t);
                (now.s, now.s_dot.max(0.0))
            }
            None => (law.at(t).s, law.at(t).ds),
        };
        let path = self.reference.path();
        let times: Vec<f64> = (1..=o.horizon).map(|k| t + k as f64 * o.step).collect();
        // The linearization points of each step: the path at the progress the last prediction
        // gives for it (`s̄`, `ṡ̄`), its pose and velocity there for the rotor map, the first
        // step's at the state measured. Each QP after the first linearizes at its predecessor's
        // progress. (The vehicle's own predicted states were tried for the maps: an iterate far
        // off the path then linearizes further off it, and the sequence diverged in the catch-up.)
        let now = Map::at(&self.body, chart, &chart.state(x))?;
        let progress_at = |tk: f64| self.prediction.as_ref().map_or_else(|| (law.at(tk).s, law.at(tk).ds), |p| (p.at(tk).s, p.at(tk).s_dot));
        let mut bar: Vec<(f64, f64)> = (0..=o.horizon).map(|k| progress_at(t + k as f64 * o.step)).map(|(s, ds)| (s.clamp(0.0, s_end), ds.max(0.0))).collect();
        let y = (z.fixed_rows::<6>(0).into_owned(), z.fixed_rows::<6>(6).into_owned());
        let l = self.qp.layout();
        // Sequential QP: linearized again about each solution until its s moves less than
        // SQP_TOLERANCE (one QP alone, on a curve, lets the tangent lines of a stale s̄ pull
        // the plan off the path after a hold).
        let mut solution = None;
        for _ in 0..o.iterations {
            // A path pose the chart cannot read (a heading that turns on past the anchor's
            // half turn within the horizon, before the atlas re-anchors at the vehicle) is
            // carried on the last readable step's tangent line, and its rotor map too.
            let (mut linearized, mut maps): (Vec<Linearized>, Vec<Map>) = (Vec::with_capacity(o.horizon), vec![now]);
            for k in 0..o.horizon {
                let (s_bar, cap) = (bar[k + 1].0, law.at(times[k]).s);
                let pace = self.pace_at(s_bar);
                let read = Linearized::new(chart, path, s_bar, cap, pace).ok().filter(|l| l.y.fixed_rows::<3>(0).norm() < MAX_READ);
                let step = match (read, linearized.last()) {
                    (Some(l), _) => l,
                    (None, Some(last)) => Linearized { y: last.y + last.tangent * (s_bar - last.s_bar), s_bar, cap, pace, ..*last },
                    (None, None) => return Err(Error::Singular { q_r0: 0.0, limit: linearize::MIN_QR0 }),
                };
                linearized.push(step);
                if k + 1 < o.horizon {
                    let jet = chart.output_jet(&path.pose_jet(bar[k + 1].0));
                    let map = (jet.value.fixed_rows::<3>(0).norm() < MAX_READ).then(|| Map::of_outputs(&self.body, chart, &jet.value, &(jet.d1 * bar[k + 1].1)).ok()).flatten();
                    maps.push(map.unwrap_or(maps[maps.len() - 1]));
                }
            }
            let problem = Problem { z: y, progress: (s0, s_dot0), d, maps: &maps, path: &linearized };
            let Some(v) = self.qp.solve_qp(t, &problem)? else { break };
            let next: Vec<(f64, f64)> = std::iter::once((s0, s_dot0)).chain((0..o.horizon).map(|k| (v[l.s(k)].clamp(0.0, s_end), v[l.s_dot(k)].max(0.0)))).collect();
            let moved = bar.iter().zip(&next).map(|(a, b)| (a.0 - b.0).abs()).fold(0.0, f64::max);
            bar = next;
            solution = Some(v);
            if moved < SQP_TOLERANCE {
                break;
            }
        }
        let Some(v) = solution else {
            return match self.prediction {
                Some(_) => Ok(()),
                None => Err(Error::Infeasible(format!("mpcc: the first QP, at t = {t}, did not converge"))),
            };
        };
        let input = |k: usize| (Vector6::from_fn(|c, _| v[l.a(k, c)]), v[l.v(k)]);
        let mut stages = Vec::with_capacity(o.horizon);
        let (a0, v0) = input(0);
        stages.push(Stage { y: y.0, y_dot: y.1, s: s0, s_dot: s_dot0, a: a0, v: v0 });
        for k in 1..o.horizon {
            let (a, v_k) = input(k);
            let j = k - 1;
            stages.push(Stage { y: Vector6::from_fn(|c, _| v[l.y(j, c)]), y_dot: Vector6::from_fn(|c, _| v[l.y_dot(j, c)]), s: v[l.s(j)], s_dot: v[l.s_dot(j)], a, v: v_k });
        }
        self.prediction = Some(Prediction { t, h: o.step, stages });
        self.solved_at = t;
        Ok(())
    }
}

impl Controller for Mpcc {
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        let law = *self.reference.time_law();
        let s_end = law.at(law.end_time()).s;
        let s_now = self.prediction.as_ref().map_or(law.at(t).s, |p| p.at(t).s).clamp(0.0, s_end);
        let jet = PoseJet { timing: law.at(t), pose: self.memo.pose_jet(self.reference.path(), s_now) };
        let old = *self.atlas.chart();
        let switched = self.atlas.update(&(x.position(), x.attitude()), &jet.pose());
        let chart = *self.atlas.chart();
        if switched {
            if let Some(o) = &mut self.observer {
                o.reanchor(self.tail.equivalent_disturbance(&old, &chart, x, &o.estimate())?);
            }
        }
        let z = chart.z(x);
        let d = self.observer.as_mut().map_or(Vector6::zeros(), |o| o.step(t, &z, switched));
        let due = self.prediction.is_none() || switched || t - self.solved_at >= 1.0 / self.qp.options.rate - 1e-9;
        if due {
            self.solve(t, &chart, x, &z, d)?;
        }
        let plan = self.prediction.as_ref().expect("solved above").at(t);
        let planned = stack(&plan.y, &plan.y_dot);
        let e = z - planned;
        let mu = plan.a - d - self.gains.kp.component_mul(&e.fixed_rows::<6>(0)) - self.gains.kd.component_mul(&e.fixed_rows::<6>(6));
        let s = plan.s.clamp(0.0, s_end);
        let cmd = self.tail.command(&chart, x, mu, law.time_of(s), Timing { s, ds: plan.s_dot, dds: plan.v })?;
        if let Some(o) = &mut self.observer {
            o.record(t, &mu, &z, &planned, cmd.allocation.saturated);
        }
        Ok(cmd)
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}

/// `[y; ẏ]`.
fn stack(y: &Vector6<f64>, y_dot: &Vector6<f64>) -> ZVector {
    let mut z = ZVector::zeros();
    z.fixed_rows_mut::<6>(0).copy_from(y);
    z.fixed_rows_mut::<6>(6).copy_from(y_dot);
    z
}

#[cfg(test)]
mod tests;
