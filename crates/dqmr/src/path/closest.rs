//! Closest points: the foot point of a query on the path, globally, near a hint or followed
//! along a flight, and the checks that no other branch of the path is nearer.

use super::{Chord, Path};
use crate::error::Result;
use nalgebra::Vector3;

/// A point of the path nearest to a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Path parameter of the foot point.
    pub s: f64,
    /// Distance from the query to it, m.
    pub distance: f64,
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

impl Path {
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
            let c = Closest { s: self.copy_nearest(c.s, prefer), ..c };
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

    /// Whether `chord`'s stretch of the path, on some lap, reaches more than `exclude` from `s`:
    /// its copy on the first lap lies lowest, on the last one it reaches highest.
    fn chord_outside(&self, chord: &Chord, s: f64, exclude: f64) -> bool {
        let (lo, hi) = (chord.data as f64 * self.sample_step, (chord.data + 1) as f64 * self.sample_step);
        let last = self.lap.map_or(0.0, |lap| ((self.duration - lo) / lap).floor() * lap);
        lo < s - exclude || hi + last > s + exclude
    }

    /// The point of the path at `s` on the indexed stretch (a parameter of the first lap, or a
    /// little past its ends) that is nearest `prefer`: itself, or where the path goes round more
    /// than once, its copy on the lap nearest `prefer`.
    fn copy_nearest(&self, s: f64, prefer: f64) -> f64 {
        let Some(lap) = self.lap else { return s };
        let s = s.rem_euclid(lap);
        let laps = ((self.duration - s) / lap).floor();
        s + ((prefer - s) / lap).round().clamp(0.0, laps) * lap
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
            if step.abs() <= 1e-12 * (1.0 + s.abs()) {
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

/// The foot point followed causally, one query at a time ([`Path::closest_following`] from the
/// previous answer; the first query searches globally). The metrics of a whole flight use
/// [`crate::path::foot_points`] instead, which sees the flight's future too.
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
    /// [`crate::flight::Episode`]).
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
