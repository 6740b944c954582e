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
use crate::outputs::{position_of, ZVector};
use crate::path::{JetMemo, Path};
use crate::reference::{PoseJet, Reference, Timing};
use crate::vehicle::Vehicle;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};
use nalgebra::{DMatrix, DualQuaternion, Matrix3, Matrix3x6, Matrix6, Quaternion, SMatrix, Vector3, Vector6};
use serde::{Deserialize, Serialize};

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

/// Price of the schedule cap's slack per unit of path parameter, as a multiple of the progress
/// reward: an exact penalty (the cap holds wherever some plan keeps it).
const SLACK_PRICE: f64 = 100.0;

/// How far (path parameter) the solution's s may move from the point the path was linearized
/// about before the sequential QP stops.
const SQP_TOLERANCE: f64 = 1e-3;

/// How far (path parameter) a QP's s may leave the point its path was linearized about: the
/// tangent lines hold to `κ δ²/2` there (1.2 cm on the paper's spiral). Without it the
/// sequential QP oscillated in wind, each linearization sending s a whole second of path away
/// from the last. Each linearization point is itself a feasible progress (the last prediction's
/// or the last QP's), so the region never empties the problem.
const TRUST_REGION: f64 = 0.25;

/// Largest `|vec q_r|` of a path pose the horizon reads in the current chart (`sin 75°`: 150°
/// from the anchor): beyond it the outputs' Jacobians grow like `1/q_r0`.
const MAX_READ: f64 = 0.966;

/// Weight that keeps the split between more than six rotors unique, toward the middle of their
/// range: small against every other term.
const SPLIT_WEIGHT: f64 = 1e-6;

/// Relative duality gap and feasibility at which a QP counts as solved: the plan is applied
/// through feedback a tolerance of the optimum's cost does not change; clarabel's 1e-8 took
/// 12 interior-point iterations on the paper's catch-up where this takes 10.
const SOLVER_TOLERANCE: f64 = 1e-6;

/// clarabel's settings for the QPs here: silent, [`SOLVER_TOLERANCE`], and without iterative
/// refinement and equilibration, which cost 40% of a solve on these well-scaled problems
/// (BENCHMARKS.md, "MPCC").
fn solver_settings(tolerance: f64) -> clarabel::solver::DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tolerance)
        .tol_gap_rel(tolerance)
        .tol_feas(tolerance)
        .iterative_refinement_enable(false)
        .equilibrate_enable(false)
        .build()
        .expect("valid settings")
}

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

/// Where each variable of the QP sits: per step k of the horizon the input `(a_k, v_k)`, the
/// state after it `(y, ẏ, s, ṡ)_{k+1}`, the rotors' `ŵ_k` and the cap's slack `ξ_{k+1}`.
#[derive(Clone, Copy, Debug)]
struct Layout {
    rotors: usize,
    steps: usize,
}

impl Layout {
    fn block(&self) -> usize {
        22 + self.rotors
    }
    fn len(&self) -> usize {
        self.steps * self.block()
    }
    fn a(&self, k: usize, c: usize) -> usize {
        k * self.block() + c
    }
    fn v(&self, k: usize) -> usize {
        k * self.block() + 6
    }
    /// The state variables after step `k` (so of stage k + 1).
    fn y(&self, k: usize, c: usize) -> usize {
        k * self.block() + 7 + c
    }
    fn y_dot(&self, k: usize, c: usize) -> usize {
        k * self.block() + 13 + c
    }
    fn s(&self, k: usize) -> usize {
        k * self.block() + 19
    }
    fn s_dot(&self, k: usize) -> usize {
        k * self.block() + 20
    }
    fn w(&self, k: usize, i: usize) -> usize {
        k * self.block() + 21 + i
    }
    fn xi(&self, k: usize) -> usize {
        k * self.block() + 21 + self.rotors
    }
}

/// A sparse matrix given as triplets (duplicates add up).
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        self.rows.push(r);
        self.cols.push(c);
        self.vals.push(v);
    }
    /// An entry of a symmetric matrix, kept in its upper triangle.
    fn sym(&mut self, r: usize, c: usize, v: f64) {
        self.push(r.min(c), r.max(c), v);
    }
    fn csc(self, m: usize, n: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(m, n, self.rows, self.cols, self.vals)
    }
}

/// What one QP is built from besides the options: the initial state, the observer's estimate,
/// the linearization at the current state, the path about the previous solution and the caps.
struct Problem<'a> {
    z: (Vector6<f64>, Vector6<f64>),
    progress: (f64, f64),
    d: Vector6<f64>,
    /// Per step k: the linearizing map at the state it starts from.
    maps: &'a [Map],
    /// Per step k (the state after it): the path's output `y_d(s̄)` and tangent `y_d'(s̄)` at
    /// the linearization point s̄, s̄ itself, and the cap σ.
    path: &'a [Linearized],
}

/// A QP as clarabel takes it: minimize `½ xᵀ P x + qᵀ x` subject to `A x + s = b`, `s` in the
/// cones (zero for the equalities, non-negative for the inequalities).
struct Qp {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

/// The body wrench of an output acceleration at one state, `u = E⁻¹ (μ − D) − [0; f_g]`
/// (torque first), so that the rotors' rows of the QP are linear in `a`.
#[derive(Clone, Copy, Debug)]
struct Map {
    e_inv: Matrix6<f64>,
    drift: Vector6<f64>,
    gravity: Vector6<f64>,
}

impl Map {
    /// At the chart state `x` (read in `chart`), gravity from the world attitude.
    fn at(body: &RigidBody, chart: &Chart, x: &State) -> Result<Self> {
        let lin = linearize::linearize(body, x)?;
        let world = DualQuaternion::from_real_and_dual(chart.attitude().quaternion() * x.pose.real, Quaternion::identity());
        let mut gravity = Vector6::zeros();
        gravity.fixed_rows_mut::<3>(3).copy_from(&body.gravity_body(&world));
        Ok(Map { e_inv: lin.e_inv, drift: lin.d, gravity })
    }

    /// At the chart state of outputs `y`, `ẏ`: `q_r = (√(1 − |vec q_r|²), vec q_r)` (the chart
    /// keeps `q_r0 >= 0`), `q_d0 = −vec q_r · vec q_d / q_r0` (a unit dual quaternion's
    /// real and dual parts are orthogonal), and the twist from `ẏ`.
    fn of_outputs(body: &RigidBody, chart: &Chart, y: &Vector6<f64>, y_dot: &Vector6<f64>) -> Result<Self> {
        let (v_r, v_d) = (y.fixed_rows::<3>(0).into_owned(), y.fixed_rows::<3>(3).into_owned());
        let w = (1.0 - v_r.norm_squared()).max(0.0).sqrt();
        if w < linearize::MIN_QR0 {
            return Err(Error::Singular { q_r0: w, limit: linearize::MIN_QR0 });
        }
        let pose = DualQuaternion::from_real_and_dual(Quaternion::from_parts(w, v_r), Quaternion::from_parts(-v_r.dot(&v_d) / w, v_d));
        let (omega, v) = linearize::twist_from_output_rate(&pose, y_dot)?;
        Self::at(body, chart, &State { pose, omega, v })
    }
}

/// One step's state about its linearization points: the path at `s̄` (outputs, their tangent,
/// position, its tangent), the cap σ, and the position read off the outputs linearized about
/// the path's own, `p(y) ≈ p̄ + J (y − ȳ)` (the outputs mix position with attitude through the lever arm:
/// distances along and across the path are measured in metres, not in outputs).
#[derive(Clone, Copy, Debug)]
struct Linearized {
    y: Vector6<f64>,
    tangent: Vector6<f64>,
    position_tangent: Vector3<f64>,
    s_bar: f64,
    cap: f64,
    jacobian: Matrix3x6<f64>,
}

impl Linearized {
    /// The path at `s_bar` read in `chart`, the position read off the outputs about the path's
    /// own, the cap `cap`.
    fn new(chart: &Chart, path: &Path, s_bar: f64, cap: f64) -> Result<Self> {
        let jet = chart.output_jet(&path.pose_jet(s_bar));
        let (_, jacobian) =
            position_of(&jet.value).ok_or(Error::Singular { q_r0: (1.0 - jet.value.fixed_rows::<3>(0).norm_squared()).max(0.0).sqrt(), limit: linearize::MIN_QR0 })?;
        Ok(Linearized { y: jet.value, tangent: jet.d1, position_tangent: jacobian * jet.d1, s_bar, cap, jacobian })
    }

    /// The errors `e = G [y; s] − c` whose weighted squares the step costs: position (3, metres)
    /// from the path point, then attitude (`vec q_r`, 3) from the path's.
    fn errors(&self) -> (SMatrix<f64, 6, 7>, Vector6<f64>) {
        let mut g = SMatrix::<f64, 6, 7>::zeros();
        g.fixed_view_mut::<3, 6>(0, 0).copy_from(&self.jacobian);
        g.fixed_view_mut::<3, 1>(0, 6).copy_from(&-self.position_tangent);
        g.fixed_view_mut::<3, 3>(3, 0).copy_from(&Matrix3::identity());
        g.fixed_view_mut::<3, 1>(3, 6).copy_from(&-self.tangent.fixed_rows::<3>(0));
        let mut c = Vector6::zeros();
        c.fixed_rows_mut::<3>(0).copy_from(&(self.jacobian * self.y - self.position_tangent * self.s_bar));
        c.fixed_rows_mut::<3>(3).copy_from(&(self.y.fixed_rows::<3>(0) - self.tangent.fixed_rows::<3>(0) * self.s_bar));
        (g, c)
    }

    /// The weights of [`Linearized::errors`]: lag `q_l` along the path's tangent, contouring
    /// `q_c` across it, attitude `q_a`.
    fn weights(&self, o: &MpccOptions) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let t = self.position_tangent;
        let along = if t.norm() > 0.0 { t * t.transpose() / t.norm_squared() * (o.lag - o.contour) } else { Matrix3::zeros() };
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * o.contour + along));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * o.attitude));
        m
    }
}

/// The model predictive contouring controller (module docs).
#[derive(Clone, Debug)]
pub struct Mpcc {
    tail: Linearizing,
    gains: Gains,
    options: MpccOptions,
    reference: Reference,
    atlas: Atlas,
    observer: Option<Estimator>,
    weights: Vector6<f64>,
    /// `A` torque first, each rotor's column times its ω_max², and each rotor's `[lo, hi]`.
    rotors: DMatrix<f64>,
    bounds: Vec<(f64, f64)>,
    body: RigidBody,
    prediction: Option<Prediction>,
    /// When the last QP was solved.
    solved_at: f64,
    memo: JetMemo,
}

impl Mpcc {
    /// The controller for `reference` on `vehicle` (refused unless fully actuated), with the PD
    /// `gains` of the tail and a disturbance `observer`.
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: Gains, observer: Option<Observer>, reference: Reference, options: MpccOptions) -> Result<Self> {
        options.validate()?;
        let tail = Linearizing::new(vehicle, gravity, weights, "model predictive contouring control")?;
        let n = vehicle.n_rotors();
        let a = vehicle.allocation_matrix();
        let [lo, hi] = options.rotor_range;
        let rotors = DMatrix::from_fn(6, n, |j, i| a[((j + 3) % 6, i)] * vehicle.rotors()[i].w_max.powi(2));
        let bounds = vehicle.rotors().iter().map(|r| ((r.w_min / r.w_max).powi(2).max(lo), hi)).collect();
        Ok(Mpcc {
            tail,
            gains,
            options,
            reference,
            atlas: Atlas::default(),
            observer: observer.map(Estimator::new),
            weights: super::lyapunov_p(&gains).a,
            rotors,
            bounds,
            body: RigidBody::of(vehicle, gravity),
            prediction: None,
            solved_at: f64::NEG_INFINITY,
            memo: JetMemo::default(),
        })
    }

    /// The same, starting in `atlas` (its distance; see [`crate::chart`]).
    pub fn with_atlas(mut self, atlas: Atlas) -> Self {
        self.atlas = atlas;
        self
    }

    fn layout(&self) -> Layout {
        Layout { rotors: self.rotors.ncols(), steps: self.options.horizon }
    }

    /// The QP (module docs) as clarabel takes it: `P`, `q`, `A`, `b` and the cones.
    fn assemble(&self, p: &Problem) -> Qp {
        let (l, o) = (self.layout(), &self.options);
        let (h, n, w) = (o.step, l.rotors, &self.weights);
        let (mut cost, mut q) = (Triplets::default(), vec![0.0; l.len()]);
        let (mut rows, mut b) = (Triplets::default(), Vec::new());
        let row = |b: &mut Vec<f64>, rhs: f64| {
            b.push(rhs);
            b.len() - 1
        };
        // Equalities: the double integrators and the allocation at each step.
        for k in 0..l.steps {
            for c in 0..6 {
                let r = row(&mut b, if k == 0 { p.z.0[c] + h * p.z.1[c] } else { 0.0 });
                rows.push(r, l.y(k, c), 1.0);
                rows.push(r, l.a(k, c), -0.5 * h * h);
                if k > 0 {
                    rows.push(r, l.y(k - 1, c), -1.0);
                    rows.push(r, l.y_dot(k - 1, c), -h);
                }
                let r = row(&mut b, if k == 0 { p.z.1[c] } else { 0.0 });
                rows.push(r, l.y_dot(k, c), 1.0);
                rows.push(r, l.a(k, c), -h);
                if k > 0 {
                    rows.push(r, l.y_dot(k - 1, c), -1.0);
                }
            }
            let r = row(&mut b, if k == 0 { p.progress.0 + h * p.progress.1 } else { 0.0 });
            rows.push(r, l.s(k), 1.0);
            rows.push(r, l.v(k), -0.5 * h * h);
            if k > 0 {
                rows.push(r, l.s(k - 1), -1.0);
                rows.push(r, l.s_dot(k - 1), -h);
            }
            let r = row(&mut b, if k == 0 { p.progress.1 } else { 0.0 });
            rows.push(r, l.s_dot(k), 1.0);
            rows.push(r, l.v(k), -h);
            if k > 0 {
                rows.push(r, l.s_dot(k - 1), -1.0);
            }
            let map = &p.maps[k];
            let rhs = -(map.e_inv * (p.d + map.drift)) - map.gravity;
            for j in 0..6 {
                let r = row(&mut b, rhs[j]);
                for i in 0..n {
                    rows.push(r, l.w(k, i), self.rotors[(j, i)]);
                }
                for c in 0..6 {
                    rows.push(r, l.a(k, c), -map.e_inv[(j, c)]);
                }
            }
        }
        let equalities = b.len();
        // Inequalities, `A x <= b`: the rotor ranges, the pace, the cap and its slack.
        for k in 0..l.steps {
            for (i, &(lo, hi)) in self.bounds.iter().enumerate() {
                let r = row(&mut b, hi);
                rows.push(r, l.w(k, i), 1.0);
                let r = row(&mut b, -lo);
                rows.push(r, l.w(k, i), -1.0);
            }
            let r = row(&mut b, 0.0);
            rows.push(r, l.s_dot(k), -1.0);
            let r = row(&mut b, o.max_pace);
            rows.push(r, l.s_dot(k), 1.0);
            let r = row(&mut b, p.path[k].cap);
            rows.push(r, l.s(k), 1.0);
            rows.push(r, l.xi(k), -1.0);
            let r = row(&mut b, p.path[k].s_bar + TRUST_REGION);
            rows.push(r, l.s(k), 1.0);
            let r = row(&mut b, TRUST_REGION - p.path[k].s_bar);
            rows.push(r, l.s(k), -1.0);
            let r = row(&mut b, 0.0);
            rows.push(r, l.xi(k), -1.0);
        }
        // The cost, ½ xᵀ P x + qᵀ x, each step weighed by h.
        for k in 0..l.steps {
            let step = &p.path[k];
            let t = step.tangent;
            let (wt, tt) = (t.component_mul(w), t.dot(&t.component_mul(w)));
            // ‖G x − c‖²_M with x = [y; s]: ½ xᵀ (2 GᵀMG) x − (2 GᵀMc)ᵀ x.
            let (g, c) = step.errors();
            let gm = g.transpose() * step.weights(o);
            let (hess, grad) = (gm * g * (2.0 * h), gm * c * (-2.0 * h));
            let var = |i: usize| if i < 6 { l.y(k, i) } else { l.s(k) };
            for i in 0..7 {
                for j in i..7 {
                    cost.sym(var(i), var(j), hess[(i, j)]);
                }
                q[var(i)] += grad[i];
            }
            for i in 0..6 {
                cost.sym(l.y_dot(k, i), l.y_dot(k, i), 2.0 * h * o.velocity * w[i]);
                cost.sym(l.y_dot(k, i), l.s_dot(k), -2.0 * h * o.velocity * wt[i]);
                cost.sym(l.a(k, i), l.a(k, i), 2.0 * h * o.effort);
            }
            cost.sym(l.s_dot(k), l.s_dot(k), 2.0 * h * o.velocity * tt);
            q[l.s(k)] -= h * o.progress;
            cost.sym(l.v(k), l.v(k), 2.0 * h * o.smoothness);
            cost.sym(l.xi(k), l.xi(k), 2.0 * h * o.effort);
            q[l.xi(k)] += h * SLACK_PRICE * o.progress.max(1.0);
            for (i, &(lo, hi)) in self.bounds.iter().enumerate() {
                cost.sym(l.w(k, i), l.w(k, i), 2.0 * h * SPLIT_WEIGHT);
                q[l.w(k, i)] -= h * SPLIT_WEIGHT * (lo + hi);
            }
        }
        let m = b.len();
        let cones = vec![ZeroConeT(equalities), NonnegativeConeT(m - equalities)];
        Qp { p: cost.csc(l.len(), l.len()), q, a: rows.csc(m, l.len()), b, cones }
    }

    /// Solves the QP at `t` from the outputs `z` read in `chart`, with the disturbance estimate
    /// `d`, and keeps its prediction. A solve that does not converge keeps the previous one.
    fn solve(&mut self, t: f64, chart: &Chart, x: &State, z: &ZVector, d: Vector6<f64>) -> Result<()> {
        let o = self.options;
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
        let l = self.layout();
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
                let read = Linearized::new(chart, path, s_bar, cap).ok().filter(|l| l.y.fixed_rows::<3>(0).norm() < MAX_READ);
                let step = match (read, linearized.last()) {
                    (Some(l), _) => l,
                    (None, Some(last)) => Linearized { y: last.y + last.tangent * (s_bar - last.s_bar), s_bar, cap, ..*last },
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
            let Some(v) = self.solve_qp(t, &problem)? else { break };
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

    /// The solution of one QP, `None` where clarabel does not converge.
    fn solve_qp(&self, t: f64, problem: &Problem) -> Result<Option<Vec<f64>>> {
        self.solve_qp_to(t, problem, SOLVER_TOLERANCE)
    }

    fn solve_qp_to(&self, t: f64, problem: &Problem, tolerance: f64) -> Result<Option<Vec<f64>>> {
        let qp = self.assemble(problem);
        let settings = solver_settings(tolerance);
        let mut solver = DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &qp.cones, settings)
            .map_err(|e| Error::Infeasible(format!("mpcc: the QP at t = {t} was refused by the solver: {e}")))?;
        solver.solve();
        Ok(matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved).then(|| std::mem::take(&mut solver.solution.x)))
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
        let due = self.prediction.is_none() || switched || t - self.solved_at >= 1.0 / self.options.rate - 1e-9;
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
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn the_map_of_a_states_outputs_is_the_map_of_the_state() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let body = RigidBody::of(&v, 9.81);
        let x = State::from_pose(&Vector3::new(1.3, -0.7, 2.0), &UnitQuaternion::from_euler_angles(0.2, -0.1, 0.9), Vector3::new(0.3, -0.2, 0.5), Vector3::new(1.0, 0.4, -0.3));
        for chart in [Chart::world(), Chart::anchored(Vector3::new(1.0, -1.0, 1.5), UnitQuaternion::from_euler_angles(0.1, 0.0, 0.8))] {
            let z = chart.z(&x);
            let exact = Map::at(&body, &chart, &chart.state(&x)).unwrap();
            let back = Map::of_outputs(&body, &chart, &z.fixed_rows::<6>(0).into_owned(), &z.fixed_rows::<6>(6).into_owned()).unwrap();
            assert!((exact.e_inv - back.e_inv).norm() < 1e-9 * exact.e_inv.norm(), "{}", (exact.e_inv - back.e_inv).norm());
            assert!((exact.drift - back.drift).norm() < 1e-9, "{}", (exact.drift - back.drift).norm());
            assert!((exact.gravity - back.gravity).norm() < 1e-9, "{}", (exact.gravity - back.gravity).norm());
            // And it is the linearizing input the tail computes.
            let tail = Linearizing::new(&v, 9.81, Default::default(), "test").unwrap();
            let mu = Vector6::new(0.1, -0.2, 0.05, 0.3, -0.1, 0.2);
            let u = exact.e_inv * (mu - exact.drift) - exact.gravity;
            assert!((u - tail.wrench(&chart, &x, &mu).unwrap().torque_first()).norm() < 1e-9);
        }
    }

    /// The cost of the module docs, written out from its definition: the states simulated from
    /// the inputs by the double integrators, the split of six rotors solved from the wrench, the
    /// slack the least that meets the cap. `None` where a constraint is broken.
    fn documented_cost(c: &Mpcc, p: &Problem, inputs: &[(Vector6<f64>, f64)]) -> Option<f64> {
        let (o, h, w) = (&c.options, c.options.step, &c.weights);
        let (mut y, mut y_dot, mut s, mut s_dot) = (p.z.0, p.z.1, p.progress.0, p.progress.1);
        let a_inv = c.rotors.clone().try_inverse().unwrap();
        let mut cost = 0.0;
        for (k, &(a, v)) in inputs.iter().enumerate() {
            let u = p.maps[k].e_inv * (a - p.d - p.maps[k].drift) - p.maps[k].gravity;
            let split = &a_inv * nalgebra::DVector::from_column_slice(u.as_slice());
            let mid: f64 = c.bounds.iter().zip(split.iter()).map(|(&(lo, hi), &x)| (x - 0.5 * (lo + hi)).powi(2)).sum();
            if c.bounds.iter().zip(split.iter()).any(|(&(lo, hi), &x)| x < lo - 1e-7 || x > hi + 1e-7) {
                return None;
            }
            y += y_dot * h + a * (0.5 * h * h);
            y_dot += a * h;
            s += s_dot * h + v * (0.5 * h * h);
            s_dot += v * h;
            if s_dot < -1e-7 || s_dot > o.max_pace + 1e-7 {
                return None;
            }
            let l = p.path[k];
            if (s - l.s_bar).abs() > TRUST_REGION + 1e-7 {
                return None;
            }
            let e_p = l.jacobian * (y - l.y) - l.position_tangent * (s - l.s_bar);
            let t_hat = l.position_tangent.normalize();
            let (lag, contour) = (t_hat * e_p.dot(&t_hat), e_p - t_hat * e_p.dot(&t_hat));
            let e_r = (y - l.y - l.tangent * (s - l.s_bar)).fixed_rows::<3>(0).into_owned();
            let speed = y_dot - l.tangent * s_dot;
            let xi = (s - l.cap).max(0.0);
            cost += h
                * (o.lag * lag.norm_squared()
                    + o.contour * contour.norm_squared()
                    + o.attitude * e_r.norm_squared()
                    + o.velocity * speed.component_mul(w).dot(&speed)
                    + o.effort * a.norm_squared()
                    + o.smoothness * v * v
                    - o.progress * s
                    + SLACK_PRICE * o.progress.max(1.0) * xi
                    + o.effort * xi * xi
                    + SPLIT_WEIGHT * mid);
        }
        Some(cost)
    }

    /// A recorded catch-up: the controller, its QP's parts, and the time: behind its schedule
    /// (s = 3 at t = 6, σ = 5) and a little off the path, moving, with a disturbance estimate.
    struct Recorded {
        c: Mpcc,
        z: (Vector6<f64>, Vector6<f64>),
        d: Vector6<f64>,
        maps: Vec<Map>,
        linearized: Vec<Linearized>,
        t: f64,
    }

    impl Recorded {
        fn new() -> Self {
            let v = Vehicle::preset("neo11-tilted").unwrap();
            let path =
                crate::path::Path::from_toml("shape = \"spiral\"\nr = 1.0\nkappa = 0.05\nzeta = 0.5\nduration = 40.0\n[attitude]\nroll_amp_deg = 5.0\nroll_freq = 0.8\n").unwrap();
            let law = crate::reference::TimeLaw::new(0.0, 2.0, 1.0, 40.0).unwrap();
            let gains = Gains::uniform(4.0, 4.0).unwrap();
            let c = Mpcc::new(&v, 9.81, Default::default(), gains, None, Reference::new(path.clone(), law), MpccOptions { horizon: 8, ..Default::default() }).unwrap();
            let chart = Chart::world();
            let x = State::from_pose(&(path.position(3.0) + Vector3::new(0.02, -0.03, 0.01)), &path.attitude(3.0), Vector3::new(0.01, 0.0, -0.02), Vector3::new(0.3, 0.4, 0.0));
            let z = chart.z(&x);
            let (t, o) = (6.0, c.options);
            let linearized = (1..=o.horizon).map(|k| Linearized::new(&chart, &path, 3.0 + 0.8 * k as f64 * o.step, law.at(t + k as f64 * o.step).s).unwrap()).collect();
            let maps = vec![Map::at(&c.body, &chart, &x).unwrap(); o.horizon];
            let d = Vector6::new(0.01, -0.02, 0.0, 0.05, 0.0, -0.03);
            Recorded { z: (z.fixed_rows::<6>(0).into_owned(), z.fixed_rows::<6>(6).into_owned()), d, maps, linearized, t, c }
        }

        fn problem(&self) -> Problem<'_> {
            Problem { z: self.z, progress: (3.0, 0.9), d: self.d, maps: &self.maps, path: &self.linearized }
        }
    }

    #[test]
    fn the_plan_solves_the_kkt_system_of_its_own_active_set() {
        // A second solver: with the constraints clarabel's solution holds with equality taken as
        // equalities (and no others), the KKT system is linear; its dense LU solution must be
        // clarabel's plan, with multipliers of the sign that lets none of those constraints go.
        let r = Recorded::new();
        let p = r.problem();
        let x = r.c.solve_qp_to(r.t, &p, 1e-10).unwrap().unwrap();
        let qp = r.c.assemble(&p);
        let (n, m) = (x.len(), qp.b.len());
        let dense = |mat: &CscMatrix<f64>| {
            let mut d = DMatrix::zeros(mat.m, mat.n);
            for j in 0..mat.n {
                for k in mat.colptr[j]..mat.colptr[j + 1] {
                    d[(mat.rowval[k], j)] += mat.nzval[k];
                }
            }
            d
        };
        let upper = dense(&qp.p);
        let hessian = &upper + upper.transpose() - DMatrix::from_diagonal(&upper.diagonal());
        let a = dense(&qp.a);
        let equalities = match qp.cones[0] {
            ZeroConeT(k) => k,
            _ => unreachable!("the equalities come first"),
        };
        let slack: Vec<f64> = (0..m).map(|i| qp.b[i] - a.row(i).iter().zip(&x).map(|(a, x)| a * x).sum::<f64>()).collect();
        // Binding: within the interior point's distance from its boundary, well apart from the
        // rows that do not bind.
        let active: Vec<usize> = (0..m).filter(|&i| i < equalities || slack[i].abs() < 1e-5).collect();
        let loosest = (equalities..m).filter(|i| !active.contains(i)).map(|i| slack[i]).fold(f64::INFINITY, f64::min);
        assert!(loosest > 1e-3, "a row {loosest} from binding: the active set is ambiguous");
        assert!(active.len() > equalities, "some limit binds on a catch-up");
        assert!(slack[equalities..].iter().all(|s| *s > -1e-7), "every inequality holds");
        let k = active.len();
        let mut kkt = DMatrix::zeros(n + k, n + k);
        kkt.view_mut((0, 0), (n, n)).copy_from(&hessian);
        let mut rhs = nalgebra::DVector::zeros(n + k);
        for (row, &i) in active.iter().enumerate() {
            for j in 0..n {
                kkt[(n + row, j)] = a[(i, j)];
                kkt[(j, n + row)] = a[(i, j)];
            }
            rhs[n + row] = qp.b[i];
        }
        for j in 0..n {
            rhs[j] = -qp.q[j];
        }
        let solved = kkt.lu().solve(&rhs).expect("the active set's KKT system is regular");
        let gap = (0..n).map(|j| (solved[j] - x[j]).abs()).fold(0.0, f64::max);
        assert!(gap < 1e-5, "dense KKT and clarabel differ by {gap}");
        // The rows left out hold there too, and Px + q + Aᵀλ = 0 with λ ≥ 0 on the binding
        // inequalities (A x ≤ b pushes back).
        let held = (equalities..m).filter(|i| !active.contains(i)).map(|i| qp.b[i] - (0..n).map(|j| a[(i, j)] * solved[j]).sum::<f64>()).fold(f64::INFINITY, f64::min);
        assert!(held > 0.0, "a row left out is broken by {held}");
        let worst = active.iter().enumerate().filter(|(_, &i)| i >= equalities).map(|(row, _)| solved[n + row]).fold(f64::INFINITY, f64::min);
        assert!(worst > -1e-6, "a binding limit with multiplier {worst}");
    }

    #[test]
    fn the_plan_minimizes_the_documented_cost_within_the_limits() {
        use rand::SeedableRng;
        let r = Recorded::new();
        let (c, t, o, p) = (&r.c, r.t, r.c.options, r.problem());
        let linearized = &r.linearized;
        // Solved to 1e-10, so that the plan's states are its inputs' to rounding.
        let sol = c.solve_qp_to(t, &p, 1e-10).unwrap().unwrap();
        let l = c.layout();
        let inputs: Vec<(Vector6<f64>, f64)> = (0..o.horizon).map(|k| (Vector6::from_fn(|i, _| sol[l.a(k, i)]), sol[l.v(k)])).collect();
        // Feasible, and the QP's own objective is the cost as documented (up to its constant).
        let best = documented_cost(c, &p, &inputs).expect("the plan keeps every limit");
        let qp = c.assemble(&p);
        // ½ xᵀ P x from the upper triangle, each entry off the diagonal counted twice.
        let mut quadratic = 0.0;
        for j in 0..sol.len() {
            for k in qp.p.colptr[j]..qp.p.colptr[j + 1] {
                let i = qp.p.rowval[k];
                quadratic += qp.p.nzval[k] * sol[i] * sol[j] * if i == j { 1.0 } else { 2.0 };
            }
        }
        let objective = 0.5 * quadratic + (0..sol.len()).map(|i| qp.q[i] * sol[i]).sum::<f64>();
        let constant: f64 = linearized
            .iter()
            .map(|l| {
                let (_, c) = l.errors();
                o.step * c.dot(&(l.weights(&o) * c))
            })
            .sum();
        let split_constant: f64 = o.step * SPLIT_WEIGHT * c.bounds.iter().map(|&(lo, hi)| (0.5 * (lo + hi)).powi(2)).sum::<f64>() * o.horizon as f64;
        assert!((objective + constant + split_constant - best).abs() < 1e-6 * (1.0 + best.abs()), "QP {} vs documented {best}", objective + constant + split_constant);
        // The plan is optimal exactly when no feasible direction lowers the cost (the problem is
        // convex): toward random feasible plans (each rotor uniform in its range, the path
        // parameter's acceleration keeping ṡ inside [0, ṡ_max]), a step of any length costs more.
        use rand::RngExt;
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(5);
        let mut tried = 0;
        for _ in 0..200 {
            let mut s_dot = p.progress.1;
            let target: Vec<(Vector6<f64>, f64)> = (0..o.horizon)
                .map(|k| {
                    let split = nalgebra::DVector::from_iterator(c.bounds.len(), c.bounds.iter().map(|&(lo, hi)| rng.random_range(lo..hi)));
                    let u = Vector6::from_column_slice((&c.rotors * split).as_slice());
                    let m = &p.maps[k];
                    let a = m.e_inv.try_inverse().unwrap() * (u + m.gravity) + m.drift + p.d;
                    let next = rng.random_range(0.7..0.9);
                    let v = (next - s_dot) / o.step;
                    s_dot = next;
                    (a, v)
                })
                .collect();
            documented_cost(c, &p, &target).expect("a plan built inside the limits keeps them");
            for theta in [1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.0] {
                let mixed: Vec<(Vector6<f64>, f64)> = inputs.iter().zip(&target).map(|((a, v), (at, vt))| (a + (at - a) * theta, v + (vt - v) * theta)).collect();
                let cost = documented_cost(c, &p, &mixed).expect("between two feasible plans, feasible");
                tried += 1;
                assert!(cost >= best - 1e-8 * (1.0 + best.abs()), "a feasible plan {theta} of the way to another costs {cost} < {best}");
            }
        }
        assert_eq!(tried, 1200);
    }
}
