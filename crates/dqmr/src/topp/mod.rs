//! Time-optimal path parameterization (TOPP) of a fully actuated multirotor on a path's pose
//! profile, by reachability analysis (TOPP-RA: H. Pham, Q.-C. Pham, "A New Approach to
//! Time-Optimal Path Parameterization Based on Reachability Analysis", IEEE T-RO 34(3), 2018).
//!
//! A vehicle that follows the pose `z_d(s)` exactly and only chooses its progress `s(t)` needs
//! the body wrench `W = a(s) s̈ + b(s) ṡ² + c(s)` ([`coefficients`]). The rotors deliver exactly
//! the wrenches of a polytope ([`WrenchSet`]), so every limit is a linear inequality in
//! `(u, x) = (s̈, ṡ²)`. On a grid `s_0 < … < s_N` with `x_{i+1} = x_i + 2 Δ_i u_i` and the
//! constraints of each interval imposed at both its ends (the *interpolation* discretization;
//! [`Discretization`]), the backward pass gives the controllable sets `K_i`, the greedy forward
//! pass inside them the time-optimal profile, and the forward pass alone the reachable sets
//! `L_i`. Every set is the range of one variable over a two-variable polygon, computed exactly by
//! eliminating the other (Fourier–Motzkin, no general LP solver).
//!
//! ```
//! use dqmr::{path::Path, topp::{Options, Topp}, Vehicle};
//! let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 1]\nend = [4, 0, 1]\nspeed = 1.0").unwrap();
//! let vehicle = Vehicle::preset("neo11-tilted").unwrap();
//! let topp = Topp::new(&path, &vehicle, 9.81, 0.0, 4.0, &Options { intervals: 400, ..Options::default() }).unwrap();
//! let p = topp.profile(0.0, 0.0).unwrap();                  // rest to rest, 4 m sideways
//! assert!(p.duration > 1.0 && p.duration < 4.0);
//! assert!((p.t.last().unwrap() - p.duration).abs() < 1e-12);
//! ```

mod catch_up;
mod lp;
pub mod thrust;
mod wrench_set;

#[cfg(test)]
mod tests;

pub use catch_up::CatchUp;
pub use wrench_set::{RotorMargin, WrenchSet};

use crate::allocation::{AllocationOptions, Allocator};
use crate::dynamics::{Environment, Multirotor, State};
use crate::error::{positive, Error, Result};
use crate::path::Path;
use crate::vehicle::{Vehicle, Wrench};
use lp::{project, Row, SLACK};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Cap on `ṡ²`, so that every LP is bounded where nothing else limits the speed (a node
/// where the path stands still). Far above any speed a multirotor reaches on a path in seconds.
const X_CAP: f64 = 1e8;

/// What the vehicle holds of the path while TOPP chooses its progress.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Model {
    /// The whole pose (position and attitude profile), by a body wrench: a fully actuated
    /// vehicle under the linearizing controllers ([`coefficients`], [`WrenchSet::new`]).
    #[default]
    Pose,
    /// The position, the attitude free to point a thrust along body z: a quadrotor, or any
    /// vehicle under SE(3) control ([`thrust::coefficients`], [`WrenchSet::thrust`]).
    Thrust,
}

impl Model {
    /// The model of the controllers that can fly `vehicle` by default: the pose where it is
    /// fully actuated, else the thrust.
    pub fn of(vehicle: &Vehicle) -> Self {
        if vehicle.is_fully_actuated() {
            Model::Pose
        } else {
            Model::Thrust
        }
    }

    /// The rotors' set within `margin`.
    pub fn wrench_set(self, vehicle: &Vehicle, margin: RotorMargin) -> Result<WrenchSet> {
        match self {
            Model::Pose => WrenchSet::new(vehicle, margin),
            Model::Thrust => WrenchSet::thrust(vehicle, margin),
        }
    }

    /// The coefficients of `W(s)` at `s`.
    pub fn coefficients(self, path: &Path, vehicle: &Vehicle, gravity: f64, s: f64) -> Coefficients {
        match self {
            Model::Pose => coefficients(path, vehicle, gravity, s),
            Model::Thrust => thrust::coefficients(path, vehicle, gravity, s),
        }
    }
}

/// Where the limits hold on each grid interval (the two schemes of Pham & Pham).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Discretization {
    /// Node i's limits on `(u_i, x_i)` only. Between nodes a rotor may leave its range by O(Δ).
    Collocation,
    /// Also node i+1's limits on `(u_i, x_i + 2Δu_i)`: every node holds with both the incoming
    /// and the outgoing `s̈`, and between nodes the excess is O(Δ²) (docs/topp.md).
    #[default]
    Interpolation,
}

/// The grid and limits of a TOPP problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Rotor range.
    pub margin: RotorMargin,
    /// Equal grid intervals over `[s0, s1]`, at least 2.
    pub intervals: usize,
    /// Collocation or interpolation.
    pub discretization: Discretization,
    /// Steady wind, world frame, m/s: its rotor drag on the vehicle in the path's pose becomes
    /// part of the wrench the rotors must make ([`air_wrench`]).
    pub wind: Vector3<f64>,
}

impl Default for Options {
    /// The default margin, 1000 intervals, interpolation.
    fn default() -> Self {
        Options { margin: RotorMargin::default(), intervals: 1000, discretization: Discretization::default(), wind: Vector3::zeros() }
    }
}

/// `W(s) = a s̈ + b ṡ² + c`, the body wrench `[f; τ]` (force first) that follows the path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    /// Per unit of `s̈`: `[m Rᵀp'; JΩ]`.
    pub a: Vector6<f64>,
    /// Per unit of `ṡ²`: `[m Rᵀp''; JΩ' + Ω × JΩ]`.
    pub b: Vector6<f64>,
    /// Gravity: `[m g Rᵀe_z; 0]`.
    pub c: Vector6<f64>,
}

/// The coefficients at `s`. With `ṗ = p' ṡ`, `p̈ = p' s̈ + p'' ṡ²` and the body rate `ω = Ω ṡ`,
/// `Ω = 2 vec(q* ⊗ q')`, `ω̇ = Ω s̈ + Ω' ṡ²` with `Ω' = 2 vec(q* ⊗ q'')` (`q'* ⊗ q'` is real):
/// Newton–Euler `f = m Rᵀ(p̈ + g e_z)`, `τ = Jω̇ + ω × Jω` (model (13), docs/model.md).
pub fn coefficients(path: &Path, vehicle: &Vehicle, gravity: f64, s: f64) -> Coefficients {
    let p = path.position_jet(s);
    let pose = path.pose_jet(s);
    let (q, dq, ddq) = (pose.value.real, pose.d1.real, pose.d2.real);
    let r = UnitQuaternion::new_unchecked(q);
    let omega = (q.conjugate() * dq).vector() * 2.0;
    let omega_d = (q.conjugate() * ddq).vector() * 2.0;
    let (m, j) = (vehicle.mass(), vehicle.inertia());
    let stack = |f: Vector3<f64>, t: Vector3<f64>| Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
    let (omega, omega_d) = (Vector3::from(omega), Vector3::from(omega_d));
    Coefficients {
        a: stack(r.inverse_transform_vector(&p.d1) * m, j * omega),
        b: stack(r.inverse_transform_vector(&p.d2) * m, j * omega_d + omega.cross(&(j * omega))),
        c: stack(r.inverse_transform_vector(&Vector3::z()) * (m * gravity), Vector3::zeros()),
    }
}

/// The steady `wind`'s wrench `[f; τ]` (body frame) on `vehicle` hovering in the path's pose at
/// `s`: the rotor drag of the model (docs/model.md) at the rotor speeds that hold that attitude
/// against gravity, from the air crossing the discs at the wind's speed. The drag of the
/// vehicle's own motion along the path (linear in `ṡ`, which `W = a s̈ + b ṡ² + c` has no room
/// for) is left out, as it is without wind.
///
/// ```
/// use dqmr::{path::Path, topp::air_wrench, Vehicle};
/// use nalgebra::Vector3;
/// let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 1]\nend = [4, 0, 1]\nspeed = 1.0").unwrap();
/// let v = Vehicle::preset("neo11-tilted").unwrap();
/// let push = air_wrench(&path, &v, 9.81, &Vector3::new(2.0, 0.0, 0.0), 1.0);
/// // Level, a wind along +x pushes along +x; twice the wind, twice the push.
/// assert!(push.x > 0.0 && push.y.abs() < 1e-9 * push.x);
/// let twice = air_wrench(&path, &v, 9.81, &Vector3::new(4.0, 0.0, 0.0), 1.0);
/// assert!((twice.x - 2.0 * push.x).abs() < 1e-12);
/// ```
pub fn air_wrench(path: &Path, vehicle: &Vehicle, gravity: f64, wind: &Vector3<f64>, s: f64) -> Vector6<f64> {
    let air = Air::new(vehicle, gravity, wind);
    air.at(path, s, &coefficients(path, vehicle, gravity, s))
}

/// What [`air_wrench`] needs of a vehicle, built once for every node of a grid (an allocator's
/// SVD and a copy of the vehicle each node cost more than the drag itself).
struct Air {
    plant: Multirotor,
    allocator: Allocator,
    env: Environment,
}

impl Air {
    fn new(vehicle: &Vehicle, gravity: f64, wind: &Vector3<f64>) -> Self {
        Air {
            plant: Multirotor::new(vehicle.clone(), gravity),
            allocator: Allocator::new(vehicle, AllocationOptions::default()),
            env: Environment { wind: *wind, ..Environment::default() },
        }
    }

    /// [`air_wrench`] at `s`, whose calm coefficients are `calm`.
    fn at(&self, path: &Path, s: f64, calm: &Coefficients) -> Vector6<f64> {
        let hover = self.allocator.allocate(&Wrench::from_force_first(&calm.c));
        let attitude = UnitQuaternion::new_unchecked(path.pose_jet(s).value.real);
        let x = State::from_pose(&path.position(s), &attitude, Vector3::zeros(), Vector3::zeros());
        self.plant.air_and_external(&x, &hover.speeds, &self.env).force_first()
    }
}

/// An interval of `ṡ²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// A time-optimal profile on the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// The nodes `s_i`.
    pub s: Vec<f64>,
    /// `ṡ` at each node (seconds of path per second: 1 is the nominal pace).
    pub s_dot: Vec<f64>,
    /// `s̈` on each interval `[s_i, s_{i+1}]` (one fewer than the nodes), constant there.
    pub s_ddot: Vec<f64>,
    /// Time at each node from the start, s: `t_{i+1} = t_i + 2Δ_i/(ṡ_i + ṡ_{i+1})`, exact for
    /// constant `s̈`.
    pub t: Vec<f64>,
    /// `t` at the last node, s.
    pub duration: f64,
}

/// TOPP on a grid over `[s0, s1]` of a path, for one vehicle, gravity and rotor margin: the
/// constraints `α u + β x <= γ` at every node, ready for the passes.
#[derive(Clone, Debug)]
pub struct Topp {
    s: Vec<f64>,
    /// `rows[i]`: stage i's constraints on `(u_i, x_i)`, normalized so that `|(α, β)| = 1` where
    /// not zero: node i's own first (`own` of them), then node i+1's under interpolation.
    rows: Vec<Vec<Row>>,
    own: usize,
    /// `ṡ²` the node allows at all (the feasible set `X_i`), `None` if none.
    feasible: Vec<Option<Interval>>,
    /// What the rows came from, for the limits between nodes and under an extra wrench.
    coefficients: Vec<Coefficients>,
    /// The steady wind's wrench at each node, taken out of `c` (empty in calm air).
    air: Vec<Vector6<f64>>,
    set: WrenchSet,
    discretization: Discretization,
}

/// The `s̈` range cut by one facet, `e s̈ <= room`: an upper bound, a lower one, or, where `e = 0`
/// and `room < 0`, a limit no `s̈` meets (the range empty, `lo > hi`, for good).
#[inline]
fn cut(range: &mut (f64, f64), e: f64, room: f64) {
    if e > 0.0 {
        range.1 = range.1.min(room / e);
    } else if e < 0.0 {
        range.0 = range.0.max(room / e);
    } else if room < 0.0 {
        *range = (f64::INFINITY, f64::NEG_INFINITY);
    }
}

/// A wrench set's facets `(n, h)` against a TOPP grid's coefficients: `[nᵀa, nᵀb, nᵀc]` at each
/// node, facet by facet ([`Topp::facet_table`]). Clones share it.
#[derive(Clone, Debug)]
pub struct FacetTable {
    rows: Arc<[[f64; 3]]>,
    normals: Arc<[(Vector6<f64>, f64)]>,
}

impl Topp {
    /// The constraints of `path` between `s0` and `s1` on `options.intervals` equal steps, the
    /// pose held ([`Model::Pose`]).
    pub fn new(path: &Path, vehicle: &Vehicle, gravity: f64, s0: f64, s1: f64, options: &Options) -> Result<Self> {
        Self::of(Model::Pose, path, vehicle, gravity, s0, s1, options)
    }

    /// [`Topp::new`] for what `model` holds of the path.
    pub fn of(model: Model, path: &Path, vehicle: &Vehicle, gravity: f64, s0: f64, s1: f64, options: &Options) -> Result<Self> {
        let intervals = options.intervals;
        positive("gravity", gravity)?;
        if !(s0.is_finite() && s1.is_finite() && 0.0 <= s0 && s0 < s1 && s1 <= path.duration() * (1.0 + 1e-12)) {
            return Err(Error::field("topp.range", format!("[{s0}, {s1}]"), format!("0 <= s0 < s1 <= {} (the path's duration)", path.duration())));
        }
        if intervals < 2 {
            return Err(Error::field("topp.intervals", intervals, "at least 2 grid intervals"));
        }
        let set = model.wrench_set(vehicle, options.margin)?;
        let s: Vec<f64> = (0..=intervals).map(|i| s0 + (s1 - s0) * i as f64 / intervals as f64).collect();
        let calm: Vec<Coefficients> = s.iter().map(|&si| model.coefficients(path, vehicle, gravity, si)).collect();
        let air: Vec<Vector6<f64>> = if options.wind == Vector3::zeros() {
            Vec::new()
        } else {
            let air = Air::new(vehicle, gravity, &options.wind);
            s.iter()
                .zip(&calm)
                .map(|(&si, k)| match model {
                    Model::Pose => air.at(path, si, k),
                    Model::Thrust => thrust::air_force(&air, path, vehicle, gravity, si),
                })
                .collect()
        };
        let coefficients: Vec<Coefficients> = calm.iter().zip(air.iter().chain(std::iter::repeat(&Vector6::zeros()))).map(|(k, w)| Coefficients { c: k.c - w, ..*k }).collect();
        Ok(Topp { air, ..Self::from_coefficients(s, &coefficients, &set, options.discretization)? })
    }

    /// The constraints `W(s_i) = a_i u + b_i x + c_i ∈ set` on increasing nodes `s`, for
    /// coefficients of any origin (a model with more terms than [`coefficients`], say).
    pub fn from_coefficients(s: Vec<f64>, coefficients: &[Coefficients], set: &WrenchSet, discretization: Discretization) -> Result<Self> {
        if s.len() < 3 || s.len() != coefficients.len() {
            return Err(Error::field("topp.grid", format!("{} nodes, {} coefficients", s.len(), coefficients.len()), "at least 3 nodes, one set of coefficients each"));
        }
        if let Some(i) = (1..s.len()).find(|&i| s[i] <= s[i - 1] || !s[i].is_finite() || !s[i - 1].is_finite()) {
            return Err(Error::field(format!("topp.grid[{i}]"), s[i], format!("a finite node above the previous one, {}", s[i - 1])));
        }
        if let Some(i) = coefficients.iter().position(|c| !(c.a.iter().chain(&c.b).chain(&c.c).all(|x| x.is_finite()))) {
            return Err(Error::field(format!("topp.grid[{i}]"), s[i], "a node where the path's derivatives are finite"));
        }
        // Node i's limits as (α, β, γ): α u + β x <= γ.
        let raw: Vec<Vec<[f64; 3]>> = coefficients.iter().map(|c| set.facets().map(|(n, h)| [n.dot(&c.a), n.dot(&c.b), h - n.dot(&c.c)]).collect()).collect();
        let normalized = |[alpha, beta, gamma]: [f64; 3]| {
            let norm = alpha.hypot(beta);
            if norm > 0.0 {
                Row { e: alpha / norm, k: beta / norm, r: gamma / norm }
            } else {
                Row { e: 0.0, k: 0.0, r: gamma }
            }
        };
        let last = s.len() - 1;
        let rows: Vec<Vec<Row>> = (0..=last)
            .map(|i| {
                let mut stage: Vec<Row> = raw[i].iter().copied().map(normalized).collect();
                if discretization == Discretization::Interpolation && i < last {
                    // Node i+1's rows at x_{i+1} = x_i + 2Δu_i: (α + 2Δβ) u + β x <= γ.
                    let d2 = 2.0 * (s[i + 1] - s[i]);
                    stage.extend(raw[i + 1].iter().map(|&[a, b, g]| normalized([a + d2 * b, b, g])));
                }
                stage
            })
            .collect();
        let feasible = rows
            .iter()
            .map(|node| {
                let mut sys = node[..set.len()].to_vec();
                sys.extend([Row { e: 0.0, k: -1.0, r: 0.0 }, Row { e: 0.0, k: 1.0, r: X_CAP }]);
                project(&sys).map(|(lo, hi)| Interval { lo, hi })
            })
            .collect();
        Ok(Topp { s, rows, own: set.len(), feasible, coefficients: coefficients.to_vec(), air: Vec::new(), set: set.clone(), discretization })
    }

    /// The same grid and path (and wind) with the rotors' wrenches limited to `set` instead.
    pub fn with_set(&self, set: &WrenchSet) -> Topp {
        let coefficients = &self.coefficients;
        let topp = Self::from_coefficients(self.s.clone(), coefficients, set, self.discretization).expect("a grid and coefficients that built a TOPP");
        Topp { air: self.air.clone(), ..topp }
    }

    /// The grid nodes.
    pub fn grid(&self) -> &[f64] {
        &self.s
    }

    /// The maximum-velocity curve: at each node the largest `ṡ` at which some `s̈` keeps every
    /// rotor in range, or an error at the first node where the pose cannot be held at any speed.
    pub fn max_velocity_curve(&self) -> Result<Vec<f64>> {
        self.feasible.iter().zip(&self.s).map(|(x, s)| x.map(|x| x.hi.sqrt()).ok_or_else(|| self.unreachable_pose(*s))).collect()
    }

    /// The interval `[s_i, s_{i+1}]` that holds `s` (the first or last one outside the grid).
    pub fn interval_of(&self, s: f64) -> usize {
        self.s.partition_point(|&si| si <= s).clamp(1, self.s.len() - 1) - 1
    }

    /// The coefficients at `s`, linear between the nodes around it (exact at the nodes).
    pub fn coefficients_at(&self, s: f64) -> Coefficients {
        let i = self.interval_of(s);
        let theta = ((s - self.s[i]) / self.step(i)).clamp(0.0, 1.0);
        let (p, q) = (&self.coefficients[i], &self.coefficients[i + 1]);
        Coefficients { a: p.a.lerp(&q.a, theta), b: p.b.lerp(&q.b, theta), c: p.c.lerp(&q.c, theta) }
    }

    /// The wrench set of the rotor margin.
    pub fn wrench_set(&self) -> &WrenchSet {
        &self.set
    }

    /// The `s̈` that keep the wrench in `set` (the margin's, [`Topp::wrench_set`], or another)
    /// at `s` and `ṡ² = x` when the vehicle also needs the body wrench `extra` (force first;
    /// what feedback adds to the path's own wrench, say): every facet
    /// `nᵀ(a u + b x + c + extra) <= h` bounds u alone, with the coefficients of
    /// [`Topp::coefficients_at`]. Above the maximum-velocity curve no `s̈` does, and the range
    /// comes out empty, `lo > hi`.
    pub fn acceleration_range(&self, set: &WrenchSet, s: f64, x: f64, extra: &Vector6<f64>) -> (f64, f64) {
        self.acceleration_ranges(set, s, [x], extra)[0]
    }

    /// `set`'s facets against the coefficients at every node, for
    /// [`Topp::acceleration_ranges_in`].
    pub fn facet_table(&self, set: &WrenchSet) -> FacetTable {
        self.table(set, false)
    }

    /// [`Topp::facet_table`] in calm air: for an extra wrench that estimates the wind's itself
    /// (a disturbance observer's), which the steady wind's would count twice.
    pub fn facet_table_in_calm_air(&self, set: &WrenchSet) -> FacetTable {
        self.table(set, true)
    }

    fn table(&self, set: &WrenchSet, calm: bool) -> FacetTable {
        let air = |i: usize| if calm { self.air.get(i).copied().unwrap_or_default() } else { Vector6::zeros() };
        let rows = self.coefficients.iter().enumerate().flat_map(|(i, k)| set.facets().map(move |(n, _)| [n.dot(&k.a), n.dot(&k.b), n.dot(&(k.c + air(i)))])).collect();
        FacetTable { rows, normals: set.facets().map(|(n, h)| (*n, h)).collect::<Vec<_>>().into() }
    }

    /// [`Topp::acceleration_ranges`] from a [`FacetTable`] of this grid: `nᵀa`, `nᵀb` and `nᵀc`
    /// interpolated between the nodes as the coefficients are (the same ranges to rounding),
    /// `nᵀextra` once per facet. The time-optimal governor asks this at every control step.
    ///
    /// # Panics
    /// With a table of a grid of another length (a table belongs to the grid that made it).
    pub fn acceleration_ranges_in<const N: usize>(&self, table: &FacetTable, s: f64, xs: [f64; N], extra: &Vector6<f64>) -> [(f64, f64); N] {
        let facets = table.normals.len();
        assert_eq!(table.rows.len(), self.s.len() * facets, "a facet table of another TOPP grid");
        let i = self.interval_of(s);
        let theta = ((s - self.s[i]) / self.step(i)).clamp(0.0, 1.0);
        let (here, next) = (&table.rows[i * facets..(i + 1) * facets], &table.rows[(i + 1) * facets..(i + 2) * facets]);
        let lerp = |a: f64, b: f64| a + (b - a) * theta;
        let mut ranges = [(f64::NEG_INFINITY, f64::INFINITY); N];
        let free = *extra == Vector6::zeros();
        for ((p, q), (n, h)) in here.iter().zip(next).zip(table.normals.iter()) {
            let (e, nb) = (lerp(p[0], q[0]), lerp(p[1], q[1]));
            let rest = lerp(p[2], q[2]) + if free { 0.0 } else { n.dot(extra) };
            for (range, x) in ranges.iter_mut().zip(xs) {
                cut(range, e, h - (nb * x + rest));
            }
        }
        ranges
    }

    /// [`Topp::acceleration_range`] at one `s` for several `ṡ²`, the coefficients and each
    /// facet's `nᵀa` taken once.
    pub fn acceleration_ranges<const N: usize>(&self, set: &WrenchSet, s: f64, xs: [f64; N], extra: &Vector6<f64>) -> [(f64, f64); N] {
        let k = self.coefficients_at(s);
        let rests = xs.map(|x| k.b * x + k.c + extra);
        let mut ranges = [(f64::NEG_INFINITY, f64::INFINITY); N];
        for (n, h) in set.facets() {
            let e = n.dot(&k.a);
            for (range, rest) in ranges.iter_mut().zip(&rests) {
                cut(range, e, h - n.dot(rest));
            }
        }
        ranges
    }

    fn unreachable_pose(&self, s: f64) -> Error {
        Error::Infeasible(format!("TOPP: at s = {s:.4} the rotors cannot hold the path's pose at any speed within the margin"))
    }

    fn step(&self, i: usize) -> f64 {
        self.s[i + 1] - self.s[i]
    }

    /// Controllable sets `K_i` (Pham & Pham): the `ṡ²` at node i from which
    /// some admissible control sequence ends at the last node with `ṡ² ∈ end`. `None` where empty
    /// (and before it).
    pub fn controllable_sets(&self, end: Interval) -> Vec<Option<Interval>> {
        self.controllable(self.s.len() - 1, end)
    }

    /// `K_i` for `i <= last`, with `K_last = end ∩ X_last`.
    fn controllable(&self, last: usize, end: Interval) -> Vec<Option<Interval>> {
        let mut k = vec![None; last + 1];
        k[last] = self.feasible[last].and_then(|x| intersect(x, end));
        let mut sys = Vec::with_capacity(self.rows[0].len() + 4);
        for i in (0..last).rev() {
            let Some(next) = k[i + 1] else { break };
            let d2 = 2.0 * self.step(i);
            // Eliminate u: x + 2Δu ∈ K_{i+1}, x >= 0, node i's rotor limits.
            sys.clear();
            sys.extend_from_slice(&self.rows[i]);
            sys.extend([Row { e: d2, k: 1.0, r: next.hi }, Row { e: -d2, k: -1.0, r: -next.lo }, Row { e: 0.0, k: -1.0, r: 0.0 }, Row { e: 0.0, k: 1.0, r: X_CAP }]);
            k[i] = project(&sys).map(|(lo, hi)| Interval { lo, hi });
        }
        k
    }

    /// Reachable sets `L_i` (Pham & Pham): the `ṡ²` at node i that admissible
    /// controls reach from `ṡ² ∈ start` at the first node (each within the node's feasible set).
    /// `None` where empty (and after it).
    pub fn reachable_sets(&self, start: Interval) -> Vec<Option<Interval>> {
        let n = self.s.len();
        let mut l = vec![None; n];
        l[0] = self.feasible[0].and_then(|x| intersect(x, start));
        let mut sys = Vec::with_capacity(self.rows[0].len() + 4);
        for i in 0..n - 1 {
            let Some(here) = l[i] else { break };
            let d2 = 2.0 * self.step(i);
            // y = x + 2Δu: with u = (y − x)/2Δ, row α u + β x <= γ becomes
            // (β − α/2Δ) x + (α/2Δ) y <= γ; eliminate x ∈ L_i.
            sys.clear();
            sys.extend(self.rows[i].iter().map(|r| Row { e: r.k - r.e / d2, k: r.e / d2, r: r.r }));
            sys.extend([Row { e: 1.0, k: 0.0, r: here.hi }, Row { e: -1.0, k: 0.0, r: -here.lo }, Row { e: 0.0, k: -1.0, r: 0.0 }, Row { e: 0.0, k: 1.0, r: X_CAP }]);
            l[i + 1] = project(&sys).map(|(lo, hi)| Interval { lo, hi }).and_then(|y| self.feasible[i + 1].and_then(|x| intersect(x, y)));
        }
        l
    }

    /// The time-optimal profile from `ṡ = s_dot0` at the first node to `ṡ = s_dot1` at the last
    /// (TOPP-RA's two passes), or an error if no admissible profile joins them.
    pub fn profile(&self, s_dot0: f64, s_dot1: f64) -> Result<Profile> {
        crate::error::non_negative("s_dot0", s_dot0)?;
        crate::error::non_negative("s_dot1", s_dot1)?;
        let last = self.s.len() - 1;
        self.profile_to(last, s_dot0 * s_dot0, s_dot1 * s_dot1).ok_or_else(|| {
            Error::Infeasible(format!("TOPP: no admissible profile from ṡ = {s_dot0} at s = {:.4} to ṡ = {s_dot1} at s = {:.4} within the rotor margin", self.s[0], self.s[last]))
        })
    }

    /// The time-optimal profile over nodes `0..=last` from `ṡ² = x0` to `ṡ² = x1`: the backward
    /// pass for `K_i`, then the greedy forward pass that takes the largest `u_i` keeping
    /// `x_{i+1} ∈ K_{i+1}`.
    fn profile_to(&self, last: usize, x0: f64, x1: f64) -> Option<Profile> {
        let tol = |x: f64| SLACK * (1.0 + x);
        let k = self.controllable(last, Interval { lo: x1, hi: x1 });
        let k0 = k[0]?;
        if x0 < k0.lo - tol(k0.lo) || x0 > k0.hi + tol(k0.hi) {
            return None;
        }
        let mut x = x0.clamp(k0.lo, k0.hi);
        let mut s_dot = Vec::with_capacity(last + 1);
        let mut s_ddot = Vec::with_capacity(last);
        let mut t = Vec::with_capacity(last + 1);
        s_dot.push(x.sqrt());
        t.push(0.0);
        for i in 0..last {
            let next = k[i + 1]?;
            let d2 = 2.0 * self.step(i);
            // With x fixed, every row bounds u alone.
            let (mut lo, mut hi) = ((next.lo - x) / d2, (next.hi - x) / d2);
            for r in &self.rows[i] {
                if r.e > 0.0 {
                    hi = hi.min((r.r - r.k * x) / r.e);
                } else if r.e < 0.0 {
                    lo = lo.max((r.r - r.k * x) / r.e);
                }
            }
            if lo > hi + tol(hi.abs()) {
                return None;
            }
            let u = hi.max(lo);
            let x_next = (x + d2 * u).clamp(next.lo, next.hi).max(0.0);
            let v = x_next.sqrt();
            let dt = self.step(i) * 2.0 / (s_dot[i] + v);
            if !dt.is_finite() {
                return None; // at rest on two nodes in a row: the profile never moves on
            }
            s_ddot.push((x_next - x) / d2);
            t.push(t[i] + dt);
            s_dot.push(v);
            x = x_next;
        }
        let duration = t[last];
        Some(Profile { s: self.s[..=last].to_vec(), s_dot, s_ddot, t, duration })
    }
}

fn intersect(a: Interval, b: Interval) -> Option<Interval> {
    let (lo, hi) = (a.lo.max(b.lo), a.hi.min(b.hi));
    (lo <= hi).then_some(Interval { lo, hi })
}
