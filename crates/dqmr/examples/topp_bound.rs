//! The catch-up bound on the paper's experiment (docs/topp.md): the vehicle at rest at the held
//! pose s = σ(9 s) at t = 16 s, for the full rotor range and the default margin, at 20° and 30°
//! cant, and the grid convergence. `cargo run --release -p dqmr --example topp_bound`.

use dqmr::scenario::Scenario;
use dqmr::topp::RotorMargin;
use std::time::Instant;

fn main() -> dqmr::Result<()> {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).expect("bundled scenario");
    let (release, held_since) = (16.0, 9.0);
    for cant in [20.0, 30.0] {
        let scenario = Scenario::from_toml(&text.replace("cant_deg = 20.0", &format!("cant_deg = {cant}")))?;
        let law = scenario.reference().time_law();
        let s = law.at(held_since).s;
        let gap = scenario.reference().path().arc_length(law.at(release).s) - scenario.reference().path().arc_length(s);
        println!("cant {cant}°: held at s = {s}, Δ at release = {gap:.3} m, schedule ends at {:.3} s", law.end_time());
        for margin in [RotorMargin::new("margin", 0.0, 1.0)?, RotorMargin::default()] {
            let (c, converged) = scenario.catch_up_bound(release, s, 0.0, Some(margin))?;
            let mvc = scenario.topp(s, 40.0, Some(margin))?.max_velocity_curve()?;
            let min_mvc = mvc.iter().copied().fold(f64::INFINITY, f64::min);
            println!(
                "  margin [{}, {}]: on schedule at t = {:.3} s ({:.3} s after release; {:.3} s converged) at s = {:.3}, ṡ = {:.3}; profile peak ṡ = {:.3}; min MVC {:.3}; schedule feasible: {}",
                margin.lo,
                margin.hi,
                c.time,
                c.time - release,
                converged,
                c.s,
                c.s_dot,
                c.profile.s_dot.iter().copied().fold(0.0, f64::max),
                min_mvc,
                c.schedule_feasible
            );
        }
    }
    let scenario = Scenario::from_toml(&text)?;
    let s = scenario.reference().time_law().at(held_since).s;
    for (n, scheme) in ["interpolation", "collocation"].into_iter().flat_map(|d| [250, 500, 1000, 2000, 4000].map(|n| (n, d))) {
        let sc = Scenario::from_toml(&format!("{text}\n[topp]\nintervals = {n}\ndiscretization = \"{scheme}\"\n"))?;
        let start = Instant::now();
        let (c, converged) = sc.catch_up_bound(release, s, 0.0, None)?;
        let elapsed = start.elapsed().as_secs_f64();
        let p = sc.topp(s, 40.0, None)?.profile(0.0, 0.0)?;
        println!(
            "{scheme}, intervals {n}: catch-up at {:.4} s (converged {:.4} s), rest-to-rest {:.4} s, {:.2} ms per converged catch-up (both grids included)",
            c.time,
            release + converged,
            p.duration,
            elapsed * 1e3
        );
    }
    drag_effect(&scenario, release, s)?;
    Ok(())
}

/// Rotor drag (left out of the constraint) put back as a known wrench: frozen along the last
/// profile (its ṡ, and rotor speeds from its wrench; the schedule's after the meeting), the
/// catch-up solved again, four times.
fn drag_effect(scenario: &Scenario, release: f64, s: f64) -> dqmr::Result<()> {
    use dqmr::dynamics::{Environment, Multirotor, State};
    use dqmr::topp::{coefficients, Topp, WrenchSet};
    use nalgebra::{Matrix6, Vector3, Vector6};
    let (v, g, path, law) = (scenario.vehicle(), scenario.spec().gravity, scenario.reference().path(), scenario.reference().time_law());
    let plant = Multirotor::new(v.clone(), g);
    let a: Matrix6<f64> = v.allocation_matrix().fixed_columns::<6>(0).into();
    let a_inv = a.try_inverse().expect("six independent rotors");
    let set = WrenchSet::new(v, scenario.topp_margin())?;
    let grid = scenario.topp(s, path.duration(), None)?.grid().to_vec();
    let base: Vec<_> = grid.iter().map(|&si| coefficients(path, v, g, si)).collect();
    let (mut c, _) = scenario.catch_up_bound(release, s, 0.0, None)?;
    let no_drag = c.time;
    let mut coeffs = base.clone();
    for _ in 0..4 {
        let tau = |si: f64| (0..200).fold((law.t0(), law.end_time()), |(lo, hi), _| if law.at(0.5 * (lo + hi)).s >= si { (lo, 0.5 * (lo + hi)) } else { (0.5 * (lo + hi), hi) }).1;
        for (i, &si) in grid.iter().enumerate() {
            let (sd, sdd) = if i + 1 < c.profile.s.len() {
                (c.profile.s_dot[i], c.profile.s_ddot[i])
            } else {
                let m = law.at(tau(si));
                (m.ds, m.dds)
            };
            let k = base[i];
            let w = k.a * sdd + k.b * sd * sd + k.c;
            let speeds = (a_inv * (w + coeffs[i].c - k.c)).map(|x| x.max(0.0).sqrt());
            let mut rv = dqmr::vehicle::RotorVector::zeros();
            rv.fixed_rows_mut::<6>(0).copy_from(&speeds);
            let jet = path.position_jet(si);
            let pose = path.pose_jet(si);
            let q = path.attitude(si);
            let omega = Vector3::from((pose.value.real.conjugate() * pose.d1.real).vector() * 2.0) * sd;
            let x = State::from_pose(&jet.value, &q, omega, q.inverse_transform_vector(&jet.d1) * sd);
            let d = plant.air_and_external(&x, &rv, &Environment::default());
            // The rotors must cancel the drag: it enters the needed wrench with a minus sign.
            coeffs[i].c = k.c - Vector6::new(d.force.x, d.force.y, d.force.z, d.torque.x, d.torque.y, d.torque.z);
        }
        c = Topp::from_coefficients(grid.clone(), &coeffs, &set, scenario.spec().topp.discretization)?.catch_up(law, release, 0.0)?;
        println!("  drag iteration: catch-up at {:.4} s", c.time);
    }
    println!("rotor drag as a frozen wrench: catch-up at {:.3} s ({:+.3} s against {:.3} s without)", c.time, c.time - no_drag, no_drag);
    Ok(())
}
