//! Path geometries. Each writes its position `α(s)` once, generic over the scalar, so that
//! evaluating it on num-dual's `Dual3` gives the first three derivatives exactly (and nesting a
//! `Dual` inside gives the fourth, which tangent-following yaw needs).
//!
//! The parameter `s` is in seconds of nominal flight for every shape: the nominal trajectory is
//! `α(s)` with `s = t − t0` once the time law's ramp is over (speed factor 1).

use super::Scalar;
use crate::error::{finite, positive, Error, Result};
use serde::{Deserialize, Serialize};

/// Eq. (33): the outward spiral `r (1 + κ s) [cos(ζ s + θ_in), sin(ζ s + θ_in)] + p0`, z = z0.
/// `p0` is the spiral's centre (the paper's text calls it the start, which it is not).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spiral {
    /// Initial radius r, m.
    pub r: f64,
    /// Spiral rate κ, 1/s.
    pub kappa: f64,
    /// Angular rate ζ, rad/s (negative: clockwise).
    pub zeta: f64,
    /// Initial angle θ_in, rad.
    pub theta_in: f64,
    /// Centre p0, m.
    pub center: [f64; 3],
}

/// A horizontal circle, or a helix when `climb != 0`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Radius, m.
    pub radius: f64,
    /// Angular rate, rad/s.
    pub zeta: f64,
    /// Angle at s = 0, rad.
    pub phase: f64,
    /// Centre, m.
    pub center: [f64; 3],
    /// Vertical speed, m/s (0: circle).
    pub climb: f64,
}

/// Lemniscate of Gerono, a figure eight: `a [sin ζs, sin ζs cos ζs]` about the centre.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lemniscate {
    /// Half width along x, m.
    pub a: f64,
    /// Angular rate, rad/s (one eight takes 2π/ζ).
    pub zeta: f64,
    /// Centre, m.
    pub center: [f64; 3],
}

/// A straight segment flown at constant speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Start, m.
    pub start: [f64; 3],
    /// End, m.
    pub end: [f64; 3],
    /// Speed, m/s.
    pub speed: f64,
}

/// A C² cubic spline through timed waypoints (natural end conditions: zero second derivative
/// at both ends, so the path starts and ends with a non-zero tangent), with yaw splined the
/// same way. Knot times are shifted so that s = 0 at the first waypoint.
#[derive(Clone, Debug, PartialEq)]
pub struct Spline {
    knots: Vec<f64>,
    /// Per segment, per channel (x, y, z, yaw): coefficients of `c0 + c1 h + c2 h² + c3 h³`.
    coefficients: Vec<[[f64; 4]; 4]>,
}

impl Spline {
    /// Through `points` at `times` (strictly increasing), with optional `yaw` (rad) per point.
    pub fn new(times: &[f64], points: &[[f64; 3]], yaw: Option<&[f64]>) -> Result<Self> {
        if times.len() < 2 {
            return Err(Error::field("path.waypoints", format!("{} waypoint(s)", times.len()), "at least 2 waypoints"));
        }
        if points.len() != times.len() || yaw.is_some_and(|y| y.len() != times.len()) {
            return Err(Error::field("path.waypoints", format!("{} times, {} points", times.len(), points.len()), "one time, point (and yaw) per waypoint"));
        }
        finite("path.waypoints.t", times)?;
        finite("path.waypoints.position", &points.iter().flatten().copied().collect::<Vec<_>>())?;
        if let Some(y) = yaw {
            finite("path.waypoints.yaw", y)?;
        }
        if let Some(i) = (1..times.len()).find(|&i| times[i] <= times[i - 1]) {
            return Err(Error::field(format!("path.waypoints[{i}].t"), times[i], format!("a time after the previous waypoint's {}", times[i - 1])));
        }
        let knots: Vec<f64> = times.iter().map(|t| t - times[0]).collect();
        let channels: Vec<Vec<f64>> = (0..4).map(|c| (0..times.len()).map(|i| if c < 3 { points[i][c] } else { yaw.map_or(0.0, |y| y[i]) }).collect()).collect();
        let per_channel: Vec<Vec<[f64; 4]>> = channels.iter().map(|v| natural_cubic(&knots, v)).collect();
        let coefficients = (0..knots.len() - 1).map(|k| [per_channel[0][k], per_channel[1][k], per_channel[2][k], per_channel[3][k]]).collect();
        Ok(Spline { knots, coefficients })
    }

    /// Duration of the spline in s.
    pub fn duration(&self) -> f64 {
        *self.knots.last().expect("at least two knots")
    }

    /// Channel `c` (0..3 position, 3 yaw) at `s`, extrapolating the end cubics outside.
    fn channel<T: Scalar>(&self, c: usize, s: T) -> T {
        let k = match self.knots.partition_point(|&t| t <= s.re()) {
            0 => 0,
            i => (i - 1).min(self.coefficients.len() - 1),
        };
        let h = s - self.knots[k];
        let [c0, c1, c2, c3] = self.coefficients[k][c];
        ((h * c3 + c2) * h + c1) * h + c0
    }

    /// Splined yaw, rad.
    pub fn yaw<T: Scalar>(&self, s: T) -> T {
        self.channel(3, s)
    }
}

/// Natural cubic spline coefficients per interval. The second derivatives `m` at the knots
/// (`m_0 = m_{n−1} = 0`) solve a tridiagonal system, strictly diagonally dominant, so the
/// Thomas algorithm (elimination without pivoting) is stable, and linear in the knots: a dense
/// LU took over 20 s for 4,000 waypoints and would need 3.2 GB for 20,000.
fn natural_cubic(t: &[f64], y: &[f64]) -> Vec<[f64; 4]> {
    let n = t.len();
    let h: Vec<f64> = (0..n - 1).map(|i| t[i + 1] - t[i]).collect();
    // Row i of the interior: h_{i−1} m_{i−1} + 2 (h_{i−1} + h_i) m_i + h_i m_{i+1} = r_i.
    let (mut upper, mut rhs, mut m) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 1..n - 1 {
        let r = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
        let pivot = 2.0 * (h[i - 1] + h[i]) - h[i - 1] * upper[i - 1];
        upper[i] = h[i] / pivot;
        rhs[i] = (r - h[i - 1] * rhs[i - 1]) / pivot;
    }
    for i in (1..n - 1).rev() {
        m[i] = rhs[i] - upper[i] * m[i + 1];
    }
    (0..n - 1)
        .map(|i| {
            let c1 = (y[i + 1] - y[i]) / h[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
            [y[i], c1, m[i] / 2.0, (m[i + 1] - m[i]) / (6.0 * h[i])]
        })
        .collect()
}

/// A validated geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Eq. (33).
    Spiral(Spiral),
    /// Circle or helix.
    Circle(Circle),
    /// Figure eight.
    Lemniscate(Lemniscate),
    /// Straight line.
    Segment(Segment),
    /// Through waypoints.
    Spline(Spline),
}

impl Shape {
    /// `α(s)`, generic so that dual numbers carry its derivatives.
    #[inline]
    pub fn position<T: Scalar>(&self, s: T) -> [T; 3] {
        match self {
            Shape::Spiral(p) => {
                let rho = (s * p.kappa + 1.0) * p.r;
                let (sin, cos) = (s * p.zeta + p.theta_in).sin_cos();
                [rho * cos + p.center[0], rho * sin + p.center[1], T::from(p.center[2])]
            }
            Shape::Circle(c) => {
                let (sin, cos) = (s * c.zeta + c.phase).sin_cos();
                [cos * c.radius + c.center[0], sin * c.radius + c.center[1], s * c.climb + c.center[2]]
            }
            Shape::Lemniscate(l) => {
                let (sin, cos) = (s * l.zeta).sin_cos();
                [sin * l.a + l.center[0], sin * cos * l.a + l.center[1], T::from(l.center[2])]
            }
            Shape::Segment(g) => {
                let len = distance(&g.start, &g.end);
                let u = s * (g.speed / len);
                [0, 1, 2].map(|i| u * (g.end[i] - g.start[i]) + g.start[i])
            }
            Shape::Spline(sp) => [0, 1, 2].map(|c| sp.channel(c, s)),
        }
    }

    /// Closed-form arc length from s = 0, where the shape has one.
    pub fn closed_form_arc_length(&self, s: f64) -> Option<f64> {
        match self {
            Shape::Spiral(p) if p.kappa > 0.0 => {
                // L = r/(ζκ) [F(w) − F(ζ)], F(u) = ½(u q + κ² ln(u + q)), q = √(u² + κ²),
                // w = ζ(1 + κs); the difference written in d = w − ζ = ζκs, which the plain
                // form loses to cancellation as κs → 0 (22.2 m instead of 20 at κ = 1e-17).
                let (z, k) = (p.zeta.abs(), p.kappa);
                let w = z * (1.0 + k * s);
                let (qz, qw) = ((z * z + k * k).sqrt(), (w * w + k * k).sqrt());
                let ratio = (w + z) / (qw + qz); // (q_w − q_z) / d
                let x = z * k * s * (1.0 + ratio) / (z + qz); // (w + q_w)/(ζ + q_z) − 1
                Some(0.5 * p.r * s * (qw + z * ratio) + 0.5 * p.r * k / z * x.ln_1p())
            }
            Shape::Spiral(p) => Some(p.r * p.zeta.abs() * s),
            Shape::Circle(c) => Some((c.radius * c.radius * c.zeta * c.zeta + c.climb * c.climb).sqrt() * s),
            Shape::Segment(g) => Some(g.speed * s),
            Shape::Lemniscate(_) | Shape::Spline(_) => None,
        }
    }

    /// The parameter period of `α` where it has one: a circle without climb and a figure eight
    /// come round to where they were every `2π/|ζ|`.
    pub fn period(&self) -> Option<f64> {
        match self {
            Shape::Circle(c) if c.climb == 0.0 => Some(std::f64::consts::TAU / c.zeta.abs()),
            Shape::Lemniscate(l) => Some(std::f64::consts::TAU / l.zeta.abs()),
            _ => None,
        }
    }
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Validates the numbers of a shape, naming fields under `path.`.
pub(super) fn validate(shape: &Shape) -> Result<()> {
    match shape {
        Shape::Spiral(p) => {
            positive("path.r", p.r)?;
            if !(p.kappa.is_finite() && p.kappa >= 0.0) {
                return Err(Error::field("path.kappa", p.kappa, "a finite number >= 0 (outward spiral)"));
            }
            nonzero("path.zeta", p.zeta)?;
            finite("path.theta_in", &[p.theta_in])?;
            point("path.center", &p.center)
        }
        Shape::Circle(c) => {
            positive("path.radius", c.radius)?;
            nonzero("path.zeta", c.zeta)?;
            finite("path.phase", &[c.phase])?;
            finite("path.climb", &[c.climb])?;
            point("path.center", &c.center)
        }
        Shape::Lemniscate(l) => {
            positive("path.a", l.a)?;
            nonzero("path.zeta", l.zeta)?;
            point("path.center", &l.center)
        }
        Shape::Segment(g) => {
            point("path.start", &g.start)?;
            point("path.end", &g.end)?;
            if distance(&g.start, &g.end) < 1e-9 {
                return Err(Error::field("path.end", format!("{:?}", g.end), "a point other than path.start (zero-length path)"));
            }
            positive("path.speed", g.speed).map(|_| ())
        }
        Shape::Spline(_) => Ok(()),
    }
}

/// A point of the path as given: finite, within [`super::MAX_EXTENT`] of the origin.
fn point(field: &str, xs: &[f64; 3]) -> Result<()> {
    finite(field, xs)?;
    match xs.iter().position(|x| x.abs() > super::MAX_EXTENT) {
        None => Ok(()),
        Some(i) => Err(Error::field(format!("{field}[{i}]"), format!("{:e}", xs[i]), format!("a coordinate within ±{:e} m", super::MAX_EXTENT))),
    }
}

fn nonzero(field: &str, x: f64) -> Result<()> {
    if x.is_finite() && x != 0.0 {
        Ok(())
    } else {
        Err(Error::field(field, x, "a finite, non-zero rate in rad/s"))
    }
}

#[cfg(test)]
mod tests {
    use super::natural_cubic;
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;

    /// The second derivatives by a dense LU of the whole system (the first implementation).
    fn dense(t: &[f64], y: &[f64]) -> Vec<f64> {
        let n = t.len();
        let h: Vec<f64> = (0..n - 1).map(|i| t[i + 1] - t[i]).collect();
        let (mut a, mut b) = (DMatrix::<f64>::zeros(n, n), DVector::<f64>::zeros(n));
        (a[(0, 0)], a[(n - 1, n - 1)]) = (1.0, 1.0);
        for i in 1..n - 1 {
            (a[(i, i - 1)], a[(i, i)], a[(i, i + 1)]) = (h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]);
            b[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
        }
        a.lu().solve(&b).unwrap().as_slice().to_vec()
    }

    proptest! {
        #[test]
        fn the_linear_solve_is_the_dense_one(steps in prop::collection::vec(0.01..3.0f64, 1..60), values in prop::collection::vec(-50.0..50.0f64, 61)) {
            let t: Vec<f64> = std::iter::once(0.0).chain(steps.iter().scan(0.0, |acc, h| { *acc += h; Some(*acc) })).collect();
            let y = &values[..t.len()];
            let m = dense(&t, y);
            let scale = 1.0 + m.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            for (i, c) in natural_cubic(&t, y).iter().enumerate() {
                // c2 = m_i / 2, and the cubic ends at the next knot with the next second derivative.
                prop_assert!((2.0 * c[2] - m[i]).abs() <= 1e-9 * scale, "knot {i}: {} against {}", 2.0 * c[2], m[i]);
                let h = t[i + 1] - t[i];
                prop_assert!((2.0 * c[2] + 6.0 * c[3] * h - m[i + 1]).abs() <= 1e-9 * scale);
                prop_assert!((((c[3] * h + c[2]) * h + c[1]) * h + c[0] - y[i + 1]).abs() <= 1e-9 * (1.0 + y[i + 1].abs()));
            }
        }
    }
}
