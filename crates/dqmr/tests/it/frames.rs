//! Disturbance frames at rotated attitudes: a pulse force acts in the world frame at the CoM, a
//! pulse torque in the body frame, wind and gusts in the world frame through rotor drag
//! `−c |w_i| v_⊥,i` at each hub (dynamics.rs). Each expected value is worked out here in the
//! world frame from Newton–Euler and the documented conventions, not read back from the code, at
//! two attitudes where a frame mix-up changes the answer by far more than the tolerance.

use dqmr::disturbance::{Disturbance, Disturbances, SensorNoise};
use dqmr::dynamics::{Environment, Multirotor, State};
use dqmr::sim::{NativePlant, Plant};
use dqmr::vehicle::RotorVector;
use dqmr::Vehicle;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

const G: f64 = 9.81;
/// RotorS Neo 11 rotor drag, N/(rad/s · m/s), and the `neo11-tilted` cant (docs/vehicles.md).
const DRAG: f64 = 2.0673e-4;
const CANT_DEG: f64 = 20.0;

fn attitudes() -> [(&'static str, UnitQuaternion<f64>); 2] {
    let deg = f64::to_radians;
    [("yaw 90°", UnitQuaternion::from_euler_angles(0.0, 0.0, deg(90.0))), ("roll 30° pitch −20° yaw 75°", UnitQuaternion::from_euler_angles(deg(30.0), deg(-20.0), deg(75.0)))]
}

fn plant() -> Multirotor {
    Multirotor::new(Vehicle::preset("neo11-tilted").unwrap(), G)
}

/// The world-frame CoM acceleration and the body angular acceleration of the model at `x`.
fn accelerations(m: &Multirotor, x: &State, speeds: &RotorVector, env: &Environment) -> (Vector3<f64>, Vector3<f64>) {
    let d = m.body.derivative(x, &m.wrench(x, speeds, env));
    let (omega_dot, v_dot) = (Vector3::new(d[8], d[9], d[10]), Vector3::new(d[11], d[12], d[13]));
    // v is the body-frame velocity, so p̈ = R (v̇ + ω × v).
    (x.attitude() * (v_dot + x.omega.cross(&x.v)), omega_dot)
}

/// What `d` alone contributes at time `t`.
fn environment(d: Disturbance, t: f64) -> Environment {
    Disturbances::new(vec![d], SensorNoise::default(), 10.0, 1e-3, 0).unwrap().environment(t)
}

fn still(q: &UnitQuaternion<f64>) -> State {
    State::from_pose(&Vector3::new(1.0, -2.0, 3.0), q, Vector3::zeros(), Vector3::zeros())
}

/// `Σ_i (I − z_i z_iᵀ)` over the six rotor axes, in the body frame, in closed form. Rotor i
/// sits on the arm at angle a_i (30°, 90°, …) with axis `z_i = cos θ e_z − σ_i sin θ t_i`, t_i
/// the arm's tangent, σ_i = ±1 alternating. The cross terms `Σ σ_i t_i` vanish and six tangents
/// 60° apart give `Σ t_i t_iᵀ = 3 (I − e_z e_zᵀ)`, so the sum is
/// `diag(6 − 3 sin²θ, 6 − 3 sin²θ, 6 sin²θ)`. With equal speeds w and no rotation the drag is
/// `−c w R D Rᵀ v_air` for the world air-relative velocity `v_air`.
fn disc_projection_sum() -> Matrix3<f64> {
    let s2 = CANT_DEG.to_radians().sin().powi(2);
    Matrix3::from_diagonal(&Vector3::new(6.0 - 3.0 * s2, 6.0 - 3.0 * s2, 6.0 * s2))
}

fn equal_speeds(w: f64) -> RotorVector {
    let mut s = RotorVector::zeros();
    s.rows_mut(0, 6).fill(w);
    s
}

#[test]
fn the_preset_is_the_one_the_closed_forms_assume() {
    let v = Vehicle::preset("neo11-tilted").unwrap();
    assert_eq!(v.n_rotors(), 6);
    for r in v.rotors() {
        assert_eq!(r.drag, DRAG);
        assert!((r.axis.z - CANT_DEG.to_radians().cos()).abs() < 1e-15);
    }
}

#[test]
fn a_pulse_force_acts_in_the_world_frame_at_the_com() {
    let m = plant();
    let f = Vector3::new(4.0, 1.0, -2.0);
    let env = environment(Disturbance::Pulse { start: 1.0, duration: 0.5, force: f.into(), torque: [0.0; 3] }, 1.2);
    assert_eq!((env.force, env.torque, env.wind), (f, Vector3::zeros(), Vector3::zeros()));
    let mass = m.vehicle.mass();
    let j = *m.vehicle.inertia();
    for (name, q) in attitudes() {
        // Rotors stopped (no thrust, no drag since |w| = 0), but spinning and moving, so the
        // body-frame terms ω × v and ω × Jω are in play.
        let x = State::from_pose(&Vector3::new(1.0, 2.0, 3.0), &q, Vector3::new(0.4, -0.3, 0.9), Vector3::new(1.0, -0.5, 0.2));
        let (a, omega_dot) = accelerations(&m, &x, &RotorVector::zeros(), &env);
        // Oracle: Newton in the world frame, p̈ = F/m − g e_z, whatever the attitude.
        let expected = f / mass - Vector3::z() * G;
        assert!((a - expected).norm() < 1e-12, "{name}: {a} against {expected}");
        // The force read as body-frame would give R F/m: 1.7 m/s² or more away here.
        assert!((q * f - f).norm() / mass > 1.0, "{name}: the attitude does not tell the frames apart");
        // At the CoM it exerts no torque: Euler's torque-free J ω̇ = −ω × Jω.
        assert!((j * omega_dot + x.omega.cross(&(j * x.omega))).norm() < 1e-13, "{name}: {omega_dot}");
    }
}

#[test]
fn a_pulse_torque_acts_in_the_body_frame() {
    let m = plant();
    let tau = Vector3::new(0.12, -0.05, 0.08);
    let env = environment(Disturbance::Pulse { start: 1.0, duration: 0.5, force: [0.0; 3], torque: tau.into() }, 1.0);
    assert_eq!((env.force, env.torque), (Vector3::zeros(), tau));
    let j = *m.vehicle.inertia();
    for (name, q) in attitudes() {
        let x = State::from_pose(&Vector3::zeros(), &q, Vector3::new(-0.6, 0.2, 1.1), Vector3::new(0.3, 0.0, -0.4));
        let (a, omega_dot) = accelerations(&m, &x, &RotorVector::zeros(), &env);
        // Oracle: Euler's equation in the body frame, J ω̇ = τ − ω × Jω (checked by multiplying
        // by J rather than inverting it).
        let rhs = tau - x.omega.cross(&(j * x.omega));
        assert!((j * omega_dot - rhs).norm() < 1e-13, "{name}: J ω̇ = {} against {rhs}", j * omega_dot);
        // A torque read as world-frame would be Rᵀτ in the body: ω̇ off by J⁻¹ (τ − Rᵀτ), over
        // 1 rad/s² here against a 1e-13 N m tolerance on J ω̇.
        let swapped = j.try_inverse().unwrap() * (tau - q.inverse() * tau);
        assert!(swapped.norm() > 1.0, "{name}: {swapped}");
        // A pure torque does not move the CoM: free fall.
        assert!((a + Vector3::z() * G).norm() < 1e-12, "{name}: {a}");
    }
}

#[test]
fn steady_wind_pushes_through_rotor_drag_in_the_world_frame() {
    let m = plant();
    let wind = Vector3::new(4.0, -3.0, 1.5);
    let env = environment(Disturbance::Wind { velocity: wind.into() }, 0.3);
    assert_eq!(env.wind, wind);
    let (w, mass) = (600.0, m.vehicle.mass());
    let speeds = equal_speeds(w);
    let d = disc_projection_sum();
    for (name, q) in attitudes() {
        let r = q.to_rotation_matrix().into_inner();
        let x = still(&q);
        let (a0, alpha0) = accelerations(&m, &x, &speeds, &Environment::default());
        let (a1, alpha1) = accelerations(&m, &x, &speeds, &env);
        // Oracle: the closed form above with v_air = −wind (vehicle at rest).
        let expected = r * d * r.transpose() * wind * (DRAG * w / mass);
        assert!((a1 - a0 - expected).norm() < 1e-12, "{name}: {} against {expected}", a1 - a0);
        // The six drag torques cancel by the same symmetry (Σ t_i = 0, Σ σ_i t_i t_iᵀ = 0).
        assert!((alpha1 - alpha0).norm() < 1e-12, "{name}: {}", alpha1 - alpha0);
        // Wind left in the world frame as if it were body-frame would give c w R D wind / m:
        // more than 1 m/s² away at both attitudes.
        let swapped = r * d * wind * (DRAG * w / mass);
        assert!((swapped - expected).norm() > 1.0, "{name}: {}", (swapped - expected).norm());
        // Only the air-relative velocity counts: flying at −wind through still air is the same.
        let flying = State { v: q.inverse() * -wind, ..x };
        let (a2, _) = accelerations(&m, &flying, &speeds, &Environment::default());
        let (a2_still, _) = accelerations(&m, &flying, &RotorVector::zeros(), &Environment::default());
        let (a0_still, _) = accelerations(&m, &x, &RotorVector::zeros(), &Environment::default());
        assert!(((a2 - a2_still) - (a0 - a0_still) - expected).norm() < 1e-12, "{name}");
    }
}

#[test]
fn rotor_drag_per_hub_on_a_spinning_moving_vehicle_in_wind() {
    // Unequal speeds, body rate, velocity and wind together. Oracle: each hub's drag worked out
    // in the world frame: hub at R r_i moving at ṗ + (R ω) × (R r_i) through air moving at the
    // wind, force −c |w_i| (v_air − ẑ_i (ẑ_i · v_air)) with ẑ_i = R z_i, torque (R r_i) × f_i.
    // Against the model's derivative minus the same state under the rotors' thrust alone.
    let m = plant();
    let v = &m.vehicle;
    let wind = Vector3::new(-2.0, 5.0, 0.7);
    let env = Environment { wind, ..Default::default() };
    let mut speeds = RotorVector::zeros();
    for (i, w) in [520.0, 610.0, 480.0, 700.0, 555.0, 640.0].into_iter().enumerate() {
        speeds[i] = w;
    }
    let thrust_only = v.wrench(&speeds.component_mul(&speeds));
    let j = *v.inertia();
    for (name, q) in attitudes() {
        let x = State::from_pose(&Vector3::new(0.5, 0.5, 2.0), &q, Vector3::new(0.8, -1.2, 2.5), Vector3::new(1.5, -0.7, 0.4));
        let (p_dot, omega_world) = (q * x.v, q * x.omega);
        let (mut force, mut torque) = (Vector3::zeros(), Vector3::zeros());
        for (i, rotor) in v.rotors().iter().enumerate() {
            let (hub, axis) = (q * rotor.position, q * rotor.axis.into_inner());
            let air = p_dot + omega_world.cross(&hub) - wind;
            let f = (air - axis * axis.dot(&air)) * (-DRAG * speeds[i]);
            force += f;
            torque += hub.cross(&f);
        }
        let d_full = m.body.derivative(&x, &m.wrench(&x, &speeds, &env));
        let d_thrust = m.body.derivative(&x, &thrust_only);
        let dv_dot = Vector3::new(d_full[11] - d_thrust[11], d_full[12] - d_thrust[12], d_full[13] - d_thrust[13]);
        let domega_dot = Vector3::new(d_full[8] - d_thrust[8], d_full[9] - d_thrust[9], d_full[10] - d_thrust[10]);
        assert!((q * dv_dot - force / v.mass()).norm() < 1e-12, "{name}: {} against {}", q * dv_dot, force / v.mass());
        assert!((j * domega_dot - q.inverse() * torque).norm() < 1e-13, "{name}: {} against {}", j * domega_dot, q.inverse() * torque);
        // Not a vanishing check: the drag here is of order newtons.
        assert!(force.norm() > 1.0 && torque.norm() > 0.05, "{name}: {force} {torque}");
    }
}

#[test]
fn a_gust_at_its_peak_is_that_wind_in_the_world_frame() {
    let m = plant();
    let peak = Vector3::new(-5.0, 2.0, 3.0);
    let gust = Disturbance::Gust { start: 2.0, duration: 0.8, peak: peak.into() };
    // peak/2 (1 − cos 2π (t − start)/duration): the whole peak mid-window, half at a quarter.
    assert!((environment(gust.clone(), 2.4).wind - peak).norm() < 1e-12);
    assert!((environment(gust.clone(), 2.2).wind - peak * 0.5).norm() < 1e-12);
    let env = environment(gust, 2.4);
    let (w, mass) = (450.0, m.vehicle.mass());
    let speeds = equal_speeds(w);
    for (name, q) in attitudes() {
        let r = q.to_rotation_matrix().into_inner();
        let x = still(&q);
        let (a0, _) = accelerations(&m, &x, &speeds, &Environment::default());
        let (a1, _) = accelerations(&m, &x, &speeds, &env);
        // Oracle: the closed-form drag of `disc_projection_sum` with the peak as the wind.
        let expected = r * disc_projection_sum() * r.transpose() * peak * (DRAG * w / mass);
        assert!((a1 - a0 - expected).norm() < 1e-12, "{name}: {} against {expected}", a1 - a0);
        assert!(expected.norm() > 0.5, "{name}: {expected}");
    }
}

#[test]
fn one_plant_step_under_a_pulse_moves_the_world_velocity_by_f_dt_over_m() {
    // End to end as the closed loop runs it: Disturbances → Environment → NativePlant (motors,
    // then RK4). Oracle: over dt = 1e-4 s the pulse adds F dt/m to the world velocity and
    // J⁻¹τ dt to the body rate, to O(dt²) (drag and the turning thrust change on the step by a
    // relative 1e-4 at most; the tolerance is 1e-3 relative, a frame swap changes either by > 50 %).
    let v = Vehicle::preset("neo11-tilted").unwrap();
    let (f, tau, dt) = (Vector3::new(4.0, 1.0, -2.0), Vector3::new(0.12, -0.05, 0.08), 1e-4);
    let mut pulse = Disturbances::new(vec![Disturbance::Pulse { start: 0.0, duration: 1.0, force: f.into(), torque: tau.into() }], SensorNoise::default(), 2.0, dt, 0).unwrap();
    let env = pulse.environment(0.0);
    let j_inv = v.inertia().try_inverse().unwrap();
    for (name, q) in attitudes() {
        let x0 = State::from_pose(&Vector3::zeros(), &q, Vector3::zeros(), q.inverse() * Vector3::new(0.5, 0.2, -0.1));
        let mut pushed = NativePlant::new(&v, G, x0);
        let mut free = pushed.clone();
        let hover = pushed.speeds();
        pushed.step(&hover, &env, false, dt).unwrap();
        free.step(&hover, &Environment::default(), false, dt).unwrap();
        let (pushed, free) = (pushed.state(), free.state());
        let dv = pushed.velocity_world() - free.velocity_world();
        let expected = f * (dt / v.mass());
        assert!((dv - expected).norm() < 1e-3 * expected.norm(), "{name}: {dv} against {expected}");
        assert!((q * expected - expected).norm() > 0.5 * expected.norm());
        let domega = pushed.omega - free.omega;
        let expected = j_inv * tau * dt;
        assert!((domega - expected).norm() < 1e-3 * expected.norm(), "{name}: {domega} against {expected}");
        assert!((j_inv * (q.inverse() * tau) * dt - expected).norm() > 0.5 * expected.norm());
    }
}
