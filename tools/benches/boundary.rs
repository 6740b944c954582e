//! What the C ABI adds to a control step: each controller called directly in Rust (the
//! baseline, in this process) and through `dqmr_controller_command`, from the same state as
//! crates/dqmr/benches/core.rs's `controller` group (t = 20 s of the paper's flight, 5 cm and 2°
//! off the reference, τ* warm). `make bench` prints the medians.

use criterion::{criterion_group, criterion_main, Criterion};
use dqmr::dynamics::State;
use dqmr::scenario::{ControllerKind, Scenario};
use dqmr_ffi::{dqmr_controller_command, dqmr_controller_free, dqmr_controller_new, DqmrCommand, DqmrState, DqmrStatus};
use nalgebra::Vector3;
use std::ffi::CString;
use std::hint::black_box;

/// `x` as the C ABI takes it.
fn c_state(x: &State) -> DqmrState {
    let q = x.attitude();
    DqmrState { position: x.position().into(), attitude: [q.w, q.i, q.j, q.k], velocity: x.v.into(), angular_velocity: x.omega.into() }
}

fn boundary(c: &mut Criterion) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml")).unwrap();
    let s = Scenario::from_toml(&text).unwrap();
    let text = CString::new(text).unwrap();
    let state_at = |t: f64| s.reference().state_near(t, Vector3::new(0.05, -0.02, 0.01), [0.02, -0.03, 0.01]);
    let mut g = c.benchmark_group("c_abi");
    for kind in [ControllerKind::Tracking, ControllerKind::Recovery, ControllerKind::RecoveryOptimal] {
        let mut rust = s.controller(kind).unwrap();
        let name = CString::new(kind.name()).unwrap();
        let mut ffi = std::ptr::null_mut();
        assert_eq!(unsafe { dqmr_controller_new(text.as_ptr(), name.as_ptr(), &mut ffi) }, DqmrStatus::Ok);
        let mut cmd = DqmrCommand::default();
        for k in 0..100 {
            let t = 19.8 + 0.002 * k as f64;
            let x = state_at(t);
            rust.command(t, &x).unwrap();
            assert_eq!(unsafe { dqmr_controller_command(ffi, t, &c_state(&x), &mut cmd) }, DqmrStatus::Ok);
        }
        let x = state_at(20.0);
        let c_x = c_state(&x);
        g.bench_function(format!("rust_{}", kind.name()), |b| b.iter(|| rust.command(black_box(20.0), black_box(&x))));
        g.bench_function(format!("c_{}", kind.name()), |b| b.iter(|| unsafe { dqmr_controller_command(ffi, black_box(20.0), black_box(&c_x), &mut cmd) }));
        unsafe { dqmr_controller_free(ffi) };
    }
    g.finish();
}

criterion_group!(benches, boundary);
criterion_main!(benches);
