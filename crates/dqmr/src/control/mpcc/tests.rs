//! The QP against its own definition, a second solver and feasible directions; the rotor map
//! of a state's outputs against the state's (the flights are in `tests/it/mpcc.rs`).

use super::qp::*;
use super::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::ZeroConeT;
use nalgebra::{DMatrix, UnitQuaternion, Vector3};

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
    let (o, h, w) = (&c.qp.options, c.qp.options.step, &c.qp.weights);
    let (mut y, mut y_dot, mut s, mut s_dot) = (p.z.0, p.z.1, p.progress.0, p.progress.1);
    let a_inv = c.qp.rotors.clone().try_inverse().unwrap();
    let mut cost = 0.0;
    for (k, &(a, v)) in inputs.iter().enumerate() {
        let u = p.maps[k].e_inv * (a - p.d - p.maps[k].drift) - p.maps[k].gravity;
        let split = &a_inv * nalgebra::DVector::from_column_slice(u.as_slice());
        let mid: f64 = c.qp.bounds.iter().zip(split.iter()).map(|(&(lo, hi), &x)| (x - 0.5 * (lo + hi)).powi(2)).sum();
        if c.qp.bounds.iter().zip(split.iter()).any(|(&(lo, hi), &x)| x < lo - 1e-7 || x > hi + 1e-7) {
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
/// (s = 3 at t = 6, σ = 5, [`Recorded::new`]) and a little off the path, moving, with a
/// disturbance estimate; or another such state along the spiral ([`Recorded::at`]).
struct Recorded {
    c: Mpcc,
    s: f64,
    z: (Vector6<f64>, Vector6<f64>),
    d: Vector6<f64>,
    maps: Vec<Map>,
    linearized: Vec<Linearized>,
    t: f64,
}

impl Recorded {
    fn new() -> Self {
        Self::at(3.0, 6.0, Vector3::new(0.02, -0.03, 0.01), Vector6::new(0.01, -0.02, 0.0, 0.05, 0.0, -0.03))
    }

    /// Behind its schedule at `s` at time `t`, `offset` off the path, with the estimate `d`, on a
    /// horizon of 8 steps.
    fn at(s: f64, t: f64, offset: Vector3<f64>, d: Vector6<f64>) -> Self {
        Self::with(s, t, offset, d, MpccOptions { horizon: 8, ..Default::default() })
    }

    /// The same with `options`.
    fn with(s: f64, t: f64, offset: Vector3<f64>, d: Vector6<f64>, options: MpccOptions) -> Self {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let path =
            crate::path::Path::from_toml("shape = \"spiral\"\nr = 1.0\nkappa = 0.05\nzeta = 0.5\nduration = 40.0\n[attitude]\nroll_amp_deg = 5.0\nroll_freq = 0.8\n").unwrap();
        let law = crate::reference::TimeLaw::new(0.0, 2.0, 1.0, 40.0).unwrap();
        let gains = Gains::uniform(4.0, 4.0).unwrap();
        let c = Mpcc::new(&v, 9.81, Default::default(), gains, None, Reference::new(path.clone(), law), options).unwrap();
        let chart = Chart::world();
        let x = State::from_pose(&(path.position(s) + offset), &path.attitude(s), Vector3::new(0.01, 0.0, -0.02), Vector3::new(0.3, 0.4, 0.0));
        let z = chart.z(&x);
        let o = c.qp.options;
        let linearized = (1..=o.horizon).map(|k| Linearized::new(&chart, &path, s + 0.8 * k as f64 * o.step, law.at(t + k as f64 * o.step).s, o.max_pace).unwrap()).collect();
        let maps = vec![Map::at(&c.body, &chart, &x).unwrap(); o.horizon];
        Recorded { z: (z.fixed_rows::<6>(0).into_owned(), z.fixed_rows::<6>(6).into_owned()), s, d, maps, linearized, t, c }
    }

    fn problem(&self) -> Problem<'_> {
        Problem { z: self.z, progress: (self.s, 0.9), d: self.d, maps: &self.maps, path: &self.linearized }
    }
}

#[test]
fn the_plan_solves_the_kkt_system_of_its_own_active_set() {
    // A second solver: with the constraints clarabel's solution holds with equality taken as
    // equalities (and no others), the KKT system is linear; its dense LU solution must be
    // clarabel's plan, with multipliers of the sign that lets none of those constraints go. On
    // the recorded catch-up, and on catch-ups along the spiral (its dip in lateral authority at
    // s ≈ 10 among them), each 2 s of path behind, off the path and with an estimate of its own.
    assert_eq!(kkt_check(&Recorded::new()), Ok(()));
    let mut checked = 0;
    for (i, s) in [1.5, 6.0, 9.5, 12.0, 18.0, 25.0, 33.0].into_iter().enumerate() {
        let k = i as f64;
        let offset = Vector3::new(0.03 * (k - 3.0), 0.02 * (2.0 - k).abs(), -0.01 * k);
        let d = Vector6::new(0.02, -0.01 * k, 0.01, 0.04 - 0.01 * k, 0.0, 0.02);
        match kkt_check(&Recorded::at(s, s + 2.0, offset, d)) {
            Ok(()) => checked += 1,
            Err(why) => assert!(why.starts_with("ambiguous"), "at s = {s}: {why}"),
        }
    }
    assert!(checked >= 5, "only {checked} of 7 catch-ups had an unambiguous active set");
}

/// The dense KKT solve of `r`'s QP on the rows clarabel's plan binds, against that plan;
/// `Err("ambiguous ...")` where a row is too near binding to tell.
fn kkt_check(r: &Recorded) -> std::result::Result<(), String> {
    let p = r.problem();
    let x = r.c.qp.solve_qp_to(r.t, &p, 1e-10).unwrap().unwrap();
    let qp = r.c.qp.assemble(&p);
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
    // Binding: within the interior point's distance from its boundary (measured: at most 4e-8
    // at tolerance 1e-10), well apart from the rows that do not bind (the nearest 3e-4).
    let active: Vec<usize> = (0..m).filter(|&i| i < equalities || slack[i].abs() < 1e-6).collect();
    let loosest = (equalities..m).filter(|i| !active.contains(i)).map(|i| slack[i]).fold(f64::INFINITY, f64::min);
    if loosest <= 1e-4 {
        return Err(format!("ambiguous: a row {loosest} from binding"));
    }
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
    // clarabel stops at a residual of 1e-10 on an active-set system of condition 5e6 to 1.2e7
    // (measured): agreement to 1e-4 of the plan's largest entry is what that allows (measured:
    // 1.1e-6 at most), an assembly error is of the plan's own size.
    let size = x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    assert!(gap < 1e-4 * size, "dense KKT and clarabel differ by {gap} (largest entry {size})");
    // The rows left out hold there too, and Px + q + Aᵀλ = 0 with λ ≥ 0 on the binding
    // inequalities (A x ≤ b pushes back).
    let held = (equalities..m).filter(|i| !active.contains(i)).map(|i| qp.b[i] - (0..n).map(|j| a[(i, j)] * solved[j]).sum::<f64>()).fold(f64::INFINITY, f64::min);
    assert!(held > 0.0, "a row left out is broken by {held}");
    let worst = active.iter().enumerate().filter(|(_, &i)| i >= equalities).map(|(row, _)| solved[n + row]).fold(f64::INFINITY, f64::min);
    assert!(worst > -1e-6, "a binding limit with multiplier {worst}");
    Ok(())
}

#[test]
fn the_plan_minimizes_the_documented_cost_within_the_limits() {
    use rand::SeedableRng;
    let r = Recorded::new();
    let (c, t, o, p) = (&r.c, r.t, r.c.qp.options, r.problem());
    let linearized = &r.linearized;
    // Solved to 1e-10, so that the plan's states are its inputs' to rounding.
    let sol = c.qp.solve_qp_to(t, &p, 1e-10).unwrap().unwrap();
    let l = c.qp.layout();
    let inputs: Vec<(Vector6<f64>, f64)> = (0..o.horizon).map(|k| (Vector6::from_fn(|i, _| sol[l.a(k, i)]), sol[l.v(k)])).collect();
    // Feasible, and the QP's own objective is the cost as documented (up to its constant).
    let best = documented_cost(c, &p, &inputs).expect("the plan keeps every limit");
    let qp = c.qp.assemble(&p);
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
    let split_constant: f64 = o.step * SPLIT_WEIGHT * c.qp.bounds.iter().map(|&(lo, hi)| (0.5 * (lo + hi)).powi(2)).sum::<f64>() * o.horizon as f64;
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
                let split = nalgebra::DVector::from_iterator(c.qp.bounds.len(), c.qp.bounds.iter().map(|&(lo, hi)| rng.random_range(lo..hi)));
                let u = Vector6::from_column_slice((&c.qp.rotors * split).as_slice());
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

/// The catch-ups of `the_plan_solves_the_kkt_system_of_its_own_active_set` on the default horizon,
/// their QPs written as JSON (`P`, `A` in compressed columns, `q`, `b`, the equalities first) to
/// the file `DQMR_QP_DUMP` names, for the solver comparison of BENCHMARKS.md ("MPCC"):
/// `DQMR_QP_DUMP=/tmp/qps.json cargo test --release -p dqmr --lib -- --ignored write_the_catch_ups_qps`.
#[test]
#[ignore = "writes a file for tools/solver_comparison"]
fn write_the_catch_ups_qps() {
    let csc = |m: &CscMatrix<f64>| format!("{{\"m\":{},\"n\":{},\"colptr\":{:?},\"rowval\":{:?},\"nzval\":{:?}}}", m.m, m.n, m.colptr, m.rowval, m.nzval);
    let qps: Vec<String> = [3.0, 1.5, 6.0, 9.5, 12.0, 18.0, 25.0, 33.0]
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let k = i as f64;
            let (offset, d) = (Vector3::new(0.03 * (k - 3.0), 0.02 * (2.0 - k).abs(), -0.01 * k), Vector6::new(0.02, -0.01 * k, 0.01, 0.04 - 0.01 * k, 0.0, 0.02));
            let r = Recorded::with(s, s + 2.0, offset, d, MpccOptions::default());
            let qp = r.c.qp.assemble(&r.problem());
            let ZeroConeT(eq) = qp.cones[0] else { panic!("the equalities first") };
            format!("{{\"P\":{},\"q\":{:?},\"A\":{},\"b\":{:?},\"eq\":{eq}}}", csc(&qp.p), qp.q, csc(&qp.a), qp.b)
        })
        .collect();
    std::fs::write(std::env::var("DQMR_QP_DUMP").expect("DQMR_QP_DUMP names the file"), format!("[{}]", qps.join(","))).unwrap();
}
