//! `bench_controller`: timings of a controller's step and of whole flights, for `dqmr bench`.

use crate::errors::core_error;
use crate::scenario::PyScenario;
use dqmr::dynamics::RigidBody;
use dqmr::scenario::ControllerKind;
use dqmr::Wrench;
use nalgebra::Vector3;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Median of `samples` timings of `batch` calls of `f`, in ns per call.
fn median_ns(samples: usize, batch: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..samples.max(1))
        .map(|_| {
            let start = std::time::Instant::now();
            for _ in 0..batch {
                f();
            }
            start.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Timings measured here, now, for `dqmr bench`: the baseline (one bare RK4 step of the
/// dual-quaternion rigid body), one control step of `controller` at t = 20 s of the scenario
/// (warm, 5 cm and 2° off the reference), and whole flights of the scenario. Medians in ns,
/// flights in s.
#[pyfunction]
#[pyo3(signature = (scenario, controller, samples = 15, batch = 2000, flights = 3))]
pub(crate) fn bench_controller<'py>(py: Python<'py>, scenario: &PyScenario, controller: &str, samples: usize, batch: usize, flights: usize) -> PyResult<Bound<'py, PyDict>> {
    use std::hint::black_box;
    let s = &scenario.inner;
    let kind = ControllerKind::from_name(controller).map_err(core_error)?;
    let mut ctl = s.controller(kind).map_err(core_error)?;
    let r = s.reference();
    let state_at = |t: f64| r.state_near(t, Vector3::new(0.05, -0.02, 0.01), [0.02, -0.03, 0.01]);
    for k in 0..100 {
        let t = 19.8 + 0.002 * k as f64;
        ctl.command(t, &state_at(t)).map_err(core_error)?;
    }
    let x = state_at(20.0);
    let body = RigidBody::of(s.vehicle(), s.spec().gravity);
    let wrench = Wrench { force: Vector3::new(1.0, -0.5, 34.0), torque: Vector3::new(0.02, -0.01, 0.05) };
    let (baseline, step, flight) = py.detach(|| {
        let baseline = median_ns(samples, batch, || {
            black_box(body.rk4_step(black_box(&x), 1e-3, |_| wrench));
        });
        let step = median_ns(samples, batch, || {
            black_box(ctl.command(black_box(20.0), black_box(&x)).ok());
        });
        let flight = median_ns(flights, 1, || {
            black_box(dqmr::flight::fly(s, kind).ok());
        }) * 1e-9;
        (baseline, step, flight)
    });
    let d = PyDict::new(py);
    d.set_item("baseline_rk4_ns", baseline)?;
    d.set_item("controller_step_ns", step)?;
    d.set_item("flight_s", flight)?;
    d.set_item("flown_s", s.duration())?;
    Ok(d)
}
