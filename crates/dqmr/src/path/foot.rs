//! The foot points of a whole flight, on which λ (34) and Δ (35) stand.
//!
//! Where a path crosses or comes back near itself (a figure eight, a circle flown three times,
//! the loops of a spiral), the nearest point can jump between branches while the vehicle flies
//! on along one of them. The foot point must follow the vehicle's progress along the path, and
//! jump only where the vehicle really left its branch for another. Seen from one instant the two
//! cannot be told apart; seen over the flight they can: a vehicle that crosses, is held at a
//! crossing, or is pushed across a loop comes back to its branch within a few seconds, while
//! one that cut across stays on the new branch.
//!
//! So the foot points are the cheapest sequence in hindsight (a Viterbi search): continuous
//! tracks of local minima of the distance, each followed by [`Path::closest_newton`] from its
//! previous foot point (by [`Path::closest_following`] where that does not converge), cost
//! `∫ λ dt` plus [`BACKWARD_COST`] per metre the foot point runs backward, and a jump from one
//! track to another costs [`JUMP_COST`]. A branch is taken only when the distance it saves
//! over the time the vehicle stays near it exceeds that cost, twice over if the vehicle comes
//! back.

use super::{Clearance, Closest, Path, REACQUIRE_ABOVE};
use nalgebra::Vector3;

/// What a jump of the foot point to another branch costs, in m·s of `∫ λ dt`. A crossing flown
/// at speed v with an error e saves about e²/v (0.1 m at 0.5 m/s: 0.02 m·s); a 7 s hold 8 cm
/// from a crossing saves 0.56 m·s, which does not pay for the jump there and back (1 m·s); a
/// vehicle 0.6 m from its loop, at rest on the next one, pays for the jump in under a second.
pub const JUMP_COST: f64 = 0.5;

/// What a metre of foot-point motion backward along the path costs, in m·s per m. A branch
/// that comes back alongside (an out-and-back, the far side of a hairpin) is followed backward
/// while the vehicle flies forward, and would otherwise meet the vehicle's own branch at the
/// turn for free; a vehicle really pushed back pays the same on every track.
pub const BACKWARD_COST: f64 = 1.0;

/// Tracks kept at once: the cheapest ones.
const MAX_TRACKS: usize = 8;

/// One hypothesis: a continuous track of foot points and the cost of the best sequence ending
/// on it.
#[derive(Clone, Copy, Debug)]
struct Track {
    id: u32,
    foot: Closest,
    /// `L(foot.s)`, for the backward cost of the next step.
    arc: f64,
    cost: f64,
}

/// One track's foot point at one sample and the track it came from at the previous sample.
#[derive(Clone, Copy, Debug)]
struct Entry {
    id: u32,
    from: u32,
    foot: Closest,
}

/// The foot points of a flight, and where they jump between branches.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FootPoints {
    /// One per sample.
    pub feet: Vec<Closest>,
    /// Samples whose foot point is on another branch than the previous sample's.
    pub jumps: Vec<usize>,
}

/// The foot points of `points` sampled at times `t` (non-decreasing), starting from the local
/// minimum that `start` leads to (the schedule's parameter at the first sample), or from
/// another branch if that one is nearer enough over the flight to pay for it. `window` is the
/// search window of each track, in units of s; it must stay below half the parameter spacing of
/// the path's branches. Inputs are checked by [`crate::metrics::path_errors`].
///
/// ```
/// use dqmr::path::{foot_points, Path};
/// use nalgebra::Vector3;
/// // A circle flown three times: every point has three nearest points, one per turn; the foot
/// // points follow the schedule's turn from the start and do not jump between turns.
/// let circle = Path::from_toml("shape = \"circle\"\nradius = 1.0\nzeta = 1.0\nduration = 18.85").unwrap();
/// let t: Vec<f64> = (0..1885).map(|k| k as f64 * 0.01).collect();
/// let points: Vec<Vector3<f64>> = t.iter().map(|&s| circle.position(s) * 1.1).collect();
/// let feet = foot_points(&circle, &t, &points, 0.0, 1.0);
/// assert!(feet.jumps.is_empty());
/// assert!(feet.feet.iter().zip(&t).all(|(f, s)| (f.s - s).abs() < 1e-6 && (f.distance - 0.1).abs() < 1e-9));
/// ```
pub fn foot_points(path: &Path, t: &[f64], points: &[Vector3<f64>], start: f64, window: f64) -> FootPoints {
    let Some(first) = points.first() else { return FootPoints::default() };
    let foot = path.closest_following(first, start.clamp(0.0, path.duration()), window);
    let mut tracks = vec![Track { id: 0, foot, arc: path.arc_length(foot.s), cost: 0.0 }];
    let mut next_id = 1;
    let mut entries: Vec<Entry> = Vec::with_capacity(points.len());
    let mut offsets: Vec<usize> = Vec::with_capacity(points.len() + 1);
    let mut clearance: Option<Clearance> = None;
    let exclude = 0.5 * window;
    for (k, p) in points.iter().enumerate() {
        let dt = if k == 0 { 0.0 } else { t[k] - t[k - 1] };
        // The cheapest sequence so far, from which any track may be entered at JUMP_COST.
        let (best_id, best_cost) = cheapest(&tracks);
        for track in &mut tracks {
            if k > 0 {
                let hint = track.foot.s;
                track.foot = path.closest_newton(p, hint, window).unwrap_or_else(|| path.closest_following(p, hint, window));
                let arc = path.arc_length(track.foot.s);
                track.cost += BACKWARD_COST * (track.arc - arc).max(0.0);
                track.arc = arc;
            }
            let from = if best_cost + JUMP_COST < track.cost {
                track.cost = best_cost + JUMP_COST;
                best_id
            } else {
                track.id
            };
            track.cost += track.foot.distance * dt;
            entries.push(Entry { id: track.id, from, foot: track.foot });
        }
        // Another branch nearer than every track starts a track of its own: a point more than
        // half a window from the nearest track's foot point in s (nearer is no new branch).
        let near = tracks.iter().map(|tr| tr.foot).fold(Closest { s: 0.0, distance: f64::INFINITY }, |a, b| if b.distance < a.distance { b } else { a });
        let nearest = near.distance;
        // A look at the tree that found nothing near serves the next samples too (a recovery
        // flight off the path by more than REACQUIRE_ABOVE asked it at every sample: 9% of it).
        let ruled_out = clearance.as_ref().is_some_and(|c| c.rules_out(p, nearest, near.s));
        let look = nearest > REACQUIRE_ABOVE && !ruled_out;
        if look && !path.nearer_elsewhere(p, nearest, near.s, exclude) {
            clearance = Some(path.clearance(p, near.s, exclude));
        } else if look {
            // Of the turns of a path flown over itself, the one that skips the least.
            let from = tracks.iter().find(|tr| tr.id == best_id).map_or(start, |tr| tr.foot.s);
            let g = path.closest_global_preferring(p, from);
            let new_branch = tracks.iter().all(|tr| (tr.foot.s - g.s).abs() > exclude);
            if new_branch && g.distance < nearest * (1.0 - 1e-6) {
                // Starting elsewhere than the schedule's branch costs a jump too.
                tracks.push(Track { id: next_id, foot: g, arc: path.arc_length(g.s), cost: best_cost + JUMP_COST + g.distance * dt });
                entries.push(Entry { id: next_id, from: best_id, foot: g });
                next_id += 1;
            }
        }
        prune(&mut tracks);
        offsets.push(entries.len());
    }
    backtrack(&tracks, &entries, &offsets)
}

/// The cheapest track (the oldest among equals, so coincident branches keep the first).
fn cheapest(tracks: &[Track]) -> (u32, f64) {
    tracks.iter().fold((u32::MAX, f64::INFINITY), |(id, cost), tr| if tr.cost < cost || (tr.cost == cost && tr.id < id) { (tr.id, tr.cost) } else { (id, cost) })
}

/// Drops tracks that have met another one (the same foot point: the cheaper goes on) and tracks
/// that cost a jump more than the cheapest (entering them from it would be no dearer), and
/// keeps at most [`MAX_TRACKS`].
fn prune(tracks: &mut Vec<Track>) {
    tracks.sort_by(|a, b| a.cost.total_cmp(&b.cost).then(a.id.cmp(&b.id)));
    let best = tracks[0].cost;
    let mut kept: Vec<Track> = Vec::with_capacity(tracks.len());
    for tr in tracks.iter() {
        let met = kept.iter().any(|k| (k.foot.s - tr.foot.s).abs() <= 1e-9 * (1.0 + tr.foot.s.abs()));
        if kept.is_empty() || (!met && tr.cost < best + JUMP_COST && kept.len() < MAX_TRACKS) {
            kept.push(*tr);
        }
    }
    *tracks = kept;
}

/// The foot points of the cheapest track at the end, followed back through its jumps.
fn backtrack(tracks: &[Track], entries: &[Entry], offsets: &[usize]) -> FootPoints {
    let mut id = cheapest(tracks).0;
    let mut out = FootPoints { feet: vec![Closest { s: 0.0, distance: 0.0 }; offsets.len()], jumps: Vec::new() };
    for k in (0..offsets.len()).rev() {
        let begin = if k == 0 { 0 } else { offsets[k - 1] };
        let e = entries[begin..offsets[k]].iter().find(|e| e.id == id).expect("every live track has an entry at every sample since its start");
        out.feet[k] = e.foot;
        if e.from != e.id && k > 0 {
            out.jumps.push(k);
        }
        id = e.from;
    }
    out.jumps.reverse();
    out
}
