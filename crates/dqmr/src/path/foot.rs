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
//! track to another costs [`JUMP_COST`], and [`BACKWARD_COST`] per metre it goes back along the
//! path: a vehicle at rest where the path ends on its own crossing, 10 cm off in the wind, is as
//! near the branch through it that the path flew three quarters of the way along, and would
//! otherwise be taken back there for the price of one jump. A branch is taken only when the distance it saves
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
    /// How far the foot point moved at the last sample, in s: the next search starts that much
    /// further on, and Newton needs one step fewer.
    step: f64,
}

/// One track's foot point at one sample and the track it came from at the previous sample.
#[derive(Clone, Copy, Debug)]
struct Entry {
    id: u32,
    from: u32,
    foot: Closest,
    arc: f64,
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
    let mut search = FootSearch::new(path, start, window);
    let mut out = FootPoints { feet: Vec::with_capacity(points.len()), jumps: Vec::new() };
    let mut keep = |d: Decided| {
        if d.jump {
            out.jumps.push(d.index);
        }
        out.feet.push(d.foot);
    };
    for (t, p) in t.iter().zip(points) {
        search.push(*t, p, &mut keep);
    }
    search.finish(&mut keep);
    out
}

/// One sample's foot point, once no later sample can change it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decided {
    /// The sample's index, from 0 in the order pushed.
    pub index: usize,
    /// Its foot point.
    pub foot: Closest,
    /// The arc length `L(s⊥)` from the path's start to the foot point, m.
    pub arc: f64,
    /// Whether the foot point is on another branch than the previous sample's.
    pub jump: bool,
}

/// The search of [`foot_points`] one sample at a time, in constant memory: a sample's foot point
/// is given out as soon as every track still alive descends from the same one at that sample
/// (whichever wins at the end, its past there is that one's). Where the flight follows one
/// track that is at once; where several live on (a vehicle held near a crossing), the samples
/// wait until all but one are dropped or the tracks' pasts meet. The foot points are those of
/// the search over the whole flight in hindsight, to the bit.
///
/// ```
/// use dqmr::path::{foot_points, FootSearch, Path};
/// use nalgebra::Vector3;
/// let circle = Path::from_toml("shape = \"circle\"\nradius = 1.0\nzeta = 1.0\nduration = 6.28").unwrap();
/// let t: Vec<f64> = (0..600).map(|k| k as f64 * 0.01).collect();
/// let points: Vec<Vector3<f64>> = t.iter().map(|&s| circle.position(s) * 1.05).collect();
/// let mut search = FootSearch::new(&circle, 0.0, 1.0);
/// let mut feet = Vec::new();
/// for (t, p) in t.iter().zip(&points) {
///     search.push(*t, p, |d| feet.push(d.foot));
///     assert!(search.undecided() <= 1); // one track: each sample is decided at once
/// }
/// search.finish(|d| feet.push(d.foot));
/// assert_eq!(feet, foot_points(&circle, &t, &points, 0.0, 1.0).feet);
/// ```
#[derive(Clone, Debug)]
pub struct FootSearch<'a> {
    path: &'a Path,
    start: f64,
    window: f64,
    tracks: Vec<Track>,
    next_id: u32,
    /// The entries of the undecided samples, oldest first; `ends[i]` closes sample
    /// `decided + i`.
    entries: Vec<Entry>,
    ends: Vec<usize>,
    /// Samples given out.
    decided: usize,
    /// Undecided samples at which the next look back is due (with several tracks alive).
    look_back_at: usize,
    last_t: Option<f64>,
    clearance: Option<Clearance>,
    /// Reused by the look back and the give-out, so that a step allocates nothing.
    ids: Vec<u32>,
    chosen: Vec<Decided>,
    /// `false` only in the tests: everything waits for [`FootSearch::finish`].
    eager: bool,
}

/// Undecided samples before the first look back through several tracks; it is due again after
/// as many samples as are still undecided then (so a look back costs O(1) per sample).
const LOOK_BACK: usize = 64;

impl<'a> FootSearch<'a> {
    /// A search on `path` from the local minimum `start` leads to (see [`foot_points`]).
    pub fn new(path: &'a Path, start: f64, window: f64) -> Self {
        FootSearch {
            path,
            start,
            window,
            tracks: Vec::with_capacity(MAX_TRACKS + 1),
            next_id: 0,
            entries: Vec::new(),
            ends: Vec::new(),
            decided: 0,
            look_back_at: LOOK_BACK,
            last_t: None,
            clearance: None,
            ids: Vec::with_capacity(MAX_TRACKS + 1),
            chosen: Vec::new(),
            eager: true,
        }
    }

    /// The search over the whole flight in hindsight, against which the tests check the eager
    /// one.
    #[cfg(test)]
    pub(crate) fn hindsight(path: &'a Path, start: f64, window: f64) -> Self {
        FootSearch { eager: false, ..Self::new(path, start, window) }
    }

    /// Samples pushed whose foot point is not given out yet.
    pub fn undecided(&self) -> usize {
        self.ends.len()
    }

    /// The next sample, at time `t` (not before the previous one's); `decided` receives, in
    /// order, every sample this one decides.
    pub fn push(&mut self, t: f64, p: &Vector3<f64>, decided: impl FnMut(Decided)) {
        let path = self.path;
        let (window, exclude) = (self.window, 0.5 * self.window);
        let first = self.last_t.is_none();
        let dt = self.last_t.map_or(0.0, |last| t - last);
        self.last_t = Some(t);
        if first {
            let foot = path.closest_following(p, self.start.clamp(0.0, path.duration()), window);
            self.tracks.push(Track { id: 0, foot, arc: path.arc_length(foot.s), cost: 0.0, step: 0.0 });
            self.next_id = 1;
        }
        // The cheapest sequence so far, from which any track may be entered at JUMP_COST (and
        // BACKWARD_COST per metre the jump goes back along the path).
        let (best_id, best_cost) = cheapest(&self.tracks);
        let best_arc = self.tracks.iter().find(|tr| tr.id == best_id).map_or(0.0, |tr| tr.arc);
        let entry = |arc: f64| best_cost + JUMP_COST + BACKWARD_COST * (best_arc - arc).max(0.0);
        for track in &mut self.tracks {
            if !first {
                let hint = track.foot.s;
                let guess = (hint + track.step).clamp(0.0, path.duration());
                track.foot = path.closest_newton(p, guess, window).unwrap_or_else(|| path.closest_following(p, hint, window));
                track.step = track.foot.s - hint;
                let arc = path.arc_length(track.foot.s);
                track.cost += BACKWARD_COST * (track.arc - arc).max(0.0);
                track.arc = arc;
            }
            let from = if entry(track.arc) < track.cost {
                track.cost = entry(track.arc);
                best_id
            } else {
                track.id
            };
            track.cost += track.foot.distance * dt;
            self.entries.push(Entry { id: track.id, from, foot: track.foot, arc: track.arc });
        }
        // Another branch nearer than every track starts a track of its own: a point more than
        // half a window from the nearest track's foot point in s (nearer is no new branch).
        let near = self.tracks.iter().map(|tr| tr.foot).fold(Closest { s: 0.0, distance: f64::INFINITY }, |a, b| if b.distance < a.distance { b } else { a });
        let nearest = near.distance;
        // A look at the tree that found nothing near serves the next samples too (a recovery
        // flight off the path by more than REACQUIRE_ABOVE asked it at every sample: 9% of it).
        let ruled_out = self.clearance.as_ref().is_some_and(|c| c.rules_out(p, nearest, near.s));
        let look = nearest > REACQUIRE_ABOVE && !ruled_out;
        if look && !path.nearer_elsewhere(p, nearest, near.s, exclude) {
            self.clearance = Some(path.clearance(p, near.s, exclude));
        } else if look {
            // Of the turns of a path flown over itself, the one that skips the least.
            let from = self.tracks.iter().find(|tr| tr.id == best_id).map_or(self.start, |tr| tr.foot.s);
            let g = path.closest_global_preferring(p, from);
            let new_branch = self.tracks.iter().all(|tr| (tr.foot.s - g.s).abs() > exclude);
            if new_branch && g.distance < nearest * (1.0 - 1e-6) {
                // Starting elsewhere than the schedule's branch costs a jump too.
                let id = self.next_id;
                let arc = path.arc_length(g.s);
                self.tracks.push(Track { id, foot: g, arc, cost: entry(arc) + g.distance * dt, step: 0.0 });
                self.entries.push(Entry { id, from: best_id, foot: g, arc });
                self.next_id += 1;
            }
        }
        prune(&mut self.tracks);
        self.ends.push(self.entries.len());
        if self.eager && (self.tracks.len() == 1 || self.ends.len() >= self.look_back_at) {
            self.give_out_shared(decided);
        }
    }

    /// Gives out the remaining samples along the cheapest track.
    pub fn finish(mut self, decided: impl FnMut(Decided)) {
        let id = cheapest(&self.tracks).0;
        self.give_out(self.ends.len(), id, decided);
    }

    /// Gives out the samples up to the last one at which all live tracks descend from one entry.
    fn give_out_shared(&mut self, decided: impl FnMut(Decided)) {
        let mut ids = std::mem::take(&mut self.ids);
        ids.clear();
        ids.extend(self.tracks.iter().map(|tr| tr.id));
        ids.sort_unstable();
        for k in (0..self.ends.len()).rev() {
            ids.dedup();
            if let [id] = ids[..] {
                self.give_out(k + 1, id, decided);
                break;
            }
            for id in &mut ids {
                *id = self.entry(k, *id).from;
            }
            ids.sort_unstable();
        }
        self.ids = ids;
        self.look_back_at = (2 * self.ends.len()).max(LOOK_BACK);
    }

    /// Gives out the first `n` undecided samples, along the track `id` holds at the n-th, and
    /// forgets them.
    fn give_out(&mut self, n: usize, mut id: u32, mut decided: impl FnMut(Decided)) {
        let mut chosen = std::mem::take(&mut self.chosen);
        chosen.clear();
        for k in (0..n).rev() {
            let e = *self.entry(k, id);
            let index = self.decided + k;
            chosen.push(Decided { index, foot: e.foot, arc: e.arc, jump: e.from != e.id && index > 0 });
            id = e.from;
        }
        chosen.iter().rev().for_each(|d| decided(*d));
        self.chosen = chosen;
        let used = if n == 0 { 0 } else { self.ends[n - 1] };
        self.entries.drain(..used);
        self.ends.drain(..n);
        self.ends.iter_mut().for_each(|e| *e -= used);
        self.decided += n;
    }

    /// The entry of track `id` at undecided sample `k`.
    fn entry(&self, k: usize, id: u32) -> &Entry {
        let begin = if k == 0 { 0 } else { self.ends[k - 1] };
        self.entries[begin..self.ends[k]].iter().find(|e| e.id == id).expect("every live track has an entry at every sample since its start")
    }
}

/// The cheapest track (the oldest among equals, so coincident branches keep the first).
fn cheapest(tracks: &[Track]) -> (u32, f64) {
    tracks.iter().fold((u32::MAX, f64::INFINITY), |(id, cost), tr| if tr.cost < cost || (tr.cost == cost && tr.id < id) { (tr.id, tr.cost) } else { (id, cost) })
}

/// Drops tracks that have met another one (the same foot point: the cheaper goes on) and tracks
/// that cost a jump more than the cheapest (entering them from it would be no dearer), and
/// keeps at most [`MAX_TRACKS`].
fn prune(tracks: &mut Vec<Track>) {
    if tracks.len() == 1 {
        return;
    }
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
