//! What happens to the vehicle besides its controller: the forced stop of the paper's experiment,
//! wind, gusts, turbulence, force and torque pulses, and sensor noise, which reaches the
//! controller as it is or through the [`crate::estimator`]. All random draws come from one
//! seeded ChaCha8 stream, so a scenario and its seed give the same flight everywhere.

use crate::dq;
use crate::dynamics::{Environment, State};
use crate::error::{finite, non_negative, positive, Error, Result};
use crate::estimator::{Estimator, EstimatorSpec};
use nalgebra::{Matrix2, Matrix4, UnitQuaternion, Vector2, Vector3, Vector4};
use rand::rngs::ChaCha8Rng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// One disturbance, as written in a scenario's `[[disturbances]]` list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Disturbance {
    /// The vehicle is held still (pose frozen, twist zero) over `[start, start + duration)`,
    /// its controller running; then released: the paper's forced stop.
    Hold {
        /// When the hold begins (inside the flight).
        #[schemars(extend("unit" = "s", "minimum" = 0.0))]
        start: f64,
        /// How long it lasts (ending inside the flight).
        #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
        duration: f64,
    },
    /// Constant wind, acting through rotor drag.
    Wind {
        /// Wind velocity, world frame.
        #[schemars(extend("unit" = "m/s"))]
        velocity: [f64; 3],
    },
    /// A `1 − cos` gust: `peak/2 (1 − cos(2π (t − start)/duration))` over the window.
    Gust {
        /// When the gust begins.
        #[schemars(extend("unit" = "s", "minimum" = 0.0))]
        start: f64,
        /// How long it lasts.
        #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
        duration: f64,
        /// Peak wind, world frame.
        #[schemars(extend("unit" = "m/s"))]
        peak: [f64; 3],
    },
    /// Dryden turbulence (MIL-F-8785C forms) on the world axes.
    Turbulence {
        /// Intensity, RMS per axis.
        #[schemars(extend("unit" = "m/s", "minimum" = 0.0))]
        sigma: f64,
        /// Scale length L.
        #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
        length: f64,
        /// Reference airspeed V, which sets the time scale L/V.
        #[schemars(extend("unit" = "m/s", "exclusiveMinimum" = 0.0))]
        airspeed: f64,
    },
    /// A force (world frame, at the centre of mass) and a torque (body frame) over a window.
    Pulse {
        /// When the pulse begins.
        #[schemars(extend("unit" = "s", "minimum" = 0.0))]
        start: f64,
        /// How long it lasts.
        #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
        duration: f64,
        /// Force, world frame.
        #[serde(default)]
        #[schemars(extend("unit" = "N"))]
        force: [f64; 3],
        /// Torque, body frame.
        #[serde(default)]
        #[schemars(extend("unit" = "N m"))]
        torque: [f64; 3],
    },
}

/// Gaussian noise on the controller's state estimate (zero: exact state).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// Position, standard deviation per axis.
    #[schemars(extend("unit" = "m", "minimum" = 0.0))]
    pub position: f64,
    /// Attitude, standard deviation per axis of a small rotation.
    #[schemars(extend("unit" = "rad", "minimum" = 0.0))]
    pub attitude: f64,
    /// World velocity, standard deviation per axis.
    #[schemars(extend("unit" = "m/s", "minimum" = 0.0))]
    pub velocity: f64,
    /// Body rate, standard deviation per axis.
    #[schemars(extend("unit" = "rad/s", "minimum" = 0.0))]
    pub rate: f64,
}

impl Disturbance {
    /// Checks the numbers, naming the field as `disturbances[i].…`.
    pub fn validate(&self, i: usize, flight_duration: f64) -> Result<()> {
        let f = |name: &str| format!("disturbances[{i}].{name}");
        let window = |start: f64, duration: f64| -> Result<()> {
            non_negative(&f("start"), start)?;
            positive(&f("duration"), duration)?;
            if start >= flight_duration {
                return Err(Error::field(f("start"), start, format!("a time inside the flight (duration {flight_duration} s)")));
            }
            Ok(())
        };
        match self {
            Disturbance::Hold { start, duration } => {
                window(*start, *duration)?;
                if start + duration > flight_duration {
                    return Err(Error::field(f("duration"), duration, format!("a hold that ends inside the flight (start {start} s + duration <= {flight_duration} s)")));
                }
                Ok(())
            }
            Disturbance::Wind { velocity } => finite(&f("velocity"), velocity),
            Disturbance::Gust { start, duration, peak } => {
                window(*start, *duration)?;
                finite(&f("peak"), peak)
            }
            Disturbance::Turbulence { sigma, length, airspeed } => {
                non_negative(&f("sigma"), *sigma)?;
                positive(&f("length"), *length)?;
                positive(&f("airspeed"), *airspeed).map(|_| ())
            }
            Disturbance::Pulse { start, duration, force, torque } => {
                window(*start, *duration)?;
                finite(&f("force"), force)?;
                finite(&f("torque"), torque)
            }
        }
    }
}

/// A Dryden shaping filter for one axis, discretized exactly for a fixed step: the state
/// transition by the matrix exponential, the noise covariance by Van Loan's method.
#[derive(Clone, Debug)]
struct ShapingFilter {
    phi: Matrix2<f64>,
    /// Cholesky factor of the per-step noise covariance.
    noise: Matrix2<f64>,
    c: Vector2<f64>,
    x: Vector2<f64>,
}

/// Cholesky factor of a 2×2 covariance that may be singular (the longitudinal filter uses one
/// of its two states only).
fn factor(p: &Matrix2<f64>) -> Matrix2<f64> {
    let p = (p + p.transpose()) * 0.5;
    p.cholesky().map(|c| c.l()).unwrap_or_else(|| Matrix2::from_diagonal(&p.diagonal().map(|v| v.max(0.0).sqrt())))
}

impl ShapingFilter {
    /// Longitudinal: `σ √(2T) / (1 + T s)`; lateral and vertical: `σ √T (1 + √3 T s)/(1 + T s)²`;
    /// T = L/V, driven by unit white noise, so the output variance is σ². The state starts in
    /// its stationary distribution.
    fn new(lateral: bool, sigma: f64, t: f64, dt: f64, rng: &mut ChaCha8Rng) -> Self {
        let (a, b, c) = if lateral {
            (Matrix2::new(0.0, 1.0, -1.0 / (t * t), -2.0 / t), Vector2::new(0.0, 1.0), Vector2::new(1.0, 3f64.sqrt() * t) * (sigma * t.sqrt() / (t * t)))
        } else {
            (Matrix2::new(-1.0 / t, 0.0, 0.0, -1.0 / t), Vector2::new(1.0, 0.0), Vector2::new(sigma * (2.0 * t).sqrt() / t, 0.0))
        };
        // Van Loan: exp([[−A, BBᵀ], [0, Aᵀ]] dt) = [[·, Φ⁻¹Q], [0, Φᵀ]].
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-a * dt));
        m.fixed_view_mut::<2, 2>(0, 2).copy_from(&(b * b.transpose() * dt));
        m.fixed_view_mut::<2, 2>(2, 2).copy_from(&(a.transpose() * dt));
        let e = m.exp();
        let phi: Matrix2<f64> = e.fixed_view::<2, 2>(2, 2).transpose();
        let q: Matrix2<f64> = phi * e.fixed_view::<2, 2>(0, 2);
        let x = factor(&stationary_covariance(&a, &b)) * normal2(rng);
        ShapingFilter { phi, noise: factor(&q), c, x }
    }

    fn step(&mut self, rng: &mut ChaCha8Rng) -> f64 {
        let out = self.c.dot(&self.x);
        self.x = self.phi * self.x + self.noise * normal2(rng);
        out
    }
}

/// The stationary covariance P of `ẋ = A x + B w` (unit white noise), from the continuous
/// Lyapunov equation `A P + P Aᵀ + B Bᵀ = 0` as one 4×4 solve; the sampled filter has the same.
/// (Summing `Φᵏ Q Φᵀᵏ` instead takes T/dt terms: 10⁸ for a 1000 m scale at 0.01 m/s.)
fn stationary_covariance(a: &Matrix2<f64>, b: &Vector2<f64>) -> Matrix2<f64> {
    let i = Matrix2::identity();
    let k: Matrix4<f64> = i.kronecker(a) + a.kronecker(&i);
    let bb = b * b.transpose();
    let vec_p = k.lu().solve(&-Vector4::new(bb[(0, 0)], bb[(1, 0)], bb[(0, 1)], bb[(1, 1)])).unwrap_or_else(Vector4::zeros);
    Matrix2::new(vec_p[0], vec_p[2], vec_p[1], vec_p[3])
}

fn normal2(rng: &mut ChaCha8Rng) -> Vector2<f64> {
    Vector2::new(StandardNormal.sample(rng), StandardNormal.sample(rng))
}

fn normal3(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(StandardNormal.sample(rng), StandardNormal.sample(rng), StandardNormal.sample(rng))
}

impl Disturbance {
    /// The window `[start, start + duration)` it acts over, if it has one.
    fn window(&self) -> Option<(f64, f64)> {
        match self {
            Disturbance::Hold { start, duration } | Disturbance::Gust { start, duration, .. } | Disturbance::Pulse { start, duration, .. } => Some((*start, *duration)),
            Disturbance::Wind { .. } | Disturbance::Turbulence { .. } => None,
        }
    }
}

/// The time up to which the lists `a` and `b` (under one seed, sensor noise and physics step)
/// act the same on a flight, s: infinite for equal lists; where entries differ, the first start
/// of either, except that two holds from the same start agree until the shorter one ends. Lists
/// that differ otherwise (in length, wind, turbulence) agree nowhere: 0.
///
/// ```
/// use dqmr::disturbance::{shared_until, Disturbance};
/// let hold = |duration| Disturbance::Hold { start: 9.0, duration };
/// let gust = |start| Disturbance::Gust { start, duration: 2.0, peak: [3.0, 0.0, 0.0] };
/// assert_eq!(shared_until(&[hold(7.0), gust(30.0)], &[hold(3.0), gust(20.0)]), 12.0);
/// assert_eq!(shared_until(&[hold(7.0)], &[hold(7.0)]), f64::INFINITY);
/// assert_eq!(shared_until(&[hold(7.0)], &[]), 0.0);
/// ```
pub fn shared_until(a: &[Disturbance], b: &[Disturbance]) -> f64 {
    if a.len() != b.len() {
        return 0.0;
    }
    a.iter()
        .zip(b)
        .map(|(x, y)| match (x, y) {
            _ if x == y => f64::INFINITY,
            (Disturbance::Hold { start: s, duration: d }, Disturbance::Hold { start: s2, duration: d2 }) if s == s2 => s + d.min(*d2),
            _ => match (x.window(), y.window()) {
                (Some((s, _)), Some((s2, _))) => s.min(s2),
                _ => 0.0,
            },
        })
        .fold(f64::INFINITY, f64::min)
}

/// The windows `(start, end)` of the disturbances of `list` that can set the vehicle back on its
/// schedule, holds, pulses and gusts: the last to end is the release the recovery is timed from
/// (steady wind and turbulence do not end).
pub fn setback_windows(list: &[Disturbance]) -> Vec<(f64, f64)> {
    list.iter().filter_map(Disturbance::window).map(|(start, duration)| (start, start + duration)).collect()
}

/// The hold windows `(start, end)` of `list`.
pub fn hold_windows(list: &[Disturbance]) -> Vec<(f64, f64)> {
    list.iter()
        .filter_map(|d| match d {
            Disturbance::Hold { start, duration } => Some((*start, start + duration)),
            _ => None,
        })
        .collect()
}

/// Runtime state of a scenario's disturbances, stepped once per physics step of `dt`, and of its
/// sensors, measured once per control step.
#[derive(Debug)]
pub struct Disturbances {
    list: Vec<Disturbance>,
    noise: SensorNoise,
    rng: ChaCha8Rng,
    turbulence: Vec<[ShapingFilter; 3]>,
    estimator: Option<Estimator>,
}

impl Clone for Disturbances {
    fn clone(&self) -> Self {
        Disturbances { list: self.list.clone(), noise: self.noise, rng: fork(&self.rng), turbulence: self.turbulence.clone(), estimator: self.estimator.clone() }
    }
}

/// The random stream from where `rng` is. ChaCha8Rng is not `Clone` (a copied key stream is a
/// hazard in cryptography); a batch's flights fork their disturbances where they part.
fn fork(rng: &ChaCha8Rng) -> ChaCha8Rng {
    ChaCha8Rng::deserialize_state(&rng.serialize_state())
}

impl Disturbances {
    /// Validated disturbances for a flight of `duration` s with physics step `dt` and `seed`.
    pub fn new(list: Vec<Disturbance>, noise: SensorNoise, duration: f64, dt: f64, seed: u64) -> Result<Self> {
        for (i, d) in list.iter().enumerate() {
            d.validate(i, duration)?;
        }
        for (name, v) in [("position", noise.position), ("attitude", noise.attitude), ("velocity", noise.velocity), ("rate", noise.rate)] {
            non_negative(&format!("sensor_noise.{name}"), v)?;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let turbulence = list
            .iter()
            .filter_map(|d| match d {
                Disturbance::Turbulence { sigma, length, airspeed } => Some((*sigma, length / airspeed)),
                _ => None,
            })
            .map(|(sigma, t)| [false, true, true].map(|lateral| ShapingFilter::new(lateral, sigma, t, dt, &mut rng)))
            .collect();
        Ok(Disturbances { list, noise, rng, turbulence, estimator: None })
    }

    /// These disturbances with the sensors' measurements filtered by the estimator of `spec`
    /// before the controller sees them, updated every `control_dt` s ([`measure`](Self::measure)
    /// once per control step).
    pub fn with_estimator(self, spec: &EstimatorSpec, control_dt: f64) -> Result<Self> {
        let n = self.noise;
        let estimator = Estimator::new(spec, [n.position, n.velocity], [n.attitude, n.rate], control_dt)?;
        Ok(Disturbances { estimator: Some(estimator), ..self })
    }

    /// No disturbance at all.
    pub fn none() -> Self {
        Disturbances { list: Vec::new(), noise: SensorNoise::default(), rng: ChaCha8Rng::seed_from_u64(0), turbulence: Vec::new(), estimator: None }
    }

    /// `other`'s list and noise carried on from where these disturbances are: their random
    /// stream, turbulence filters and estimator, for a flight continued as another that they act
    /// the same on so far ([`shared_until`]).
    pub(crate) fn continued_as(&self, other: Disturbances) -> Disturbances {
        Disturbances { rng: fork(&self.rng), turbulence: self.turbulence.clone(), estimator: self.estimator.clone(), ..other }
    }

    /// Whether the vehicle is held at time `t`.
    pub fn held(&self, t: f64) -> bool {
        self.list.iter().any(|d| matches!(d, Disturbance::Hold { start, duration } if t >= *start && t < start + duration))
    }

    /// Wind, force and torque acting over the physics step starting at `t` (advances the
    /// turbulence by one step).
    pub fn environment(&mut self, t: f64) -> Environment {
        let mut env = Environment::default();
        for d in &self.list {
            match d {
                Disturbance::Wind { velocity } => env.wind += Vector3::from(*velocity),
                Disturbance::Gust { start, duration, peak } if t >= *start && t < start + duration => {
                    let phase = std::f64::consts::TAU * (t - start) / duration;
                    env.wind += Vector3::from(*peak) * (0.5 * (1.0 - phase.cos()));
                }
                Disturbance::Pulse { start, duration, force, torque } if t >= *start && t < start + duration => {
                    env.force += Vector3::from(*force);
                    env.torque += Vector3::from(*torque);
                }
                _ => {}
            }
        }
        for axes in &mut self.turbulence {
            env.wind += Vector3::new(axes[0].step(&mut self.rng), axes[1].step(&mut self.rng), axes[2].step(&mut self.rng));
        }
        env
    }

    /// The state the controller gets: as the sensors report it, through the estimator if there
    /// is one.
    pub fn measure(&mut self, x: &State) -> State {
        let z = self.sensed(x);
        match &mut self.estimator {
            Some(e) => e.update(&z),
            None => z,
        }
    }

    /// The state as the sensors report it.
    fn sensed(&mut self, x: &State) -> State {
        let n = self.noise;
        if n == SensorNoise::default() {
            return *x;
        }
        let q = x.attitude();
        let p = x.position() + normal3(&mut self.rng) * n.position;
        let q_meas = q * UnitQuaternion::from_scaled_axis(normal3(&mut self.rng) * n.attitude);
        let v_world = x.velocity_world() + normal3(&mut self.rng) * n.velocity;
        let omega = x.omega + normal3(&mut self.rng) * n.rate;
        State { pose: dq::renormalize(&dq::from_pose(&p, &q_meas)), omega, v: q_meas.inverse_transform_vector(&v_world) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dryden_has_the_asked_variance_and_time_scale() {
        let (sigma, length, airspeed, dt) = (1.5, 20.0, 4.0, 0.01);
        let mut d = Disturbances::new(vec![Disturbance::Turbulence { sigma, length, airspeed }], SensorNoise::default(), 1e9, dt, 7).unwrap();
        let n = 400_000;
        let w: Vec<Vector3<f64>> = (0..n).map(|k| d.environment(k as f64 * dt).wind).collect();
        let t = length / airspeed;
        for axis in 0..3 {
            let var = w.iter().map(|v| v[axis] * v[axis]).sum::<f64>() / n as f64;
            // 4000 s of a process with a 5 s time scale: about 400 independent samples.
            assert!((var / (sigma * sigma) - 1.0).abs() < 0.15, "axis {axis}: variance {var}");
        }
        // Longitudinal autocorrelation at lag T is e⁻¹ for the first-order form.
        let lag = (t / dt) as usize;
        let r = (0..n - lag).map(|k| w[k].x * w[k + lag].x).sum::<f64>() / ((n - lag) as f64 * sigma * sigma);
        assert!((r - (-1f64).exp()).abs() < 0.1, "autocorrelation {r}");
        // Lateral: R(τ) = σ² (1 − τ/(2T)) e^{−τ/T}, so R(T) = e⁻¹/2.
        let r = (0..n - lag).map(|k| w[k].y * w[k + lag].y).sum::<f64>() / ((n - lag) as f64 * sigma * sigma);
        assert!((r - 0.5 * (-1f64).exp()).abs() < 0.1, "lateral autocorrelation {r}");
    }

    #[test]
    fn dryden_starts_stationary_at_any_time_scale() {
        // The stationary covariance from the Lyapunov solve against the discrete sum it replaced
        // (Σ Φᵏ Q Φᵀᵏ, summable where T/dt is small), and the output variance cᵀPc = σ² of the
        // Dryden forms, up to T/dt = 10⁸ (1000 m at 0.01 m/s), which must also build at once.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (t, dt) in [(0.5, 0.01), (5.0, 0.01), (1e5, 1e-3)] {
            for lateral in [false, true] {
                let f = ShapingFilter::new(lateral, 2.0, t, dt, &mut rng);
                let (a, b) = if lateral {
                    (Matrix2::new(0.0, 1.0, -1.0 / (t * t), -2.0 / t), Vector2::new(0.0, 1.0))
                } else {
                    (Matrix2::new(-1.0 / t, 0.0, 0.0, -1.0 / t), Vector2::new(1.0, 0.0))
                };
                let p = stationary_covariance(&a, &b);
                assert!((f.c.dot(&(p * f.c)) / 4.0 - 1.0).abs() < 1e-9, "T = {t}, lateral {lateral}");
                if t / dt < 1e4 {
                    let q = f.noise * f.noise.transpose();
                    let (mut sum, mut term) = (q, q);
                    for _ in 0..200_000 {
                        term = f.phi * term * f.phi.transpose();
                        sum += term;
                    }
                    assert!((sum - p).norm() < 1e-6 * p.norm(), "T = {t}: {sum} against {p}");
                }
            }
        }
    }

    #[test]
    fn same_seed_same_turbulence() {
        let make = |seed| Disturbances::new(vec![Disturbance::Turbulence { sigma: 1.0, length: 10.0, airspeed: 2.0 }], SensorNoise::default(), 10.0, 1e-3, seed).unwrap();
        let (mut a, mut b, mut c) = (make(3), make(3), make(4));
        let wa: Vec<_> = (0..100).map(|k| a.environment(k as f64 * 1e-3).wind).collect();
        let wb: Vec<_> = (0..100).map(|k| b.environment(k as f64 * 1e-3).wind).collect();
        let wc: Vec<_> = (0..100).map(|k| c.environment(k as f64 * 1e-3).wind).collect();
        assert_eq!(wa, wb);
        assert_ne!(wa, wc);
    }

    #[test]
    fn gusts_pulses_and_holds_act_in_their_windows() {
        let list = vec![
            Disturbance::Gust { start: 1.0, duration: 2.0, peak: [4.0, 0.0, 0.0] },
            Disturbance::Pulse { start: 5.0, duration: 0.5, force: [0.0, 3.0, 0.0], torque: [0.0, 0.0, 0.1] },
            Disturbance::Hold { start: 6.0, duration: 1.0 },
        ];
        let mut d = Disturbances::new(list.clone(), SensorNoise::default(), 10.0, 1e-3, 0).unwrap();
        assert_eq!(d.environment(0.5).wind, Vector3::zeros());
        assert!((d.environment(2.0).wind.x - 4.0).abs() < 1e-12); // the peak, mid-gust
        assert!((d.environment(1.5).wind.x - 2.0).abs() < 1e-12);
        assert_eq!(d.environment(5.2).force, Vector3::new(0.0, 3.0, 0.0));
        assert_eq!(d.environment(5.6).force, Vector3::zeros());
        assert!(!d.held(5.99) && d.held(6.0) && d.held(6.99) && !d.held(7.0));
        assert_eq!(hold_windows(&list), vec![(6.0, 7.0)]);
    }

    #[test]
    fn bad_disturbances_are_refused() {
        let err = |d: Disturbance| Disturbances::new(vec![d], SensorNoise::default(), 30.0, 1e-3, 0).unwrap_err().to_string();
        assert!(err(Disturbance::Hold { start: 25.0, duration: 7.0 }).contains("disturbances[0].duration = 7"));
        assert!(err(Disturbance::Hold { start: 40.0, duration: 1.0 }).contains("disturbances[0].start = 40"));
        assert!(err(Disturbance::Gust { start: 1.0, duration: 0.0, peak: [1.0, 0.0, 0.0] }).contains("disturbances[0].duration = 0"));
        assert!(err(Disturbance::Wind { velocity: [f64::NAN, 0.0, 0.0] }).contains("disturbances[0].velocity"));
        assert!(err(Disturbance::Turbulence { sigma: 1.0, length: -2.0, airspeed: 1.0 }).contains("disturbances[0].length = -2"));
        let noise = SensorNoise { position: -0.1, ..Default::default() };
        assert!(Disturbances::new(vec![], noise, 30.0, 1e-3, 0).unwrap_err().to_string().contains("sensor_noise.position"));
    }
}
