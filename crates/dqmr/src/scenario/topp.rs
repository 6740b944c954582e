//! The scenario's front end to the time-optimal parameterization ([`crate::topp`]): TOPP on its
//! path, vehicle and `[topp]` grid, and the catch-up bound from a flight's state at its release.

use super::spec::ToppSpec;
use super::Scenario;
use crate::disturbance::Disturbance;
use crate::error::Result;
use crate::metrics::{Bound, Release};
use crate::topp::{CatchUp, Model, Options, RotorMargin, Topp};
use nalgebra::Vector3;

/// The longest stretch of path, in units of s, that `[topp] intervals` grid
/// ([`Scenario::topp_span`]).
pub const TOPP_SPAN: f64 = 100.0;

impl Scenario {
    /// The steady wind of the scenario's `wind` disturbances together, world frame, m/s: what
    /// the bound and the time-optimal governor plan in (gusts and turbulence come and go, and
    /// are left to the feedback).
    pub fn steady_wind(&self) -> Vector3<f64> {
        self.spec.disturbances.iter().fold(Vector3::zeros(), |sum, d| match d {
            Disturbance::Wind { velocity } => sum + Vector3::from(*velocity),
            _ => sum,
        })
    }

    /// The rotor range of the TOPP bound, `[topp] margin`.
    pub fn topp_margin(&self) -> RotorMargin {
        RotorMargin { lo: self.spec.topp.margin[0], hi: self.spec.topp.margin[1] }
    }

    /// TOPP on the scenario's path between `s0` and `s1` for its vehicle, gravity and steady
    /// wind ([`Scenario::steady_wind`]), with `[topp] intervals` per [`Scenario::topp_span`] (at
    /// least 2 intervals, at most [`ToppSpec::MAX_INTERVALS`]), with `margin` or the scenario's,
    /// in the vehicle's own model ([`Model::of`]: the pose for a fully actuated vehicle, the
    /// thrust for one that is not): the model of the bound.
    pub fn topp(&self, s0: f64, s1: f64, margin: Option<RotorMargin>) -> Result<Topp> {
        self.topp_of(Model::of(&self.vehicle), s0, s1, margin)
    }

    /// [`Scenario::topp`] in `model`.
    pub fn topp_of(&self, model: Model, s0: f64, s1: f64, margin: Option<RotorMargin>) -> Result<Topp> {
        self.topp_on(model, s0, s1, margin, self.spec.topp.intervals)
    }

    /// The stretch of path parameter that `[topp] intervals` grid: the whole path, or each
    /// [`TOPP_SPAN`] of a longer one, so that a catch-up is gridded alike on a path of any
    /// length.
    pub fn topp_span(&self) -> f64 {
        self.reference.path().duration().min(TOPP_SPAN)
    }

    /// [`Scenario::topp_of`] on `intervals` per [`Scenario::topp_span`].
    fn topp_on(&self, model: Model, s0: f64, s1: f64, margin: Option<RotorMargin>, intervals: usize) -> Result<Topp> {
        let n = ((intervals as f64 * (s1 - s0) / self.topp_span()).ceil() as usize).clamp(2, ToppSpec::MAX_INTERVALS);
        let options = Options { margin: margin.unwrap_or(self.topp_margin()), intervals: n, discretization: self.spec.topp.discretization, wind: self.steady_wind() };
        Topp::of(model, self.reference.path(), &self.vehicle, self.spec.gravity, s0, s1, &options)
    }

    /// The catch-ups from `ṡ = s_dot` at `s` at each of `times` ([`Topp::catch_ups`]) with
    /// `intervals` per [`Scenario::topp_span`], on a grid over a window ahead of `s`:
    /// [`TOPP_SPAN`] long, doubled for the times not met within it until it reaches the path's
    /// end. A catch-up within the first window (as on every path up to [`TOPP_SPAN`], whose
    /// window is the whole path) costs what its stretch costs, however long the path.
    fn catch_ups(&self, s: f64, s_dot: f64, times: &[f64], margin: Option<RotorMargin>, intervals: usize) -> Result<Vec<Result<CatchUp>>> {
        let (law, end) = (self.reference.time_law(), self.reference.path().duration());
        let mut met: Vec<Option<Result<CatchUp>>> = vec![None; times.len()];
        let mut span = TOPP_SPAN;
        loop {
            let s1 = if s + span >= end { end } else { s + span };
            let open: Vec<usize> = (0..times.len()).filter(|&i| met[i].is_none()).collect();
            let at: Vec<f64> = open.iter().map(|&i| times[i]).collect();
            let within = self.topp_on(Model::of(&self.vehicle), s, s1, margin, intervals)?.catch_ups_within(law, &at, s_dot)?;
            for (&i, c) in open.iter().zip(within) {
                met[i] = c.transpose();
            }
            if s1 == end || met.iter().all(Option::is_some) {
                // Past the path's end every time is met or has its error.
                return Ok(met.into_iter().map(|c| c.expect("met or refused at the path's end")).collect());
            }
            span *= 2.0;
        }
    }

    /// The catch-up bound from `(s, ṡ)` at time `t` on the scenario's schedule
    /// ([`Topp::catch_up`]) on the `[topp]` grid, and the bound's time after `t` converged in
    /// the grid (extrapolated from the grid and a half grid, docs/topp.md "A bound you can quote").
    pub fn catch_up_bound(&self, t: f64, s: f64, s_dot: f64, margin: Option<RotorMargin>) -> Result<(CatchUp, f64)> {
        let intervals = self.spec.topp.intervals;
        let grid = self.catch_ups(s, s_dot, &[t], margin, intervals)?.pop().expect("one time, one bound")?;
        let half = self.catch_ups(s, s_dot, &[t], margin, intervals / 2).ok().and_then(|mut h| h.pop()).and_then(|h| h.ok());
        let after = converged(grid.time - t, half.map(|c| c.time - t));
        Ok((grid, after))
    }

    /// The catch-up bounds from `(s, ṡ)` at each of `times`, s after each, converged in the
    /// grid: the interpolation scheme's time is above the continuous optimum by an error of
    /// first order in the grid step (docs/topp.md, "A bound you can quote"), so the `[topp]`
    /// grid's time `T` and that of a grid half as dense `T½` extrapolate to `2T − T½`
    /// (Richardson), within 0.1% of a 32-times finer grid's limit on the paper's flights. Where
    /// the two differ by more than 5%, or the coarser is the lower (the grid too coarse to be
    /// in that regime), the grid's own time.
    fn catch_up_times(&self, s: f64, s_dot: f64, times: &[f64], margin: RotorMargin) -> Result<Vec<Result<f64>>> {
        let intervals = self.spec.topp.intervals;
        let grid = self.catch_ups(s, s_dot, times, Some(margin), intervals)?;
        // The half grid only refines: where it has no answer, the grid's own time stands.
        let half = self.catch_ups(s, s_dot, times, Some(margin), intervals / 2).ok();
        let half_at = |i: usize, t: f64| half.as_ref().and_then(|h| h[i].as_ref().ok()).map(|h| h.time - t);
        Ok(grid.into_iter().zip(times).enumerate().map(|(i, (g, t))| g.map(|g| converged(g.time - t, half_at(i, *t)))).collect())
    }

    /// The catch-up bound from a flight's state at its release, s from the release: TOPP from
    /// its foot point on the path with the foot point's speed `v·p'/|p'|²`, within the first of
    /// [`Scenario::bound_margins`] that has a catch-up from that state. `None` where the vehicle
    /// is not behind the schedule then, its velocity is not known (not finite), or no range has
    /// one.
    pub fn bound_after(&self, release: &Release) -> Option<Bound> {
        self.bounds_after(&[*release])[0]
    }

    /// The rotor ranges a flight's catch-up bound is sought in, in turn: the `[topp]` margin;
    /// `recovery_optimal.rotor_range`, the range the time-optimal governor falls back on where
    /// the margin cannot keep the schedule's pace; the rotors' whole range. A state outside the
    /// margin's controllable set (a vehicle blown faster than the margin could brake from, in a
    /// strong wind) has no catch-up within the margin, and a wider range may still have one.
    pub fn bound_margins(&self) -> [RotorMargin; 3] {
        let [lo, hi] = self.spec.recovery_optimal.rotor_range;
        [self.topp_margin(), RotorMargin { lo, hi }, RotorMargin { lo: 0.0, hi: 1.0 }]
    }

    /// [`Scenario::bound_after`] of many flights, with one TOPP for those released at one point
    /// with one velocity (flights held for different lengths there) and each profile to a node
    /// computed once for them ([`Topp::catch_ups`]).
    pub fn bounds_after(&self, releases: &[Release]) -> Vec<Option<Bound>> {
        let mut bounds = vec![None; releases.len()];
        let mut done = vec![false; releases.len()];
        for (i, r) in releases.iter().enumerate() {
            if done[i] || !r.velocity.iter().all(|v| v.is_finite()) {
                continue;
            }
            let alike: Vec<usize> =
                (i..releases.len()).filter(|&j| j == i || (!done[j] && releases[j].s.to_bits() == r.s.to_bits() && releases[j].velocity == r.velocity)).collect();
            alike.iter().for_each(|&j| done[j] = true);
            let tangent = self.reference.path().position_jet(r.s).d1;
            let s_dot = (r.velocity.dot(&tangent) / tangent.norm_squared()).max(0.0);
            for margin in self.bound_margins() {
                let open: Vec<usize> = alike.iter().copied().filter(|&j| bounds[j].is_none()).collect();
                if open.is_empty() {
                    break;
                }
                let times: Vec<f64> = open.iter().map(|&j| releases[j].t).collect();
                let Ok(after) = self.catch_up_times(r.s, s_dot, &times, margin) else { continue };
                for (&j, after) in open.iter().zip(after) {
                    bounds[j] = after.ok().map(|after_s| Bound { after_s, margin: [margin.lo, margin.hi] });
                }
            }
        }
        bounds
    }
}

/// The grid's time `grid` extrapolated with the time `half` of a grid half as dense
/// ([`Scenario::catch_up_times`]).
fn converged(grid: f64, half: Option<f64>) -> f64 {
    match half {
        Some(half) if (0.0..=0.05 * grid).contains(&(half - grid)) => 2.0 * grid - half,
        _ => grid,
    }
}
