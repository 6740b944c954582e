use dqmr::allocation::{AllocationWeights, Allocator};
use dqmr::chart::Chart;
use dqmr::control::{Command, Controller, Pid, PidGains};
use dqmr::disturbance::{Disturbance, Disturbances, SensorNoise};
use dqmr::dynamics::State;
use dqmr::path::Path;
use dqmr::reference::{Reference, TimeLaw};
use dqmr::sim::{fly, Flight, Rates, Log};
use dqmr::{Vehicle, Wrench};
use nalgebra::{Matrix3, Vector3, Vector6};

const G: f64 = 9.81;

fn hover() -> Reference {
    let text = "shape = \"segment\"\nstart = [0.0, 0.0, 0.0]\nend = [1.0, 0.0, 0.0]\nspeed = 1.0";
    Reference::new(Path::from_toml(text).unwrap(), TimeLaw::new(1e6, 1.0, 1.0, 1.0).unwrap())
}

fn pushed(c: &mut dyn Controller, v: &Vehicle, rates: &Rates, duration: f64, start: f64, len: f64, force: [f64; 3]) -> Flight {
    let mut d = Disturbances::new(vec![Disturbance::Pulse { start, duration: len, force, torque: [0.0; 3] }], SensorNoise::default(), duration, rates.physics_dt, 0).unwrap();
    fly(v, G, State::at_rest(Vector3::zeros()), c, rates, duration, &mut d)
}

struct Emulated { mass: f64, inertia: Matrix3<f64>, allocator: Allocator, gains: PidGains, reference: Reference, ip: Vector3<f64>, ir: Vector3<f64>, last: Option<(f64, bool)>, freeze: bool }

impl Emulated {
    fn new(v: &Vehicle, gains: PidGains, reference: Reference, freeze: bool) -> Self {
        Emulated { mass: v.mass(), inertia: *v.inertia(), allocator: Allocator::new(v, AllocationWeights::default()), gains, reference, ip: Vector3::zeros(), ir: Vector3::zeros(), last: None, freeze }
    }
}

impl Controller for Emulated {
    fn command(&mut self, t: f64, x: &State) -> dqmr::Result<Command> {
        let d = self.reference.motion(t);
        let q = x.attitude();
        let e_p = d.position - x.position();
        let e_v = d.velocity - x.velocity_world();
        let q_err = q.inverse() * d.attitude;
        let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
        let e_r = q_err.imag() * (2.0 * sign);
        if let Some((t_prev, saturated)) = self.last {
            if !(self.freeze && saturated) {
                let dt = t - t_prev;
                let (lp, lr) = (self.gains.position_integral_limit, self.gains.attitude_integral_limit);
                self.ip = (self.ip + e_p * dt).map(|v| v.clamp(-lp, lp));
                self.ir = (self.ir + e_r * dt).map(|v| v.clamp(-lr, lr));
            }
        }
        let [kp, ki, kd] = self.gains.position;
        let a = d.acceleration + e_p * kp + self.ip * ki + e_v * kd + Vector3::z() * G;
        let force = q.inverse_transform_vector(&(a * self.mass));
        let [kpr, kir, kdr] = self.gains.attitude;
        let omega_d = q_err * d.omega;
        let alpha = e_r * kpr + self.ir * kir + (omega_d - x.omega) * kdr + q_err * d.omega_dot;
        let j = &self.inertia;
        let torque = j * alpha + x.omega.cross(&(j * x.omega));
        let allocation = self.allocator.allocate(&Wrench { force, torque });
        self.last = Some((t, allocation.saturated));
        Ok(Command { speeds: allocation.speeds, mu: Vector6::repeat(f64::NAN), allocation, tau: t, progress: self.reference.time_law().at(t), tau_star: f64::NAN, rho: f64::NAN, chart: Chart::world() })
    }
}

fn integral(log: &Log, k: usize, m: f64, g: &PidGains) -> Vector3<f64> {
    let x = &log.states[k];
    let [kp, ki, kd] = g.position;
    (x.attitude() * log.requested[k].force / m - Vector3::z() * G + x.position() * kp + x.velocity_world() * kd) / ki
}

#[test]
fn explore() {
    let v = Vehicle::preset("neo11-tilted").unwrap();
    let g = PidGains::default();
    let rates = Rates::default();
    for f in [7.0, 8.0, 10.0, 12.0] {
        for len in [1.0, 1.5, 2.0] {
        let (start, dur) = (1.0, 10.0);
        let mut pid = Pid::new(&v, G, Default::default(), g, hover()).unwrap();
        let a = pushed(&mut pid, &v, &rates, dur, start, len, [f, 0.0, 0.0]);
        let mut same = Emulated::new(&v, g, hover(), true);
        let b = pushed(&mut same, &v, &rates, dur, start, len, [f, 0.0, 0.0]);
        let mut unf = Emulated::new(&v, g, hover(), false);
        let c = pushed(&mut unf, &v, &rates, dur, start, len, [f, 0.0, 0.0]);
        a.outcome.as_ref().unwrap(); c.outcome.as_ref().unwrap();
        let diff = a.log.states.iter().zip(&b.log.states).map(|(p, q)| (p.to_vector() - q.to_vector()).amax()).fold(0.0, f64::max);
        let rel = ((start + len) / 0.002).round() as usize;
        let stats = |fl: &Flight| {
            let l = &fl.log;
            let sat_push = (0..rel).filter(|&k| l.saturated[k]).count();
            let sat_after = (rel..l.len()).filter(|&k| l.saturated[k]).count();
            let xmax = l.states.iter().map(|s| s.position().x).fold(f64::MIN, f64::max);
            let xmin = l.states[rel..].iter().map(|s| s.position().x).fold(f64::MAX, f64::min);
            let last_sat = (0..l.len()).rev().find(|&k| l.saturated[k]).unwrap_or(0);
            format!("sat {sat_push}/{sat_after} last_sat t={:.3} xmax {xmax:.3} x@rel {:.3} I@rel {:.4} minI {:.4} overshoot {xmin:.4} end {:.2e}", l.t[last_sat], l.states[rel].position().x, integral(l, rel, v.mass(), &g).x,
               (0..l.len()).map(|k| integral(l, k, v.mass(), &g).x).fold(f64::MAX, f64::min), l.states.last().unwrap().position().x)
        };
        println!("F={f} len={len} diff {diff:e}\n  real {}\n  unfr {}", stats(&a), stats(&c));
        }
    }
}
