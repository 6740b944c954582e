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
mod foot;
mod shapes;

pub use attitude::{AttitudeProfile, AttitudeSpec, Sinusoid, Yaw, YawMode};
pub use foot::{foot_points, Decided, FootPoints, FootSearch, BACKWARD_COST, JUMP_COST};
pub use shapes::{Circle, Lemniscate, Segment, Shape, Spiral, Spline};

use crate::error::{Error, Result};
use nalgebra::{DualQuaternion, Quaternion, UnitQuaternion, Vector3, Vector6};
use num_dual::{Dual, Dual3, DualNum};
use rstar::primitives::{GeomWithData, Line};
use rstar::PointDistance;
use rstar::RTree;
use serde::{Deserialize, Serialize};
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

/// A value and its first three derivatives with respect to the path parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<V> {
    /// f(s).
    pub value: V,
    /// f'(s).
    pub d1: V,
    /// f''(s).
    pub d2: V,
    /// f'''(s).
    pub d3: V,
}

impl<V: Copy + std::ops::Add<Output = V> + std::ops::Mul<f64, Output = V>> Jet<V> {
    /// The jet at `s + h` from its own third-order Taylor series: the value to O(h⁴), the
    /// derivatives to O(h³), O(h²) and O(h).
    ///
    /// ```
    /// use dqmr::path::Jet;
    /// // A cubic is its own Taylor series: x³ at 1 carried to 1.5.
    /// let cube = Jet { value: 1.0, d1: 3.0, d2: 6.0, d3: 6.0 }.shifted(0.5);
    /// assert_eq!([cube.value, cube.d1, cube.d2, cube.d3], [3.375, 6.75, 9.0, 6.0]);
    /// ```
    #[inline]
    pub fn shifted(&self, h: f64) -> Self {
        Jet {
            value: self.value + (self.d1 + (self.d2 + self.d3 * (h / 3.0)) * (h / 2.0)) * h,
            d1: self.d1 + (self.d2 + self.d3 * (h / 2.0)) * h,
            d2: self.d2 + self.d3 * h,
            d3: self.d3,
        }
    }
}

/// How far along s (path parameter) [`JetMemo::at`] carries a jet instead of evaluating the
/// path: its second derivative is then off by `Δs² q⁗ / 2`, below rounding (docs/control.md).
pub const CARRY_REACH: f64 = 1e-7;

/// The pose jet of a search's last exact evaluation. A warm-started search (τ*, a vehicle's path
/// point) takes its first Newton step on it, carried to where the step starts
/// ([`Jet::shifted`]), and its result is read off it where that is within [`CARRY_REACH`] of the
/// last evaluation: the last Newton step moves by far less than that (docs/control.md).
///
/// It also keeps the last two jets it evaluated, by their parameter, and hands one back where
/// the same parameter is asked again: where the schedule rests (before t0, past its end) the
/// reference, and τ*'s search at the end, ask for the same one or two `s` at every step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JetMemo {
    last: Option<(f64, Jet<DualQuaternion<f64>>)>,
    repeats: [Option<(f64, Jet<DualQuaternion<f64>>)>; 2],
    /// The slot of `repeats` the next evaluation replaces (the older one).
    older: usize,
}

impl JetMemo {
    /// The remembered jet carried to `s`, if it was evaluated within `reach` of it.
    #[inline]
    pub fn near(&self, s: f64, reach: f64) -> Option<Jet<DualQuaternion<f64>>> {
        match &self.last {
            Some((at, jet)) if (s - at).abs() <= reach => Some(if s == *at { *jet } else { jet.shifted(s - at) }),
            _ => None,
        }
    }

    /// [`Path::pose_jet`] at `s`, remembered.
    #[inline]
    pub fn evaluate(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        let jet = self.pose_jet(path, s);
        self.last = Some((s, jet));
        jet
    }

    /// The pose jet at `s`: the remembered one carried there within [`CARRY_REACH`], else
    /// [`Path::pose_jet`].
    #[inline]
    pub fn at(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        match self.near(s, CARRY_REACH) {
            Some(jet) => jet,
            None => self.pose_jet(path, s),
        }
    }

    /// [`Path::pose_jet`] at `s`, the one kept where `s` is one of the last two evaluated.
    #[inline]
    pub fn pose_jet(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        // By the bits: −0 and +0 are one number but not one jet (the sines keep the sign).
        if let Some((_, jet)) = self.repeats.iter().flatten().find(|(at, _)| at.to_bits() == s.to_bits()) {
            return *jet;
        }
        let jet = path.pose_jet(s);
        self.repeats[self.older] = Some((s, jet));
        self.older ^= 1;
        jet
    }
}

/// A point of the path nearest to a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Path parameter of the foot point.
    pub s: f64,
    /// Distance from the query to it, m.
    pub distance: f64,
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
    /// queries in logarithmic time; shared by clones.
    index: Arc<RTree<Chord>>,
    /// Parameter step between samples, and how far the path strays from a chord at most, m.
    sample_step: f64,
    sagitta: f64,
    /// `sin, cos` of half a yaw that never changes, computed once: evaluating them at every
    /// sample (a Dual3 sine of a constant in each pose jet) was a sixth of the jet's sines.
    fixed_yaw: Option<(f64, f64)>,
    /// Lower and upper corners of the box around [`BOX_SAMPLES`] + 1 points of α uniform in s.
    bounds: (Vector3<f64>, Vector3<f64>),
}

/// A look at the path away from a foot point, kept for the points near it ([`Path::clearance`]).
#[derive(Clone, Copy, Debug)]
pub struct Clearance {
    p: Vector3<f64>,
    s: f64,
    margin: f64,
    distance: f64,
    sagitta: f64,
}

impl Clearance {
    /// Whether it proves that [`Path::nearer_elsewhere`]`(q, distance, s, exclude)` is false,
    /// `exclude` the one it was made for: `s` within its margin of the look's, so that every
    /// chord outside the window around `s` was outside the look's shrunk window, each at least
    /// the look's distance from its point, less how far `q` has moved.
    pub fn rules_out(&self, q: &Vector3<f64>, distance: f64, s: f64) -> bool {
        (s - self.s).abs() <= self.margin && self.distance - (q - self.p).norm() > distance + self.sagitta
    }
}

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
        let steps = ((duration * 16.0).ceil() as usize).clamp(64, 1 << 22);
        let fixed_yaw = match attitude.yaw {
            Yaw::Constant(y) if attitude.yaw_rate == 0.0 => Some((y * 0.5).sin_cos()),
            _ => None,
        };
        let mut path = Path {
            shape,
            attitude,
            duration,
            table: Arc::new([]),
            table_step: duration / steps as f64,
            index: Arc::new(RTree::new()),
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
        // One sample every 2 cm of arc (at least 256, at most MAX_SAMPLES), uniform in s.
        let n = ((path.length() / 0.02).ceil() as usize).clamp(256, MAX_SAMPLES);
        path.sample_step = duration / n as f64;
        let point = |s: f64| {
            let p = path.position(s);
            [p.x, p.y, p.z]
        };
        let chords: Vec<Chord> = (0..n).map(|k| Chord::new(Line::new(point(k as f64 * path.sample_step), point((k + 1) as f64 * path.sample_step)), k)).collect();
        // A smooth path strays from a short chord the most at its middle (the sagitta, h²κ/8);
        // twice the largest covers where it does not quite.
        let stray = |c: &Chord| c.geom().distance_2(&point((c.data as f64 + 0.5) * path.sample_step)).sqrt();
        path.sagitta = 2.0 * chords.iter().map(stray).fold(0.0, f64::max) + 1e-12 * (1.0 + path.length());
        path.index = Arc::new(RTree::bulk_load(chords));
        for k in 0..=BOX_SAMPLES {
            let p = path.position(duration * k as f64 / BOX_SAMPLES as f64);
            path.bounds = (path.bounds.0.inf(&p), path.bounds.1.sup(&p));
        }
        Ok(path)
    }

    /// Parses and builds a path from TOML (see [`PathSpec`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        let spec: PathSpec = toml::from_str(text).map_err(|e| Error::Parse(format!("path TOML: {e}")))?;
        spec.build()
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
    /// s, ends included (computed with the path: a scenario's limits are drawn around it).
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
        let vec = |q: &DualQuaternion<f64>| crate::linearize::output(q);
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
        let i = ((s / self.table_step).floor().max(0.0) as usize).min(self.table.len() - 2);
        self.table[i] + self.speed_integral(i as f64 * self.table_step, s)
    }

    /// `L⁻¹(l)`: the parameter at arc length `l`, clamped to `[0, duration]`.
    pub fn parameter_at_length(&self, l: f64) -> f64 {
        if l <= 0.0 {
            return 0.0;
        }
        if l >= self.length() {
            return self.duration;
        }
        // Bracket from the table (L is monotone), then Newton with L' = |α'|, kept in the bracket.
        let i = self.table.partition_point(|&x| x <= l).clamp(1, self.table.len() - 1);
        let (mut lo, mut hi) = ((i - 1) as f64 * self.table_step, (i as f64 * self.table_step).min(self.duration));
        let mut s = lo + (hi - lo) * (l - self.table[i - 1]) / (self.table[i] - self.table[i - 1]).max(f64::MIN_POSITIVE);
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

    /// `|α(s) − p|²` and its first two derivatives in s.
    #[inline]
    fn squared_distance(&self, s: f64, p: &Vector3<f64>) -> (f64, f64, f64) {
        let j = self.position_jet(s);
        let r = j.value - p;
        (r.norm_squared(), 2.0 * r.dot(&j.d1), 2.0 * (j.d1.norm_squared() + r.dot(&j.d2)))
    }

    /// A local minimum of the distance on `[lo, hi]`: a grid of `n` ≤ 8 intervals, then
    /// safeguarded Newton on `(α − p)·α' = 0` inside the chosen grid point's neighbourhood. The
    /// grid point is the nearest one (of equally near ones, as a path that retraces itself has,
    /// the one nearest `prefer`) or, with `descend`, the one reached by walking downhill from
    /// the grid point nearest `prefer`: the minimum whose basin holds `prefer`.
    fn closest_in(&self, p: &Vector3<f64>, lo: f64, hi: f64, n: usize, prefer: f64, descend: bool) -> Closest {
        let step = (hi - lo) / n as f64;
        let mut d2s = [f64::INFINITY; 9];
        for (k, d2) in d2s.iter_mut().enumerate().take(n + 1) {
            *d2 = (self.position(lo + k as f64 * step) - p).norm_squared();
        }
        let pick = if descend {
            let mut k = if step > 0.0 { (((prefer - lo) / step).round().max(0.0) as usize).min(n) } else { 0 };
            loop {
                let down = [k.wrapping_sub(1), k + 1].into_iter().filter(|&j| j <= n).min_by(|a, b| d2s[*a].total_cmp(&d2s[*b]));
                match down {
                    Some(j) if d2s[j] < d2s[k] => k = j,
                    _ => break k,
                }
            }
        } else {
            (0..=n).fold(0, |b, k| if nearer(d2s[k], lo + k as f64 * step, d2s[b], lo + b as f64 * step, prefer) { k } else { b })
        };
        let (best, mut best_d2) = (lo + pick as f64 * step, d2s[pick]);
        let (a, b) = ((best - step).max(lo), (best + step).min(hi));
        let mut s = best;
        for _ in 0..20 {
            let (_, g, h) = self.squared_distance(s, p);
            let next = if h > 0.0 {
                s - g / h
            } else if g > 0.0 {
                a
            } else {
                b
            };
            let next = next.clamp(a, b);
            if (next - s).abs() < 1e-13 * (1.0 + s.abs()) {
                s = next;
                break;
            }
            s = next;
        }
        let d2 = (self.position(s) - p).norm_squared();
        if d2 > best_d2 {
            (s, best_d2) = (best, best_d2);
        } else {
            best_d2 = d2;
        }
        Closest { s, distance: best_d2.sqrt() }
    }

    /// The nearest point of the whole path: the chords between samples (one every 2 cm of arc)
    /// nearest to `p` in the R*-tree, each refined by Newton over it and its neighbours, until
    /// no remaining chord comes nearer than the best answer by more than the path strays from
    /// its chords. Logarithmic in the path's length. Among equally near points (a path flown
    /// over itself), the first.
    pub fn closest_global(&self, p: &Vector3<f64>) -> Closest {
        self.closest_global_preferring(p, 0.0)
    }

    /// [`Path::closest_global`], choosing among equally near points (to 1e-9 relative) the one
    /// whose parameter is nearest `prefer`.
    pub fn closest_global_preferring(&self, p: &Vector3<f64>, prefer: f64) -> Closest {
        let mut best = Closest { s: 0.0, distance: f64::INFINITY };
        // Refine once per stretch of neighbouring chords (a far query meets many of them).
        let mut refined: Vec<usize> = Vec::new();
        for (chord, d2) in self.index.nearest_neighbor_iter_with_distance_2([p.x, p.y, p.z]) {
            if d2.sqrt() > best.distance + self.sagitta {
                break;
            }
            let k = chord.data;
            if refined.iter().any(|r| r.abs_diff(k) <= 4) {
                continue;
            }
            refined.push(k);
            let (a, b) = (k.saturating_sub(1) as f64 * self.sample_step, ((k + 2) as f64 * self.sample_step).min(self.duration));
            let c = self.closest_in(p, a, b, 3, prefer, false);
            if nearer(c.distance, c.s, best.distance, best.s, prefer) {
                best = c;
            }
        }
        best
    }

    /// Whether a point of the path more than `exclude` from `s` in parameter may be nearer `p`
    /// than `distance`: some chord of the R*-tree within `distance` and the path's stray from
    /// its chords of `p` whose stretch of the path reaches that far from `s`. `false` proves
    /// there is none, at the cost of a look at the few chords that near.
    pub fn nearer_elsewhere(&self, p: &Vector3<f64>, distance: f64, s: f64, exclude: f64) -> bool {
        let r = distance + self.sagitta;
        self.index.locate_within_distance([p.x, p.y, p.z], r * r).any(|c| self.chord_outside(c, s, exclude))
    }

    /// Whether `chord`'s stretch of the path reaches more than `exclude` from `s`.
    fn chord_outside(&self, chord: &Chord, s: f64, exclude: f64) -> bool {
        (chord.data as f64 * self.sample_step) < s - exclude || ((chord.data + 1) as f64 * self.sample_step) > s + exclude
    }

    /// What one look at the tree proves about the path away from `s` around `p`: the distance
    /// from `p` to the nearest chord reaching more than `exclude / 2` from `s`. It answers
    /// [`Path::nearer_elsewhere`] with that `exclude` ("no") for points near `p` whose `s` is
    /// within `exclude / 2` of this one, until they have moved by the slack it leaves
    /// ([`Clearance::rules_out`]).
    pub fn clearance(&self, p: &Vector3<f64>, s: f64, exclude: f64) -> Clearance {
        let margin = 0.5 * exclude;
        let shrunk = exclude - margin;
        let distance = self.index.nearest_neighbor_iter_with_distance_2([p.x, p.y, p.z]).find(|(c, _)| self.chord_outside(c, s, shrunk)).map_or(f64::INFINITY, |(_, d2)| d2.sqrt());
        Clearance { p: *p, s, margin, distance, sagitta: self.sagitta }
    }

    /// The nearest local minimum of the distance within `window` of `hint` (grid of 8, Newton).
    pub fn closest_near(&self, p: &Vector3<f64>, hint: f64, window: f64) -> Closest {
        let lo = (hint - window).max(0.0);
        let hi = (hint + window).min(self.duration);
        self.closest_in(p, lo, hi.max(lo), 8, hint, false)
    }

    /// The local minimum of the distance by Newton's method on `(α(s) − p)·α'(s) = 0` from
    /// `hint`, where it converges in four steps to within `window` of `hint`: the foot point of
    /// a point that moved little since its foot point was `hint`, at a third of the cost of
    /// [`Path::closest_following`]; `None` where it does not converge there.
    pub fn closest_newton(&self, p: &Vector3<f64>, hint: f64, window: f64) -> Option<Closest> {
        let mut s = hint;
        for _ in 0..4 {
            let jet = self.position_jet(s);
            let e = jet.value - p;
            let (f, df) = (e.dot(&jet.d1), jet.d1.norm_squared() + e.dot(&jet.d2));
            if df.is_nan() || df <= 0.0 {
                return None;
            }
            let next = (s - f / df).clamp(0.0, self.duration);
            let step = next - s;
            s = next;
            if step.abs() <= 1e-12 * (1.0 + self.duration) {
                // The last jet carried by the step: the distance is off by O(step²), far below
                // rounding, without evaluating the path again.
                return ((s - hint).abs() < window).then(|| Closest { s, distance: (e + jet.d1 * step).norm() });
            }
        }
        None
    }

    /// The local minimum of the distance that `hint` leads to: downhill from `hint` on a grid
    /// of the window around it (so another branch inside the window, at a crossing or a tight
    /// hairpin, is not taken), the window sliding while the minimum sits on its edge. The
    /// answer moves continuously along the path and its cost does not grow with the path's
    /// length. After 64 slides, the global answer.
    pub fn closest_following(&self, p: &Vector3<f64>, mut hint: f64, window: f64) -> Closest {
        for _ in 0..MAX_SLIDES {
            let (lo, hi) = ((hint - window).max(0.0), (hint + window).min(self.duration));
            let c = self.closest_in(p, lo, hi.max(lo), 8, hint, true);
            let at_edge = (c.s - (hint - window)).abs() < 1e-9 * window || (c.s - (hint + window)).abs() < 1e-9 * window;
            if !at_edge {
                return c;
            }
            hint = c.s;
        }
        self.closest_global(p)
    }
}

/// Whether a point at distance `d` (or squared distance: the order is the same) and parameter
/// `s` beats the best so far: nearer, or as near (to 1e-9 relative) and nearer `prefer` in s.
fn nearer(d: f64, s: f64, best_d: f64, best_s: f64, prefer: f64) -> bool {
    if best_d.is_finite() && (d - best_d).abs() <= 1e-9 * (1.0 + best_d) {
        (s - prefer).abs() < (best_s - prefer).abs()
    } else {
        d < best_d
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

/// The foot point followed causally, one query at a time ([`Path::closest_following`] from the
/// previous answer; the first query searches globally). The metrics of a whole flight use
/// [`foot_points`] instead, which sees the flight's future too.
///
/// Where a path comes back near itself (the loops of a spiral are `2π r κ/ζ` apart, 0.63 m for
/// r = 1, κ = 0.05, ζ = 0.5), a vehicle pushed off the path can come nearer to another branch
/// than to the one it was following. The tracker keeps the followed branch (so Δ does not jump
/// by a loop while the vehicle is between branches) until another branch is clearly nearer:
/// while the tracked distance exceeds [`REACQUIRE_ABOVE`], a global search runs too, and its
/// answer replaces the tracked one when it is less than [`REACQUIRE_RATIO`] times as far. A
/// vehicle that cuts across loops and lands on a later one is thus measured on the loop it
/// flies. The window (default 1 s of path parameter) must stay below half the parameter
/// spacing of the branches, 2π/ζ for the spiral.
#[derive(Clone, Debug)]
pub struct ClosestTracker {
    window: f64,
    last: Option<f64>,
    far: usize,
}

/// Slides of the window before the tracker gives up and searches globally.
const MAX_SLIDES: usize = 64;
/// Tracked distance (m) above which [`ClosestTracker`] also looks at the whole path.
pub const REACQUIRE_ABOVE: f64 = 0.05;
/// Another branch replaces the tracked one when it is this many times as near, or nearer.
pub const REACQUIRE_RATIO: f64 = 0.5;
/// [`ClosestTracker::update_near`] looks at the whole path every this many queries while the
/// vehicle is beyond [`REACQUIRE_ABOVE`].
pub const REACQUIRE_EVERY: usize = 16;

impl ClosestTracker {
    /// A tracker whose window is `window` units of s on each side.
    pub fn new(window: f64) -> Result<Self> {
        crate::error::positive("closest.window", window)?;
        Ok(ClosestTracker { window, last: None, far: 0 })
    }

    /// The foot point of `p`.
    pub fn update(&mut self, path: &Path, p: &Vector3<f64>) -> Closest {
        let c = match self.last {
            None => path.closest_global(p),
            Some(hint) => {
                let c = path.closest_following(p, hint, self.window);
                if c.distance > REACQUIRE_ABOVE {
                    let g = path.closest_global(p);
                    if g.distance < REACQUIRE_RATIO * c.distance {
                        return self.set(g);
                    }
                }
                c
            }
        };
        self.set(c)
    }

    /// The foot point of `p` by Newton's method on `(α(s) − p)·α'(s) = 0` from the previous
    /// foot point, where it converges inside the window; the windowed search otherwise. Within
    /// [`REACQUIRE_ABOVE`] of the path it is [`ClosestTracker::update`]'s answer; beyond it the
    /// whole path is looked at every [`REACQUIRE_EVERY`] queries instead of every one, so a
    /// switch to a clearly nearer branch comes up to 15 queries late (32 ms at 500 Hz). About a
    /// third of the cost near the path and a fifth 30 cm off it (an environment's step,
    /// [`crate::episode`]).
    pub fn update_near(&mut self, path: &Path, p: &Vector3<f64>) -> Closest {
        if let Some(c) = self.last.and_then(|hint| path.closest_newton(p, hint, self.window)) {
            let look_around = c.distance > REACQUIRE_ABOVE && {
                self.far += 1;
                self.far % REACQUIRE_EVERY == 0
            };
            if !look_around {
                return self.set(c);
            }
        }
        self.update(path, p)
    }

    fn set(&mut self, c: Closest) -> Closest {
        self.last = Some(c.s);
        c
    }
}

/// A path as written in TOML (the `[path]` table of a scenario). Each shape takes its own keys;
/// a key that the shape does not use is an error.
///
/// ```toml
/// shape = "spiral"       # spiral | circle | helix | lemniscate | segment | spline
/// r = 1.0                # spiral: r, kappa, zeta, theta_in_deg, center
/// kappa = 0.05
/// zeta = 0.5
/// center = [0.0, 0.0, 1.0]
/// duration = 40.0        # s of nominal flight (segment and spline: implied)
/// [attitude]
/// roll_amp_deg = 5.0
/// roll_freq = 0.8
/// pitch_amp_deg = 5.0
/// pitch_freq = 0.8
/// ```
///
/// circle and helix: radius, zeta, phase_deg, center, climb (helix); lemniscate: a, zeta,
/// center; segment: start, end, speed; spline: waypoints = [[t, x, y, z(, yaw_deg)], ...].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = per_shape)]
pub struct PathSpec {
    /// The geometry; each takes the keys listed under it.
    pub shape: String,
    /// Nominal flight time along the path (segment and spline: implied by speed or waypoints).
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: Option<f64>,
    /// Spiral (33): initial radius r.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub r: Option<f64>,
    /// Spiral (33): growth rate κ of the radius, r (1 + κ s).
    #[schemars(extend("unit" = "1/s"))]
    pub kappa: Option<f64>,
    /// Angular rate ζ (negative: clockwise seen from above).
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: Option<f64>,
    /// Spiral (33): angle θ_in at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub theta_in_deg: Option<f64>,
    /// Centre of the spiral, circle, helix or lemniscate (default: the origin).
    #[schemars(extend("unit" = "m"))]
    pub center: Option<[f64; 3]>,
    /// Circle and helix radius.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub radius: Option<f64>,
    /// Circle and helix: angle at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub phase_deg: Option<f64>,
    /// Helix: vertical speed.
    #[schemars(extend("unit" = "m/s"))]
    pub climb: Option<f64>,
    /// Lemniscate of Gerono a [sin ζs, sin ζs cos ζs]: half width along x.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub a: Option<f64>,
    /// Segment: first point.
    #[schemars(extend("unit" = "m"))]
    pub start: Option<[f64; 3]>,
    /// Segment: last point.
    #[schemars(extend("unit" = "m"))]
    pub end: Option<[f64; 3]>,
    /// Segment: constant speed.
    #[schemars(extend("unit" = "m/s", "exclusiveMinimum" = 0.0))]
    pub speed: Option<f64>,
    /// Spline: rows [t, x, y, z] or [t, x, y, z, yaw_deg], times increasing (a C² cubic
    /// through them, natural ends). In a scenario file, `waypoints = "file.csv"` reads them
    /// from a CSV file next to it.
    #[schemars(extend("unit" = "[s, m, m, m, deg]"))]
    pub waypoints: Option<Vec<Vec<f64>>>,
    /// `[path.attitude]`: roll, pitch and yaw along the path.
    #[serde(default)]
    pub attitude: AttitudeSpec,
}

/// Each shape with the keys it takes (all but `center`, `theta_in_deg` and `phase_deg`
/// required), in the order the reference page lists them.
pub const SHAPES: [(&str, &[&str]); 6] = [
    ("spiral", &["r", "kappa", "zeta", "theta_in_deg", "center", "duration"]),
    ("circle", &["radius", "zeta", "phase_deg", "center", "duration"]),
    ("helix", &["radius", "zeta", "phase_deg", "center", "climb", "duration"]),
    ("lemniscate", &["a", "zeta", "center", "duration"]),
    ("segment", &["start", "end", "speed"]),
    ("spline", &["waypoints"]),
];

const OPTIONAL_SHAPE_KEYS: [&str; 3] = ["center", "theta_in_deg", "phase_deg"];

/// The schema of a path: one alternative per shape, each with its own keys and `attitude`.
fn per_shape(schema: &mut schemars::Schema) {
    let properties = schema.get("properties").cloned().unwrap_or_default();
    let one_of: Vec<serde_json::Value> = SHAPES
        .iter()
        .map(|(shape, keys)| {
            let mut props = serde_json::Map::new();
            props.insert("shape".into(), serde_json::json!({"const": shape}));
            for k in keys.iter().chain(&["attitude"]) {
                props.insert(k.to_string(), properties[k].clone());
            }
            let required: Vec<&str> = std::iter::once("shape").chain(keys.iter().copied().filter(|k| !OPTIONAL_SHAPE_KEYS.contains(k))).collect();
            serde_json::json!({"title": shape, "type": "object", "properties": props, "required": required, "additionalProperties": false})
        })
        .collect();
    let description = schema.get("description").cloned();
    *schema = schemars::json_schema!({"oneOf": one_of});
    if let Some(d) = description {
        schema.insert("description".into(), d);
    }
}

/// Paths built last, by their specs: a sweep or a batch of episodes builds the same path for
/// every run, and building it (the R*-tree of its chords, the arc-length table) cost as much as
/// a second of flight. Built paths are immutable and their clones share everything.
static BUILT: crate::recent::Recent<PathSpec, Path, 4> = crate::recent::Recent::new();

impl PathSpec {
    /// Builds the path, naming any missing, extra or invalid field (a spec built before gives
    /// the path built then).
    pub fn build(&self) -> Result<Path> {
        BUILT.get_or_build(self, || self.build_anew())
    }

    fn build_anew(&self) -> Result<Path> {
        let names = SHAPES.map(|(n, _)| n);
        let Some((_, allowed)) = SHAPES.iter().find(|(n, _)| *n == self.shape) else {
            return Err(Error::field("path.shape", &self.shape, format!("one of {}", names.join(", "))));
        };
        let given = [
            ("duration", self.duration.is_some()),
            ("r", self.r.is_some()),
            ("kappa", self.kappa.is_some()),
            ("zeta", self.zeta.is_some()),
            ("theta_in_deg", self.theta_in_deg.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("phase_deg", self.phase_deg.is_some()),
            ("climb", self.climb.is_some()),
            ("a", self.a.is_some()),
            ("start", self.start.is_some()),
            ("end", self.end.is_some()),
            ("speed", self.speed.is_some()),
            ("waypoints", self.waypoints.is_some()),
        ];
        if let Some((key, _)) = given.iter().find(|(k, g)| *g && !allowed.contains(k)) {
            return Err(Error::field(format!("path.{key}"), "given", format!("no `{key}` for shape '{}' (it takes {})", self.shape, allowed.join(", "))));
        }
        let need = |v: Option<f64>, key: &str| v.ok_or_else(|| Error::field(format!("path.{key}"), "missing", format!("a value for shape '{}'", self.shape)));
        let center = self.center.unwrap_or([0.0; 3]);
        let (shape, duration) = match self.shape.as_str() {
            "spiral" => (
                Shape::Spiral(Spiral {
                    r: need(self.r, "r")?,
                    kappa: need(self.kappa, "kappa")?,
                    zeta: need(self.zeta, "zeta")?,
                    theta_in: self.theta_in_deg.unwrap_or(0.0).to_radians(),
                    center,
                }),
                need(self.duration, "duration")?,
            ),
            "circle" | "helix" => (
                Shape::Circle(Circle {
                    radius: need(self.radius, "radius")?,
                    zeta: need(self.zeta, "zeta")?,
                    phase: self.phase_deg.unwrap_or(0.0).to_radians(),
                    center,
                    climb: if self.shape == "helix" { need(self.climb, "climb")? } else { 0.0 },
                }),
                need(self.duration, "duration")?,
            ),
            "lemniscate" => (Shape::Lemniscate(Lemniscate { a: need(self.a, "a")?, zeta: need(self.zeta, "zeta")?, center }), need(self.duration, "duration")?),
            "segment" => {
                let missing = |key: &str| Error::field(format!("path.{key}"), "missing", "a point [x, y, z] in m");
                let g = Segment { start: self.start.ok_or_else(|| missing("start"))?, end: self.end.ok_or_else(|| missing("end"))?, speed: need(self.speed, "speed")? };
                shapes::validate(&Shape::Segment(g.clone()))?;
                let len = (Vector3::from(g.end) - Vector3::from(g.start)).norm();
                let duration = len / g.speed;
                (Shape::Segment(g), duration)
            }
            _ => {
                let rows = self.waypoints.as_ref().ok_or_else(|| Error::field("path.waypoints", "missing", "rows [t, x, y, z] or [t, x, y, z, yaw_deg]"))?;
                let width = rows.first().map_or(4, Vec::len);
                if let Some(i) = rows.iter().position(|r| r.len() != width || !(width == 4 || width == 5)) {
                    return Err(Error::field(format!("path.waypoints[{i}]"), format!("{:?}", rows[i]), "all rows [t, x, y, z] or all [t, x, y, z, yaw_deg]"));
                }
                let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
                let points: Vec<[f64; 3]> = rows.iter().map(|r| [r[1], r[2], r[3]]).collect();
                let yaw: Option<Vec<f64>> = (width == 5).then(|| rows.iter().map(|r| r[4].to_radians()).collect());
                let sp = Spline::new(&times, &points, yaw.as_deref())?;
                let duration = sp.duration();
                (Shape::Spline(sp), duration)
            }
        };
        let has_yaw = matches!(&self.waypoints, Some(r) if r.first().is_some_and(|w| w.len() == 5));
        Path::new(shape, self.attitude.build(has_yaw)?, duration)
    }
}

#[cfg(test)]
pub(crate) mod tests;
