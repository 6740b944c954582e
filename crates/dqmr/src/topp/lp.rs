//! The two-variable linear programs of TOPP-RA, solved exactly by Fourier–Motzkin elimination.
//!
//! Every LP of a TOPP-RA pass has two unknowns and asks for the range of one of them (or of a
//! linear combination, after a change of variables). Eliminating the other unknown from the
//! system `e v + k w <= r` pairs every row that bounds `v` from below with every row that bounds
//! it from above; what is left are one-variable inequalities on `w`, whose intersection is the
//! answer. For `m` rows this costs at most `m²/4` pairs, with no iteration and no tolerance on
//! optimality: the range is exact up to rounding.

/// One inequality `e v + k w <= r`: `v` is eliminated, `w` kept.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Row {
    pub e: f64,
    pub k: f64,
    pub r: f64,
}

/// Below this, a (normalized) coefficient counts as zero.
const ZERO: f64 = 1e-12;
/// Rows whose scaled upper bounds fit on the stack (the paper's hexarotor gives at most 28).
const STACK: usize = 64;
/// Relative slack allowed when deciding that a range is empty (rounding of the pairs).
pub(crate) const SLACK: f64 = 1e-9;

/// The range `[lo, hi]` of `w` over `{(v, w) : every row}`, or `None` if that set is empty.
/// `w` must be bounded by the rows (callers add explicit caps).
pub(crate) fn project(rows: &[Row]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut bound = |k: f64, r: f64| -> bool {
        if k > ZERO {
            hi = hi.min(r / k);
        } else if k < -ZERO {
            lo = lo.max(r / k);
        } else if r < -SLACK {
            return false;
        }
        true
    };
    // Each upper bound of v divided by its e once (b/b.e), for every pair below: a pair is then
    // two sums (the same numbers as dividing in each pair; this was most of a catch-up bound).
    let mut stack = [(0.0, 0.0); STACK];
    let mut heap = Vec::new();
    let upper: &mut [(f64, f64)] = if rows.len() <= STACK {
        &mut stack
    } else {
        heap.resize(rows.len(), (0.0, 0.0));
        &mut heap
    };
    let mut n = 0;
    for b in rows.iter().filter(|b| b.e > ZERO) {
        let q = 1.0 / b.e;
        upper[n] = (b.k * q, b.r * q);
        n += 1;
    }
    for a in rows {
        if a.e.abs() <= ZERO {
            if !bound(a.k, a.r) {
                return None;
            }
        } else if a.e < 0.0 {
            // a bounds v from below; pair it with every upper bound: a/|a.e| + b/b.e.
            let p = -1.0 / a.e;
            let (k, r) = (a.k * p, a.r * p);
            for (bk, br) in &upper[..n] {
                if !bound(k + bk, r + br) {
                    return None;
                }
            }
        }
    }
    if lo > hi + SLACK * (1.0 + hi.abs()) {
        None
    } else {
        Some((lo.min(hi), hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the extreme `w` over all vertices (pairs of rows taken as equalities) that
    /// satisfy every row.
    fn by_vertices(rows: &[Row]) -> Option<(f64, f64)> {
        let mut out: Option<(f64, f64)> = None;
        for (i, a) in rows.iter().enumerate() {
            for b in &rows[i + 1..] {
                let det = a.e * b.k - a.k * b.e;
                if det.abs() < 1e-12 {
                    continue;
                }
                let v = (a.r * b.k - a.k * b.r) / det;
                let w = (a.e * b.r - a.r * b.e) / det;
                if rows.iter().all(|c| c.e * v + c.k * w <= c.r + 1e-9) {
                    out = Some(out.map_or((w, w), |(lo, hi)| (lo.min(w), hi.max(w))));
                }
            }
        }
        out
    }

    #[test]
    fn matches_vertex_enumeration_on_random_polygons() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
        let mut uniform = || -> f64 { StandardNormal.sample(&mut rng) };
        let (mut feasible, mut empty, mut many) = (0, 0, 0);
        // 8 cuts, and 80 (more rows than the stack holds) in every tenth polygon.
        for case in 0..500 {
            // A box keeps the polygon bounded; random cuts may empty it.
            let mut rows = vec![Row { e: 1.0, k: 0.0, r: 2.0 }, Row { e: -1.0, k: 0.0, r: 2.0 }, Row { e: 0.0, k: 1.0, r: 2.0 }, Row { e: 0.0, k: -1.0, r: 2.0 }];
            let (cuts, depth) = if case % 10 == 0 { (80, 1.2) } else { (8, 0.4) };
            for _ in 0..cuts {
                let (e, k) = (uniform(), uniform());
                rows.push(Row { e, k, r: e.hypot(k) * (depth + 0.5 * uniform()) });
            }
            match (project(&rows), by_vertices(&rows)) {
                (Some(a), Some(b)) => {
                    feasible += 1;
                    many += usize::from(cuts == 80);
                    assert!((a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9, "{a:?} vs {b:?}");
                }
                (None, None) => empty += 1,
                (a, b) => panic!("projection {a:?}, vertices {b:?} for {rows:?}"),
            }
        }
        assert!(feasible > 50 && empty > 50 && many > 10, "{feasible} feasible ({many} of 84 rows), {empty} empty");
    }
}
