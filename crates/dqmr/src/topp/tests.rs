use super::*;
use crate::path::tests::paper_spiral;
use crate::reference::TimeLaw;
use nalgebra::{Matrix3, Matrix6};

const G: f64 = 9.81;

fn opts(margin: RotorMargin, intervals: usize) -> Options {
    Options { margin, intervals, discretization: Discretization::Interpolation, ..Options::default() }
}

fn tilted() -> Vehicle {
    Vehicle::preset("neo11-tilted").unwrap()
}

/// `A⁻¹` of a six-rotor vehicle, straight from nalgebra: independent of the facet construction.
fn inverse_allocation(v: &Vehicle) -> Matrix6<f64> {
    let a: Matrix6<f64> = v.allocation_matrix().fixed_columns::<6>(0).into();
    a.try_inverse().unwrap()
}

/// Squared-speed bounds of rotor i under `margin`.
fn bounds(v: &Vehicle, margin: RotorMargin, i: usize) -> (f64, f64) {
    let w2 = v.rotors()[i].w_max.powi(2);
    (margin.lo * w2, margin.hi * w2)
}

/// A straight horizontal segment at constant attitude (level, yaw 30°), 1 m per unit of s.
fn segment(length: f64) -> Path {
    Path::from_toml(&format!("shape = \"segment\"\nstart = [0, 0, 1]\nend = [{}, {}, 1]\nspeed = 1.0\n[attitude]\nyaw = \"constant\"\nyaw_deg = 30.0", 0.6 * length, 0.8 * length))
        .unwrap()
}

/// The along-path acceleration range on the segment, rotor by rotor: `w² = A⁻¹(a u + c)` is
/// affine in u, so each rotor's range bounds u on an interval.
fn segment_accel_range(v: &Vehicle, path: &Path, margin: RotorMargin) -> (f64, f64) {
    let r = path.attitude(0.0);
    let p1 = path.position_jet(0.5).d1;
    let f_a = r.inverse_transform_vector(&p1) * v.mass();
    let f_c = r.inverse_transform_vector(&Vector3::z()) * (v.mass() * G);
    let ainv = inverse_allocation(v);
    let (ga, gc) = (ainv * Vector6::new(f_a.x, f_a.y, f_a.z, 0.0, 0.0, 0.0), ainv * Vector6::new(f_c.x, f_c.y, f_c.z, 0.0, 0.0, 0.0));
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..6 {
        let (wl, wh) = bounds(v, margin, i);
        let (u1, u2) = ((wl - gc[i]) / ga[i], (wh - gc[i]) / ga[i]);
        lo = lo.max(u1.min(u2));
        hi = hi.min(u1.max(u2));
    }
    (lo, hi)
}

#[test]
fn straight_segment_is_bang_bang_in_closed_form() {
    let (v, margin, length) = (tilted(), RotorMargin::default(), 6.0);
    let path = segment(length);
    let (dec, acc) = segment_accel_range(&v, &path, margin);
    assert!(acc > 0.5 && dec < -0.5, "u in [{dec}, {acc}]");
    for (discretization, (v0, v1)) in [Discretization::Collocation, Discretization::Interpolation].into_iter().flat_map(|d| [(d, (0.0, 0.0)), (d, (0.5, 0.2)), (d, (1.0, 1.5))]) {
        let topp = Topp::new(&path, &v, G, 0.0, length, &Options { margin, intervals: 1000, discretization, ..Options::default() }).unwrap();
        // Accelerate at `acc` from x0, brake at |dec| into x1: x0 + 2 acc s* = x1 + 2|dec|(L − s*).
        let d = -dec;
        let s_star = (v1 * v1 + 2.0 * d * length - v0 * v0) / (2.0 * (acc + d));
        let peak = (v0 * v0 + 2.0 * acc * s_star).sqrt();
        let expected = (peak - v0) / acc + (peak - v1) / d;
        let p = topp.profile(v0, v1).unwrap();
        assert!((p.duration - expected).abs() < 1e-3 * expected, "{v0}->{v1}: {} vs {expected}", p.duration);
        assert!((p.s_dot[p.s_dot.len() - 1] - v1).abs() < 1e-6 && (p.s_dot[0] - v0).abs() < 1e-12, "{:?}", (p.s_dot[0], p.s_dot.last()));
        let peak_topp = p.s_dot.iter().copied().fold(0.0, f64::max);
        assert!((peak_topp - peak).abs() < 1e-2 * peak, "peak {peak_topp} vs {peak}");
    }
}

/// The MVC at `s` by clarabel: maximize x over (w²/w_max², u, x) with `A w² = a u + b x + c`.
fn mvc_by_clarabel(path: &Path, v: &Vehicle, margin: RotorMargin, s: f64) -> f64 {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
    let n = v.n_rotors();
    let c = coefficients(path, v, G, s);
    let a = v.allocation_matrix();
    let w2: Vec<f64> = v.rotors().iter().map(|r| r.w_max * r.w_max).collect();
    let mut rows: Vec<Vec<f64>> = (0..6)
        .map(|k| {
            let mut row: Vec<f64> = (0..n).map(|i| a[(k, i)] * w2[i]).collect();
            row.extend([-c.a[k], -c.b[k]]);
            row
        })
        .collect();
    let mut b: Vec<f64> = c.c.iter().copied().collect();
    for (sign, bound) in [(1.0, margin.hi), (-1.0, -margin.lo)] {
        for i in 0..n {
            let mut row = vec![0.0; n + 2];
            row[i] = sign;
            rows.push(row);
            b.push(bound);
        }
    }
    let mut q = vec![0.0; n + 2];
    q[n + 1] = -1.0;
    let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-10).tol_gap_rel(1e-10).build().unwrap();
    let mut solver =
        DefaultSolver::new(&CscMatrix::zeros((n + 2, n + 2)), &q, &CscMatrix::from(rows.iter().map(|r| r.iter())), &b, &[ZeroConeT(6), NonnegativeConeT(2 * n)], settings).unwrap();
    solver.solve();
    assert_eq!(solver.solution.status, SolverStatus::Solved);
    solver.solution.x[n + 1]
}

#[test]
fn max_velocity_curve_matches_a_general_lp() {
    let path = paper_spiral(40.0);
    for (v, margin) in [(tilted(), RotorMargin::default()), (tilted(), RotorMargin::new("m", 0.0, 1.0).unwrap()), (crate::allocation::tests::octorotor(), RotorMargin::default())] {
        let topp = Topp::new(&path, &v, G, 0.0, 40.0, &opts(margin, 8)).unwrap();
        let mvc = topp.max_velocity_curve().unwrap();
        for (s, m) in topp.grid().iter().zip(&mvc) {
            let x = mvc_by_clarabel(&path, &v, margin, *s);
            assert!((m * m - x).abs() < 1e-6 * x, "{} rotors, s = {s}: {} vs clarabel {x}", v.n_rotors(), m * m);
        }
    }
}

#[test]
fn six_rotor_facets_are_the_rows_of_the_inverse() {
    let (v, margin) = (tilted(), RotorMargin::default());
    let set = WrenchSet::new(&v, margin).unwrap();
    assert_eq!(set.len(), 12);
    let ainv = inverse_allocation(&v);
    // Random wrenches around hover: inside the set exactly when A⁻¹W is within the bounds.
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(3);
    let mut inside = 0;
    for _ in 0..400 {
        let mut w = Vector6::new(0.0, 0.0, v.mass() * G, 0.0, 0.0, 0.0);
        for k in 0..6 {
            let z: f64 = StandardNormal.sample(&mut rng);
            w[k] += z * if k < 3 { 6.0 } else { 1.0 };
        }
        let w2 = ainv * w;
        let by_inverse = (0..6).all(|i| {
            let (lo, hi) = bounds(&v, margin, i);
            lo <= w2[i] && w2[i] <= hi
        });
        inside += by_inverse as usize;
        assert_eq!(set.violation(&w) <= 0.0, by_inverse, "{w:?}");
    }
    assert!(inside > 40 && inside < 360, "{inside} of 400 inside");
}

#[test]
fn refuses_a_vehicle_that_is_not_fully_actuated() {
    let err = Topp::new(&paper_spiral(40.0), &Vehicle::preset("hex-coplanar").unwrap(), G, 0.0, 40.0, &opts(RotorMargin::default(), 10)).unwrap_err();
    assert!(matches!(err, Error::NotFullyActuated { rank: 4, .. }), "{err}");
    assert!(RotorMargin::new("topp.margin", 0.5, 0.4).unwrap_err().to_string().contains("topp.margin = [0.5, 0.4]"));
}

/// Body rate of an attitude path by central differences: `[ω]× = Rᵀ Ṙ`.
fn rate_by_differences(r: &dyn Fn(f64) -> Matrix3<f64>, t: f64, h: f64) -> Vector3<f64> {
    let w = r(t).transpose() * (r(t + h) - r(t - h)) / (2.0 * h);
    Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) * 0.5
}

#[test]
fn coefficients_match_newton_euler_by_finite_differences() {
    let (path, v) = (paper_spiral(40.0), tilted());
    let j = *v.inertia();
    for (s0, sd, sdd) in [(3.0, 0.7, 0.4), (17.3, 1.6, -0.8), (31.0, 2.2, 0.1)] {
        let s_of = |t: f64| s0 + sd * t + 0.5 * sdd * t * t;
        let rot = |t: f64| path.attitude(s_of(t)).to_rotation_matrix().into_inner();
        let h = 1e-3;
        let acc = (path.position(s_of(h)) - path.position(s_of(0.0)) * 2.0 + path.position(s_of(-h))) / (h * h);
        let omega = rate_by_differences(&rot, 0.0, 1e-5);
        let omega_dot = (rate_by_differences(&rot, h, 1e-5) - rate_by_differences(&rot, -h, 1e-5)) / (2.0 * h);
        let force = rot(0.0).transpose() * (acc + Vector3::z() * G) * v.mass();
        let torque = j * omega_dot + omega.cross(&(j * omega));
        let c = coefficients(&path, &v, G, s0);
        let w = c.a * sdd + c.b * sd * sd + c.c;
        let expected = Vector6::new(force.x, force.y, force.z, torque.x, torque.y, torque.z);
        assert!((w - expected).norm() < 1e-5 * expected.norm(), "s = {s0}: {w:?} vs {expected:?}");
        assert!((w.fixed_rows::<3>(3) - torque).norm() < 1e-5, "torque at s = {s0}");
    }
}

#[test]
fn profile_keeps_every_rotor_in_range_and_its_times_integrate() {
    let (path, v, margin) = (paper_spiral(40.0), tilted(), RotorMargin::default());
    let topp = Topp::new(&path, &v, G, 3.0, 20.0, &opts(margin, 400)).unwrap();
    let p = topp.profile(0.0, 1.0).unwrap();
    let ainv = inverse_allocation(&v);
    let mut at_limit = 0;
    // w² of rotor k, as a fraction of ω_max², flying s̈ = u at (s, ṡ² = x).
    let w2 = |s: f64, u: f64, x: f64| {
        let c = coefficients(&path, &v, G, s);
        ainv * (c.a * u + c.b * x + c.c) / v.rotors()[0].w_max.powi(2)
    };
    let tol = 1e-6;
    for i in 0..p.s_ddot.len() {
        // Interpolation: node i with its outgoing s̈, node i+1 with the same (incoming) s̈.
        let mut limited = false;
        for (node, x) in [(i, p.s_dot[i].powi(2)), (i + 1, p.s_dot[i + 1].powi(2))] {
            let f = w2(p.s[node], p.s_ddot[i], x);
            for k in 0..6 {
                assert!(f[k] >= margin.lo - tol && f[k] <= margin.hi + tol, "s = {}: rotor {k} at {} of ω_max²", p.s[node], f[k]);
                limited |= (f[k] - margin.lo).abs() < tol || (f[k] - margin.hi).abs() < tol;
            }
        }
        at_limit += limited as usize;
    }
    // Between the nodes the excess is second order under interpolation, first order under
    // collocation (which holds node i only).
    let excess = |p: &Profile| {
        (0..p.s_ddot.len())
            .map(|i| {
                let (d, u) = (p.s[i + 1] - p.s[i], p.s_ddot[i]);
                let f = w2(p.s[i] + 0.5 * d, u, p.s_dot[i].powi(2) + d * u);
                f.iter().map(|w| (w - margin.hi).max(margin.lo - w)).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    };
    let collocation = Topp::new(&path, &v, G, 3.0, 20.0, &Options { discretization: Discretization::Collocation, ..opts(margin, 400) }).unwrap().profile(0.0, 1.0).unwrap();
    let (e_int, e_col) = (excess(&p), excess(&collocation));
    assert!(e_int < 0.25 * e_col, "midpoint excess: interpolation {e_int}, collocation {e_col}");
    eprintln!("midpoint excess (fraction of ω_max²): interpolation {e_int:.2e}, collocation {e_col:.2e}");
    // Time optimal: on most intervals some rotor rides a limit at one of its ends.
    assert!(at_limit > p.s_ddot.len() / 2, "limits met on {at_limit} of {} intervals", p.s_ddot.len());
    // Integrate s̈(s) in time (RK4 on s, ṡ) and compare the arrival time with the profile's.
    let accel = |s: f64| p.s_ddot[(((s - 3.0) / (17.0 / 400.0)) as usize).min(399)];
    let (mut s, mut sd, mut t, dt) = (3.0, 0.0, 0.0, 1e-4);
    while s < 20.0 {
        let (k1s, k1v) = (sd, accel(s));
        let (k2s, k2v) = (sd + 0.5 * dt * k1v, accel(s + 0.5 * dt * k1s));
        let (k3s, k3v) = (sd + 0.5 * dt * k2v, accel(s + 0.5 * dt * k2s));
        let (k4s, k4v) = (sd + dt * k3v, accel(s + dt * k3s));
        let s_next = s + dt / 6.0 * (k1s + 2.0 * k2s + 2.0 * k3s + k4s);
        let sd_next = sd + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if s_next >= 20.0 {
            t += dt * (20.0 - s) / (s_next - s);
        } else {
            t += dt;
        }
        (s, sd) = (s_next, sd_next);
    }
    assert!((t - p.duration).abs() < 1e-3 * p.duration, "integrated {t} vs {}", p.duration);
    assert!((p.s_dot[400] - 1.0).abs() < 1e-6);
}

#[test]
fn sets_bracket_the_profile() {
    let (path, v) = (paper_spiral(40.0), tilted());
    let topp = Topp::new(&path, &v, G, 3.0, 12.0, &opts(RotorMargin::default(), 200)).unwrap();
    let p = topp.profile(0.5, 0.8).unwrap();
    let k = topp.controllable_sets(Interval { lo: 0.64, hi: 0.64 });
    let l = topp.reachable_sets(Interval { lo: 0.25, hi: 0.25 });
    let mvc = topp.max_velocity_curve().unwrap();
    for i in 0..p.s.len() {
        let (k, l, x) = (k[i].unwrap(), l[i].unwrap(), p.s_dot[i].powi(2));
        let tol = 1e-6 * (1.0 + x);
        assert!(k.lo - tol <= x && x <= k.hi + tol && l.lo - tol <= x && x <= l.hi + tol, "node {i}: {x} vs K {k:?}, L {l:?}");
        assert!(k.hi <= mvc[i].powi(2) * (1.0 + 1e-9) + 1e-12);
    }
}

#[test]
fn catch_up_on_a_segment_is_the_double_integrator_bang_bang() {
    let (v, margin, length) = (tilted(), RotorMargin::default(), 20.0);
    let path = segment(length);
    let (dec, acc) = segment_accel_range(&v, &path, margin);
    let law = TimeLaw::new(1.0, 1.0, 1.0, length).unwrap();
    let s0 = law.at(3.0).s;
    let topp = Topp::new(&path, &v, G, s0, length, &opts(margin, 2000)).unwrap();
    // Held at s0 until t, for three lengths of hold: the bounds at once are each alone.
    let times = [5.0, 6.5, 8.0];
    let at_once = topp.catch_ups(&law, &times, 0.0).unwrap();
    for (&t, c) in times.iter().zip(at_once) {
        let c = c.unwrap();
        assert_eq!(c, topp.catch_up(&law, t, 0.0).unwrap());
        // Gap e = σ − s: e(0) = Δ, ė(0) = 1, ë = −acc then +|dec| until e = ė = 0.
        let (gap, d) = (law.at(t).s - s0, -dec);
        let (qa, qb, qc) = (-(acc / 2.0 + acc * acc / (2.0 * d)), 1.0 + acc / d, gap - 1.0 / (2.0 * d));
        let t1 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let expected = t + t1 + (acc * t1 - 1.0) / d;
        assert!((c.time - expected).abs() < 2e-3 * (expected - t), "{} vs {expected} from {t} s", c.time);
        assert!(c.schedule_feasible && (c.s_dot - 1.0).abs() < 1e-9);
        assert!((law.at(c.time).s - c.s).abs() < 1e-6);
    }
}

#[test]
fn catch_up_is_the_first_node_met_in_time() {
    // Against every node in turn, on the paper's spiral released at rest, slow and at speed: the
    // bound is the first node whose time-optimal meeting leaves no negative slack, its parameter
    // interpolated on the slack from the node before (none before node 1).
    let (path, v) = (paper_spiral(40.0), tilted());
    let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
    for (s0, t, s_dot) in [(4.0, 16.0, 0.0), (1.0, 9.0, 0.0), (12.0, 21.0, 0.5), (30.0, 36.0, 1.2)] {
        let topp = Topp::new(&path, &v, G, s0, 40.0, &opts(RotorMargin::default(), 150)).unwrap();
        let c = topp.catch_up(&law, t, s_dot).unwrap();
        assert!(c.schedule_feasible);
        let last = topp.s.len() - 1;
        let slack = |m: usize| {
            let tau = law.time_of(topp.s[m]);
            topp.profile_to(m, s_dot * s_dot, law.at(tau).ds.powi(2)).map(|p| tau - t - p.duration)
        };
        let met: Vec<bool> = (1..last).map(|m| slack(m).is_some_and(|x| x >= 0.0)).collect();
        let first = met.iter().position(|&m| m).expect("met before the end") + 1;
        assert!(met[first - 1..].iter().all(|&m| m), "from s0 = {s0}: met at node {first}, then missed");
        let s_meet = match slack(first - 1) {
            Some(before) if first > 1 => {
                let after = slack(first).unwrap();
                topp.s[first - 1] + (topp.s[first] - topp.s[first - 1]) * before / (before - after)
            }
            _ => topp.s[first],
        };
        assert_eq!((c.s, c.time), (s_meet, law.time_of(s_meet)), "from s0 = {s0}, met first at node {first}");
    }
}

#[test]
fn a_window_ahead_meets_as_the_whole_grid_or_says_it_does_not() {
    // A grid over the first k intervals of the whole one has the same nodes, so a meeting the
    // window holds is the whole grid's to the bit; one past it is `None`; a window past the
    // schedule's end is refused.
    let (path, v) = (paper_spiral(40.0), tilted());
    let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
    let (s0, n) = (4.0, 360);
    let whole = Topp::new(&path, &v, G, s0, 40.0, &opts(RotorMargin::default(), n)).unwrap();
    let times = [10.0, 16.0, 30.0];
    let full: Vec<CatchUp> = whole.catch_ups(&law, &times, 0.0).unwrap().into_iter().map(Result::unwrap).collect();
    let k = 160; // to s = 20: past the first two meetings (s = 4.9, 19.4), short of the third (the end)
    assert!(full[1].s < whole.s[k] && full[2].s > whole.s[k], "met at {}, {}, {}", full[0].s, full[1].s, full[2].s);
    let window = Topp::new(&path, &v, G, s0, whole.s[k], &opts(RotorMargin::default(), k)).unwrap();
    assert_eq!(window.s, whole.s[..=k]);
    let within = window.catch_ups_within(&law, &times, 0.0).unwrap();
    assert_eq!(within[0].as_ref().unwrap().as_ref(), Some(&full[0]));
    assert_eq!(within[1].as_ref().unwrap().as_ref(), Some(&full[1]));
    assert_eq!(within[2].as_ref().unwrap(), &None);
    assert!(window.catch_ups(&law, &times, 0.0).unwrap_err().to_string().contains("topp.range"));
    let short = TimeLaw::new(5.0, 2.0, 1.0, 30.0).unwrap();
    let e = whole.catch_ups_within(&short, &times, 0.0).unwrap_err().to_string();
    assert!(e.contains("topp.range") && e.contains("at most s = 30"), "{e}");
}

#[test]
fn bad_arguments_name_their_field() {
    let (path, v) = (paper_spiral(40.0), tilted());
    let e = Topp::new(&path, &v, G, 5.0, 50.0, &opts(RotorMargin::default(), 10)).unwrap_err().to_string();
    assert!(e.contains("topp.range = [5, 50]"), "{e}");
    let e = Topp::new(&path, &v, G, 0.0, 40.0, &opts(RotorMargin::default(), 1)).unwrap_err().to_string();
    assert!(e.contains("topp.intervals = 1"), "{e}");
    let topp = Topp::new(&path, &v, G, 3.0, 40.0, &opts(RotorMargin::default(), 50)).unwrap();
    let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
    assert!(topp.catch_up(&law, 6.0, 0.0).unwrap_err().to_string().contains("behind the schedule"));
    assert!(topp.profile(-1.0, 0.0).unwrap_err().to_string().contains("s_dot0 = -1"));
    let set = WrenchSet::new(&v, RotorMargin::default()).unwrap();
    let c = coefficients(&path, &v, G, 1.0);
    let e = Topp::from_coefficients(vec![0.0, 1.0, 1.0], &[c; 3], &set, Discretization::Interpolation).unwrap_err().to_string();
    assert!(e.contains("topp.grid[2] = 1"), "{e}");
    // Much faster than the rotors allow at the end of a tight spiral: refused.
    assert!(matches!(topp.profile(0.0, 50.0), Err(Error::Infeasible(_))));
}

#[test]
fn tangent_yaw_along_y_has_finite_coefficients() {
    // A circle starts with its tangent along +y, where atan2's derivatives divide by zero if
    // taken as atan(y/x).
    let path = Path::from_toml("shape = \"circle\"\nradius = 1.5\nzeta = 0.6\nduration = 10\n[attitude]\nyaw = \"tangent\"").unwrap();
    let (v, c) = (tilted(), coefficients(&path, &tilted(), G, 0.0));
    let near = coefficients(&path, &v, G, 1e-7);
    assert!((c.a - near.a).norm() + (c.b - near.b).norm() < 1e-5, "{c:?} vs {near:?}");
    // Tangent yaw turns at the path's rate: Ω = (0, 0, ζ) per unit ṡ.
    assert!((c.a[5] - v.inertia()[(2, 2)] * 0.6).abs() < 1e-9);
    assert!(Topp::new(&path, &v, G, 0.0, 10.0, &opts(RotorMargin::default(), 20)).is_ok());
}

#[test]
fn acceleration_range_under_an_extra_wrench_is_each_rotors_range() {
    // Independent of the facets: with w² = A⁻¹ (a u + b x + c + extra) affine in u, each rotor's
    // squared-speed range bounds u on an interval; their intersection is the range. Between the
    // nodes the coefficients are linear, as acceleration_range takes them.
    let (v, margin) = (tilted(), RotorMargin::default());
    let path = paper_spiral(40.0);
    let topp = Topp::new(&path, &v, G, 0.0, 40.0, &opts(margin, 400)).unwrap();
    let ainv = inverse_allocation(&v);
    let extra = Vector6::new(0.3, -0.6, 1.0, 0.01, -0.02, 0.005);
    let mut checked = 0;
    for (s, x) in [(3.21, 0.5), (10.0, 1.2), (17.77, 2.0), (25.5, 0.9), (39.9, 0.1)] {
        let k = topp.coefficients_at(s);
        let (ga, g0) = (ainv * k.a, ainv * (k.b * x + k.c + extra));
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..6 {
            let (wl, wh) = bounds(&v, margin, i);
            let (u1, u2) = ((wl - g0[i]) / ga[i], (wh - g0[i]) / ga[i]);
            lo = lo.max(u1.min(u2));
            hi = hi.min(u1.max(u2));
        }
        let (a, b) = topp.acceleration_range(topp.wrench_set(), s, x, &extra);
        if lo <= hi {
            assert!((a - lo).abs() < 1e-9 * (1.0 + lo.abs()) && (b - hi).abs() < 1e-9 * (1.0 + hi.abs()), "s = {s}: [{a}, {b}] vs [{lo}, {hi}]");
            checked += 1;
        } else {
            assert!(a > b, "s = {s}: an empty range must come out empty");
        }
    }
    assert!(checked >= 3);
    // The facet table, which the governor asks at every step, gives the same ranges to rounding,
    // empty ones included (over the MVC), with and without an extra wrench.
    let table = topp.facet_table(topp.wrench_set());
    let mvc = topp.max_velocity_curve().unwrap();
    let (mut ranges, mut empties) = (0, 0);
    for k in 0..200 {
        let s = 40.0 * (k as f64 + 0.37) / 200.0;
        let i = topp.interval_of(s);
        let top = mvc[i].min(mvc[i + 1]).powi(2);
        for extra in [Vector6::zeros(), extra] {
            let xs = [0.0, 0.5 * top, 0.999 * top, 1.5 * top];
            let (direct, tabled) = (topp.acceleration_ranges(topp.wrench_set(), s, xs, &extra), topp.acceleration_ranges_in(&table, s, xs, &extra));
            for (d, t) in direct.iter().zip(&tabled) {
                let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-9 * (1.0 + a.abs());
                assert!(if d.0 > d.1 { t.0 > t.1 } else { close(d.0, t.0) && close(d.1, t.1) }, "s = {s}: {d:?} against {t:?}");
                (ranges, empties) = if d.0 > d.1 { (ranges, empties + 1) } else { (ranges + 1, empties) };
            }
        }
    }
    assert!(ranges > 500 && empties > 100, "{ranges} ranges, {empties} empty");
    // At the nodes, with no extra, a range exists just under the MVC and none just above it
    // (both speeds in one call: an empty range must not leak into the other).
    for i in [0, 57, 200, 399] {
        let (s, x) = (topp.grid()[i], mvc[i] * mvc[i]);
        let [under, over] = topp.acceleration_ranges(topp.wrench_set(), s, [x * (1.0 - 1e-6), x * (1.0 + 1e-6)], &Vector6::zeros());
        assert!(under.0 <= under.1, "node {i}: just under the MVC a range must exist");
        assert!(over.0 > over.1, "node {i}: just over the MVC none may");
    }
}

/// PX4's X500: four equal rotors from 0 rad/s, so its pure thrust within a margin is
/// `margin · 4 k_f ω_max²` exactly.
fn x500_thrust(margin: RotorMargin) -> (Vehicle, f64, f64) {
    let v = Vehicle::preset("x500").unwrap();
    let r = &v.rotors()[0];
    let whole = 4.0 * r.k_f * r.w_max * r.w_max;
    (v, margin.lo * whole, margin.hi * whole)
}

#[test]
fn the_thrust_set_is_inside_the_thrust_sphere_and_within_two_percent_of_it() {
    // Against |f| ≤ T_hi and f_z ≥ T_lo from the rotors' numbers: no force past the sphere is in
    // the set, every upward force within 98.3% of it is (the hull's faces are 15° across), the
    // straight-up thrust T_hi is on its boundary, and so is the floor.
    let margin = RotorMargin::default();
    let (v, t_lo, t_hi) = x500_thrust(margin);
    let set = WrenchSet::thrust(&v, margin).unwrap();
    let force = |f: Vector3<f64>| Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..2000 {
        let (z, phi) = (uniform(), std::f64::consts::TAU * uniform());
        let u = Vector3::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
        assert!(set.violation(&force(u * t_hi * (1.0 + 1e-9))) > 0.0, "{u:?}");
        if u.z * 0.983 * t_hi > t_lo {
            assert!(set.violation(&force(u * (0.983 * t_hi))) <= 0.0, "{u:?}");
        }
    }
    // (T_hi and T_lo come out of an LP: to its tolerance.)
    assert!(set.violation(&force(Vector3::z() * t_hi)).abs() < 1e-6 * t_hi);
    assert!(set.violation(&force(Vector3::z() * t_lo)).abs() < 1e-6 * t_hi);
    assert!(WrenchSet::new(&v, margin).is_err(), "the pose's set needs full actuation");
}

#[test]
fn a_quadrotor_climbs_a_column_in_the_bang_bang_time_of_its_thrust() {
    // Straight up, rest to rest: full thrust, then the floor's, the analytic bang-bang
    // t = v/a₁ + v/a₂ with v² = 2 L a₁ a₂/(a₁ + a₂), a₁ = T_hi/m − g, a₂ = g − T_lo/m. Straight up
    // and the floor are on the set's boundary exactly: what is left is the grid's first-order
    // error. Sideways at constant height, against √((T_hi/m)² − g²) each way: the hull's faces
    // cost up to 1.7% of the force, so the time is a little above (measured 1.1%, the grid included).
    let margin = RotorMargin::default();
    let (v, t_lo, t_hi) = x500_thrust(margin);
    let m = v.mass();
    let length = 4.0;
    let column = Path::from_toml(&format!("shape = \"segment\"\nstart = [0, 0, 1]\nend = [0, 0, {}]\nspeed = 1.0", 1.0 + length)).unwrap();
    let up = Topp::of(Model::Thrust, &column, &v, G, 0.0, length, &opts(margin, 2000)).unwrap().profile(0.0, 0.0).unwrap();
    let (a1, a2) = (t_hi / m - G, G - t_lo / m);
    let top = (2.0 * length * a1 * a2 / (a1 + a2)).sqrt();
    let exact = top / a1 + top / a2;
    assert!((up.duration - exact).abs() < 2e-3 * exact, "{} vs {exact}", up.duration);
    let side = segment(length);
    let across = Topp::of(Model::Thrust, &side, &v, G, 0.0, length, &opts(margin, 2000)).unwrap().profile(0.0, 0.0).unwrap();
    let a = ((t_hi / m).powi(2) - G * G).sqrt();
    let exact = 2.0 * (length / a).sqrt();
    assert!(across.duration >= exact * (1.0 - 1e-3) && across.duration < 1.03 * exact, "{} vs {exact}", across.duration);
}
