//! τ* of maneuver regulation (28) against a brute-force minimization of `‖z − z_d(τ)‖²_P` on a
//! fine grid, from states off the path: pushed, held, ahead, behind, beside a loop of the
//! spiral. The oracle shares only the reference and P's closed form (itself checked against the
//! Lyapunov equation in the crate's unit tests); the search's Newton steps, window and fallback
//! grid are what is under test.

use dqmr::allocation::AllocationOptions;
use dqmr::chart::Chart;
use dqmr::control::{lyapunov_p, Gains, Regulation, RegulationOptions};
use dqmr::dynamics::State;
use dqmr::outputs::{z_coordinates, ZVector};
use dqmr::path::Path;
use dqmr::reference::{Reference, TimeLaw};
use dqmr::Vehicle;
use nalgebra::Vector3;

/// The paper's spiral (33) and schedule: t0 = 5 s, 2 s ramp, 40 s of path.
fn paper_reference() -> Reference {
    let path = Path::from_toml(
        "shape = \"spiral\"\nr = 1.0\nkappa = 0.05\nzeta = 0.5\nduration = 40.0\n\
         [attitude]\nroll_amp_deg = 5.0\nroll_freq = 0.8\npitch_amp_deg = 5.0\npitch_freq = 0.8",
    )
    .unwrap();
    Reference::new(path, TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap())
}

fn regulation(gains: Gains) -> Regulation {
    let v = Vehicle::preset("neo11-tilted").unwrap();
    Regulation::new(&v, 9.81, AllocationOptions::default(), gains, paper_reference(), RegulationOptions::default(), None).unwrap()
}

/// argmin over `[lo, hi]` of φ(τ) = ‖z − z_d(τ)‖²_P, on a grid of 1e-5 s, and the minimum.
fn brute_force(gains: &Gains, z: &ZVector, lo: f64, hi: f64) -> (f64, f64) {
    let (reference, p) = (paper_reference(), lyapunov_p(gains));
    let phi = |tau: f64| {
        let e = z - reference.at_in(tau, &Chart::default()).z;
        p.dot(&e, &e)
    };
    let n = ((hi - lo) / 1e-5) as usize;
    (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).map(|tau| (tau, phi(tau))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap()
}

/// The schedule's state at `tau`, moved by `dp` and with its velocity scaled by `speed`.
fn off_path(tau: f64, dp: Vector3<f64>, speed: f64) -> State {
    let x = paper_reference().state(tau);
    State::from_pose(&(x.position() + dp), &x.attitude(), x.omega * speed, x.velocity_world() * speed)
}

fn outward(tau: f64) -> Vector3<f64> {
    let p = paper_reference().state(tau).position();
    Vector3::new(p.x, p.y, 0.0).normalize()
}

#[test]
fn tau_star_is_the_minimizer_of_28_from_states_off_the_path() {
    let gains = Gains::uniform(4.0, 4.0).unwrap();
    let cases = [
        ("pushed 0.2 m out", off_path(20.0, outward(20.0) * 0.2, 1.0)),
        ("held at rest", off_path(15.0, Vector3::zeros(), 0.0)),
        ("beside a loop, 0.3 m out (the next is 0.63 m out)", off_path(26.0, outward(26.0) * 0.3, 1.0)),
        ("pushed back along the path and up", off_path(30.0, Vector3::new(0.0, 0.0, 0.15), 0.6)),
    ];
    for (name, x) in cases {
        let z = z_coordinates(&x);
        // The truth is near the pose's own τ; start the search from ahead and from behind it
        // (the window is ±0.5 s, so the brute force looks at the same window).
        let (own, _) = brute_force(&gains, &z, 10.0, 35.0);
        for start in [own - 0.05, own + 0.05] {
            let (truth, phi_min) = brute_force(&gains, &z, start - 0.5, start + 0.5);
            let tau = regulation(gains).search(start, &Chart::default(), &z);
            // One control step of Newton (3 steps) from 0.05 s away lands on the minimizer; a
            // Newton step off by a factor of 2 would bounce between start and its mirror.
            assert!((tau - truth).abs() < 2e-5, "{name}, from {start}: τ* {tau} against {truth} (φ {phi_min})");
        }
        // From 0.3 s away it gets there within a few control steps at the same state.
        let mut r = regulation(gains);
        let start = own + 0.3;
        let (truth, _) = brute_force(&gains, &z, start - 0.5, start + 0.5);
        let tau = (0..5).map(|_| r.search(start, &Chart::default(), &z)).last().unwrap();
        assert!((tau - truth).abs() < 2e-5, "{name}, from {start}: τ* {tau} against {truth}");
    }
}

#[test]
fn the_weighting_p_moves_tau_star_where_position_and_velocity_disagree() {
    // Position of τ = 15.0, velocity of τ = 15.4: a P that weighs velocity errors more (k_p = 1,
    // k_d = 0.5: P[ẏ,ẏ] = 4 against P[y,y] = 2.25, where k_p = k_d = 4 gives 0.16 against 1.1)
    // pulls τ* toward 15.4. Each controller must find the minimizer of its own P, and the two
    // must differ by far more than the tolerance.
    let reference = paper_reference();
    let (at, moving) = (reference.state(15.0), reference.state(15.4));
    let x = State::from_pose(&at.position(), &at.attitude(), moving.omega, moving.velocity_world());
    let z = z_coordinates(&x);
    let mut found = Vec::new();
    for gains in [Gains::uniform(4.0, 4.0).unwrap(), Gains::uniform(1.0, 0.5).unwrap()] {
        let (truth, _) = brute_force(&gains, &z, 14.7, 15.7);
        let mut r = regulation(gains);
        let tau = (0..5).map(|_| r.search(15.2, &Chart::default(), &z)).last().unwrap();
        assert!((tau - truth).abs() < 2e-5, "{gains:?}: τ* {tau} against {truth}");
        found.push(tau);
    }
    assert!(found[1] - found[0] > 0.05, "P changes τ* only by {}", found[1] - found[0]);
}
