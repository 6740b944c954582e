//! Per-step costs of the core. The baseline is a bare RK4 step of the dual-quaternion rigid
//! body under a constant wrench (DESIGN §10: about 0.12 µs on these machines); `make bench`
//! prints every median with its ratio to it.

use criterion::{criterion_group, criterion_main, Criterion};
use dqmr::allocation::{AllocationWeights, Allocator};
use dqmr::control::{Controller, Gains, PoseHold};
use dqmr::dynamics::{Environment, Multirotor, RigidBody, State};
use dqmr::{linearize, Vehicle, Wrench};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use std::hint::black_box;

fn flying_state() -> State {
    State::from_pose(
        &Vector3::new(0.4, -0.2, 1.0),
        &UnitQuaternion::from_euler_angles(0.08, -0.05, 0.6),
        Vector3::new(0.2, -0.1, 0.3),
        Vector3::new(0.5, 0.2, -0.1),
    )
}

fn benches(c: &mut Criterion) {
    let vehicle = Vehicle::preset("neo11-tilted").unwrap();
    let body = RigidBody::of(&vehicle, 9.81);
    let plant = Multirotor::new(vehicle.clone(), 9.81);
    let x = flying_state();
    let hover = vehicle.hover_speeds().unwrap();
    let wrench = Wrench { force: Vector3::new(1.0, -0.5, 34.0), torque: Vector3::new(0.02, -0.01, 0.05) };
    let env = Environment { wind: Vector3::new(2.0, 0.0, 0.0), ..Default::default() };
    let mu = Vector6::new(0.01, -0.02, 0.03, 0.1, -0.05, 0.02);
    let alloc = Allocator::new(&vehicle, AllocationWeights::default());
    let mut saturating = vehicle.hover_wrench(9.81);
    saturating.force.x = 12.0; // beyond the 9.7 N of lateral force the 20° cant gives at hover

    let mut g = c.benchmark_group("step");
    g.bench_function("baseline_rigid_body_rk4", |b| b.iter(|| body.rk4_step(black_box(&x), 1e-3, |_| wrench)));
    g.bench_function("plant_rk4_rotors_drag_wind", |b| b.iter(|| plant.step(black_box(&x), black_box(&hover), &env, 1e-3)));
    g.bench_function("linearize_e_einv_d", |b| b.iter(|| linearize::linearize(&body, black_box(&x))));
    g.bench_function("linearizing_input", |b| b.iter(|| linearize::linearizing_input(&body, black_box(&x), black_box(&mu))));
    g.bench_function("allocation_unsaturated", |b| b.iter(|| alloc.allocate(black_box(&wrench))));
    g.bench_function("allocation_saturated", |b| b.iter(|| alloc.allocate(black_box(&saturating))));
    let mut hold = PoseHold::new(&vehicle, 9.81, Gains::uniform(4.0, 4.0).unwrap(), &Vector3::zeros(), &UnitQuaternion::identity()).unwrap();
    g.bench_function("pose_hold_control_step", |b| b.iter(|| hold.command(0.0, black_box(&x))));
    g.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
