//! From a requested body wrench to rotor speeds within the rotors' limits.
//!
//! First the least-norm exact solution `w² = A⁺ [f; τ]`. If it respects every rotor's
//! `[w_min², w_max²]` (and, with more than six rotors, the preferred range below), that is the
//! answer and nothing is saturated. Otherwise the bounded
//! least-squares problem
//!
//! ```text
//! minimize  ‖W (A w² − [f; τ])‖² + ε ‖w²‖²   subject to  w_min² <= w² <= w_max²
//! ```
//!
//! is solved by a primal active-set method on fixed-size matrices (no allocation), started from
//! the clipped `A⁺` solution, and the allocation is saturated where its solution misses the
//! wrench: no split within the limits delivers it. `W` weighs force rows by
//! [`AllocationOptions::force`] (per N) and torque rows by [`AllocationOptions::torque`] (per N m). The default 1 : 10 means one N m of
//! torque error costs as much as ten N of force error: with the Neo 11's 0.29 m arms one N of
//! rotor thrust makes about 0.3 N m, so torque is held about three times harder than force.
//! Attitude is what keeps a saturated vehicle flyable, so it gets the priority. The tiny `ε`
//! (1e-12 of the Hessian's trace) makes the solution unique when n > 6 and changes nothing else.
//!
//! With more rotors than six the wrench has many exact splits, and `A⁺`'s (the least-norm one)
//! may ask a rotor for less than nothing where another split keeps every rotor spinning. There
//! the same solve runs first on the preferred range [`AllocationOptions::rotor_range`]: the
//! split it finds, where it delivers the wrench, keeps every rotor inside that range; only where
//! none does are the physical limits used. Six independent rotors have one split, and nothing
//! changes for them.
//!
//! ```
//! use dqmr::{allocation::Allocator, Vehicle, Wrench};
//! let v = Vehicle::preset("neo11-tilted").unwrap();
//! let alloc = Allocator::new(&v, Default::default());
//! let out = alloc.allocate(&v.hover_wrench(9.81));
//! assert!(!out.saturated && out.error_norm() < 1e-9);
//! ```

use crate::error::{positive, Result};
use crate::vehicle::{RotorVector, Vehicle, Wrench};
use nalgebra::{DMatrix, SMatrix, SVector, Vector6};
use serde::{Deserialize, Serialize};

/// How a wrench is split (the `[allocation]` table of a scenario): the relative weights of the
/// force and torque rows in the saturated case, and the rotor range kept where the split is free.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AllocationOptions {
    /// Weight of force errors in the saturated least squares.
    #[schemars(extend("unit" = "1/N", "exclusiveMinimum" = 0.0))]
    pub force: f64,
    /// Weight of torque errors in the saturated least squares.
    #[schemars(extend("unit" = "1/(N m)", "exclusiveMinimum" = 0.0))]
    pub torque: f64,
    /// `[lo, hi]`, fractions of ω_max²: with more than six rotors, every rotor is kept in this
    /// range wherever some split of the wrench allows it (the time-optimal governor's own
    /// default range, `[recovery_optimal] rotor_range`).
    pub rotor_range: [f64; 2],
}

impl Default for AllocationOptions {
    fn default() -> Self {
        AllocationOptions { force: 1.0, torque: 10.0, rotor_range: [0.02, 0.97] }
    }
}

impl AllocationOptions {
    /// Refused unless both weights are finite and > 0 and `0 <= lo < hi <= 1`, naming the
    /// field under `table` (`allocation`).
    pub fn validate(&self, table: &str) -> Result<()> {
        positive(&format!("{table}.force"), self.force)?;
        positive(&format!("{table}.torque"), self.torque)?;
        crate::topp::RotorMargin::new(&format!("{table}.rotor_range"), self.rotor_range[0], self.rotor_range[1]).map(|_| ())
    }
}

/// Result of one allocation.
#[derive(Clone, Copy, Debug)]
pub struct Allocation {
    /// Rotor speed commands, rad/s.
    pub speeds: RotorVector,
    /// The wrench those speeds produce (`A w²`).
    pub delivered: Wrench,
    /// The wrench asked for.
    pub requested: Wrench,
    /// Whether no split within the rotor limits delivers the wrench (the delivered one misses
    /// it by more than [`Allocator::is_attainable`]'s tolerance).
    pub saturated: bool,
    /// Active-set iterations (0 when the least-norm split was kept).
    pub iterations: usize,
}

impl Allocation {
    /// `requested − delivered`.
    pub fn error(&self) -> Wrench {
        self.requested - self.delivered
    }
    /// Euclidean norm of `[f; τ]` of the error.
    pub fn error_norm(&self) -> f64 {
        self.error().force_first().norm()
    }
}

/// Precomputed allocation for one vehicle.
///
/// The work is done by a kernel whose matrices have the smallest of 4, 6, 8 or 12 columns that
/// holds the vehicle's rotors (slots past the rotor count are held at zero): a Cholesky
/// factorization costs about 50 ns at 6×6 and 490 ns at 12×12 here, and the active set needs
/// one per iteration.
#[derive(Clone, Debug)]
pub struct Allocator {
    kernel: Kernel,
}

// One allocator per vehicle, built once: inline storage beats a pointer chase per step.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Kernel {
    R4(BoxLsq<4>),
    R6(BoxLsq<6>),
    R8(BoxLsq<8>),
    R12(BoxLsq<12>),
}

impl Allocator {
    /// Precomputes `A⁺` and the weighted normal matrix of `vehicle`; `options` must be valid
    /// ([`AllocationOptions::validate`]: a preferred range outside [0, 1] is clamped into it).
    pub fn new(vehicle: &Vehicle, options: AllocationOptions) -> Self {
        let kernel = match vehicle.n_rotors() {
            0..=4 => Kernel::R4(BoxLsq::new(vehicle, options)),
            5..=6 => Kernel::R6(BoxLsq::new(vehicle, options)),
            7..=8 => Kernel::R8(BoxLsq::new(vehicle, options)),
            _ => Kernel::R12(BoxLsq::new(vehicle, options)),
        };
        Allocator { kernel }
    }

    /// Whether the rotors can produce `wrench` exactly (to 1e-9 of its size) within their limits.
    pub fn is_attainable(&self, wrench: &Wrench) -> bool {
        let decided = match &self.kernel {
            Kernel::R4(k) => k.attainable(wrench),
            Kernel::R6(k) => k.attainable(wrench),
            Kernel::R8(k) => k.attainable(wrench),
            Kernel::R12(k) => k.attainable(wrench),
        };
        decided.unwrap_or_else(|| self.allocate(wrench).error_norm() <= self.tolerance(wrench))
    }

    /// How far the delivered wrench may miss `wrench` for it to count as attainable: 1e-9 of its
    /// size, or of the largest wrench the rotors make where it is larger (the miss of a wrench
    /// far beyond them is then not lost in its own rounding, nor an overflow of 1e200 N).
    fn tolerance(&self, wrench: &Wrench) -> f64 {
        let capacity = match &self.kernel {
            Kernel::R4(k) => k.capacity,
            Kernel::R6(k) => k.capacity,
            Kernel::R8(k) => k.capacity,
            Kernel::R12(k) => k.capacity,
        };
        attainable_tolerance(wrench, capacity)
    }

    /// How far along the segment from `from` to `to` (wrenches as `[f; τ]`) the rotors reach:
    /// the largest `α = k / 2¹²`, `k < 2¹²`, with `from + (to − from) α` attainable, what twelve
    /// bisections of [0, 1] find; `None` where `from` itself is out of reach. Where the rotors
    /// are six independent ones, `A⁻¹` of the segment is a line, and where it leaves the box
    /// gives `k` at once, confirmed by two checks (`k` in reach, `k + 1` not); elsewhere, or
    /// where the confirmation fails within the tolerance, the bisection runs.
    ///
    /// Both give a point where the reach ends, the same one wherever the reachable part of the
    /// segment is one piece from `from`. It can be two only within the 1e-9 tolerance of
    /// [`Allocator::is_attainable`]: a segment that starts on a face of the attainable set and
    /// runs along it, out of reach and back in as the tolerance grows with the wrench. There
    /// the bisection's answer is one of the ends and this one may be another.
    ///
    /// ```
    /// use dqmr::{allocation::Allocator, Vehicle};
    /// let v = Vehicle::preset("neo11-tilted").unwrap();
    /// let alloc = Allocator::new(&v, Default::default());
    /// let hover = v.hover_wrench(9.81).force_first();
    /// let alpha = alloc.reach(&hover, &(hover * 3.0)).unwrap();
    /// // Three times the hover thrust is beyond the rotors, hover is not, and α is where between.
    /// let at = |a: f64| dqmr::Wrench::from_force_first(&(hover + (hover * 3.0 - hover) * a));
    /// assert!(alpha > 0.0 && alpha < 1.0);
    /// assert!(alloc.is_attainable(&at(alpha)) && !alloc.is_attainable(&at(alpha + 1.0 / 4096.0)));
    /// ```
    pub fn reach(&self, from: &Vector6<f64>, to: &Vector6<f64>) -> Option<f64> {
        const STEPS: u32 = 1 << 12;
        let at = |k: u32| Wrench::from_force_first(&(from + (to - from) * (k as f64 / STEPS as f64)));
        let ok = |k: u32| self.is_attainable(&at(k));
        if !ok(0) {
            return None;
        }
        let crossing = match &self.kernel {
            Kernel::R6(k) => k.crossing(from, to),
            Kernel::R4(_) | Kernel::R8(_) | Kernel::R12(_) => None,
        };
        if let Some(k) = crossing.map(|alpha| (alpha * STEPS as f64).floor().clamp(0.0, (STEPS - 1) as f64) as u32) {
            if (k == 0 || ok(k)) && (k + 1 == STEPS || !ok(k + 1)) {
                return Some(k as f64 / STEPS as f64);
            }
        }
        // The same grid, halved twelve times from [0, STEPS].
        let (mut lo, mut hi) = (0, STEPS);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if ok(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(lo as f64 / STEPS as f64)
    }

    /// Rotor speeds for `requested`, within the limits, with a report (see the module docs).
    pub fn allocate(&self, requested: &Wrench) -> Allocation {
        match &self.kernel {
            Kernel::R4(k) => k.allocate(requested),
            Kernel::R6(k) => k.allocate(requested),
            Kernel::R8(k) => k.allocate(requested),
            Kernel::R12(k) => k.allocate(requested),
        }
    }
}

/// How far the delivered wrench may miss the requested one for it to count as attainable, for
/// rotors that make wrenches up to `capacity` ([`Allocator::tolerance`]).
fn attainable_tolerance(wrench: &Wrench, capacity: f64) -> f64 {
    1e-9 * (1.0 + wrench.force_first().norm().min(capacity))
}

/// The bounded least-squares problem in scaled unknowns `s = w² / w_max²` (each of order one
/// whatever the motor), on `N` slots.
#[derive(Clone, Debug)]
struct BoxLsq<const N: usize> {
    n: usize,
    a: SMatrix<f64, 6, N>,
    pinv: SMatrix<f64, N, 6>,
    scale: SVector<f64, N>,
    lo: SVector<f64, N>,
    hi: SVector<f64, N>,
    /// The preferred range within `[lo, hi]`, where the split is free (more rotors than six).
    keep: Option<(SVector<f64, N>, SVector<f64, N>)>,
    weights: Vector6<f64>,
    hessian: SMatrix<f64, N, N>,
    /// `Σ ‖a_i‖`: no split in the box makes a wrench larger than this.
    capacity: f64,
    /// Half the smallest singular value of `a` where it is square and invertible (six
    /// independent rotors), else 0: then `‖a s − t‖ ≥ σ_min ‖s − a⁻¹t‖` bounds what any `s` in
    /// the box misses by.
    half_sigma_min: f64,
}

/// Cap on active-set iterations; each changes the active set by one, and 3n suffices in practice.
const MAX_ITERATIONS: usize = 48;

impl<const N: usize> BoxLsq<N> {
    fn new(vehicle: &Vehicle, weights: AllocationOptions) -> Self {
        let n = vehicle.n_rotors();
        debug_assert!(n <= N);
        let (lo2, hi2) = vehicle.squared_speed_bounds();
        let a_full = vehicle.allocation_matrix();
        let mut a = SMatrix::<f64, 6, N>::zeros();
        let mut scale = SVector::<f64, N>::zeros();
        let mut lo = SVector::<f64, N>::zeros();
        let mut hi = SVector::<f64, N>::zeros();
        for i in 0..n {
            scale[i] = hi2[i];
            lo[i] = lo2[i] / hi2[i];
            hi[i] = 1.0;
            a.set_column(i, &(a_full.column(i) * hi2[i]));
        }
        let used = DMatrix::from_fn(6, n, |i, j| a[(i, j)]);
        let sigma = used.singular_values();
        let [keep_lo, keep_hi] = weights.rotor_range;
        let free = n > 6 && sigma.min() > 1e-9 * sigma.max();
        let keep = free.then(|| {
            let keep_lo = SVector::<f64, N>::from_fn(|i, _| if i < n { lo[i].max(keep_lo).min(1.0) } else { 0.0 });
            (keep_lo, SVector::from_fn(|i, _| if i < n { keep_hi.min(1.0).max(keep_lo[i]) } else { 0.0 }))
        });
        let half_sigma_min = if n == 6 && sigma.min() > 1e-9 * sigma.max() { 0.5 * sigma.min() } else { 0.0 };
        let pinv_used = used.pseudo_inverse(1e-12).expect("SVD of a 6×n matrix converges");
        let mut pinv = SMatrix::<f64, N, 6>::zeros();
        pinv.view_mut((0, 0), (n, 6)).copy_from(&pinv_used);
        let w = Vector6::new(weights.force, weights.force, weights.force, weights.torque, weights.torque, weights.torque);
        let aw = SMatrix::<f64, 6, N>::from_fn(|i, j| a[(i, j)] * w[i]);
        let mut hessian = aw.transpose() * aw;
        let eps = 1e-12 * hessian.trace();
        for i in 0..n {
            hessian[(i, i)] += eps;
        }
        let capacity = (0..n).map(|i| a.column(i).norm()).sum();
        BoxLsq { n, a, pinv, scale, lo, hi, keep, weights: w.component_mul(&w), hessian, capacity, half_sigma_min }
    }

    /// Whether `requested` is attainable, where that is decided without the active set (as
    /// [`Allocator::is_attainable`] would decide it): yes where `A⁺t` reproduces it within the
    /// box; no where `A` is square and `A⁻¹t` lies so far outside the box that every point of
    /// the box misses by more than the tolerance. `None` between.
    fn attainable(&self, requested: &Wrench) -> Option<bool> {
        let target = requested.force_first();
        let exact = self.pinv * target;
        let tolerance = attainable_tolerance(requested, self.capacity);
        let miss = (self.a * exact - target).norm();
        let mut outside = 0.0;
        for i in 0..self.n {
            outside += (exact[i] - exact[i].clamp(self.lo[i], self.hi[i])).powi(2);
        }
        if outside == 0.0 && miss <= tolerance {
            return Some(true);
        }
        (self.half_sigma_min * outside.sqrt() > tolerance + miss).then_some(false)
    }

    /// Where the segment from `from` to `to` leaves the box (α in [0, 1], 1 if it does not),
    /// where `a` is square and invertible: there `a⁻¹` maps it to a line. `None` elsewhere.
    fn crossing(&self, from: &Vector6<f64>, to: &Vector6<f64>) -> Option<f64> {
        if self.half_sigma_min == 0.0 {
            return None;
        }
        let (start, end) = (self.pinv * from, self.pinv * to);
        let mut alpha = 1.0f64;
        for i in 0..self.n {
            let d = end[i] - start[i];
            let bound = if d > 0.0 {
                self.hi[i]
            } else if d < 0.0 {
                self.lo[i]
            } else {
                continue;
            };
            alpha = alpha.min((bound - start[i]) / d);
        }
        Some(alpha)
    }

    fn allocate(&self, requested: &Wrench) -> Allocation {
        let target = requested.force_first();
        let exact = self.pinv * target;
        let made = self.a * exact;
        let within = |s: &SVector<f64, N>, (lo, hi): (&SVector<f64, N>, &SVector<f64, N>)| (0..self.n).all(|i| s[i] >= lo[i] && s[i] <= hi[i]);
        let physical = (&self.lo, &self.hi);
        // A⁺t solves the weighted problem only where it reproduces t: with fewer than six
        // independent rotors (a quadrotor) it is the unweighted least squares instead (its
        // objective was 4.6 times the optimum on a 4-rotor vehicle).
        let reproduces = (made - target).norm() <= attainable_tolerance(requested, self.capacity);
        let preferred = self.keep.as_ref().map_or(physical, |(lo, hi)| (lo, hi));
        if reproduces && within(&exact, preferred) {
            return self.allocation(requested, &exact, made, false, 0);
        }
        let g = -(self.a.transpose() * target.component_mul(&self.weights));
        let (s, iterations) = match self.keep {
            Some(_) if reproduces => {
                // Another split within the preferred range, where one delivers the wrench.
                let (kept, k) = self.active_set(&g, &exact, preferred);
                if (self.a * kept - target).norm() <= attainable_tolerance(requested, self.capacity) {
                    (kept, k)
                } else if within(&exact, physical) {
                    (exact, k)
                } else {
                    let (s, more) = self.active_set(&g, &exact, physical);
                    (s, k + more)
                }
            }
            _ if reproduces && within(&exact, physical) => (exact, 0),
            _ => self.active_set(&g, &exact, physical),
        };
        let delivered = self.a * s;
        let saturated = iterations > 0 && (delivered - target).norm() > attainable_tolerance(requested, self.capacity);
        self.allocation(requested, &s, delivered, saturated, iterations)
    }

    /// The allocation of the scaled split `s`, which delivers `delivered`.
    fn allocation(&self, requested: &Wrench, s: &SVector<f64, N>, delivered: Vector6<f64>, saturated: bool, iterations: usize) -> Allocation {
        let mut speeds = RotorVector::zeros();
        for i in 0..self.n {
            speeds[i] = (s[i] * self.scale[i]).max(0.0).sqrt();
        }
        Allocation { speeds, delivered: Wrench::from_force_first(&delivered), requested: *requested, saturated, iterations }
    }

    /// Primal active-set method for `min ½ sᵀHs + gᵀs` on the box `[lo, hi]` (the physical
    /// one or the preferred one within it), from `start` clipped into the box. Slots past the rotor count stay held at zero.
    fn active_set(&self, g: &SVector<f64, N>, start: &SVector<f64, N>, (lo, hi): (&SVector<f64, N>, &SVector<f64, N>)) -> (SVector<f64, N>, usize) {
        // bound[i]: 0 free, -1 held at lo, +1 held at hi.
        let mut bound = [-1i8; N];
        let mut s = SVector::<f64, N>::zeros();
        for i in 0..self.n {
            s[i] = start[i].clamp(lo[i], hi[i]);
            bound[i] = if start[i] < lo[i] {
                -1
            } else if start[i] > hi[i] {
                1
            } else {
                0
            };
        }
        for iteration in 1..=MAX_ITERATIONS {
            let target = self.subproblem(g, &s, &bound);
            let mut alpha = 1.0;
            let mut blocking = None;
            for i in 0..self.n {
                if bound[i] != 0 {
                    continue;
                }
                let d = target[i] - s[i];
                let room = if d < 0.0 { lo[i] - s[i] } else { hi[i] - s[i] };
                if d != 0.0 && room / d < alpha {
                    alpha = (room / d).max(0.0);
                    blocking = Some((i, if d < 0.0 { -1 } else { 1 }));
                }
            }
            s += (target - s) * alpha;
            if let Some((i, side)) = blocking {
                bound[i] = side;
                s[i] = if side < 0 { lo[i] } else { hi[i] };
                continue;
            }
            // At the subproblem's optimum: release the held unknown whose multiplier is wrong.
            let grad = self.hessian * s + g;
            let mut worst = (None, -1e-12 * (1.0 + grad.amax()));
            for i in 0..self.n {
                let multiplier = -f64::from(bound[i]) * grad[i];
                if bound[i] != 0 && multiplier < worst.1 {
                    worst = (Some(i), multiplier);
                }
            }
            match worst.0 {
                Some(i) => bound[i] = 0,
                None => return (s, iteration),
            }
        }
        (s, MAX_ITERATIONS)
    }

    /// Minimizer over the free unknowns with the held ones fixed: `H_FF s_F = −g_F − H_FB s_B`,
    /// solved as one symmetric positive-definite system with identity rows for held unknowns.
    fn subproblem(&self, g: &SVector<f64, N>, s: &SVector<f64, N>, bound: &[i8; N]) -> SVector<f64, N> {
        let mut m = self.hessian;
        let mut rhs = -g;
        for j in 0..N {
            if bound[j] == 0 {
                continue;
            }
            for i in 0..N {
                rhs[i] -= m[(i, j)] * s[j];
            }
            m.column_mut(j).fill(0.0);
            m.row_mut(j).fill(0.0);
            m[(j, j)] = 1.0;
            rhs[j] = s[j];
        }
        match m.cholesky() {
            Some(c) => c.solve(&rhs),
            None => *s,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::vehicle::{VehicleSpec, GRAVITY};
    use nalgebra::Vector3;
    use proptest::prelude::*;

    /// The same bounded least-squares problem solved by clarabel, an interior-point QP solver.
    fn reference(v: &Vehicle, weights: AllocationOptions, wrench: &Wrench) -> Vec<f64> {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT};
        let n = v.n_rotors();
        let (lo2, hi2) = v.squared_speed_bounds();
        let w = [weights.force, weights.force, weights.force, weights.torque, weights.torque, weights.torque];
        let target = wrench.force_first();
        let a = DMatrix::from_fn(6, n, |i, j| v.allocation_matrix()[(i, j)] * hi2[j] * w[i]);
        let mut h = a.transpose() * &a;
        let eps = 1e-12 * h.trace();
        for i in 0..n {
            h[(i, i)] += eps;
        }
        let q: Vec<f64> = (0..n).map(|j| -(0..6).map(|i| a[(i, j)] * w[i] * target[i]).sum::<f64>()).collect();
        let p_rows: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| if j >= i { h[(i, j)] } else { 0.0 }).collect()).collect();
        let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
        let mut c_rows = vec![vec![0.0; n]; 2 * n];
        let mut b = vec![0.0; 2 * n];
        for i in 0..n {
            c_rows[i][i] = 1.0;
            b[i] = 1.0;
            c_rows[n + i][i] = -1.0;
            b[n + i] = -lo2[i] / hi2[i];
        }
        let c = CscMatrix::from(c_rows.iter().map(|r| r.iter()));
        let settings = DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-12).tol_gap_rel(1e-12).tol_feas(1e-12).build().unwrap();
        let mut solver = DefaultSolver::new(&p, &q, &c, &b, &[NonnegativeConeT(2 * n)], settings).unwrap();
        solver.solve();
        (0..n).map(|i| solver.solution.x[i] * hi2[i]).collect()
    }

    fn tilted(deg: f64) -> Vehicle {
        VehicleSpec { preset: Some("neo11-tilted".into()), cant_deg: Some(deg), ..Default::default() }.build().unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn matches_clarabel_on_random_wrenches(
            f in prop::array::uniform3(-40.0..40.0f64),
            t in prop::array::uniform3(-4.0..4.0f64),
            fz in 0.0..80.0f64,
            cant in prop::sample::select(vec![5.0, 20.0, 35.0]),
        ) {
            let v = tilted(cant);
            let alloc = Allocator::new(&v, AllocationOptions::default());
            let wrench = Wrench { force: Vector3::new(f[0], f[1], fz + f[2].abs()), torque: Vector3::from(t) };
            let out = alloc.allocate(&wrench);
            let reference = reference(&v, AllocationOptions::default(), &wrench);
            let (_, hi2) = v.squared_speed_bounds();
            for i in 0..6 {
                let mine = out.speeds[i] * out.speeds[i];
                prop_assert!((mine - reference[i]).abs() <= 1e-5 * hi2[i], "rotor {}: {} vs {}", i, mine, reference[i]);
                prop_assert!(out.speeds[i] <= v.rotors()[i].w_max * (1.0 + 1e-12));
            }
            if !out.saturated {
                prop_assert!(out.error_norm() < 1e-9 * (1.0 + wrench.force_first().norm()));
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn attainability_decided_early_is_the_allocations(
            f in prop::array::uniform3(-30.0..30.0f64),
            t in prop::array::uniform3(-3.0..3.0f64),
            alpha in 0.0..1.0f64,
            octo in any::<bool>(),
        ) {
            // Along the segment from hover to a random wrench, as the scaling of a saturated μ
            // probes it: the early answer, where there is one, is what the allocation says.
            let v = if octo { octorotor() } else { tilted(20.0) };
            let alloc = Allocator::new(&v, AllocationOptions::default());
            let hover = v.hover_wrench(GRAVITY);
            let far = Wrench { force: hover.force + Vector3::from(f), torque: Vector3::from(t) };
            let wrench = Wrench { force: hover.force + (far.force - hover.force) * alpha, torque: far.torque * alpha };
            let full = alloc.allocate(&wrench).error_norm() <= alloc.tolerance(&wrench);
            prop_assert_eq!(alloc.is_attainable(&wrench), full);
            let early = match &alloc.kernel {
                Kernel::R6(k) => k.attainable(&wrench),
                Kernel::R8(k) => k.attainable(&wrench),
                _ => unreachable!("six or eight rotors"),
            };
            // Six independent rotors: decided early unless within a hair of the boundary.
            if !octo {
                prop_assert!(early.is_some(), "{:?}", wrench);
            }
            if let Some(answer) = early {
                prop_assert_eq!(answer, full);
            }
        }
    }

    /// How deep inside the box `[lo, hi]` (fractions of ω_max²) the deepest exact split of
    /// `wrench` lies, by clarabel: the largest δ with `A w² = wrench` and `lo + δ <= w²/ω_max² <= hi − δ`
    /// for every rotor (negative where no split lies in the box).
    fn depth(v: &Vehicle, wrench: &Wrench, lo: &[f64], hi: f64) -> f64 {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
        let n = v.n_rotors();
        let (_, hi2) = v.squared_speed_bounds();
        // Unknowns (s_1..s_n, δ): minimize −δ.
        let p = CscMatrix::zeros((n + 1, n + 1));
        let mut q = vec![0.0; n + 1];
        q[n] = -1.0;
        let mut rows = Vec::new();
        let mut b = Vec::new();
        let target = wrench.force_first();
        for i in 0..6 {
            rows.push((0..=n).map(|j| if j < n { v.allocation_matrix()[(i, j)] * hi2[j] } else { 0.0 }).collect::<Vec<_>>());
            b.push(target[i]);
        }
        for (i, lo) in lo.iter().enumerate() {
            // s_i + δ <= hi, −s_i + δ <= −lo_i.
            let row = |own: f64| {
                (0..=n)
                    .map(|j| {
                        if j == i {
                            own
                        } else if j == n {
                            1.0
                        } else {
                            0.0
                        }
                    })
                    .collect::<Vec<_>>()
            };
            rows.extend([row(1.0), row(-1.0)]);
            b.extend([hi, -lo]);
        }
        let a = CscMatrix::from(rows.iter().map(|r| r.iter()));
        let settings = DefaultSettingsBuilder::default().verbose(false).build().unwrap();
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &[ZeroConeT(6), NonnegativeConeT(2 * n)], settings).unwrap();
        solver.solve();
        assert_eq!(solver.solution.status, SolverStatus::Solved);
        solver.solution.x[n]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn every_rotor_stays_in_the_preferred_range_wherever_some_split_does(
            f in prop::array::uniform3(-25.0..25.0f64),
            t in prop::array::uniform3(-3.0..3.0f64),
            lift in 0.3..2.2f64,
            n in prop::sample::select(vec![6usize, 8, 12]),
        ) {
            // Against clarabel's deepest split: inside the preferred range by 1e-6 or more, ours
            // keeps every rotor in it; inside the physical box, ours is not saturated; outside
            // it by 1e-6, ours is (the cases within 1e-6 of a face are either).
            let v = multirotor(n);
            let options = AllocationOptions::default();
            let alloc = Allocator::new(&v, options);
            let hover = v.hover_wrench(GRAVITY);
            let wrench = Wrench { force: hover.force * lift + Vector3::from(f), torque: Vector3::from(t) };
            let out = alloc.allocate(&wrench);
            let (lo2, hi2) = v.squared_speed_bounds();
            let [keep_lo, keep_hi] = options.rotor_range;
            let physical: Vec<f64> = (0..n).map(|i| lo2[i] / hi2[i]).collect();
            let preferred: Vec<f64> = physical.iter().map(|l| l.max(keep_lo)).collect();
            let fraction = |i: usize| out.speeds[i] * out.speeds[i] / hi2[i];
            if depth(&v, &wrench, &preferred, keep_hi) > 1e-6 {
                prop_assert!(!out.saturated && out.error_norm() <= 1e-9 * (1.0 + wrench.force_first().norm()));
                for i in 0..n {
                    prop_assert!(fraction(i) >= keep_lo - 1e-9 && fraction(i) <= keep_hi + 1e-9, "{n} rotors: rotor {i} at {} of ω_max²", fraction(i));
                }
            }
            let physical_depth = depth(&v, &wrench, &physical, 1.0);
            if physical_depth > 1e-6 {
                prop_assert!(!out.saturated, "{n} rotors: saturated, but a split lies {physical_depth:.2e} inside the box");
            } else if physical_depth < -1e-6 {
                prop_assert!(out.saturated, "{n} rotors: not saturated, but no split lies within {:.2e} of the box", -physical_depth);
            }
        }
    }

    /// `reach` as first written: twelve bisections of [0, 1] on `is_attainable` itself.
    fn bisected(alloc: &Allocator, from: &Vector6<f64>, to: &Vector6<f64>) -> Option<f64> {
        let ok = |alpha: f64| alloc.is_attainable(&Wrench::from_force_first(&(from + (to - from) * alpha)));
        ok(0.0).then(|| {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn reach_along_a_segment_is_what_twelve_bisections_find(
            f in prop::array::uniform3(-60.0..60.0f64),
            t in prop::array::uniform3(-6.0..6.0f64),
            start in 0.0..3.0f64,
            octo in any::<bool>(),
        ) {
            // From a multiple of hover (beyond the rotors now and then) towards a random wrench.
            let v = if octo { octorotor() } else { tilted(20.0) };
            let alloc = Allocator::new(&v, AllocationOptions::default());
            let hover = v.hover_wrench(GRAVITY).force_first();
            let (from, to) = (hover * start, hover + Vector6::new(f[0], f[1], f[2], t[0], t[1], t[2]));
            prop_assert_eq!(alloc.reach(&from, &to), bisected(&alloc, &from, &to));
        }
    }

    #[test]
    fn reach_where_the_line_is_not_the_answer_is_the_bisections() {
        // Rotor 0 just past its top speed, within the attainability tolerance, and moving out so
        // slowly that the whole segment stays within it: the line leaves the box before α = 0,
        // but every grid point is attainable, so the confirmation fails and the bisection runs.
        let v = tilted(20.0);
        let alloc = Allocator::new(&v, AllocationOptions::default());
        let (_, hi2) = v.squared_speed_bounds();
        let hover = v.hover_speeds_with_gravity(GRAVITY).unwrap();
        let at = |excess: f64| {
            let mut w2 = hover.component_mul(&hover);
            w2[0] = hi2[0] * (1.0 + excess);
            v.wrench(&w2).force_first()
        };
        let (from, to) = (at(1e-9), at(2e-9));
        let Kernel::R6(kernel) = &alloc.kernel else { unreachable!("six rotors") };
        assert!(kernel.crossing(&from, &to).unwrap() < 0.0);
        assert_eq!(alloc.reach(&from, &to), Some(4095.0 / 4096.0));
        assert_eq!(alloc.reach(&from, &to), bisected(&alloc, &from, &to));
        // A segment the rotors deliver to its end: the line never leaves the box.
        let to = v.hover_wrench(GRAVITY).force_first() * 1.01;
        let hover_wrench = v.hover_wrench(GRAVITY).force_first();
        assert_eq!(kernel.crossing(&hover_wrench, &to), Some(1.0));
        assert_eq!(alloc.reach(&hover_wrench, &to), Some(4095.0 / 4096.0));
        assert_eq!(alloc.reach(&hover_wrench, &to), bisected(&alloc, &hover_wrench, &to));
    }

    /// A tilted octorotor (eight rotors, canted ±25° about their arms) from a vehicle file.
    pub(crate) fn octorotor() -> Vehicle {
        multirotor(8)
    }

    /// `n` rotors on a 0.3 m circle, canted ±25° about their arms, spins alternating.
    fn multirotor(n: usize) -> Vehicle {
        let mut text = String::from("mass = 4.0\ninertia = [0.09, 0.09, 0.17]\nk_f = 1.269e-5\nk_m = 0.016754\nw_max = 1047.2\n");
        for i in 0..n {
            let th = std::f64::consts::TAU * i as f64 / n as f64;
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let c = 25f64.to_radians();
            let axis = [sign * c.sin() * th.sin(), -sign * c.sin() * th.cos(), c.cos()];
            let spin = if i % 2 == 0 { "ccw" } else { "cw" };
            text += &format!("[[rotors]]\nposition = [{}, {}, 0.0]\naxis = [{}, {}, {}]\nspin = \"{spin}\"\n", 0.3 * th.cos(), 0.3 * th.sin(), axis[0], axis[1], axis[2]);
        }
        VehicleSpec::from_toml(&text).unwrap().build().unwrap()
    }

    #[test]
    fn every_kernel_and_weighting_matches_clarabel() {
        // The 4-, 8- and 12-slot kernels (the 6-slot one is the proptest above), with the
        // default weights and with force weighed above torque. With more rotors than wrench
        // components the optimum is a face, not a point (the ε term that picks one is below
        // clarabel's tolerance): compare the weighted objectives, which both minimize.
        for n in [4, 8, 12] {
            let v = multirotor(n);
            assert_eq!(v.rank(), n.min(6), "{n} rotors");
            let (_, hi2) = v.squared_speed_bounds();
            for weights in [AllocationOptions::default(), AllocationOptions { force: 10.0, torque: 1.0, ..Default::default() }] {
                let alloc = Allocator::new(&v, weights);
                for (fx, fz, tz) in [(3.0, 40.0, 0.1), (20.0, 45.0, -0.8), (-5.0, 120.0, 2.0), (0.0, 5.0, 0.0)] {
                    let wrench = Wrench { force: Vector3::new(fx, -0.3 * fx, fz), torque: Vector3::new(0.05, -0.02, tz) };
                    let out = alloc.allocate(&wrench);
                    let mut u = RotorVector::zeros();
                    u.as_mut_slice()[..n].copy_from_slice(&reference(&v, weights, &wrench));
                    let objective = |w: &Wrench| {
                        let e = (wrench - *w).force_first();
                        ((weights.force * e.fixed_rows::<3>(0).norm()).powi(2) + (weights.torque * e.fixed_rows::<3>(3).norm()).powi(2)).sqrt()
                    };
                    let (ours, theirs) = (objective(&out.delivered), objective(&v.wrench(&u)));
                    assert!(ours <= theirs + 1e-6 * (1.0 + wrench.force_first().norm()), "{n} rotors, {weights:?}: {ours} vs {theirs}");
                    assert!((0..n).all(|i| out.speeds[i] * out.speeds[i] <= hi2[i] * (1.0 + 1e-12)));
                }
            }
        }
    }

    #[test]
    fn hover_is_exact_and_unsaturated() {
        let v = tilted(20.0);
        let out = Allocator::new(&v, AllocationOptions::default()).allocate(&v.hover_wrench(GRAVITY));
        let w = v.hover_speeds().unwrap();
        assert!(!out.saturated && out.iterations == 0);
        assert!((out.speeds - w).amax() < 1e-9);
    }

    #[test]
    fn impossible_wrench_saturates_and_keeps_torque() {
        // Three times the weight cannot be lifted (thrust/weight is about 2.4): every rotor goes
        // to w_max, the torque error stays zero and the force falls short.
        let v = tilted(20.0);
        let mut wrench = v.hover_wrench(GRAVITY);
        wrench.force.z *= 3.0;
        let out = Allocator::new(&v, AllocationOptions::default()).allocate(&wrench);
        assert!(out.saturated);
        assert!(out.error().torque.norm() < 1e-9);
        assert!(out.error().force.z > 0.0);
        for r in 0..6 {
            assert!((out.speeds[r] - v.rotors()[r].w_max).abs() < 1e-9);
        }
    }
}
