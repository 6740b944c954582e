//! The QP of one solve (`super`'s docs give it whole): where its variables sit, its
//! matrices assembled from the linearization points, and clarabel's solution.

use super::MpccOptions;
use crate::chart::Chart;
use crate::dynamics::{RigidBody, State};
use crate::error::{Error, Result};
use crate::linearize;
use crate::outputs::{pose_of, position_of};
use crate::path::Path;
use crate::vehicle::Vehicle;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT};
use nalgebra::{DMatrix, DualQuaternion, Matrix3, Matrix3x6, Matrix6, Quaternion, SMatrix, Vector3, Vector6};

/// Price of the schedule cap's slack per unit of path parameter, as a multiple of the progress
/// reward: an exact penalty (the cap holds wherever some plan keeps it).
pub(super) const SLACK_PRICE: f64 = 100.0;

/// How far (path parameter) a QP's s may leave the point its path was linearized about: the
/// tangent lines hold to `κ δ²/2` there (1.2 cm on the paper's spiral). Without it the
/// sequential QP oscillated in wind, each linearization sending s a whole second of path away
/// from the last. Each linearization point is itself a feasible progress (the last prediction's
/// or the last QP's), so the region never empties the problem.
pub(super) const TRUST_REGION: f64 = 0.25;

/// Weight that keeps the split between more than six rotors unique, toward the middle of their
/// range: small against every other term.
pub(super) const SPLIT_WEIGHT: f64 = 1e-6;

/// Relative duality gap and feasibility at which a QP counts as solved: the plan is applied
/// through feedback a tolerance of the optimum's cost does not change; clarabel's 1e-8 took
/// 12 interior-point iterations on the paper's catch-up where this takes 10.
pub(super) const SOLVER_TOLERANCE: f64 = 1e-6;

/// clarabel's settings for the QPs here: silent, [`SOLVER_TOLERANCE`], and without iterative
/// refinement and equilibration, which cost 40% of a solve on these well-scaled problems
/// (BENCHMARKS.md, "MPCC").
pub(super) fn solver_settings(tolerance: f64) -> clarabel::solver::DefaultSettings<f64> {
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

/// Where each variable of the QP sits: per step k of the horizon the input `(a_k, v_k)`, the
/// state after it `(y, ẏ, s, ṡ)_{k+1}`, the rotors' `ŵ_k` and the cap's slack `ξ_{k+1}`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Layout {
    pub(super) rotors: usize,
    pub(super) steps: usize,
}

impl Layout {
    pub(super) fn block(&self) -> usize {
        22 + self.rotors
    }
    pub(super) fn len(&self) -> usize {
        self.steps * self.block()
    }
    pub(super) fn a(&self, k: usize, c: usize) -> usize {
        k * self.block() + c
    }
    pub(super) fn v(&self, k: usize) -> usize {
        k * self.block() + 6
    }
    /// The state variables after step `k` (so of stage k + 1).
    pub(super) fn y(&self, k: usize, c: usize) -> usize {
        k * self.block() + 7 + c
    }
    pub(super) fn y_dot(&self, k: usize, c: usize) -> usize {
        k * self.block() + 13 + c
    }
    pub(super) fn s(&self, k: usize) -> usize {
        k * self.block() + 19
    }
    pub(super) fn s_dot(&self, k: usize) -> usize {
        k * self.block() + 20
    }
    pub(super) fn w(&self, k: usize, i: usize) -> usize {
        k * self.block() + 21 + i
    }
    pub(super) fn xi(&self, k: usize) -> usize {
        k * self.block() + 21 + self.rotors
    }
}

/// A sparse matrix given as triplets (duplicates add up).
#[derive(Default)]
pub(super) struct Triplets {
    pub(super) rows: Vec<usize>,
    pub(super) cols: Vec<usize>,
    pub(super) vals: Vec<f64>,
}

impl Triplets {
    pub(super) fn push(&mut self, r: usize, c: usize, v: f64) {
        self.rows.push(r);
        self.cols.push(c);
        self.vals.push(v);
    }
    /// An entry of a symmetric matrix, kept in its upper triangle.
    pub(super) fn sym(&mut self, r: usize, c: usize, v: f64) {
        self.push(r.min(c), r.max(c), v);
    }
    pub(super) fn csc(self, m: usize, n: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(m, n, self.rows, self.cols, self.vals)
    }
}

/// What one QP is built from besides the options: the initial state, the observer's estimate,
/// the linearization at the current state, the path about the previous solution and the caps.
pub(super) struct Problem<'a> {
    pub(super) z: (Vector6<f64>, Vector6<f64>),
    pub(super) progress: (f64, f64),
    pub(super) d: Vector6<f64>,
    /// Per step k: the linearizing map at the state it starts from.
    pub(super) maps: &'a [Map],
    /// Per step k (the state after it): the path's output `y_d(s̄)` and tangent `y_d'(s̄)` at
    /// the linearization point s̄, s̄ itself, and the cap σ.
    pub(super) path: &'a [Linearized],
}

/// A QP as clarabel takes it: minimize `½ xᵀ P x + qᵀ x` subject to `A x + s = b`, `s` in the
/// cones (zero for the equalities, non-negative for the inequalities).
pub(super) struct Qp {
    pub(super) p: CscMatrix<f64>,
    pub(super) q: Vec<f64>,
    pub(super) a: CscMatrix<f64>,
    pub(super) b: Vec<f64>,
    pub(super) cones: Vec<SupportedConeT<f64>>,
}

/// The body wrench of an output acceleration at one state, `u = E⁻¹ (μ − D) − [0; f_g]`
/// (torque first), so that the rotors' rows of the QP are linear in `a`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Map {
    pub(super) e_inv: Matrix6<f64>,
    pub(super) drift: Vector6<f64>,
    pub(super) gravity: Vector6<f64>,
}

impl Map {
    /// At the chart state `x` (read in `chart`), gravity from the world attitude.
    pub(super) fn at(body: &RigidBody, chart: &Chart, x: &State) -> Result<Self> {
        let lin = linearize::linearize(body, x)?;
        let world = DualQuaternion::from_real_and_dual(chart.attitude().quaternion() * x.pose.real, Quaternion::identity());
        let mut gravity = Vector6::zeros();
        gravity.fixed_rows_mut::<3>(3).copy_from(&body.gravity_body(&world));
        Ok(Map { e_inv: lin.e_inv, drift: lin.d, gravity })
    }

    /// At the chart state of outputs `y` ([`pose_of`]) and `ẏ` (the twist).
    pub(super) fn of_outputs(body: &RigidBody, chart: &Chart, y: &Vector6<f64>, y_dot: &Vector6<f64>) -> Result<Self> {
        let pose = pose_of(y)?;
        let (omega, v) = linearize::twist_from_output_rate(&pose, y_dot)?;
        Self::at(body, chart, &State { pose, omega, v })
    }
}

/// One step's state about its linearization points: the path at `s̄` (outputs, their tangent,
/// position, its tangent), the cap σ, and the position read off the outputs linearized about
/// the path's own, `p(y) ≈ p̄ + J (y − ȳ)` (the outputs mix position with attitude through the lever arm:
/// distances along and across the path are measured in metres, not in outputs).
#[derive(Clone, Copy, Debug)]
pub(super) struct Linearized {
    pub(super) y: Vector6<f64>,
    pub(super) tangent: Vector6<f64>,
    pub(super) position_tangent: Vector3<f64>,
    pub(super) s_bar: f64,
    pub(super) cap: f64,
    /// The largest `ṡ` after the step: `max_pace`, or the TOPP speed cap at `s̄` where lower.
    pub(super) pace: f64,
    pub(super) jacobian: Matrix3x6<f64>,
}

impl Linearized {
    /// The path at `s_bar` read in `chart`, the position read off the outputs about the path's
    /// own, the cap `cap`, the largest speed `pace`.
    pub(super) fn new(chart: &Chart, path: &Path, s_bar: f64, cap: f64, pace: f64) -> Result<Self> {
        let jet = chart.output_jet(&path.pose_jet(s_bar));
        let (_, jacobian) = position_of(&jet.value)?;
        Ok(Linearized { y: jet.value, tangent: jet.d1, position_tangent: jacobian * jet.d1, s_bar, cap, pace, jacobian })
    }

    /// The errors `e = G [y; s] − c` whose weighted squares the step costs: position (3, metres)
    /// from the path point, then attitude (`vec q_r`, 3) from the path's.
    pub(super) fn errors(&self) -> (SMatrix<f64, 6, 7>, Vector6<f64>) {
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
    pub(super) fn weights(&self, o: &MpccOptions) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let t = self.position_tangent;
        let along = if t.norm() > 0.0 { t * t.transpose() / t.norm_squared() * (o.lag - o.contour) } else { Matrix3::zeros() };
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * o.contour + along));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * o.attitude));
        m
    }
}

/// The QP's fixed parts: the options, the distance's weights W, and the rotors.
#[derive(Clone, Debug)]
pub(super) struct Formulation {
    pub(super) options: MpccOptions,
    pub(super) weights: Vector6<f64>,
    /// `A` torque first, each rotor's column times its ω_max², and each rotor's `[lo, hi]`.
    pub(super) rotors: DMatrix<f64>,
    pub(super) bounds: Vec<(f64, f64)>,
}

impl Formulation {
    pub(super) fn new(vehicle: &Vehicle, options: MpccOptions, weights: Vector6<f64>) -> Self {
        let a = vehicle.allocation_matrix();
        let [lo, hi] = options.rotor_range;
        let rotors = DMatrix::from_fn(6, vehicle.n_rotors(), |j, i| a[((j + 3) % 6, i)] * vehicle.rotors()[i].w_max.powi(2));
        let bounds = vehicle.rotors().iter().map(|r| ((r.w_min / r.w_max).powi(2).max(lo), hi)).collect();
        Formulation { options, weights, rotors, bounds }
    }

    pub(super) fn layout(&self) -> Layout {
        Layout { rotors: self.rotors.ncols(), steps: self.options.horizon }
    }

    /// The QP (module docs) as clarabel takes it: `P`, `q`, `A`, `b` and the cones.
    pub(super) fn assemble(&self, p: &Problem) -> Qp {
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
            let r = row(&mut b, p.path[k].pace);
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

    /// The solution of one QP, `None` where clarabel does not converge.
    pub(super) fn solve_qp(&self, t: f64, problem: &Problem) -> Result<Option<Vec<f64>>> {
        self.solve_qp_to(t, problem, SOLVER_TOLERANCE)
    }

    pub(super) fn solve_qp_to(&self, t: f64, problem: &Problem, tolerance: f64) -> Result<Option<Vec<f64>>> {
        let qp = self.assemble(problem);
        let settings = solver_settings(tolerance);
        let mut solver = DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &qp.cones, settings)
            .map_err(|e| Error::Infeasible(format!("mpcc: the QP at t = {t} was refused by the solver: {e}")))?;
        solver.solve();
        Ok(matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved).then(|| std::mem::take(&mut solver.solution.x)))
    }
}
