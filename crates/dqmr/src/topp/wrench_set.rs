//! The wrenches the rotors can deliver, as linear inequalities: the zonotope
//! `Z = {A w² : lo <= w² <= hi}` by its facets.
//!
//! With centre `A (lo + hi)/2` and generators `g_i = A_i (hi_i − lo_i)/2`, every facet of a
//! zonotope in R⁶ is spanned by 5 generators: its normal `n` is orthogonal to them, and
//! `nᵀW <= nᵀ centre + Σ_i |nᵀ g_i|` (the standard half-space form of a zonotope).
//! For six rotors these are the 12 rows of `lo <= A⁻¹W <= hi`; for eight, 2·C(8,5) = 112
//! inequalities, still exact and still linear in the wrench, so TOPP keeps its LP form.

use crate::error::{Error, Result};
use crate::vehicle::Vehicle;
use nalgebra::{Matrix5, Vector6};

/// The rotor range TOPP may use, as fractions of each rotor's `ω_max²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotorMargin {
    /// Lowest squared speed, fraction of `ω_max²` (raised to `ω_min²` where that is higher).
    pub lo: f64,
    /// Highest squared speed, fraction of `ω_max²`.
    pub hi: f64,
}

impl Default for RotorMargin {
    /// `[0.05, 0.9]`: 5% of `ω_max²` (22% of `ω_max`) keeps every rotor spinning, and the 10% on
    /// top is left to the feedback that corrects the vehicle around the bound's profile
    /// (docs/topp.md).
    fn default() -> Self {
        RotorMargin { lo: 0.05, hi: 0.9 }
    }
}

impl RotorMargin {
    /// `0 <= lo < hi <= 1`, or an error naming `field`.
    pub fn new(field: &str, lo: f64, hi: f64) -> Result<Self> {
        if lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0 {
            Ok(RotorMargin { lo, hi })
        } else {
            Err(Error::field(field, format!("[{lo}, {hi}]"), "fractions [lo, hi] of ω_max² with 0 <= lo < hi <= 1"))
        }
    }
    /// The range narrower by `fraction` of ω_max² at both ends (kept apart by at least 1%).
    pub fn reserve(self, fraction: f64) -> Self {
        let mid = 0.5 * (self.lo + self.hi);
        let half = (0.5 * (self.hi - self.lo) - fraction).max(0.005);
        RotorMargin { lo: mid - half, hi: mid + half }
    }
}

/// The attainable wrenches `[f; τ]` (force first) as `nᵀW <= h`, normals of unit length.
#[derive(Clone, Debug, PartialEq)]
pub struct WrenchSet {
    normals: Vec<Vector6<f64>>,
    offsets: Vec<f64>,
}

impl WrenchSet {
    /// The facets of `{A w² : w² in the margin's range}`; a vehicle that is not fully actuated
    /// (its zonotope has no interior in R⁶) is refused.
    pub fn new(vehicle: &Vehicle, margin: RotorMargin) -> Result<Self> {
        vehicle.require_full_actuation("the TOPP bound")?;
        let n = vehicle.n_rotors();
        let a = vehicle.allocation_matrix();
        let (w2_min, w2_max) = vehicle.squared_speed_bounds();
        let mut centre = Vector6::zeros();
        let mut generators = Vec::with_capacity(n);
        for i in 0..n {
            let (lo, hi) = ((margin.lo * w2_max[i]).max(w2_min[i]), margin.hi * w2_max[i]);
            if lo >= hi {
                return Err(Error::field("topp.margin", format!("[{}, {}]", margin.lo, margin.hi), format!("a range above rotor {i}'s ω_min² = {:.1} (rad/s)²", w2_min[i])));
            }
            let col: Vector6<f64> = a.column(i).into();
            centre += col * (0.5 * (lo + hi));
            generators.push(col * (0.5 * (hi - lo)));
        }
        let scale = generators.iter().map(|g| g.norm()).fold(0.0, f64::max);
        let mut set = WrenchSet { normals: Vec::new(), offsets: Vec::new() };
        for mask in 0u32..(1 << n) {
            if mask.count_ones() != 5 {
                continue;
            }
            let cols: Vec<&Vector6<f64>> = (0..n).filter(|i| mask & (1 << i) != 0).map(|i| &generators[i]).collect();
            // The generalized cross product: n_k = (−1)^k det(the 5 generators without row k).
            let normal = Vector6::from_fn(|k, _| {
                let minor = Matrix5::from_fn(|r, c| cols[c][if r < k { r } else { r + 1 }]);
                if k % 2 == 0 {
                    minor.determinant()
                } else {
                    -minor.determinant()
                }
            });
            // Five generators that span less than a hyperplane define no facet.
            if normal.norm() <= 1e-9 * scale.powi(5) {
                continue;
            }
            let normal = normal.normalize();
            if set.normals.iter().any(|m| m.dot(&normal).abs() > 1.0 - 1e-12) {
                continue;
            }
            let reach: f64 = generators.iter().map(|g| normal.dot(g).abs()).sum();
            for sign in [1.0, -1.0] {
                set.normals.push(normal * sign);
                set.offsets.push(sign * normal.dot(&centre) + reach);
            }
        }
        Ok(set)
    }

    /// The set of the inequalities `nᵀW <= h` given, normals of unit length.
    pub(super) fn from_facets(normals: Vec<Vector6<f64>>, offsets: Vec<f64>) -> Self {
        WrenchSet { normals, offsets }
    }

    /// The inequalities `(n, h)`: `nᵀW <= h`.
    pub fn facets(&self) -> impl Iterator<Item = (&Vector6<f64>, f64)> {
        self.normals.iter().zip(self.offsets.iter().copied())
    }

    /// Number of inequalities.
    pub fn len(&self) -> usize {
        self.normals.len()
    }

    /// Whether there are none (never, for a valid vehicle).
    pub fn is_empty(&self) -> bool {
        self.normals.is_empty()
    }

    /// The largest `nᵀW − h`: at most 0 inside the set, the distance outside it along the worst facet.
    pub fn violation(&self, w: &Vector6<f64>) -> f64 {
        self.facets().map(|(n, h)| n.dot(w) - h).fold(f64::NEG_INFINITY, f64::max)
    }
}
