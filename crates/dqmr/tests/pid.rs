use dqmr::allocation::{AllocationWeights, Allocator};
use dqmr::chart::Chart;
use dqmr::control::{Command, Controller, Pid, PidGains};
use dqmr::disturbance::{Disturbance, Disturbances, SensorNoise};
use dqmr::dynamics::State;
use dqmr::path::Path;
use dqmr::reference::{Reference, TimeLaw};
use dqmr::sim::{fly, Flight, Log, Rates};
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

struct Emulated {
    mass: f64,
    inertia: Matrix3<f64>,
    allocator: Allocator,
    gains: PidGains,
    reference: Reference,
    ip: Vector3<f64>,
    ir: Vector3<f64>,
    last: Option<(f64, bool)>,
    freeze: bool,
}

impl Emulated {
    fn new(v: &Vehicle, gains: PidGains, reference: Reference, freeze: bool) -> Self {
        Emulated {
            mass: v.mass(),
            inertia: *v.inertia(),
            allocator: Allocator::new(v, AllocationWeights::default()),
            gains,
            reference,
            ip: Vector3::zeros(),
            ir: Vector3::zeros(),
            last: None,
            freeze,
        }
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
        Ok(Command {
            speeds: allocation.speeds,
            mu: Vector6::repeat(f64::NAN),
            allocation,
            tau: t,
            progress: self.reference.time_law().at(t),
            tau_star: f64::NAN,
            rho: f64::NAN,
            chart: Chart::world(),
        })
    }
}

fn integral(log: &Log, k: usize, m: f64, g: &PidGains) -> Vector3<f64> {
    let x = &log.states[k];
    let [kp, ki, kd] = g.position;
    (x.attitude() * log.requested[k].force / m - Vector3::z() * G + x.position() * kp + x.velocity_world() * kd) / ki
}


fn integral_r(log: &Log, k: usize, v: &Vehicle, g: &PidGains) -> Vector3<f64> {
    let x = &log.states[k];
    let [kp, ki, kd] = g.attitude;
    let q_err = x.attitude().inverse();
    let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
    let e_r = q_err.imag() * (2.0 * sign);
    let j = v.inertia();
    let tau = log.requested[k].torque - x.omega.cross(&(j * x.omega));
    (j.try_inverse().unwrap() * tau - e_r * kp + x.omega * kd) / ki
}

#[test]
fn explore() {
    let v = Vehicle::preset("neo11-tilted").unwrap();
    let g = PidGains::default();
    let rates = Rates::default();
    let (f, start, len, dur) = (8.0, 1.0, 1.0, 10.0);
    let mut pid = Pid::new(&v, G, Default::default(), g, hover()).unwrap();
    let a = pushed(&mut pid, &v, &rates, dur, start, len, [f, 0.0, 0.0]);
    let l = &a.log;
    let sats: Vec<usize> = (0..l.len()).filter(|&k| l.saturated[k]).collect();
    println!("sat steps {:?}", sats.iter().map(|&k| l.t[k]).collect::<Vec<_>>());
    let rel = 1000;
    let withheld: f64 = (1..=rel).filter(|&k| l.saturated[k-1]).map(|k| -l.states[k].position().x * 0.002).sum();
    println!("withheld {withheld} I@rel {:?} Ir@rel {:?}", integral(l, rel, v.mass(), &g), integral_r(l, rel, &v, &g));
    let onset = sats[0];
    println!("I onset {:?} before {:?}", integral(l, onset, v.mass(), &g), integral(l, onset-1, v.mass(), &g));
    let maxr = (0..l.len()).map(|k| integral_r(l, k, &v, &g).amax()).fold(0.0, f64::max);
    println!("max Ir {maxr}");
    // torque
    for tq in [0.02, 0.05, 0.1] {
        let mut pid = Pid::new(&v, G, Default::default(), g, hover()).unwrap();
        let mut d = Disturbances::new(vec![Disturbance::Pulse { start: 0.0, duration: 30.0, force: [0.0;3], torque: [tq, 0.0, 0.0] }], SensorNoise::default(), 30.0, rates.physics_dt, 0).unwrap();
        let b = fly(&v, G, State::at_rest(Vector3::zeros()), &mut pid, &rates, 30.0, &mut d);
        let l = &b.log; let k = l.len()-1;
        let x = l.states[k];
        let qe = x.attitude().inverse();
        println!("tq {tq} sat {} pos {:?} e_r {:?} Ir {:?} expected e_r {}", l.saturated.iter().filter(|s| **s).count(), x.position(), qe.imag()*2.0, integral_r(l, k, &v, &g), (-tq/0.0609 + 2.0*0.2)/16.0);
    }
}
