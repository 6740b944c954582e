//! The scenario's front end to the time-optimal parameterization ([`crate::topp`]): TOPP on its
//! path, vehicle and `[topp]` grid, and the catch-up bound from a flight's state at its release.

use super::Scenario;
use crate::disturbance::Disturbance;
use crate::error::Result;
use crate::metrics::Release;
use crate::topp::{CatchUp, Options, RotorMargin, Topp};
use nalgebra::Vector3;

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
    /// wind ([`Scenario::steady_wind`]), on the
    /// `[topp]` grid density (intervals per path duration, at least 2), with `margin` or the
    /// scenario's.
    pub fn topp(&self, s0: f64, s1: f64, margin: Option<RotorMargin>) -> Result<Topp> {
        self.topp_on(s0, s1, margin, self.spec.topp.intervals)
    }

    /// [`Scenario::topp`] on `intervals` per path duration instead of `[topp]`'s.
    fn topp_on(&self, s0: f64, s1: f64, margin: Option<RotorMargin>, intervals: usize) -> Result<Topp> {
        let path = self.reference.path();
        let n = ((intervals as f64 * (s1 - s0) / path.duration()).ceil() as usize).max(2);
        let options = Options { margin: margin.unwrap_or(self.topp_margin()), intervals: n, discretization: self.spec.topp.discretization, wind: self.steady_wind() };
        Topp::new(path, &self.vehicle, self.spec.gravity, s0, s1, &options)
    }

    /// The catch-up bound from `(s, ṡ)` at time `t` on the scenario's schedule
    /// ([`Topp::catch_up`]) on the `[topp]` grid, and the bound's time after `t` converged in
    /// the grid ([`Scenario::catch_up_times`]).
    pub fn catch_up_bound(&self, t: f64, s: f64, s_dot: f64, margin: Option<RotorMargin>) -> Result<(CatchUp, f64)> {
        let end = self.reference.path().duration();
        let grid = self.topp(s, end, margin)?.catch_up(self.reference.time_law(), t, s_dot)?;
        let half = self.topp_on(s, end, margin, self.spec.topp.intervals / 2).and_then(|topp| topp.catch_up(self.reference.time_law(), t, s_dot));
        let after = converged(grid.time - t, half.ok().map(|c| c.time - t));
        Ok((grid, after))
    }

    /// The catch-up bounds from `(s, ṡ)` at each of `times`, s after each, converged in the
    /// grid: the interpolation scheme's time is above the continuous optimum by an error of
    /// first order in the grid step (docs/topp.md, "A bound you can quote"), so the `[topp]`
    /// grid's time `T` and that of a grid half as dense `T½` extrapolate to `2T − T½`
    /// (Richardson), within 0.1% of a 32-times finer grid's limit on the paper's flights. Where
    /// the two differ by more than 5%, or the coarser is the lower (the grid too coarse to be
    /// in that regime), the grid's own time.
    fn catch_up_times(&self, s: f64, s_dot: f64, times: &[f64]) -> Result<Vec<Result<f64>>> {
        let (law, end) = (self.reference.time_law(), self.reference.path().duration());
        let grid = self.topp(s, end, None)?.catch_ups(law, times, s_dot)?;
        // The half grid only refines: where it has no answer, the grid's own time stands.
        let half = self.topp_on(s, end, None, self.spec.topp.intervals / 2).and_then(|topp| topp.catch_ups(law, times, s_dot)).ok();
        let half_at = |i: usize, t: f64| half.as_ref().and_then(|h| h[i].as_ref().ok()).map(|h| h.time - t);
        Ok(grid.into_iter().zip(times).enumerate().map(|(i, (g, t))| g.map(|g| converged(g.time - t, half_at(i, *t)))).collect())
    }

    /// The catch-up bound from a flight's state at its release, s from the release: TOPP from
    /// its foot point on the path with the foot point's speed `v·p'/|p'|²`. `None` where the
    /// vehicle is not behind the schedule then, or its velocity is not known (not finite).
    pub fn bound_after(&self, release: &Release) -> Option<f64> {
        self.bounds_after(&[*release])[0]
    }

    /// [`Scenario::bound_after`] of many flights, with one TOPP for those released at one point
    /// with one velocity (flights held for different lengths there) and each profile to a node
    /// computed once for them ([`Topp::catch_ups`]).
    pub fn bounds_after(&self, releases: &[Release]) -> Vec<Option<f64>> {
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
            let times: Vec<f64> = alike.iter().map(|&j| releases[j].t).collect();
            let Ok(after) = self.catch_up_times(r.s, s_dot, &times) else { continue };
            for (&j, after) in alike.iter().zip(after) {
                bounds[j] = after.ok();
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
