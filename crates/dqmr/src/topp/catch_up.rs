//! The catch-up bound: from a state `(s, ṡ)` at time `t`, the earliest time at which the vehicle
//! can be back on the schedule `s = σ(t)` with the schedule's speed.
//!
//! Meeting the schedule at node `m` (at `s_m`, with `ṡ = σ'(τ_m)` where `σ(τ_m) = s_m`) is
//! possible by `τ_m` exactly when the time-optimal profile to that state takes at most
//! `τ_m − t`. If the schedule itself keeps within the rotor margin, that predicate stays true
//! past the first node where it holds (meet earlier, then fly the schedule), so the first such
//! node is found by false position on the slack `τ_m − t − T_m`, which is smooth in `m`: four
//! profiles on the paper's flight where bisection took ten; a step that follows two which did
//! not halve the bracket bisects, so the bracket halves at least every three steps (an
//! infeasible schedule, where the predicate need not be monotone, bisects throughout).
//! Between it and the node before, the crossing of the slack is interpolated. At the path's
//! end the schedule holds still, so arriving there at rest is meeting it, at
//! `max(t + T, end of schedule)`.
//!
//! A grid may also end short of the schedule's end (a window ahead of the state, so that a long
//! path costs no more than the stretch the catch-up needs): its last node is then an ordinary
//! meeting, and a time whose meeting there is late, or out of reach, is not met within the grid
//! ([`Topp::catch_ups_within`]); a wider window answers it.

use super::{Profile, Topp};
use crate::error::{non_negative, Error, Result};
use crate::reference::TimeLaw;

/// The earliest return to the schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct CatchUp {
    /// When the vehicle can first be on the schedule with the schedule's speed, s (absolute).
    pub time: f64,
    /// Where, in path parameter.
    pub s: f64,
    /// The schedule's `ṡ` there.
    pub s_dot: f64,
    /// The time-optimal profile from the state to the first node at or past the meeting; its
    /// times count from the state's `t`.
    pub profile: Profile,
    /// Whether the schedule keeps within the rotor margin at every node of the grid (what the
    /// search relies on).
    pub schedule_feasible: bool,
}

impl Topp {
    /// The catch-up bound from `ṡ = s_dot` at the grid's first node at time `t`, on the schedule
    /// `law`. The grid must end at the law's end of path, and the state must be on or behind the
    /// schedule (`σ(t) >= s`).
    pub fn catch_up(&self, law: &TimeLaw, t: f64, s_dot: f64) -> Result<CatchUp> {
        self.catch_ups(law, &[t], s_dot)?.pop().expect("one time, one bound")
    }

    /// [`Topp::catch_up`] from one state at each of `times` (flights held for different lengths
    /// at one point, [`crate::flight::batch`]): each profile to a node is computed once for them all,
    /// and each bound is the one [`Topp::catch_up`] gives. `Err` for a grid that does not end
    /// with the schedule; each time's own error (a state ahead of the schedule, no way to the
    /// end) in its place.
    pub fn catch_ups(&self, law: &TimeLaw, times: &[f64], s_dot: f64) -> Result<Vec<Result<CatchUp>>> {
        let (s0, last) = (self.s[0], self.s[self.s.len() - 1]);
        let s_end = law.at(law.end_time()).s;
        if !ends_with(last, s_end) {
            return Err(Error::field("topp.range", format!("[{s0}, {last}]"), format!("a grid that ends where the schedule does, s = {s_end}")));
        }
        // On such a grid every time is met or has its own error.
        let within = self.catch_ups_within(law, times, s_dot)?;
        Ok(within.into_iter().map(|c| c.map(|c| c.expect("the schedule's end is always met"))).collect())
    }

    /// [`Topp::catch_ups`] on a grid that may end before the schedule does: `Ok(None)` for a
    /// time not met by the grid's last node (late there, or unable to reach it), which a grid
    /// reaching further answers. On a grid that ends with the schedule, never `None`. `Err` for a
    /// grid that ends past the schedule's end.
    pub fn catch_ups_within(&self, law: &TimeLaw, times: &[f64], s_dot: f64) -> Result<Vec<Result<Option<CatchUp>>>> {
        non_negative("s_dot", s_dot)?;
        let (s0, last) = (self.s[0], self.s.len() - 1);
        let s_end = law.at(law.end_time()).s;
        let window = !ends_with(self.s[last], s_end);
        if window && self.s[last] > s_end {
            return Err(Error::field("topp.range", format!("[{s0}, {}]", self.s[last]), format!("a grid that ends on the schedule, at most s = {s_end}")));
        }
        let x0 = s_dot * s_dot;
        let tau: Vec<f64> = self.s.iter().map(|&s| law.time_of(s)).collect();
        let schedule_feasible = self.rows.iter().zip(&tau).all(|(rows, &tm)| {
            let m = law.at(tm);
            rows[..self.own].iter().all(|r| r.e * m.dds + r.k * m.ds * m.ds <= r.r + 1e-9 * (1.0 + r.r.abs()))
        });
        // The profile to meet the schedule at node m; None if unreachable.
        let mut profiles: Vec<Option<Option<Profile>>> = vec![None; last + 1];
        let mut profile = |m: usize| -> Option<Profile> {
            profiles[m]
                .get_or_insert_with(|| {
                    let ds = if m == last && !window { 0.0 } else { law.at(tau[m]).ds };
                    self.profile_to(m, x0, ds * ds)
                })
                .clone()
        };
        let at = |t: f64, profile: &mut dyn FnMut(usize) -> Option<Profile>| -> Result<Option<CatchUp>> {
            crate::error::finite("t", &[t])?;
            if law.at(t).s < s0 - 1e-9 {
                return Err(Error::field("s", s0, format!("a state on or behind the schedule, s <= σ(t) = {}", law.at(t).s)));
            }
            let end = match profile(last) {
                Some(end) => end,
                None if window => return Ok(None),
                None => return Err(Error::Infeasible(format!("TOPP: from ṡ = {s_dot} at s = {s0:.4} the vehicle cannot reach the path's end at rest within the rotor margin"))),
            };
            let slack_end = tau[last] - t - end.duration;
            if window && slack_end < 0.0 {
                return Ok(None);
            }
            // (slack τ_m − t − T_m, profile) of meeting at node m.
            let mut meet = |m: usize| profile(m).map(|p| (tau[m] - t - p.duration, p));
            // The first node met in time: false position on the slack where the predicate is
            // monotone (a feasible schedule), bisection elsewhere; the meetings at its two ends
            // are kept. Node 0 (slack τ_0 − t) and the last (met) are never asked.
            let (mut lo, mut hi) = (0, last);
            let (mut at_lo, mut at_hi) = (None, window.then(|| (slack_end, end.clone())));
            let (mut slack_lo, mut slack_hi) = (Some(tau[0] - t), Some(slack_end));
            // Bracket widths before the last two steps: where two steps did not halve it, the
            // next one bisects, so that it halves at least every three steps.
            let mut widths = [usize::MAX; 2];
            while hi - lo > 1 {
                let mid = match (slack_lo, slack_hi) {
                    (Some(a), Some(b)) if schedule_feasible && 2 * (hi - lo) <= widths[0] && a < 0.0 && b > 0.0 && b.is_finite() => {
                        let root = lo as f64 + (hi - lo) as f64 * a / (a - b);
                        (root.round() as usize).clamp(lo + 1, hi - 1)
                    }
                    _ => (lo + hi) / 2,
                };
                widths = [widths[1], hi - lo];
                let met = meet(mid);
                let slack = met.as_ref().map(|(slack, _)| *slack);
                if slack.is_some_and(|slack| slack >= 0.0) {
                    (hi, at_hi, slack_hi) = (mid, met, slack);
                } else {
                    (lo, at_lo, slack_lo) = (mid, met, slack);
                }
            }
            let Some((slack_hi, profile)) = at_hi else {
                let time = (t + end.duration).max(law.end_time());
                return Ok(Some(CatchUp { time, s: s_end, s_dot: 0.0, profile: end, schedule_feasible }));
            };
            let s_meet = match at_lo {
                Some((slack_lo, _)) => self.s[lo] + (self.s[hi] - self.s[lo]) * slack_lo / (slack_lo - slack_hi),
                None => self.s[hi],
            };
            let time = law.time_of(s_meet);
            Ok(Some(CatchUp { time, s: s_meet, s_dot: law.at(time).ds, profile, schedule_feasible }))
        };
        Ok(times.iter().map(|&t| at(t, &mut profile)).collect())
    }
}

/// Whether a grid ending at `s` ends where the schedule does, at `s_end`.
fn ends_with(s: f64, s_end: f64) -> bool {
    (s - s_end).abs() <= 1e-9 * (1.0 + s_end)
}
