//! Generically tilted multirotors: rotor geometry, the allocation matrix, presets, feasibility.
//!
//! Rotor `i` sits at `p_i` (body frame) with unit axis `z_i` and spin `σ_i` (+1 ccw seen from
//! above its axis, −1 cw). At speed `w_i` it gives thrust `k_f w_i²` along `z_i` and drag torque
//! `−σ_i k_m k_f w_i²` along `z_i`, so the body wrench is `[f; τ] = A w²` with column
//! `[k_f z_i ; k_f (p_i × z_i − σ_i k_m z_i)]` (docs/vehicles.md). Note that the wrench here is ordered
//! force first, while the paper's input (17) is torque first; [`Wrench`] keeps the two apart.
//!
//! ```
//! use dqmr::Vehicle;
//! let v = Vehicle::preset("neo11").unwrap();
//! assert_eq!(v.rank(), 6);
//! let w = v.hover_speeds().unwrap();
//! let lift: f64 = v.wrench(&w.component_mul(&w)).force.z;
//! assert!((lift - v.mass() * 9.81).abs() < 1e-9);
//! ```

use crate::error::{finite, non_negative, positive, Error, Result};
use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, Unit, Vector3, Vector6};
use serde::{Deserialize, Serialize};

mod spec;

pub use spec::{crazyflie, neo11, x500, InertiaSpec, MotorSpec, Quadrotor, RotorSpec, RotorsInertia, VehicleSpec, PRESETS};

/// Most rotors a vehicle may have. Per-step vectors are this long so that nothing allocates;
/// entries past [`Vehicle::n_rotors`] are zero.
pub const MAX_ROTORS: usize = 12;

/// One number per rotor (speeds, squared speeds), zero past the vehicle's rotor count.
pub type RotorVector = SVector<f64, MAX_ROTORS>;

/// The 6×[`MAX_ROTORS`] allocation matrix, rows `[f; τ]`, zero columns past the rotor count.
pub type AllocationMatrix = SMatrix<f64, 6, MAX_ROTORS>;

/// Default gravity, m/s² (RotorS uses 9.8).
pub const GRAVITY: f64 = 9.81;

/// A body-frame force and torque about the centre of mass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force, N, body frame.
    pub force: Vector3<f64>,
    /// Torque about the CoM, N m, body frame.
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// `[f; τ]`, the row order of the allocation matrix.
    pub fn force_first(&self) -> Vector6<f64> {
        let mut w = Vector6::zeros();
        w.fixed_rows_mut::<3>(0).copy_from(&self.force);
        w.fixed_rows_mut::<3>(3).copy_from(&self.torque);
        w
    }

    /// From `[f; τ]`.
    pub fn from_force_first(w: &Vector6<f64>) -> Self {
        Wrench { force: w.fixed_rows::<3>(0).into(), torque: w.fixed_rows::<3>(3).into() }
    }

    /// `u = [τ; f]`, the order of the paper's input (17).
    pub fn torque_first(&self) -> Vector6<f64> {
        let mut u = Vector6::zeros();
        u.fixed_rows_mut::<3>(0).copy_from(&self.torque);
        u.fixed_rows_mut::<3>(3).copy_from(&self.force);
        u
    }

    /// From `u = [τ; f]`.
    pub fn from_torque_first(u: &Vector6<f64>) -> Self {
        Wrench { torque: u.fixed_rows::<3>(0).into(), force: u.fixed_rows::<3>(3).into() }
    }
}

impl std::ops::Add for Wrench {
    type Output = Wrench;
    fn add(self, o: Wrench) -> Wrench {
        Wrench { force: self.force + o.force, torque: self.torque + o.torque }
    }
}

impl std::ops::Sub for Wrench {
    type Output = Wrench;
    fn sub(self, o: Wrench) -> Wrench {
        Wrench { force: self.force - o.force, torque: self.torque - o.torque }
    }
}

/// Direction of rotation, seen from above along the rotor's own axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Spin {
    /// Counter-clockwise: the reaction torque on the body is along −z_i.
    Ccw,
    /// Clockwise.
    Cw,
}

// By hand, so that anything but the two names (`spin = 1`) is refused listing them.
impl<'de> Deserialize<'de> for Spin {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Name;
        impl serde::de::Visitor<'_> for Name {
            type Value = Spin;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"ccw\" or \"cw\"")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Spin, E> {
                match v {
                    "ccw" => Ok(Spin::Ccw),
                    "cw" => Ok(Spin::Cw),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(Name)
    }
}

impl Spin {
    /// σ_i: +1 for ccw, −1 for cw.
    pub fn sign(self) -> f64 {
        match self {
            Spin::Ccw => 1.0,
            Spin::Cw => -1.0,
        }
    }
}

/// One rotor with its motor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rotor {
    /// Hub position in the body frame, m.
    pub position: Vector3<f64>,
    /// Unit thrust axis in the body frame.
    pub axis: Unit<Vector3<f64>>,
    /// Spin direction.
    pub spin: Spin,
    /// Thrust coefficient, N s² (thrust = k_f w²).
    pub k_f: f64,
    /// Drag-to-thrust ratio, m (drag torque = k_m k_f w²).
    pub k_m: f64,
    /// Lowest commandable speed, rad/s.
    pub w_min: f64,
    /// Highest speed, rad/s.
    pub w_max: f64,
    /// Motor time constant when speeding up, s (0: instantaneous).
    pub tau_up: f64,
    /// Motor time constant when slowing down, s.
    pub tau_down: f64,
    /// Rotor drag, N/(rad/s · m/s): force −c |w| v_⊥ against the air speed across the disc.
    pub drag: f64,
}

/// A rigid multirotor: mass, inertia and rotors, with its allocation analysis precomputed.
#[derive(Clone, Debug)]
pub struct Vehicle {
    name: String,
    mass: f64,
    inertia: Matrix3<f64>,
    rotors: Vec<Rotor>,
    a: AllocationMatrix,
    singular_values: Vec<f64>,
    rank: usize,
}

/// Relative tolerance on singular values when counting the rank.
const RANK_TOL: f64 = 1e-9;

impl Vehicle {
    /// Builds and validates a vehicle. Errors name the offending field.
    pub fn new(name: &str, mass: f64, inertia: Matrix3<f64>, rotors: Vec<Rotor>) -> Result<Self> {
        positive("vehicle.mass", mass)?;
        finite("vehicle.inertia", inertia.as_slice())?;
        if (inertia - inertia.transpose()).norm() > 1e-12 * inertia.norm() {
            return Err(Error::field("vehicle.inertia", format!("{inertia:?}"), "a symmetric matrix"));
        }
        if inertia.cholesky().is_none() {
            return Err(Error::field("vehicle.inertia", format!("{:?}", inertia.symmetric_eigenvalues().as_slice()), "a positive-definite matrix (all eigenvalues > 0)"));
        }
        if rotors.is_empty() || rotors.len() > MAX_ROTORS {
            return Err(Error::field("vehicle.rotors", rotors.len(), format!("1 to {MAX_ROTORS} rotors")));
        }
        for (i, r) in rotors.iter().enumerate() {
            validate_rotor(&format!("vehicle.rotors[{i}]"), r)?;
        }
        let mut a = AllocationMatrix::zeros();
        for (i, r) in rotors.iter().enumerate() {
            let z = r.axis.into_inner();
            let torque = r.position.cross(&z) - z * (r.spin.sign() * r.k_m);
            a.fixed_view_mut::<3, 1>(0, i).copy_from(&(z * r.k_f));
            a.fixed_view_mut::<3, 1>(3, i).copy_from(&(torque * r.k_f));
        }
        let used = DMatrix::from_fn(6, rotors.len(), |i, j| a[(i, j)]);
        let mut singular_values: Vec<f64> = used.singular_values().iter().copied().collect();
        singular_values.sort_by(|x, y| y.total_cmp(x));
        singular_values.resize(6, 0.0);
        let rank = singular_values.iter().filter(|s| **s > RANK_TOL * singular_values[0]).count();
        Ok(Vehicle { name: name.to_string(), mass, inertia, rotors, a, singular_values, rank })
    }

    /// A named preset with its defaults: `neo11`, `neo11-tilted`, `hex-coplanar`, `crazyflie`,
    /// `x500` ([`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self> {
        VehicleSpec { preset: Some(name.to_string()), ..Default::default() }.build()
    }

    /// Vehicle name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Mass, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Inertia about the CoM in the body frame, kg m².
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.inertia
    }
    /// The rotors.
    pub fn rotors(&self) -> &[Rotor] {
        &self.rotors
    }
    /// Number of rotors n.
    pub fn n_rotors(&self) -> usize {
        self.rotors.len()
    }
    /// The allocation matrix `A` (rows `[f; τ]`), padded with zero columns to [`MAX_ROTORS`].
    pub fn allocation_matrix(&self) -> &AllocationMatrix {
        &self.a
    }
    /// Singular values of `A`, largest first (six of them, zero-padded when n < 6).
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }
    /// Numerical rank of `A`.
    pub fn rank(&self) -> usize {
        self.rank
    }
    /// Whether force and torque can be set independently (rank 6).
    pub fn is_fully_actuated(&self) -> bool {
        self.rank == 6
    }

    /// Refuses, naming `needed_by`, unless the vehicle is fully actuated.
    pub fn require_full_actuation(&self, needed_by: &str) -> Result<()> {
        if self.is_fully_actuated() {
            Ok(())
        } else {
            Err(Error::NotFullyActuated { vehicle: self.name.clone(), rank: self.rank, sigma_min: self.singular_values[5], needed_by: needed_by.to_string() })
        }
    }

    /// Refuses, naming `needed_by`, unless the rotors can push along the body z axis and turn
    /// the vehicle about each of its axes independently (`f_z`, `τ_x`, `τ_y`, `τ_z` in the range
    /// of `A`): what an underactuated controller asks of a quadrotor, a coplanar airframe, and
    /// of a fully actuated one too.
    pub fn require_thrust_and_torques(&self, needed_by: &str) -> Result<()> {
        let used = DMatrix::from_fn(6, self.rotors.len(), |i, j| self.a[(i, j)]);
        let svd = used.svd(true, false);
        let u = svd.u.as_ref().expect("U asked for");
        let range: Vec<_> = (0..svd.singular_values.len()).filter(|&k| svd.singular_values[k] > RANK_TOL * self.singular_values[0]).map(|k| u.column(k)).collect();
        let missing = [(2, "a thrust along body z"), (3, "a roll torque"), (4, "a pitch torque"), (5, "a yaw torque")].into_iter().find(|(k, _)| {
            let e = nalgebra::DVector::from_fn(6, |i, _| if i == *k { 1.0 } else { 0.0 });
            let projected = range.iter().fold(nalgebra::DVector::zeros(6), |p, c| p + c * c.dot(&e));
            (e - projected).norm() > 1e-6
        });
        match missing {
            None => Ok(()),
            Some((_, what)) => {
                Err(Error::field("vehicle.rotors", format!("{} (rank {})", self.name, self.rank), format!("rotors that can make {what} on their own (needed by {needed_by})")))
            }
        }
    }

    /// Body wrench `A w²` of the rotor speeds squared (thrust and rotor drag torque only).
    #[inline]
    pub fn wrench(&self, speeds_squared: &RotorVector) -> Wrench {
        // Over the vehicle's rotors only, in the order of the full product: the columns past
        // them are zero and would add zeros (a hexarotor's in half the flops, 1% of a flight).
        let a = &self.a;
        let f = (1..self.rotors.len()).fold(a.column(0) * speeds_squared[0], |f, i| f + a.column(i) * speeds_squared[i]);
        Wrench::from_force_first(&f)
    }

    /// Per-rotor bounds on the squared speed, `(w_min², w_max²)`, zero past the rotor count.
    pub fn squared_speed_bounds(&self) -> (RotorVector, RotorVector) {
        let mut lo = RotorVector::zeros();
        let mut hi = RotorVector::zeros();
        for (i, r) in self.rotors.iter().enumerate() {
            lo[i] = r.w_min * r.w_min;
            hi[i] = r.w_max * r.w_max;
        }
        (lo, hi)
    }

    /// The wrench that holds the vehicle level and still against gravity `g`.
    pub fn hover_wrench(&self, g: f64) -> Wrench {
        Wrench { force: Vector3::new(0.0, 0.0, self.mass * g), torque: Vector3::zeros() }
    }

    /// Rotor speeds that hover level at the default gravity: the least-norm `w²` with `A w² =`
    /// [`Self::hover_wrench`]. Fails if that needs a speed outside a rotor's limits.
    pub fn hover_speeds(&self) -> Result<RotorVector> {
        self.hover_speeds_with_gravity(GRAVITY)
    }

    /// [`Self::hover_speeds`] for gravity `g`.
    pub fn hover_speeds_with_gravity(&self, g: f64) -> Result<RotorVector> {
        let n = self.n_rotors();
        let used = DMatrix::from_fn(6, n, |i, j| self.a[(i, j)]);
        let target = self.hover_wrench(g).force_first();
        let u = used
            .clone()
            .svd(true, true)
            .solve(&nalgebra::DVector::from_column_slice(target.as_slice()), RANK_TOL)
            .map_err(|e| Error::Infeasible(format!("hover allocation failed: {e}")))?;
        let achieved = &used * &u;
        let residual = (achieved - nalgebra::DVector::from_column_slice(target.as_slice())).norm();
        if residual > 1e-9 * target.norm() {
            return Err(Error::Infeasible(format!("vehicle '{}' cannot produce its hover wrench: residual {residual:.3e} N", self.name)));
        }
        let mut w = RotorVector::zeros();
        for (i, r) in self.rotors.iter().enumerate() {
            if !(r.w_min * r.w_min..=r.w_max * r.w_max).contains(&u[i]) {
                return Err(Error::Infeasible(format!(
                    "vehicle '{}' cannot hover: rotor {i} would need w² = {:.4e} (rad/s)², outside [{:.4e}, {:.4e}]",
                    self.name,
                    u[i],
                    r.w_min * r.w_min,
                    r.w_max * r.w_max
                )));
            }
            w[i] = u[i].sqrt();
        }
        Ok(w)
    }

    /// Largest horizontal body force available while hovering level with zero torque, in the
    /// body-frame direction at angle `heading` (rad) from x ([`Self::line_extreme`] with
    /// `base = [0, 0, m g, 0, 0, 0]`, `direction = [cos h, sin h, 0, 0, 0, 0]` over the rotors'
    /// whole range). Returns 0 when even hovering is out of reach.
    pub fn lateral_force(&self, heading: f64, g: f64) -> f64 {
        let (lo, hi) = self.squared_speed_bounds();
        let base = Vector6::new(0.0, 0.0, self.mass * g, 0.0, 0.0, 0.0);
        let direction = Vector6::new(heading.cos(), heading.sin(), 0.0, 0.0, 0.0, 0.0);
        self.line_extreme(&base, &direction, &lo, &hi).map_or(0.0, |t| t.max(0.0))
    }

    /// The pure thrusts along body z the rotors make with `lo <= w² <= hi` (no sideways force,
    /// no torque): `[T_lo, T_hi]`, N, or `None` if they make none.
    pub fn thrust_range(&self, lo: &RotorVector, hi: &RotorVector) -> Option<(f64, f64)> {
        let z = Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let top = self.line_extreme(&Vector6::zeros(), &z, lo, hi)?;
        let bottom = -self.line_extreme(&Vector6::zeros(), &-z, lo, hi)?;
        (bottom <= top).then_some((bottom, top))
    }

    /// The largest `t` with `A w² = base + t direction` and `lo <= w² <= hi`: a linear program
    /// in `w²` (clarabel), `None` where it has no solution.
    pub fn line_extreme(&self, base: &Vector6<f64>, direction: &Vector6<f64>, lo: &RotorVector, hi: &RotorVector) -> Option<f64> {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
        let n = self.n_rotors();
        // Unknowns [s_1..s_n, t] with w_i² = s_i hi_i keep the problem well scaled.
        let mut rows: Vec<Vec<f64>> = Vec::with_capacity(6 + 2 * n);
        for k in 0..6 {
            let mut row: Vec<f64> = (0..n).map(|i| self.a[(k, i)] * hi[i]).collect();
            row.push(-direction[k]);
            rows.push(row);
        }
        for sign in [1.0, -1.0] {
            for i in 0..n {
                let mut row = vec![0.0; n + 1];
                row[i] = sign;
                rows.push(row);
            }
        }
        let a = CscMatrix::from(rows.iter().map(|r| r.iter()));
        let mut b = vec![0.0; 6 + 2 * n];
        b[..6].copy_from_slice(base.as_slice());
        for i in 0..n {
            b[6 + i] = 1.0;
            b[6 + n + i] = -lo[i] / hi[i];
        }
        let mut q = vec![0.0; n + 1];
        q[n] = -1.0;
        let p = CscMatrix::<f64>::zeros((n + 1, n + 1));
        let cones = [ZeroConeT(6), NonnegativeConeT(2 * n)];
        let settings = DefaultSettingsBuilder::default().verbose(false).build().expect("valid settings");
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved).then(|| solver.solution.x[n])
    }

    /// The lateral force available at hover in every horizontal direction: the minimum of
    /// [`Self::lateral_force`] over `directions` equally spaced headings. N.
    pub fn max_lateral_force(&self, directions: usize) -> f64 {
        (0..directions.max(1)).map(|k| self.lateral_force(std::f64::consts::TAU * k as f64 / directions.max(1) as f64, GRAVITY)).fold(f64::INFINITY, f64::min)
    }

    /// Largest steady roll or pitch angle (rad) that can be held at hover: the tilt at which the
    /// weight's body-frame horizontal component `m g sin θ` uses up the lateral force, ignoring
    /// that the vertical requirement drops to `m g cos θ` (so it is slightly conservative).
    pub fn max_hover_tilt(&self, directions: usize) -> f64 {
        (self.max_lateral_force(directions) / (self.mass * GRAVITY)).min(1.0).asin()
    }
}

/// Largest wrench one rotor may make, N and N m.
pub const MAX_ROTOR_WRENCH: f64 = 1e12;

fn validate_rotor(field: &str, r: &Rotor) -> Result<()> {
    finite(&format!("{field}.position"), r.position.as_slice())?;
    let z = r.axis.into_inner();
    if !z.iter().all(|x| x.is_finite()) || (z.norm() - 1.0).abs() > 1e-9 {
        return Err(Error::field(format!("{field}.axis"), format!("{:?}", z.as_slice()), "a unit vector"));
    }
    positive(&format!("{field}.k_f"), r.k_f)?;
    non_negative(&format!("{field}.k_m"), r.k_m)?;
    non_negative(&format!("{field}.w_min"), r.w_min)?;
    positive(&format!("{field}.w_max"), r.w_max)?;
    if r.w_min >= r.w_max {
        return Err(Error::field(format!("{field}.w_min"), r.w_min, format!("less than w_max = {}", r.w_max)));
    }
    // Beyond this the allocation matrix and its decompositions overflow (a 1e200 arm hung the
    // SVD); no vehicle comes near it.
    let wrench = r.k_f * r.w_max * r.w_max * (1.0 + r.position.norm() + r.k_m);
    if !(wrench.is_finite() && wrench < MAX_ROTOR_WRENCH) {
        return Err(Error::field(
            format!("{field}.k_f"),
            format!("{:e}", r.k_f),
            format!(
                "a rotor whose largest wrench k_f w_max² (1 + |position| + k_m) is under {MAX_ROTOR_WRENCH:e} N, N m (got {wrench:e} with w_max = {}, |position| = {:e} m)",
                r.w_max,
                r.position.norm()
            ),
        ));
    }
    non_negative(&format!("{field}.tau_up"), r.tau_up)?;
    non_negative(&format!("{field}.tau_down"), r.tau_down)?;
    non_negative(&format!("{field}.drag"), r.drag)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_of_the_presets() {
        for name in ["neo11", "neo11-tilted"] {
            let v = Vehicle::preset(name).unwrap();
            assert_eq!(v.rank(), 6, "{name}");
            assert!(v.require_full_actuation("test").is_ok());
        }
        // The Crazyflie's moments are RotorPy's with Jzz lowered to the nearest rigid body's.
        let quad = Vehicle::preset("crazyflie").unwrap();
        let [jxx, jyy, jzz] = crazyflie::ROTORPY_INERTIA;
        assert_eq!(quad.rank(), 4);
        assert!(quad.inertia()[(2, 2)] == jxx + jyy && (jzz - quad.inertia()[(2, 2)]) / jzz < 0.011);
        // A flat X hovers on four equal speeds, √(m g / 4 k_f): its arms and spins balance.
        for (name, q) in [("crazyflie", crazyflie::AIRFRAME), ("x500", x500::AIRFRAME)] {
            let w = Vehicle::preset(name).unwrap().hover_speeds_with_gravity(9.81).unwrap();
            let expected = (q.mass * 9.81 / (4.0 * q.k_f)).sqrt();
            assert!((0..4).all(|i| (w[i] - expected).abs() < 1e-9 * expected), "{name}: {w:?} vs {expected}");
        }
        let flat = Vehicle::preset("hex-coplanar").unwrap();
        assert_eq!(flat.rank(), 4);
        let err = flat.require_full_actuation("maneuver regulation").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("rank 4") && msg.contains("maneuver regulation"), "{msg}");
    }

    #[test]
    fn allocation_columns_from_first_principles() {
        // Rotor 0 of neo11-tilted at 30°: thrust along its axis, torque p × f minus drag.
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let r = &v.rotors()[0];
        let mut u = RotorVector::zeros();
        u[0] = 1.0e5;
        let w = v.wrench(&u);
        let thrust = r.axis.into_inner() * (r.k_f * 1.0e5);
        assert!((w.force - thrust).norm() < 1e-12);
        let drag = -r.axis.into_inner() * (r.k_m * r.k_f * 1.0e5); // ccw: reaction along −z_i
        assert!((w.torque - (r.position.cross(&thrust) + drag)).norm() < 1e-12);
    }

    #[test]
    fn the_wrench_over_the_rotors_is_the_padded_product_to_the_bit() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let u = RotorVector::from_fn(|i, _| if i < v.n_rotors() { 1.0e5 * (1.0 + 0.37 * i as f64) } else { 0.0 });
        assert_eq!(v.wrench(&u).force_first().map(f64::to_bits), (v.allocation_matrix() * u).map(f64::to_bits));
    }

    #[test]
    fn hover_speeds_reproduce_the_weight() {
        for name in ["neo11", "neo11-tilted", "hex-coplanar"] {
            let v = Vehicle::preset(name).unwrap();
            let w = v.hover_speeds().unwrap();
            let wr = v.wrench(&w.component_mul(&w));
            let weight = v.mass() * GRAVITY;
            assert!((wr.force - Vector3::new(0.0, 0.0, weight)).norm() < 1e-9 * weight, "{name}");
            assert!(wr.torque.norm() < 1e-9, "{name}");
            // Independent: by symmetry every rotor carries a sixth of the weight along its axis.
            let cant = v.rotors()[0].axis.z.acos();
            let w_expected = (weight / 6.0 / cant.cos() / v.rotors()[0].k_f).sqrt();
            for i in 0..6 {
                assert!((w[i] - w_expected).abs() < 1e-6 * w_expected, "{name} rotor {i}");
            }
        }
    }

    #[test]
    fn lateral_force_matches_design_figures_and_the_allocator() {
        // The first design estimated about 4% of the weight at the RotorS ±5° cant, 18.6% at 20° and 29.6%
        // at 30°; this LP, worst direction of 72, gives 4.4%, 18.2% and 28.9% (docs/vehicles.md).
        let weight = neo11::MASS * GRAVITY;
        let tilted = |deg: f64| VehicleSpec { preset: Some("neo11-tilted".into()), cant_deg: Some(deg), ..Default::default() }.build().unwrap();
        for (deg, design) in [(5.0, 0.04), (20.0, 0.186), (30.0, 0.296)] {
            let v = tilted(deg);
            let f = v.max_lateral_force(72);
            assert!((f / weight - design).abs() < 0.01, "{deg}°: {}", f / weight);
            // Independent check with the allocator, in the worst direction: just inside the LP
            // optimum the wrench is exactly attainable, just outside it is not.
            let heading = (0..72).map(|k| std::f64::consts::TAU * k as f64 / 72.0).min_by(|a, b| v.lateral_force(*a, GRAVITY).total_cmp(&v.lateral_force(*b, GRAVITY))).unwrap();
            let alloc = crate::allocation::Allocator::new(&v, Default::default());
            let ask = |scale: f64| {
                let mut w = v.hover_wrench(GRAVITY);
                w.force.x = scale * f * heading.cos();
                w.force.y = scale * f * heading.sin();
                w
            };
            assert!(alloc.is_attainable(&ask(0.999)), "{deg}°: inside the LP optimum should be attainable");
            assert!(alloc.allocate(&ask(1.01)).error_norm() > 1e-3, "{deg}°: beyond the LP optimum should not be attainable");
        }
        assert!(Vehicle::preset("hex-coplanar").unwrap().max_lateral_force(12) < 1e-6);
    }

    #[test]
    fn bad_vehicles_are_refused_with_the_field_named() {
        let err = |toml: &str| VehicleSpec::from_toml(toml).and_then(|s| s.build()).unwrap_err().to_string();
        assert!(err("preset = \"neo11-tilted\"\nmass = -1.0").contains("vehicle.mass = -1"));
        assert!(err("preset = \"neo11-tilted\"\ninertia = [0.1, -0.1, 0.2]").contains("positive-definite"));
        assert!(err("preset = \"neo11-tilted\"\nmass = nan").contains("vehicle.mass = NaN"));
        assert!(err("preset = \"quad\"").contains("vehicle.preset = quad"));
        assert!(err("preset = \"neo11-tilted\"\ncant_deg = 95.0").contains("vehicle.cant_deg = 95"));
        assert!(err("preset = \"neo11-tilted\"\nwmax = 3.0").contains("unknown field `wmax`"));
        let custom = "mass = 1.0\ninertia = [0.01, 0.01, 0.02]\nk_f = 1e-5\nk_m = 0.01\nw_max = 900.0\n\
                      [[rotors]]\nposition = [0.2, 0.0, 0.0]\naxis = [0.0, 0.0, 0.0]\nspin = \"ccw\"\n";
        assert!(err(custom).contains("vehicle.rotors[0].axis"));
        let no_kf = custom.replace("k_f = 1e-5\n", "").replace("[0.0, 0.0, 0.0]", "[0.0, 0.0, 2.0]");
        assert!(err(&no_kf).contains("vehicle.rotors[0].k_f = missing"));
        // A spin that is not one of the two names says which they are.
        for spin in ["1", "\"up\"", "{ a = 1 }"] {
            let e = err(&custom.replace("spin = \"ccw\"", &format!("spin = {spin}")));
            assert!(e.contains("expected \"ccw\" or \"cw\""), "{e}");
        }
    }

    #[test]
    fn a_scenario_file_gives_its_vehicle_table() {
        let paper = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml")).unwrap();
        let from_scenario = VehicleSpec::from_toml(&paper).unwrap();
        let table: toml::Table = toml::from_str(&paper).unwrap();
        assert_eq!(from_scenario, VehicleSpec::from_toml(&toml::to_string(&table["vehicle"]).unwrap()).unwrap());
        assert_eq!(from_scenario.build().unwrap().name(), "neo11-tilted");
    }

    #[test]
    fn custom_vehicle_from_toml() {
        let text = "name = \"quad-x\"\nmass = 1.0\ninertia = [0.01, 0.01, 0.02]\nk_f = 1e-5\nk_m = 0.01\nw_max = 900.0\n\
            [[rotors]]\nposition = [0.2, 0.0, 0.0]\naxis = [0.0, 0.0, 2.0]\nspin = \"ccw\"\n\
            [[rotors]]\nposition = [0.0, 0.2, 0.0]\naxis = [0.0, 0.0, 1.0]\nspin = \"cw\"\nw_max = 800.0\n\
            [[rotors]]\nposition = [-0.2, 0.0, 0.0]\naxis = [0.0, 0.0, 1.0]\nspin = \"ccw\"\n\
            [[rotors]]\nposition = [0.0, -0.2, 0.0]\naxis = [0.0, 0.0, 1.0]\nspin = \"cw\"\n";
        let v = VehicleSpec::from_toml(text).unwrap().build().unwrap();
        assert_eq!((v.name(), v.n_rotors(), v.rank()), ("quad-x", 4, 4));
        assert_eq!(v.rotors()[0].axis.into_inner(), Vector3::z());
        assert_eq!((v.rotors()[0].w_max, v.rotors()[1].w_max), (900.0, 800.0));
    }
}
