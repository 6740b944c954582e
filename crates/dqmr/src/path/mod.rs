//! Paths: a geometry `α(s)` and an attitude profile, with derivatives to third order in `s`,
//! arc length and its inverse, and the geometric closest point (docs/paths.md).
//!
//! Derivatives come from automatic differentiation (num-dual): each shape writes `α(s)` once,
//! generic over the scalar; evaluated on `Dual3` it yields `α, α', α'', α'''` exactly. Tangent
//! yaw needs `α''''`, which a `Dual` nested in the `Dual3` supplies. A finite-difference test
//! guards every shape. The spiral, circle, helix and segment have closed-form arc length; the
//! others integrate |α'| with 5-point Gauss–Legendre on a fine table.
//!
//! ```
//! use dqmr::path::{Path, PathSpec};
//! let path = Path::from_toml("shape = \"circle\"\nradius = 2.0\nzeta = 0.5\nduration = 10.0").unwrap();
//! // A circle of radius 2 flown at 0.5 rad/s: 1 m of arc per second.
//! assert!((path.arc_length(4.0) - 4.0).abs() < 1e-12);
//! let c = path.closest_global(&nalgebra::Vector3::new(3.0, 0.0, 0.0));
//! assert!(c.s.abs() < 1e-9 && (c.distance - 1.0).abs() < 1e-9);
//! ```

mod attitude;
mod closest;
mod foot;
mod memo;
mod shapes;
mod spec;

pub use attitude::{AttitudeProfile, AttitudeSpec, Sinusoid, Yaw, YawMode};
pub use closest::{Clearance, Closest, ClosestTracker, REACQUIRE_ABOVE, REACQUIRE_EVERY, REACQUIRE_RATIO};
pub use foot::{foot_points, Decided, FootPoints, FootSearch, BACKWARD_COST, JUMP_COST};
pub use memo::{JetMemo, CARRY_REACH};
pub use shapes::{Circle, Lemniscate, Segment, Shape, Spiral, Spline};
pub use spec::{CircleSpec, HelixSpec, LemniscateSpec, PathSpec, SegmentSpec, ShapeSpec, SpiralSpec, SplineSpec};

use crate::error::{Error, Result};
use crate::jet::Jet;
use nalgebra::{DualQuaternion, Quaternion, UnitQuaternion, Vector3, Vector6};
use num_dual::{Dual, Dual3, DualNum};
use rstar::primitives::{GeomWithData, Line};
use rstar::PointDistance;
use rstar::RTree;
use std::sync::Arc;

/// Largest coordinate, m, of a point given to the closest-point searches: beyond it a squared
/// distance overflows (the searches then return infinity).
pub const MAX_COORDINATE: f64 = 1e100;

/// The chord between samples k and k + 1 of the path, for the spatial index, with k.
type Chord = GeomWithData<Line<[f64; 3]>, usize>;

/// Scalars a shape can be evaluated on: `f64` and num-dual's dual numbers over it.
pub trait Scalar: DualNum<Primitive = f64> + Copy {}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}

/// `atan2(y, x)` with its derivatives wherever `(x, y) ≠ 0`. num-dual's divides by `x`, which
/// gives NaN derivatives where `x = 0` exactly (a circle's tangent at its start); `−atan(x/y)`
/// has the same derivatives and is used where `|y| > |x|`.
fn atan2<T: Scalar>(y: T, x: T) -> T {
    let branch = if x.re().abs() >= y.re().abs() { (y / x).atan() } else { -(x / y).atan() };
    branch + (y.re().atan2(x.re()) - branch.re())
}

/// A geometry with its attitude profile over `s ∈ [0, duration]`.
#[derive(Clone, Debug)]
pub struct Path {
    shape: Shape,
    attitude: AttitudeProfile,
    duration: f64,
    /// `L(s_i)` on a uniform grid of step `table_step`, for lookups and brackets; shared by
    /// clones (a batch of episodes reads one copy).
    table: Arc<[f64]>,
    table_step: f64,
    /// Chords between samples of α along the path in an R*-tree, for global closest-point
    /// queries in logarithmic time; shared by clones. Of one lap only where the path goes round
    /// more than once ([`Path::lap`]): each chord stands for its copy on every lap, so a query
    /// costs the same on the thousandth lap as on the second.
    index: Arc<RTree<Chord>>,
    /// The period of α where the path covers more than one.
    lap: Option<f64>,
    /// Parameter step between samples, and how far the path strays from a chord at most, m.
    sample_step: f64,
    sagitta: f64,
    /// `sin, cos` of half a yaw that never changes, computed once: evaluating them at every
    /// sample (a Dual3 sine of a constant in each pose jet) was a sixth of the jet's sines.
    fixed_yaw: Option<(f64, f64)>,
    /// Lower and upper corners of the box around [`BOX_SAMPLES`] + 1 points of α uniform in s
    /// (over the first lap of a path that goes round more than once).
    bounds: (Vector3<f64>, Vector3<f64>),
}

/// Largest coordinate of a path's points, m: a thousand kilometres round the origin, beyond any
/// flight and far inside what the closest-point searches square ([`MAX_COORDINATE`]).
pub const MAX_EXTENT: f64 = 1e6;

/// Intervals of s between the samples of [`Path::bounds`].
pub const BOX_SAMPLES: usize = 2000;

/// At most this many samples in the spatial index (a 40 s spiral needs 2000).
const MAX_SAMPLES: usize = 200_000;

/// 5-point Gauss–Legendre nodes and weights on [−1, 1].
const GL5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

impl Path {
    /// A path over `[0, duration]`; refuses non-positive durations and paths of zero length.
    pub fn new(shape: Shape, attitude: AttitudeProfile, duration: f64) -> Result<Self> {
        shapes::validate(&shape)?;
        crate::error::positive("path.duration", duration)?;
        if attitude.yaw == Yaw::Waypoints && !matches!(shape, Shape::Spline(_)) {
            return Err(Error::field("path.attitude.yaw", "\"waypoints\"", "\"constant\" or \"tangent\" for a path without waypoints"));
        }
        let fixed_yaw = match attitude.yaw {
            Yaw::Constant(y) if attitude.yaw_rate == 0.0 => Some((y * 0.5).sin_cos()),
            _ => None,
        };
        // The table and the index cover the path, or its first lap where it goes round more.
        let lap = shape.period().filter(|&lap| duration > lap);
        let covered = lap.unwrap_or(duration);
        let steps = ((covered * 16.0).ceil() as usize).clamp(64, 1 << 22);
        let mut path = Path {
            shape,
            attitude,
            duration,
            table: Arc::new([]),
            table_step: covered / steps as f64,
            index: Arc::new(RTree::new()),
            lap,
            sample_step: 0.0,
            sagitta: 0.0,
            fixed_yaw,
            bounds: (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
        };
        let mut table = Vec::with_capacity(steps + 1);
        table.push(0.0);
        for i in 0..steps {
            let (a, b) = (i as f64 * path.table_step, (i + 1) as f64 * path.table_step);
            table.push(table[i] + path.speed_integral(a, b));
        }
        path.table = table.into();
        if let Yaw::Tangent(_) = path.attitude.yaw {
            // The heading of a vertical or stopping tangent is undefined.
            for k in 0..=steps {
                let s = k as f64 * path.table_step;
                let d = path.position_jet(s).d1;
                if d.x.hypot(d.y) < 1e-9 {
                    return Err(Error::field("path.attitude.yaw", "\"tangent\"", format!("a path whose horizontal tangent does not vanish (it does at s = {s:.3})")));
                }
            }
        }
        // NaN fails both comparisons: the test is written to catch it.
        if !(path.length() >= 1e-9 && path.length() < 1e9) {
            return Err(Error::field("path", format!("length {:e} m", path.length()), "a path that moves, of a finite length under 10⁶ km (check its rates and duration)"));
        }
        // One sample every 2 cm of arc (at least 256, at most MAX_SAMPLES), uniform in s, over
        // the path or its first lap.
        let length = path.arc_length(covered);
        let n = ((length / 0.02).ceil() as usize).clamp(256, MAX_SAMPLES);
        path.sample_step = covered / n as f64;
        let point = |s: f64| {
            let p = path.position(s);
            [p.x, p.y, p.z]
        };
        let chords: Vec<Chord> = (0..n).map(|k| Chord::new(Line::new(point(k as f64 * path.sample_step), point((k + 1) as f64 * path.sample_step)), k)).collect();
        // A smooth path strays from a short chord the most at its middle (the sagitta, h²κ/8);
        // twice the largest covers where it does not quite.
        let stray = |c: &Chord| c.geom().distance_2(&point((c.data as f64 + 0.5) * path.sample_step)).sqrt();
        path.sagitta = 2.0 * chords.iter().map(stray).fold(0.0, f64::max) + 1e-12 * (1.0 + length);
        path.index = Arc::new(RTree::bulk_load(chords));
        for k in 0..=BOX_SAMPLES {
            let p = path.position(covered * k as f64 / BOX_SAMPLES as f64); // a lap holds every point
            path.bounds = (path.bounds.0.inf(&p), path.bounds.1.sup(&p));
        }
        let (lo, hi) = path.bounds;
        if !(lo.amin() >= -MAX_EXTENT && hi.amax() <= MAX_EXTENT) {
            let reach = format!("a box from {:?} to {:?} m", lo.as_slice(), hi.as_slice());
            return Err(Error::field("path", reach, format!("a path within ±{MAX_EXTENT:e} m of the origin in x, y and z")));
        }
        Ok(path)
    }

    /// Parses and builds a path from TOML (see [`PathSpec`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::Parse(format!("path TOML: {e}")))?;
        PathSpec::from_table(table)?.build()
    }

    /// The geometry.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }
    /// The attitude profile.
    pub fn attitude_profile(&self) -> &AttitudeProfile {
        &self.attitude
    }
    /// End of the parameter range, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The lower and upper corners of the box around `BOX_SAMPLES + 1` points of α uniform in
    /// s, ends included, over the path or its first lap (computed with the path: a scenario's
    /// limits are drawn around it).
    ///
    /// ```
    /// let path = dqmr::path::Path::from_toml("shape = \"circle\"\nradius = 2.0\nzeta = 0.5\nduration = 20.0").unwrap();
    /// let (lo, hi) = path.bounds();
    /// assert!((hi.x - 2.0).abs() < 1e-12 && (lo.y + 2.0).abs() < 1e-4);
    /// ```
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.bounds
    }

    /// `α(s)`, m.
    #[inline]
    pub fn position(&self, s: f64) -> Vector3<f64> {
        Vector3::from(self.shape.position(s))
    }

    /// `α(s)` and its first three derivatives in `s`.
    #[inline]
    pub fn position_jet(&self, s: f64) -> Jet<Vector3<f64>> {
        let p = self.shape.position(Dual3::from_re(s).derivative());
        jet(&p)
    }

    /// |α'(s)|, m per unit of s.
    #[inline]
    pub fn speed(&self, s: f64) -> f64 {
        let p = self.shape.position(Dual::from_re(s).derivative());
        Vector3::new(p[0].eps, p[1].eps, p[2].eps).norm()
    }

    fn yaw<T: Scalar>(&self, s: T) -> T {
        self.heading(s) + s * self.attitude.yaw_rate
    }

    /// The yaw before the ramp: constant, along the tangent, or from waypoints.
    fn heading<T: Scalar>(&self, s: T) -> T {
        match self.attitude.yaw {
            Yaw::Constant(y) => T::from(y),
            Yaw::Tangent(offset) => {
                let p = self.shape.position(Dual::new(s, T::one()));
                atan2(p[1].eps, p[0].eps) + offset
            }
            Yaw::Waypoints => match &self.shape {
                Shape::Spline(sp) => sp.yaw(s),
                _ => unreachable!("checked in Path::new"),
            },
        }
    }

    /// Attitude `[w, x, y, z]` with `w >= 0` (docs/model.md), generic.
    #[inline]
    fn quaternion<T: Scalar>(&self, s: T) -> [T; 4] {
        let q = match self.fixed_yaw {
            Some(half_yaw) => self.attitude.quaternion(s, half_yaw),
            None => self.attitude.quaternion(s, (self.yaw(s) * 0.5).sin_cos()),
        };
        if q[0].re() < 0.0 {
            q.map(|c| -c)
        } else {
            q
        }
    }

    /// The attitude (body to world) at `s`.
    pub fn attitude(&self, s: f64) -> UnitQuaternion<f64> {
        let q = self.quaternion(s);
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
    }

    /// The attitude-profile error: the angle (rad) between `attitude` and the path's at `s`,
    /// what a vehicle whose attitude is its force direction cannot keep at zero.
    pub fn attitude_error(&self, s: f64, attitude: &UnitQuaternion<f64>) -> f64 {
        self.attitude(s).angle_to(attitude)
    }

    /// The pose (8) `q̂ = q_r + ε ½ [0, p] ⊗ q_r` at `s` as `[q_r; q_d]`, scalar parts first, generic.
    #[inline]
    fn pose<T: Scalar>(&self, s: T) -> [T; 8] {
        let [w, x, y, z] = self.quaternion(s);
        let p = self.shape.position(s);
        // ½ [0, p] ⊗ q_r = ½ [−p·q_rv, q_r0 p + p × q_rv]
        let half = |a: T, b: T, c: T| a * 0.5 * w + b * 0.5 - c * 0.5;
        let scalar = -(p[0] * x + p[1] * y + p[2] * z) * 0.5;
        [w, x, y, z, scalar, half(p[0], p[1] * z, p[2] * y), half(p[1], p[2] * x, p[0] * z), half(p[2], p[0] * y, p[1] * x)]
    }

    /// The pose `q̂(s)` and its first three derivatives in `s`, with the sign of [`Path::attitude`]
    /// (`q_r0 >= 0` at `s`). Outputs in any frame are taken from it (see [`crate::chart`]).
    #[inline]
    pub fn pose_jet(&self, s: f64) -> Jet<DualQuaternion<f64>> {
        let q = self.pose(Dual3::from_re(s).derivative());
        let part = |f: fn(&Dual3<f64>) -> f64| {
            DualQuaternion::from_real_and_dual(Quaternion::new(f(&q[0]), f(&q[1]), f(&q[2]), f(&q[3])), Quaternion::new(f(&q[4]), f(&q[5]), f(&q[6]), f(&q[7])))
        };
        Jet { value: part(|d| d.re), d1: part(|d| d.v1), d2: part(|d| d.v2), d3: part(|d| d.v3) }
    }

    /// `y_d(s) = [vec q_r; vec q_d]` (18) in the world frame and its first three derivatives in `s`.
    #[inline]
    pub fn output_jet(&self, s: f64) -> Jet<Vector6<f64>> {
        let j = self.pose_jet(s);
        let vec = |q: &DualQuaternion<f64>| crate::outputs::output(q);
        Jet { value: vec(&j.value), d1: vec(&j.d1), d2: vec(&j.d2), d3: vec(&j.d3) }
    }

    /// ∫ₐᵇ |α'| by 5-point Gauss–Legendre.
    fn speed_integral(&self, a: f64, b: f64) -> f64 {
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        GL5.iter().map(|(x, w)| w * self.speed(mid + half * x)).sum::<f64>() * half
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        self.arc_length(self.duration)
    }

    /// Arc length `L(s)` from s = 0, m (closed form where the shape has one), with `s` clamped
    /// to `[0, duration]` like its inverse (beyond the ends the shape's formula is no path).
    pub fn arc_length(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.duration);
        if let Some(l) = self.shape.closed_form_arc_length(s) {
            return l;
        }
        let (laps, s) = self.laps_before(s);
        let i = ((s / self.table_step).floor().max(0.0) as usize).min(self.table.len() - 2);
        laps * self.table[self.table.len() - 1] + self.table[i] + self.speed_integral(i as f64 * self.table_step, s)
    }

    /// The whole laps before `s` and the parameter on the lap after them (`0, s` on a path
    /// that does not go round more than once).
    fn laps_before(&self, s: f64) -> (f64, f64) {
        let Some(lap) = self.lap else { return (0.0, s) };
        let laps = (s / lap).floor();
        (laps, s - laps * lap)
    }

    /// `L⁻¹(l)`: the parameter at arc length `l`, clamped to `[0, duration]`.
    pub fn parameter_at_length(&self, l: f64) -> f64 {
        if l <= 0.0 {
            return 0.0;
        }
        if l >= self.length() {
            return self.duration;
        }
        // Bracket from the table (L is monotone; on its lap), then Newton with L' = |α'|, kept
        // in the bracket.
        let lap_length = self.table[self.table.len() - 1];
        let laps = self.lap.map_or(0.0, |_| (l / lap_length).floor());
        let (start, on_lap) = (laps * self.lap.unwrap_or(0.0), l - laps * lap_length);
        let i = self.table.partition_point(|&x| x <= on_lap).clamp(1, self.table.len() - 1);
        let (mut lo, mut hi) = (start + (i - 1) as f64 * self.table_step, (start + i as f64 * self.table_step).min(self.duration));
        let mut s = lo + (hi - lo) * (on_lap - self.table[i - 1]) / (self.table[i] - self.table[i - 1]).max(f64::MIN_POSITIVE);
        for _ in 0..50 {
            let f = self.arc_length(s) - l;
            if f.abs() < 1e-12 * (1.0 + l) {
                break;
            }
            if f > 0.0 {
                hi = s;
            } else {
                lo = s;
            }
            let v = self.speed(s);
            let next = s - f / v;
            s = if v > 0.0 && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        }
        s
    }
}

fn jet(p: &[Dual3<f64>; 3]) -> Jet<Vector3<f64>> {
    Jet {
        value: Vector3::new(p[0].re, p[1].re, p[2].re),
        d1: Vector3::new(p[0].v1, p[1].v1, p[2].v1),
        d2: Vector3::new(p[0].v2, p[1].v2, p[2].v2),
        d3: Vector3::new(p[0].v3, p[1].v3, p[2].v3),
    }
}

#[cfg(test)]
pub(crate) mod tests;
