//! From a requested body wrench to rotor speeds within the rotors' limits.
//!
//! First the least-norm exact solution `w² = A⁺ [f; τ]`. If it respects every rotor's
//! `[w_min², w_max²]`, that is the answer and nothing is saturated. Otherwise the bounded
//! least-squares problem
//!
//! ```text
//! minimize  ‖W (A w² − [f; τ])‖² + ε ‖w²‖²   subject to  w_min² <= w² <= w_max²
//! ```
//!
//! is solved by a primal active-set method on fixed-size matrices (no allocation), started from
//! the clipped `A⁺` solution. `W` weighs force rows by [`AllocationWeights::force`] (per N) and
//! torque rows by [`AllocationWeights::torque`] (per N m). The default 1 : 10 means one N m of
//! torque error costs as much as ten N of force error: with the Neo 11's 0.29 m arms one N of
//! rotor thrust makes about 0.3 N m, so torque is held about three times harder than force.
//! Attitude is what keeps a saturated vehicle flyable, so it gets the priority. The tiny `ε`
//! (1e-12 of the Hessian's trace) makes the solution unique when n > 6 and changes nothing else.
//!
//! ```
//! use dqmr::{allocation::Allocator, Vehicle, Wrench};
//! let v = Vehicle::preset("neo11-tilted").unwrap();
//! let alloc = Allocator::new(&v, Default::default());
//! let out = alloc.allocate(&v.hover_wrench(9.81));
//! assert!(!out.saturated && out.error_norm() < 1e-9);
//! ```

use crate::vehicle::{RotorVector, Vehicle, Wrench, MAX_ROTORS};
use nalgebra::{DMatrix, SMatrix, Vector6};
use serde::{Deserialize, Serialize};

type Square = SMatrix<f64, MAX_ROTORS, MAX_ROTORS>;
type Pinv = SMatrix<f64, MAX_ROTORS, 6>;

/// Relative weights of the force and torque rows in the saturated case.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocationWeights {
    /// Weight of force errors, per N.
    pub force: f64,
    /// Weight of torque errors, per N m.
    pub torque: f64,
}

impl Default for AllocationWeights {
    fn default() -> Self {
        AllocationWeights { force: 1.0, torque: 10.0 }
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
    /// Whether a rotor limit was active (the exact solution was out of bounds).
    pub saturated: bool,
    /// Active-set iterations (0 when the exact solution was feasible).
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

/// Precomputed allocation for one vehicle. Works in scaled unknowns `s = w² / w_max²`, so every
/// unknown is of order one whatever the motor.
#[derive(Clone, Debug)]
pub struct Allocator {
    n: usize,
    a: SMatrix<f64, 6, MAX_ROTORS>,
    pinv: Pinv,
    scale: RotorVector,
    lo: RotorVector,
    hi: RotorVector,
    weights: Vector6<f64>,
    hessian: Square,
}

/// Cap on active-set iterations; each changes the active set by one, and 3n suffices in practice.
const MAX_ITERATIONS: usize = 4 * MAX_ROTORS;

impl Allocator {
    /// Precomputes `A⁺` and the weighted normal matrix of `vehicle`.
    pub fn new(vehicle: &Vehicle, weights: AllocationWeights) -> Self {
        let n = vehicle.n_rotors();
        let (lo2, hi2) = vehicle.squared_speed_bounds();
        let a_full = vehicle.allocation_matrix();
        let mut a = SMatrix::<f64, 6, MAX_ROTORS>::zeros();
        let mut scale = RotorVector::zeros();
        let mut lo = RotorVector::zeros();
        let mut hi = RotorVector::zeros();
        for i in 0..n {
            scale[i] = hi2[i];
            lo[i] = lo2[i] / hi2[i];
            hi[i] = 1.0;
            a.set_column(i, &(a_full.column(i) * hi2[i]));
        }
        let used = DMatrix::from_fn(6, n, |i, j| a[(i, j)]);
        let pinv_used = used.pseudo_inverse(1e-12).expect("SVD of a 6×n matrix converges");
        let mut pinv = Pinv::zeros();
        pinv.view_mut((0, 0), (n, 6)).copy_from(&pinv_used);
        let w = Vector6::new(weights.force, weights.force, weights.force, weights.torque, weights.torque, weights.torque);
        let aw = SMatrix::<f64, 6, MAX_ROTORS>::from_fn(|i, j| a[(i, j)] * w[i]);
        let mut hessian = aw.transpose() * aw;
        let eps = 1e-12 * hessian.trace();
        for i in 0..n {
            hessian[(i, i)] += eps;
        }
        Allocator { n, a, pinv, scale, lo, hi, weights: w.component_mul(&w), hessian }
    }

    /// Rotor speeds for `requested`, within the limits, with a report (see the module docs).
    pub fn allocate(&self, requested: &Wrench) -> Allocation {
        let target = requested.force_first();
        let exact = self.pinv * target;
        let feasible = (0..self.n).all(|i| exact[i] >= self.lo[i] && exact[i] <= self.hi[i]);
        let (s, iterations) = if feasible {
            (exact, 0)
        } else {
            let gradient_offset = -(self.a.transpose() * target.component_mul(&self.weights));
            self.active_set(&gradient_offset, exact)
        };
        let squared = s.component_mul(&self.scale);
        Allocation {
            speeds: squared.map(|x| x.max(0.0).sqrt()),
            delivered: Wrench::from_force_first(&(self.a * s)),
            requested: *requested,
            saturated: !feasible,
            iterations,
        }
    }

    /// Primal active-set method for `min ½ sᵀHs + gᵀs` on the box `[lo, hi]`, from `start`
    /// clipped into the box. Unused rotor slots stay fixed at zero.
    fn active_set(&self, g: &RotorVector, start: RotorVector) -> (RotorVector, usize) {
        // bound[i]: 0 free, -1 held at lo, +1 held at hi; slots past n are held (at 0 = lo = hi).
        let mut bound = [-1i8; MAX_ROTORS];
        let mut s = RotorVector::zeros();
        for i in 0..self.n {
            s[i] = start[i].clamp(self.lo[i], self.hi[i]);
            bound[i] = if start[i] < self.lo[i] {
                -1
            } else if start[i] > self.hi[i] {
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
                let room = if d < 0.0 { self.lo[i] - s[i] } else { self.hi[i] - s[i] };
                if d != 0.0 && room / d < alpha {
                    alpha = (room / d).max(0.0);
                    blocking = Some((i, if d < 0.0 { -1 } else { 1 }));
                }
            }
            s += (target - s) * alpha;
            if let Some((i, side)) = blocking {
                bound[i] = side;
                s[i] = if side < 0 { self.lo[i] } else { self.hi[i] };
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
    fn subproblem(&self, g: &RotorVector, s: &RotorVector, bound: &[i8; MAX_ROTORS]) -> RotorVector {
        let mut m = self.hessian;
        let mut rhs = -g;
        for j in 0..MAX_ROTORS {
            if bound[j] == 0 {
                continue;
            }
            for i in 0..MAX_ROTORS {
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
mod tests {
    use super::*;
    use crate::vehicle::{VehicleSpec, GRAVITY};
    use nalgebra::Vector3;
    use proptest::prelude::*;

    /// The same bounded least-squares problem solved by clarabel, an interior-point QP solver.
    fn reference(v: &Vehicle, weights: AllocationWeights, wrench: &Wrench) -> Vec<f64> {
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
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .build()
            .unwrap();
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
            let alloc = Allocator::new(&v, AllocationWeights::default());
            let wrench = Wrench { force: Vector3::new(f[0], f[1], fz + f[2].abs()), torque: Vector3::from(t) };
            let out = alloc.allocate(&wrench);
            let reference = reference(&v, AllocationWeights::default(), &wrench);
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

    #[test]
    fn hover_is_exact_and_unsaturated() {
        let v = tilted(20.0);
        let out = Allocator::new(&v, AllocationWeights::default()).allocate(&v.hover_wrench(GRAVITY));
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
        let out = Allocator::new(&v, AllocationWeights::default()).allocate(&wrench);
        assert!(out.saturated);
        assert!(out.error().torque.norm() < 1e-9);
        assert!(out.error().force.z > 0.0);
        for r in 0..6 {
            assert!((out.speeds[r] - v.rotors()[r].w_max).abs() < 1e-9);
        }
    }
}
