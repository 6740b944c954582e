//! clarabel, with the settings dqmr's MPCC solves with, against OSQP on MPCC's QPs as dqmr's
//! ignored test `write_the_catch_ups_qps` writes them: the median solve time of each (cold, as
//! MPCC solves) and its plan's largest difference from clarabel's to 1e-10.
//!
//!     DQMR_QP_DUMP=/tmp/qps.json cargo test --release -p dqmr --lib -- --ignored write_the_catch_ups_qps
//!     PATH=$PWD/.venv/bin:$PATH CMAKE_POLICY_VERSION_MINIMUM=3.5 \
//!         cargo run --release --manifest-path tools/solver_comparison/Cargo.toml -- /tmp/qps.json
use clarabel::algebra::CscMatrix;
use clarabel::solver::*;
use std::time::Instant;

fn csc(v: &serde_json::Value) -> CscMatrix<f64> {
    let g = |k: &str| v[k].as_array().unwrap().clone();
    CscMatrix::new(
        v["m"].as_u64().unwrap() as usize,
        v["n"].as_u64().unwrap() as usize,
        g("colptr").iter().map(|x| x.as_u64().unwrap() as usize).collect(),
        g("rowval").iter().map(|x| x.as_u64().unwrap() as usize).collect(),
        g("nzval").iter().map(|x| x.as_f64().unwrap()).collect(),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let text = std::fs::read_to_string(std::env::args().nth(1).expect("the QPs' JSON file")).unwrap();
    let qps: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    let reps = 20;
    for (i, qp) in qps.iter().enumerate() {
        let (p, a) = (csc(&qp["P"]), csc(&qp["A"]));
        let q: Vec<f64> = qp["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let b: Vec<f64> = qp["b"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let eq = qp["eq"].as_u64().unwrap() as usize;
        let m = b.len();
        // clarabel as dqmr sets it.
        let settings = || {
            DefaultSettingsBuilder::default()
                .verbose(false)
                .tol_gap_abs(1e-6)
                .tol_gap_rel(1e-6)
                .tol_feas(1e-6)
                .iterative_refinement_enable(false)
                .equilibrate_enable(false)
                .build()
                .unwrap()
        };
        let cones = [ZeroConeT(eq), NonnegativeConeT(m - eq)];
        let mut times = Vec::new();
        let mut x_c = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            let mut s = DefaultSolver::new(&p, &q, &a, &b, &cones, settings()).unwrap();
            s.solve();
            times.push(t.elapsed().as_secs_f64());
            x_c = s.solution.x.clone();
        }
        let clarabel_ms = 1e3 * median(times);
        // A tight clarabel solution as the reference.
        let tight = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-10).tol_gap_rel(1e-10).tol_feas(1e-10).build().unwrap();
        let mut s = DefaultSolver::new(&p, &q, &a, &b, &cones, tight).unwrap();
        s.solve();
        let x_ref = s.solution.x.clone();
        // OSQP: l <= A x <= u, P upper triangular (clarabel's P is upper triangular too).
        let (l, u): (Vec<f64>, Vec<f64>) = (0..m).map(|r| if r < eq { (b[r], b[r]) } else { (f64::NEG_INFINITY, b[r]) }).unzip();
        let to_osqp =
            |c: &CscMatrix<f64>| osqp::CscMatrix { nrows: c.m, ncols: c.n, indptr: c.colptr.clone().into(), indices: c.rowval.clone().into(), data: c.nzval.clone().into() };
        for (eps, polish) in [(1e-3, false), (1e-5, false), (1e-5, true)] {
            let mut times = Vec::new();
            let mut x_o = Vec::new();
            let mut status = String::new();
            for _ in 0..reps {
                let t = Instant::now();
                let settings = osqp::Settings::default().verbose(false).eps_abs(eps).eps_rel(eps).polish(polish).max_iter(20000);
                let mut prob = osqp::Problem::new(to_osqp(&p), &q, to_osqp(&a), &l, &u, &settings).unwrap();
                let r = prob.solve();
                times.push(t.elapsed().as_secs_f64());
                match r.x() {
                    Some(x) => {
                        x_o = x.to_vec();
                        status = "solved".into();
                    }
                    None => status = format!("{:?}", std::mem::discriminant(&r)),
                }
            }
            let err = |x: &[f64]| x.iter().zip(&x_ref).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let size = x_ref.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            println!(
                "QP {i}: {} vars, {m} rows | clarabel {:.2} ms, off {:.1e} | OSQP eps {eps:e}{} {:.2} ms ({status}), off {:.1e} (plan size {size:.1})",
                q.len(),
                clarabel_ms,
                err(&x_c),
                if polish { " polished" } else { "" },
                1e3 * median(times),
                if x_o.is_empty() { f64::NAN } else { err(&x_o) }
            );
        }
    }
}
