use super::*;
use crate::dq;
use std::f64::consts::PI;

/// The paper's spiral (33) with its attitude profile (docs/paper.md): r = 1, κ = 0.05, ζ = 0.5, 5° roll/pitch at 0.8 rad/s.
pub(crate) fn paper_spiral(duration: f64) -> Path {
    Path::from_toml(&format!(
        "shape = \"spiral\"\nr = 1.0\nkappa = 0.05\nzeta = 0.5\ncenter = [0.0, 0.0, 1.0]\nduration = {duration}\n\
         [attitude]\nroll_amp_deg = 5.0\nroll_freq = 0.8\npitch_amp_deg = 5.0\npitch_freq = 0.8\npitch_phase_deg = 30.0\n"
    ))
    .unwrap()
}

fn all_shapes() -> Vec<(&'static str, Path)> {
    let spline = "shape = \"spline\"\nwaypoints = [[0, 0, 0, 1, 0], [2, 1, 0.5, 1.2, 20], [4, 2, 2, 1.0, 60], [7, 0, 3, 1.5, 90], [9, -1, 1, 1, 45]]\n\
                  [attitude]\nyaw = \"waypoints\"\nroll_amp_deg = 3.0\nroll_freq = 1.1\n";
    vec![
        ("spiral", paper_spiral(40.0)),
        ("circle", Path::from_toml("shape = \"circle\"\nradius = 1.5\nzeta = -0.7\nphase_deg = 40\nduration = 20\n[attitude]\nyaw = \"tangent\"").unwrap()),
        ("helix", Path::from_toml("shape = \"helix\"\nradius = 1.0\nzeta = 0.9\nclimb = 0.2\nduration = 20\n[attitude]\npitch_amp_deg = 4\npitch_freq = 2.0").unwrap()),
        ("lemniscate", Path::from_toml("shape = \"lemniscate\"\na = 2.0\nzeta = 0.4\ncenter = [1, 2, 3]\nduration = 30\n[attitude]\nyaw = \"tangent\"\nyaw_deg = 10").unwrap()),
        ("segment", Path::from_toml("shape = \"segment\"\nstart = [0, 0, 1]\nend = [3, 4, 1]\nspeed = 0.5\n[attitude]\nyaw_rate_deg = 72").unwrap()),
        ("spline", Path::from_toml(spline).unwrap()),
    ]
}

/// Central differences of a vector function at `s`: first, second and third derivatives.
fn finite_differences<const N: usize>(f: impl Fn(f64) -> nalgebra::SVector<f64, N>, s: f64) -> [nalgebra::SVector<f64, N>; 3] {
    let d1 = (f(s + 1e-5) - f(s - 1e-5)) / 2e-5;
    let h = 1e-3;
    let d2 = (f(s + h) - f(s) * 2.0 + f(s - h)) / (h * h);
    let h = 5e-3;
    let d3 = (f(s + 2.0 * h) - f(s + h) * 2.0 + f(s - h) * 2.0 - f(s - 2.0 * h)) / (2.0 * h * h * h);
    [d1, d2, d3]
}

#[test]
fn derivatives_match_finite_differences() {
    for (name, path) in all_shapes() {
        for k in 1..20 {
            // Avoid the spline's knots, where the third derivative jumps.
            let s = path.duration() * (k as f64 + 0.37) / 21.0;
            if let Shape::Spline(_) = path.shape() {
                if [2.0, 4.0, 7.0].iter().any(|t: &f64| (t - s).abs() < 0.02) {
                    continue;
                }
            }
            let p = path.position_jet(s);
            let fd = finite_differences(|s| path.position(s), s);
            let y = path.output_jet(s);
            let fy = finite_differences(|s| path.output_jet(s).value, s);
            for (i, (tol, a, b)) in [(1e-8, p.d1, fd[0]), (1e-6, p.d2, fd[1]), (2e-4, p.d3, fd[2])].into_iter().enumerate() {
                assert!((a - b).norm() <= tol * (1.0 + b.norm()), "{name} s={s} position d{}: {a:?} vs {b:?}", i + 1);
            }
            for (i, (tol, a, b)) in [(1e-8, y.d1, fy[0]), (1e-6, y.d2, fy[1]), (2e-4, y.d3, fy[2])].into_iter().enumerate() {
                assert!((a - b).norm() <= tol * (1.0 + b.norm()), "{name} s={s} output d{}: {a:?} vs {b:?}", i + 1);
            }
        }
    }
}

#[test]
fn pose_jet_is_the_pose_and_its_derivatives() {
    let flat = |q: &nalgebra::DualQuaternion<f64>| nalgebra::SVector::<f64, 8>::from_column_slice(q.as_ref());
    for (name, path) in all_shapes() {
        for k in 1..12 {
            let s = path.duration() * (k as f64 + 0.41) / 13.0;
            let j = path.pose_jet(s);
            let pose = dq::from_pose(&path.position(s), &path.attitude(s));
            assert!((flat(&j.value) - flat(&pose)).norm() < 1e-12, "{name} pose at s={s}");
            // Away from the yaw's branch cut, where the sign convention flips the quaternion.
            let f = |u: f64| flat(&path.pose_jet(u).value);
            if (f(s + 0.01) - f(s - 0.01)).norm() > 0.5 {
                continue;
            }
            let fd = finite_differences(f, s);
            for (i, (tol, a, b)) in [(1e-8, flat(&j.d1), fd[0]), (1e-6, flat(&j.d2), fd[1]), (2e-4, flat(&j.d3), fd[2])].into_iter().enumerate() {
                assert!((a - b).norm() <= tol * (1.0 + b.norm()), "{name} s={s} pose d{}: {a:?} vs {b:?}", i + 1);
            }
        }
    }
}

#[test]
fn a_carried_jet_is_the_taylor_series_of_the_pose_jet() {
    // Against the path's own jet at s + h: the value is off by O(h⁴), the derivatives by O(h³),
    // O(h²), O(h), so halving h divides each error by 16, 8, 4, 2 (a wrong coefficient in
    // `shifted` leaves an error one order lower).
    let part = |j: &Jet<DualQuaternion<f64>>, k: usize| [j.value, j.d1, j.d2, j.d3][k];
    let err = |j: &Jet<DualQuaternion<f64>>, e: &Jet<DualQuaternion<f64>>, k: usize| {
        let d = part(j, k) - part(e, k);
        d.real.norm().hypot(d.dual.norm())
    };
    for (name, path) in all_shapes() {
        let s = 0.37 * path.duration();
        let errors = |h: f64| {
            let (carried, exact) = (path.pose_jet(s).shifted(h), path.pose_jet(s + h));
            [0, 1, 2, 3].map(|k| err(&carried, &exact, k))
        };
        let (coarse, fine) = (errors(0.02), errors(0.01));
        for k in 0..4 {
            let order = (coarse[k] / fine[k]).log2();
            assert!((order - (4 - k) as f64).abs() < 0.3, "{name}: derivative {k} converges at order {order}");
        }
        // Within the reach the controllers carry jets, their μ_d is exact to rounding.
        let mut memo = JetMemo::default();
        memo.evaluate(&path, s);
        let (carried, exact) = (memo.at(&path, s + CARRY_REACH), path.pose_jet(s + CARRY_REACH));
        assert!((0..3).all(|k| err(&carried, &exact, k) < 1e-13), "{name}: {:?}", (0..4).map(|k| err(&carried, &exact, k)).collect::<Vec<_>>());
        assert_eq!(memo.at(&path, s + 2.0 * CARRY_REACH), path.pose_jet(s + 2.0 * CARRY_REACH), "{name}: beyond the reach the path is evaluated");
    }
}

#[test]
fn a_jet_asked_again_is_the_paths_own_to_the_bit() {
    // The pattern of a reference at rest at the schedule's end (the end and the search's
    // neighbour of it), a third parameter that replaces the older of the two kept, and −0
    // against +0: each jet the path's own, bit for bit, and the two kept the last two evaluated.
    let bits = |j: &Jet<DualQuaternion<f64>>| [j.value, j.d1, j.d2, j.d3].map(|q| [q.real.coords, q.dual.coords].map(|c| c.map(f64::to_bits)));
    for (name, path) in all_shapes() {
        let d = path.duration();
        let mut memo = JetMemo::default();
        let sorted_bits = |s: &mut dyn Iterator<Item = f64>| {
            let mut bits: Vec<u64> = s.map(f64::to_bits).collect();
            bits.sort_unstable();
            bits
        };
        let kept = |memo: &JetMemo| sorted_bits(&mut memo.repeats.iter().flatten().map(|(s, _)| *s));
        let pairs = |a: f64, b: f64| sorted_bits(&mut [a, b].into_iter());
        // A jet handed back writes nothing, so the slot the next one replaces stays the older.
        for (s, then) in [
            (d, None),
            (0.97 * d, Some((d, 0.97 * d))),
            (d, Some((d, 0.97 * d))),
            (0.5 * d, Some((0.5 * d, 0.97 * d))),
            (0.97 * d, Some((0.5 * d, 0.97 * d))),
            (d, Some((0.5 * d, d))),
            (0.0, Some((0.0, d))),
            (-0.0, Some((-0.0, 0.0))),
        ] {
            let evaluated = if s == 0.97 * d { memo.evaluate(&path, s) } else { memo.pose_jet(&path, s) };
            assert_eq!(bits(&evaluated), bits(&path.pose_jet(s)), "{name} at s = {s}");
            if let Some((a, b)) = then {
                assert_eq!(kept(&memo), pairs(a, b), "{name}: the jets kept after s = {s}");
            }
        }
    }
}

#[test]
fn a_spec_built_again_is_the_path_built_before() {
    let text = "shape = \"circle\"\nradius = 1.3\nzeta = 0.7\nduration = 9.0";
    let (first, again) = (Path::from_toml(text).unwrap(), Path::from_toml(text).unwrap());
    assert!(Arc::ptr_eq(&first.index, &again.index) && Arc::ptr_eq(&first.table, &again.table));
    // Another radius is another path, with its own index, even right after this one.
    let other = Path::from_toml(&text.replace("1.3", "1.4")).unwrap();
    assert!(!Arc::ptr_eq(&first.index, &other.index));
    assert!((other.position(2.0).norm() - 1.4).abs() < 1e-12 && (first.position(2.0).norm() - 1.3).abs() < 1e-12);
}

#[test]
fn output_is_the_pose_of_position_and_attitude() {
    for (name, path) in all_shapes() {
        for k in 0..10 {
            let s = path.duration() * k as f64 / 9.0;
            let pose = dq::renormalize(&dq::from_pose(&path.position(s), &path.attitude(s)));
            let y = crate::outputs::output(&pose);
            assert!((path.output_jet(s).value - y).norm() < 1e-12, "{name} at s={s}");
        }
    }
}

#[test]
fn attitude_profile_is_the_zyx_sinusoid() {
    let path = paper_spiral(40.0);
    for s in [0.0, 1.3, 7.7, 22.1] {
        let (roll, pitch, yaw) = path.attitude(s).euler_angles();
        assert!((roll - 5f64.to_radians() * (0.8 * s).sin()).abs() < 1e-12);
        assert!((pitch - 5f64.to_radians() * (0.8 * s + 30f64.to_radians()).sin()).abs() < 1e-12);
        assert!(yaw.abs() < 1e-12);
    }
    // Tangent yaw: the body x axis points along α'.
    let circle = &all_shapes()[1].1;
    let t = circle.position_jet(3.0).d1.normalize();
    assert!((circle.attitude(3.0) * Vector3::x() - t).norm() < 1e-12);
}

/// Composite Simpson on |α'| with α' by central differences: an independent arc length.
fn simpson_length(path: &Path, s: f64) -> f64 {
    let n = 20_000;
    let h = s / n as f64;
    let speed = |u: f64| ((path.position(u + 1e-5) - path.position(u - 1e-5)) / 2e-5).norm();
    let mut acc = speed(0.0) + speed(s);
    for k in 1..n {
        acc += speed(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    acc * h / 3.0
}

#[test]
fn arc_length_against_quadrature_and_its_inverse() {
    for (name, path) in all_shapes() {
        for frac in [0.13, 0.5, 0.91, 1.0] {
            let s = path.duration() * frac;
            let l = path.arc_length(s);
            let reference = simpson_length(&path, s);
            assert!((l - reference).abs() < 1e-7 * (1.0 + reference), "{name}: L({s}) = {l} vs {reference}");
            assert!((path.parameter_at_length(l) - s).abs() < 1e-9, "{name}: L⁻¹(L({s}))");
        }
    }
    // The spiral's closed form against the table the other shapes use (same GL5 rule), from
    // the paper's κ down to where the plain closed form cancelled (22.2 m for 20 at 1e-17).
    for kappa in [0.05, 1e-3, 1e-9, 1e-17] {
        let spiral = Path::from_toml(&format!("shape = \"spiral\"\nr = 1.0\nkappa = {kappa:e}\nzeta = 0.5\nduration = 40.0")).unwrap();
        let table_value: f64 = (0..400).map(|i| spiral.speed_integral(i as f64 * 0.1, (i + 1) as f64 * 0.1)).sum();
        assert!((spiral.arc_length(40.0) - table_value).abs() < 1e-9 * table_value, "κ = {kappa}: {} against {table_value}", spiral.arc_length(40.0));
        assert!((spiral.arc_length(7.3) - (0..73).map(|i| spiral.speed_integral(i as f64 * 0.1, (i + 1) as f64 * 0.1)).sum::<f64>()).abs() < 1e-9);
    }
}

#[test]
fn closest_point_of_points_displaced_along_normals() {
    let path = paper_spiral(40.0);
    let mut tracker = ClosestTracker::new(1.0).unwrap();
    for k in 0..400 {
        let s = 0.1 * k as f64;
        let j = path.position_jet(s);
        // In-plane normal, 0.1 m outward (the loops are 0.63 m apart: well inside the basin).
        let n = Vector3::z().cross(&j.d1).normalize();
        let inplane = tracker.update(&path, &(j.value - n * 0.1));
        assert!((inplane.s - s).abs() < 1e-8 && (inplane.distance - 0.1).abs() < 1e-10, "s={s}: {inplane:?}");
        // Straight above the plane of the spiral, 2 m up: same foot point, exactly 2 m away.
        let above = path.closest_global(&(j.value + Vector3::z() * 2.0));
        assert!((above.s - s).abs() < 1e-6 && (above.distance - 2.0).abs() < 1e-10, "s={s}: {above:?}");
    }
    // Beyond the ends along the tangent: the foot point is the end itself.
    let end = path.position_jet(40.0);
    let c = path.closest_global(&(end.value + end.d1.normalize() * 0.2));
    assert!((c.s - 40.0).abs() < 1e-12 && (c.distance - 0.2).abs() < 1e-12);
    let start = path.position_jet(0.0);
    let c = path.closest_global(&(start.value - start.d1.normalize() * 0.05));
    assert!(c.s == 0.0 && (c.distance - 0.05).abs() < 1e-12);
}

#[test]
fn the_global_search_and_nothing_nearer_elsewhere_agree_with_a_dense_scan() {
    // A point at its local foot point s: where `nearer_elsewhere` says no, no point of the
    // path more than `exclude` from s is nearer (a scan every 0.2 mm of arc); and it does say
    // no for a good share of points near a path that does not retrace itself, or it saves
    // nothing.
    let exclude = 0.5;
    for (name, path) in all_shapes() {
        let ds = 2e-4 / path.position_jet(0.5 * path.duration()).d1.norm().max(0.1);
        let scan: Vec<(f64, Vector3<f64>)> = (0..=(path.duration() / ds) as usize).map(|k| (k as f64 * ds, path.position(k as f64 * ds))).collect();
        let (mut proved, mut asked) = (0, 0);
        for k in 1..60 {
            let s = path.duration() * k as f64 / 60.0;
            let j = path.position_jet(s);
            let normal = j.d1.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
            for offset in [0.06, 0.15, 0.4] {
                let p = j.value + normal * offset;
                // The global search against the scan: the same distance (the scan's own error
                // is under 1e-7 m at these offsets).
                let nearest = scan.iter().map(|(_, q)| (q - p).norm()).fold(f64::INFINITY, f64::min);
                let g = path.closest_global(&p);
                assert!(g.distance <= nearest + 1e-9 && g.distance >= nearest - 1e-6, "{name}: s = {s}, offset {offset}: global {g:?}, scan {nearest}");
                let Some(foot) = path.closest_newton(&p, s, 1.0) else { continue };
                asked += 1;
                if !path.nearer_elsewhere(&p, foot.distance, foot.s, exclude) {
                    proved += 1;
                    let elsewhere = scan.iter().filter(|(u, _)| (u - foot.s).abs() > exclude).map(|(_, q)| (q - p).norm()).fold(f64::INFINITY, f64::min);
                    assert!(elsewhere >= foot.distance, "{name}: s = {s}, offset {offset}: {elsewhere} < {}", foot.distance);
                }
            }
        }
        match name {
            // Flown 2.1 and 1.9 times: most points are as near on the next turn.
            "circle" => assert_eq!(proved, 0),
            "lemniscate" => assert!(proved * 10 < asked),
            _ => assert!(proved * 3 > asked, "{name}: proved {proved} of {asked}"),
        }
    }
}

#[test]
fn a_clearance_rules_out_only_what_nearer_elsewhere_would() {
    // A point drifting off the path as the foot points do (2 cm of path parameter and 2 mm out
    // per sample), a clearance taken where nearer_elsewhere says no and kept while it rules the
    // question out, as foot_points does: wherever it rules out, nearer_elsewhere says no, on
    // every shape; and on the shapes that do not retrace themselves it spares most looks.
    let exclude = 0.5;
    for (name, path) in all_shapes() {
        let (mut samples, mut looks) = (0, 0);
        for k in 1..20 {
            let s0 = path.duration() * k as f64 / 20.0;
            let normal = path.position_jet(s0).d1.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
            let mut clearance: Option<Clearance> = None;
            for step in 0..60 {
                let s = s0 + 0.02 * step as f64;
                if s > path.duration() {
                    break;
                }
                let p = path.position(s) + normal * (0.06 + 0.002 * step as f64);
                let Some(foot) = path.closest_newton(&p, s, 1.0) else { continue };
                samples += 1;
                let elsewhere = path.nearer_elsewhere(&p, foot.distance, foot.s, exclude);
                if clearance.is_some_and(|c| c.rules_out(&p, foot.distance, foot.s)) {
                    assert!(!elsewhere, "{name}: s = {s}: ruled out, yet nearer elsewhere");
                    continue;
                }
                looks += 1;
                if !elsewhere {
                    clearance = Some(path.clearance(&p, foot.s, exclude));
                }
            }
        }
        if !matches!(name, "circle" | "lemniscate") {
            assert!(looks * 3 < samples, "{name}: {looks} looks at the tree for {samples} samples");
        }
    }
}

#[test]
fn tracker_stays_on_its_loop_and_follows_jumps() {
    let path = paper_spiral(40.0);
    // Between two loops (at s = 20 and s = 20 + 4π) but nearer the outer one: the tracker that
    // has been following the inner loop stays on it; a global search picks the outer loop.
    let inner = path.position(20.0);
    let outer = path.position(20.0 + 4.0 * std::f64::consts::PI);
    let p = inner + (outer - inner) * 0.6;
    let mut t = ClosestTracker::new(1.0).unwrap();
    t.update(&path, &inner);
    let followed = t.update(&path, &p);
    assert!((followed.s - 20.0).abs() < 0.5, "{followed:?}");
    assert!((path.closest_global(&p).s - (20.0 + 4.0 * std::f64::consts::PI)).abs() < 0.5);
    // Nine tenths of the way out the outer loop is clearly nearer: the tracker re-acquires it.
    let landed = t.update(&path, &(inner + (outer - inner) * 0.9));
    assert!((landed.s - (20.0 + 4.0 * std::f64::consts::PI)).abs() < 0.5, "{landed:?}");
    // A query 3 s further along the same loop (the distance falls all the way there): the
    // window slides to it.
    t.update(&path, &inner);
    let far = t.update(&path, &path.position(23.0));
    assert!((far.s - 23.0).abs() < 1e-9 && far.distance < 1e-9, "{far:?}");
}

#[test]
fn every_shape_written_out_reads_back_as_itself() {
    let texts = [
        "shape = \"spiral\"\nr = 1\nkappa = 0.05\nzeta = 0.5\nduration = 40\n[attitude]\nroll_amp_deg = 5\nroll_freq = 0.8",
        "shape = \"circle\"\nradius = 2\nzeta = -0.5\nphase_deg = 30\nduration = 10",
        "shape = \"helix\"\nradius = 2\nzeta = 0.5\ncenter = [1, 2, 3]\nclimb = 0.2\nduration = 10",
        "shape = \"lemniscate\"\na = 3\nzeta = 0.35\nduration = 35.9",
        "shape = \"segment\"\nstart = [0, 0, 1]\nend = [4, 0, 1]\nspeed = 0.5",
        "shape = \"spline\"\nwaypoints = [[0, 0, 0, 1, 0], [2, 1, 0, 1, 45], [4, 1, 1, 1, 90]]",
    ];
    for text in texts {
        let spec: PathSpec = toml::from_str(text).unwrap();
        let again: PathSpec = toml::from_str(&toml::to_string(&spec).unwrap()).unwrap();
        assert_eq!(again, spec, "{text}");
        // Every key given is written back (with the defaults the others take).
        let written: toml::Table = toml::from_str(&toml::to_string(&spec).unwrap()).unwrap();
        let given: toml::Table = toml::from_str(text).unwrap();
        assert!(given.keys().all(|k| written.contains_key(k)), "{text}");
    }
}

#[test]
fn bad_paths_are_refused_with_the_field_named() {
    let err = |t: &str| Path::from_toml(t).unwrap_err().to_string();
    assert!(err("shape = \"segment\"\nstart = [1, 2, 3]\nend = [1, 2, 3]\nspeed = 1").contains("zero-length path"));
    assert!(err("shape = \"spline\"\nwaypoints = [[0, 1, 2, 3]]").contains("at least 2 waypoints"));
    assert!(err("shape = \"spline\"\nwaypoints = [[0, 1, 2, 3], [0, 2, 2, 3]]").contains("path.waypoints[1].t = 0"));
    assert!(err("shape = \"spiral\"\nr = nan\nkappa = 0.1\nzeta = 0.5\nduration = 3").contains("path.r = NaN"));
    assert!(err("shape = \"spiral\"\nr = 1\nkappa = 0.1\nzeta = 0.5").contains("path.duration = missing"));
    assert!(err("shape = \"circle\"\nradius = 1\nzeta = 0.5\nkappa = 0.1\nduration = 3").contains("no `kappa` for shape 'circle'"));
    assert!(err("shape = \"square\"").contains("path.shape = square"));
    assert!(err("radius = 1").contains("path.shape = missing: expected one of spiral, circle, helix, lemniscate, segment, spline"));
    assert!(err("shape = \"circle\"\nradius = \"1\"\nzeta = 0.5\nduration = 3").contains("path.radius: invalid type: string \"1\", expected f64"));
    assert!(err("shape = \"segment\"\nstart = [0, 0, 0]\nspeed = 1").contains("path.end = missing: expected a point [x, y, z] in m for shape 'segment'"));
    assert!(err("shape = \"circle\"\nradius = 1\nzeta = 0\nduration = 3").contains("path.zeta = 0"));
    assert!(err("shape = \"circle\"\nradius = 1\nzeta = 1\nduration = -3").contains("path.duration = -3"));
    assert!(err("shape = \"circle\"\nradius = 1\nzeta = 1\nduration = 3\n[attitude]\nyaw = \"waypoints\"").contains("path.attitude.yaw"));
    assert!(err("shape = \"circle\"\nradius = 1\nzeta = 1\nduration = 3\n[attitude]\nroll = 3").contains("unknown field `roll`"));
}

#[test]
fn tangent_heading_is_defined_where_the_tangent_is_axis_aligned() {
    // A circle at phase 0 starts with α' along +y exactly (α'_x = 0), and crosses α'_y = 0 a
    // quarter turn later: the heading's derivatives must be finite and right at both.
    let path = Path::from_toml("shape = \"circle\"\nradius = 2.0\nzeta = 0.3\nduration = 30\n[attitude]\nyaw = \"tangent\"").unwrap();
    let flat = |q: &nalgebra::DualQuaternion<f64>| nalgebra::SVector::<f64, 8>::from_column_slice(q.as_ref());
    for s in [0.0, std::f64::consts::FRAC_PI_2 / 0.3] {
        let j = path.pose_jet(s);
        // Signs aligned with the pose at s: the second point sits on the yaw's branch cut (ψ = π).
        let fd = finite_differences(|u| flat(&path.pose_jet(u).value) * flat(&path.pose_jet(u).value).dot(&flat(&j.value)).signum(), s);
        assert!((flat(&j.d1) - fd[0]).norm() < 1e-8 && (flat(&j.d2) - fd[1]).norm() < 1e-6, "s = {s}");
        let heading = path.attitude(s).euler_angles().2.rem_euclid(2.0 * std::f64::consts::PI);
        assert!((heading - (0.3 * s + std::f64::consts::FRAC_PI_2)).abs() < 1e-9, "{heading}");
    }
}

#[test]
fn tangent_heading_needs_a_horizontal_tangent() {
    let err = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [0, 0, 2]\nspeed = 0.5\n[attitude]\nyaw = \"tangent\"").unwrap_err().to_string();
    assert!(err.contains("path.attitude.yaw") && err.contains("horizontal tangent"), "{err}");
}

/// Oracle for the foot points of a vehicle known to fly branch `s_true`: the nearest point of
/// the path within ±`half` of it, by brute force on grids of 1e-3, 1e-5 and 1e-7 (independent
/// of the Newton search in `closest_in`).
fn foot_on_branch(path: &Path, p: &Vector3<f64>, s_true: f64, half: f64) -> f64 {
    let argmin = |lo: f64, hi: f64, n: usize| {
        (0..=n).map(|i| lo + (hi - lo) * i as f64 / n as f64).min_by(|a, b| (path.position(*a) - p).norm().total_cmp(&(path.position(*b) - p).norm())).unwrap()
    };
    let (lo, hi) = ((s_true - half).max(0.0), (s_true + half).min(path.duration()));
    let coarse = argmin(lo, hi, ((hi - lo) / 1e-3) as usize);
    let fine = argmin((coarse - 1e-3).max(lo), (coarse + 1e-3).min(hi), 200);
    argmin((fine - 1e-5).max(lo), (fine + 1e-5).min(hi), 200)
}

/// The foot points of [`foot_points`], checked against the search that decides nothing before
/// the end (the hindsight Viterbi): the same to the bit, jumps included, in the order of the
/// samples. Also checks that the eager search keeps few samples undecided: at most the longest
/// stretch with several tracks alive, here under 10 s of the 100 Hz samples.
fn eager_as_in_hindsight(path: &Path, t: &[f64], positions: &[Vector3<f64>], start: f64) -> FootPoints {
    let collect = |mut search: FootSearch| {
        let (mut out, mut index, mut most) = (FootPoints::default(), 0, 0);
        let keep = |d: Decided, out: &mut FootPoints, index: &mut usize| {
            assert_eq!(d.index, *index);
            *index += 1;
            if d.jump {
                out.jumps.push(d.index);
            }
            out.feet.push(d.foot);
        };
        for (t, p) in t.iter().zip(positions) {
            search.push(*t, p, |d| keep(d, &mut out, &mut index));
            most = most.max(search.undecided());
        }
        search.finish(|d| keep(d, &mut out, &mut index));
        (out, most)
    };
    let (eager, most) = collect(FootSearch::new(path, start, 1.0));
    let (hindsight, all) = collect(FootSearch::hindsight(path, start, 1.0));
    assert_eq!(all, t.len());
    assert_eq!(eager, hindsight);
    assert_eq!(eager, foot_points(path, t, positions, start, 1.0));
    assert!(most < 1000, "{most} samples undecided at once");
    eager
}

/// Flies `positions(s)` along `s_true` (one sample per 10 ms) and checks the foot points
/// against the branch oracle, except where `s_true` is in `ambiguous`. Returns the samples
/// where the nearest point of the whole path is on another branch: the case must have some, or
/// it would not test the rule.
fn feet_follow_the_branch(path: &Path, s_true: &[f64], positions: &[Vector3<f64>], half: f64, ambiguous: std::ops::Range<f64>) -> usize {
    let t: Vec<f64> = (0..s_true.len()).map(|k| k as f64 * 0.01).collect();
    let feet = eager_as_in_hindsight(path, &t, positions, s_true[0]).feet;
    let mut elsewhere = 0;
    for (k, (p, s)) in positions.iter().zip(s_true).enumerate().filter(|(_, (_, s))| !ambiguous.contains(*s)) {
        let oracle = foot_on_branch(path, p, *s, half);
        assert!((feet[k].s - oracle).abs() < 1e-5, "sample {k}: foot {} against the branch's {oracle}", feet[k].s);
        // The oracle's s is good to 1e-7: its distance to |α'| 1e-7 on the path, far less off it.
        let d = (path.position(oracle) - p).norm();
        assert!((feet[k].distance - d).abs() < 1e-6, "sample {k}: distance {} against {d}", feet[k].distance);
        if (path.closest_global(p).s - oracle).abs() > half {
            elsewhere += 1;
        }
    }
    elsewhere
}

#[test]
fn feet_follow_the_flown_turn_of_a_figure_eight_in_wind() {
    // A lemniscate flown twice, the vehicle blown 0.15 m downwind (+x) and 0.1 m crosswind:
    // at the crossings and on the second turn another branch is as near or nearer.
    let path = Path::from_toml("shape = \"lemniscate\"\na = 2.0\nzeta = 0.3\nduration = 41.89").unwrap();
    let s: Vec<f64> = (0..4189).map(|k| k as f64 * 0.01).collect();
    let offset = Vector3::new(0.15, 0.1, 0.0);
    let positions: Vec<_> = s.iter().map(|&u| path.position(u) + offset).collect();
    assert!(feet_follow_the_branch(&path, &s, &positions, 1.5, 0.0..0.0) > 2000);
}

#[test]
fn feet_follow_the_flown_turn_of_a_circle_flown_three_times() {
    let path = Path::from_toml("shape = \"circle\"\nradius = 2.0\nzeta = 0.3\nduration = 62.83").unwrap();
    let s: Vec<f64> = (0..6283).map(|k| k as f64 * 0.01).collect();
    let positions: Vec<_> = s.iter().map(|&u| path.position(u) * 1.04 + Vector3::new(0.0, 0.05, 0.0)).collect();
    assert!(feet_follow_the_branch(&path, &s, &positions, 3.0, 0.0..0.0) > 4000);
}

#[test]
fn feet_follow_a_path_that_doubles_back() {
    // 6 m out along y = 0, a hairpin, 6 m back along y = 0.4, the vehicle 0.25 m toward the
    // way back all along: on the way out the way back is nearer (0.15 m against 0.25 m) for
    // long enough to pay a jump, and its foot point would meet the vehicle's at the hairpin.
    // In the hairpin itself (0.4 m wide) the vehicle is nearer its far side, which it reaches
    // a moment later: the foot point may take it early, and the test does not judge there.
    let out = (0..=6).map(|k| format!("[{k}, {k}, 0, 1]"));
    let back = (0..=6).map(|k| format!("[{}, {}, 0.4, 1]", 8 + k, 6 - k));
    let waypoints: Vec<String> = out.chain(["[7, 6.5, 0.2, 1]".to_string()]).chain(back).collect();
    let path = Path::from_toml(&format!("shape = \"spline\"\nwaypoints = [{}]", waypoints.join(", "))).unwrap();
    let s: Vec<f64> = (0..1400).map(|k| k as f64 * 0.01).collect();
    let positions: Vec<_> = s.iter().map(|&u| path.position(u) + Vector3::new(0.0, 0.25, 0.0)).collect();
    let n = feet_follow_the_branch(&path, &s, &positions, 0.4, 6.0..8.0);
    assert!(n > 400, "{n}");
}

#[test]
fn a_push_across_a_loop_of_the_spiral_does_not_move_the_foot_point_there() {
    // Pushed 0.45 m outward for about a second (the loops are 0.63 m apart: the outer loop is
    // then 0.18 m away, nearer than its own), then back on its loop.
    let path = paper_spiral(40.0);
    let s: Vec<f64> = (0..4000).map(|k| k as f64 * 0.01).collect();
    let positions: Vec<_> = s
        .iter()
        .map(|&u| {
            let j = path.position_jet(u);
            let outward = j.d1.cross(&Vector3::z()).normalize();
            let bump = 0.45 * (-((u - 20.0) / 0.6).powi(2)).exp();
            j.value + outward * bump
        })
        .collect();
    assert!(feet_follow_the_branch(&path, &s, &positions, 3.0, 0.0..0.0) > 20);
}

#[test]
fn a_hold_beside_a_crossing_does_not_move_the_foot_point() {
    // Held 7 s at 8 cm from a crossing of the figure eight, on the side of the other branch.
    let path = Path::from_toml("shape = \"lemniscate\"\na = 2.0\nzeta = 0.3\nduration = 41.89").unwrap();
    let crossing = PI / 0.3; // (0, 0), at 135°; the branch at 2π/ζ crosses it at 45°
    let other = path.position_jet(2.0 * PI / 0.3).d1.normalize();
    let own = path.position_jet(crossing).d1.normalize();
    let side = (other - own * own.dot(&other)).normalize();
    let mut s = Vec::new();
    let mut positions = Vec::new();
    for k in 0..4189usize + 700 {
        let u = (k.min(1047) + k.saturating_sub(1747)) as f64 * 0.01;
        let held = (1047..1747).contains(&k);
        s.push(u);
        positions.push(path.position(u) + if held { side * 0.08 } else { Vector3::zeros() });
    }
    assert!(feet_follow_the_branch(&path, &s, &positions, 1.5, 0.0..0.0) >= 700);
}

#[test]
fn a_figure_eight_ending_on_its_crossing_measures_a_vehicle_at_rest_there_on_the_end() {
    // Two eights of a = 3 end where they started, on the crossing that the path also flew
    // through three quarters of the way along. The vehicle flies the path, then rests 10 cm
    // from its end toward that other branch for 20 s (a PD offset in wind): the other branch is
    // the nearer, for long enough to pay a jump, but a jump 9 m back along the path is no
    // vehicle's progress. Without the backward cost on jumps Δ ended 9 m behind.
    let d = 4.0 * PI / 0.35;
    let path = Path::from_toml(&format!("shape = \"lemniscate\"\na = 3.0\nzeta = 0.35\nduration = {d}")).unwrap();
    let (own, other) = (path.position_jet(d).d1.normalize(), path.position_jet(0.75 * d).d1.normalize());
    let side = (other - own * own.dot(&other)).normalize();
    let flown = (d / 0.01) as usize;
    let s: Vec<f64> = (0..flown + 2000).map(|k| (k as f64 * 0.01).min(d)).collect();
    let positions: Vec<_> = s.iter().enumerate().map(|(k, &u)| path.position(u) + if k > flown { side * 0.1 } else { Vector3::zeros() }).collect();
    assert!(feet_follow_the_branch(&path, &s, &positions, 1.5, 0.0..0.0) > 1000);
}

#[test]
fn a_vehicle_that_cuts_across_to_the_end_is_measured_on_the_end() {
    // The spiral flown to s = 14, then straight across its loops to the end point in 3 s and
    // held there 10 s: the foot point jumps once, to the end, as the vehicle gets there.
    let path = paper_spiral(40.0);
    let (from, to) = (path.position(14.0), path.position(40.0));
    let mut positions: Vec<_> = (0..1400).map(|k| path.position(k as f64 * 0.01)).collect();
    positions.extend((1..=300).map(|k| from + (to - from) * (k as f64 / 300.0)));
    positions.extend(std::iter::repeat(to).take(1000));
    let t: Vec<f64> = (0..positions.len()).map(|k| k as f64 * 0.01).collect();
    let FootPoints { feet, jumps } = eager_as_in_hindsight(&path, &t, &positions, 0.0);
    assert!(feet[1399].s > 13.9 && feet.last().unwrap().s == 40.0 && feet.last().unwrap().distance < 1e-9);
    // It jumps only while crossing (to a loop it stays near long enough, then to the end), and
    // always onto the branch that is then the nearest.
    let moves: Vec<usize> = (1..feet.len()).filter(|&k| (feet[k].s - feet[k - 1].s).abs() > 1.0).collect();
    assert_eq!(moves, jumps);
    assert!(!jumps.is_empty() && jumps.iter().all(|&k| (1400..1700).contains(&k)), "{jumps:?}");
    for &k in &jumps {
        assert!((path.closest_global(&positions[k]).distance - feet[k].distance).abs() < 1e-9, "jump at {k}");
    }
}

#[test]
fn the_newton_tracker_finds_the_windowed_searchs_foot_points() {
    // A vehicle wandering within 3.5 cm of the spiral: both trackers give the same foot points.
    let path = paper_spiral(40.0);
    let (mut near, mut full) = (ClosestTracker::new(1.0).unwrap(), ClosestTracker::new(1.0).unwrap());
    let wobble = |s: f64| Vector3::new(0.02 * (7.0 * s).sin(), 0.02 * (5.0 * s).cos(), 0.02 * (3.0 * s).sin());
    for k in 0..4000 {
        let s = 0.01 * k as f64;
        let p = path.position(s) + wobble(s);
        let (a, b) = (near.update_near(&path, &p), full.update(&path, &p));
        assert!((a.s - b.s).abs() < 1e-7 && (a.distance - b.distance).abs() < 1e-12, "at s = {s}: {a:?} vs {b:?}");
    }
    // Pushed 0.5 m across a loop for 2 s of path and back: it never loses the path by more than
    // the push, and is back on it within REACQUIRE_EVERY queries of the return.
    let mut near = ClosestTracker::new(1.0).unwrap();
    for k in 0..4000 {
        let s = 0.01 * k as f64;
        let across = (20.0..22.0).contains(&s);
        let p = path.position(s) + wobble(s) + if across { Vector3::new(0.5, 0.0, 0.0) } else { Vector3::zeros() };
        let a = near.update_near(&path, &p);
        assert!(a.distance < 0.55, "at s = {s}: {a:?}");
        if s >= 22.0 + 0.01 * REACQUIRE_EVERY as f64 {
            assert!(a.distance < 0.035 && (a.s - s).abs() < 0.1, "at s = {s}: {a:?}");
        }
    }
}

#[test]
fn a_path_of_many_laps_answers_as_a_scan_of_every_lap() {
    // A circle flown 40 times and a figure eight 30 times and a half (the spatial index and the
    // arc-length table hold one lap): the global search against a scan of the whole path every
    // 0.2 mm of arc, the nearest of the equally near points being the one nearest `prefer`; the
    // arc length against composite Simpson over the whole path, and its inverse.
    let circle = Path::from_toml("shape = \"circle\"\nradius = 1.0\nzeta = 1.0\nphase_deg = 30\nduration = 251.3").unwrap();
    let eight = Path::from_toml("shape = \"lemniscate\"\na = 2.0\nzeta = 0.5\nduration = 383.3").unwrap();
    for (name, path) in [("circle", circle), ("lemniscate", eight)] {
        let lap = path.shape().period().unwrap();
        assert_eq!(path.lap, Some(lap), "{name}");
        let ds = 2e-4 / path.position_jet(0.0).d1.norm().max(path.position_jet(0.25 * lap).d1.norm());
        let scan: Vec<(f64, Vector3<f64>)> = (0..=(path.duration() / ds) as usize).map(|k| (k as f64 * ds, path.position(k as f64 * ds))).collect();
        for k in 0..24 {
            let s = lap * (0.05 + 0.9 * (k as f64 * 0.618).fract());
            let j = path.position_jet(s);
            let p = j.value + j.d1.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize() * (0.05 + 0.02 * k as f64);
            let prefer = path.duration() * (k as f64 * 0.377).fract();
            let d: Vec<f64> = scan.iter().map(|(_, q)| (q - p).norm()).collect();
            let nearest = d.iter().copied().fold(f64::INFINITY, f64::min);
            let expected =
                scan.iter().zip(&d).filter(|(_, &dk)| dk <= nearest + 1e-6).map(|((u, _), _)| *u).min_by(|a, b| (a - prefer).abs().total_cmp(&(b - prefer).abs())).unwrap();
            let g = path.closest_global_preferring(&p, prefer);
            assert!((g.distance - nearest).abs() < 1e-6, "{name}: {g:?} vs {nearest}");
            assert!((g.s - expected).abs() < 0.01, "{name}: prefer {prefer}: {} vs the scan's {expected}", g.s);
            // Every other lap holds a point as near: never nothing nearer elsewhere.
            assert!(path.nearer_elsewhere(&p, g.distance, g.s, 0.5), "{name}: at {}", g.s);
        }
        let simpson = |b: f64| {
            let n = 2 * (b * 200.0).ceil() as usize;
            let h = b / n as f64;
            (0..=n)
                .map(|i| {
                    path.speed(i as f64 * h)
                        * if i == 0 || i == n {
                            1.0
                        } else if i % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        }
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        for s in [0.3 * lap, 7.0 * lap, 17.5 * lap + 0.1, path.duration()] {
            let l = path.arc_length(s);
            assert!((l - simpson(s)).abs() < 1e-9 * l, "{name}: L({s}) = {l} vs {}", simpson(s));
            assert!((path.parameter_at_length(l) - s).abs() < 1e-9 * (1.0 + s), "{name}: {s}");
        }
    }
}
