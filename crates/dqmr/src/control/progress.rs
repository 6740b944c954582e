//! The reference's progress along the path as a state of the controller, `(s_r, ṡ_r)`, governed
//! by the time-optimal path parameterization (docs/control.md, "Time-optimal recovery").
//!
//! Each control step the governor picks `s̈_r` inside the range that the rotors allow at
//! `(s_r, ṡ_r²)` ([`Topp::acceleration_range`]): the path's own wrench (with the steady wind's
//! drag the TOPP grid carries) within the TOPP margin, and that wrench in calm air plus what the
//! controller adds to it (the extra, which estimates the wind itself) within the rotor range
//! given, so that the margin kept for feedback is spent knowingly. It steers `ṡ_r` toward the
//! smallest of three speeds:
//!
//! - **the schedule's**, plus the speed from which the reference can still brake onto it,
//!   `σ'(t) + W(σ(t) − s_r)`;
//! - **the vehicle's**, its own path point's forward speed plus `W(s_v + leash − s_r)`: s_r never leads
//!   the vehicle by much more than `leash` (from `probe` for a vehicle standing still to `leash`
//!   at the nominal pace), so a held, pushed-back or saturated vehicle is waited for instead of
//!   left behind;
//! - **the path's**, `√ K_hi(s_r)`, the upper end of the controllable set to rest at the path's
//!   end: under the maximum-velocity curve, and always able to stop at the end. Where the margin
//!   holds it below the schedule's pace σ', the whole rotor range's cap lifts it to that pace
//!   and the rotors' range alone bounds `s̈_r`: a margin that cannot be kept at the schedule's
//!   pace (a wind) is given up as far as the pace needs, and the reference keeps moving.
//!
//! `W(e) = sign(e) (√(2 b |e| + (b/c)²) − b/c)` is the braking curve of deceleration b (a fraction
//! `brake` of what the rotors give at the speed it brakes to), made linear with slope `c = k/4`
//! near `e = 0`, so that the last stretch of a merge is a smooth approach and not a bang-bang that
//! would chatter: with the target's own rate `W'(e) ė` fed forward, `ë + (k + c) ė + k c e = 0`,
//! poles at `−k` and `−c` (−12 and −3 /s). With `k` = `gain`,
//! `s̈_r = clamp(a_ff + k (v_target − ṡ_r), u_lo, u_hi)`, `a_ff` the target's own rate of change.
//! On the schedule (`e = 0`, `ṡ_r = σ'`) this is `s̈_r = σ''`: the schedule itself.

use super::Plan;
use crate::error::{Error, Result};
use crate::reference::{TimeLaw, Timing};
use crate::topp::{FacetTable, Interval, Topp, WrenchSet};
use nalgebra::Vector6;
use std::sync::Arc;

/// The governor's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProgressOptions {
    /// How far s_r may lead the vehicle's own path point, in path parameter (seconds of the
    /// nominal schedule), once the vehicle moves at the nominal pace.
    pub leash: f64,
    /// How far it may lead a vehicle that stands still (the leash grows with the pace between).
    pub probe: f64,
    /// Fraction of the rotors' deceleration that the braking curves plan with, in (0, 1].
    pub brake: f64,
    /// Gain k of ṡ_r on its target speed, 1/s.
    pub gain: f64,
    /// Largest rate of change of s̈_r where the rotor limits do not force one, 1/s³.
    pub jerk: f64,
    /// Fraction of ω_max² kept off both ends of the rotor range by the speed cap, for what the
    /// controller adds to the path's own wrench.
    pub reserve: f64,
}

impl Default for ProgressOptions {
    fn default() -> Self {
        ProgressOptions { leash: 0.25, probe: 0.1, brake: 0.7, gain: 12.0, jerk: 25.0, reserve: 0.02 }
    }
}

impl ProgressOptions {
    /// Refused unless `leash >= 0`, `0 < probe <= leash`, `0 < brake <= 1`, `gain > 0`,
    /// `jerk > 0` and `reserve >= 0`, all finite.
    pub fn validate(&self) -> Result<()> {
        crate::error::non_negative("recovery_optimal.leash", self.leash)?;
        if !(self.probe > 0.0 && self.probe <= self.leash) {
            return Err(Error::field("recovery_optimal.probe", self.probe, format!("a lead > 0 and at most the leash, {}", self.leash)));
        }
        if !(self.brake > 0.0 && self.brake <= 1.0) {
            return Err(Error::field("recovery_optimal.brake", self.brake, "a fraction of the rotors' deceleration in (0, 1]"));
        }
        crate::error::positive("recovery_optimal.gain", self.gain)?;
        crate::error::positive("recovery_optimal.jerk", self.jerk)?;
        crate::error::non_negative("recovery_optimal.reserve", self.reserve).map(|_| ())
    }
}

/// The smallest deceleration a braking curve plans with, (path parameter)/s²: where the rotors
/// give none (on the maximum-velocity curve) the curve stays defined and the clamp decides.
const MIN_BRAKE: f64 = 1e-3;

/// `(W(e), W'(e))` of the braking curve of deceleration `b`, linear of slope `c` near 0.
#[inline]
fn approach(e: f64, b: f64, c: f64) -> (f64, f64) {
    let knee = b / c;
    let root = (2.0 * b * e.abs() + knee * knee).sqrt();
    (e.signum() * (root - knee), b / root)
}

/// The progress state `(s_r, ṡ_r, s̈_r)` and the TOPP sets that govern it.
#[derive(Clone, Debug)]
pub struct Progress {
    /// The grid and its sets, shared by clones (every flight of a sweep's scenario starts from a
    /// clone of one governor).
    topp: Arc<Topp>,
    /// `K_hi` at each node: the largest `ṡ²` from which the path's end can be reached at rest,
    /// within the margin less the reserve, and within the whole rotor range less the reserve.
    k_hi: Arc<[f64]>,
    k_wide: Arc<[f64]>,
    law: TimeLaw,
    options: ProgressOptions,
    state: Timing,
    last_t: Option<f64>,
    /// The body wrench the controller needs beyond the path's own, low-passed.
    extra: Vector6<f64>,
    /// `s̈_r − σ''` at the last step.
    departure: f64,
    /// Where the last step was planned.
    plan: Plan,
    /// The margin's facets and those of the rotors' whole range (for the path's wrench plus the
    /// extra) against the grid.
    margin: FacetTable,
    physical: FacetTable,
}

/// Time constant of the low-pass on the extra wrench, s: slower than the loop it would otherwise
/// close at the control rate (s̈_r → μ_d → the motors' lag → the disturbance estimate → the
/// range of s̈_r), fast against the path.
const EXTRA_TIME_CONSTANT: f64 = 0.05;

impl Progress {
    /// The governor for schedule `law` on the TOPP grid `topp` (its rotor range bounds `s̈_r`),
    /// with the speed cap `K_hi` from `reserved`, the same grid on a rotor range narrower by
    /// what the controller adds (module docs), and `wide`, the same grid on the whole rotor
    /// range `physical` less the reserve, which caps the speed where the margin's would hold the
    /// reference below the schedule's pace. All must span the whole path `[0, s_end]`. Refused
    /// if the path cannot be flown to rest at its end within `wide`'s range.
    pub fn new(topp: Topp, reserved: &Topp, wide: &Topp, physical: WrenchSet, law: TimeLaw, options: ProgressOptions) -> Result<Self> {
        options.validate()?;
        let (grid, s_end) = (topp.grid(), law.at(law.end_time()).s);
        let (first, last) = (grid[0], grid[grid.len() - 1]);
        if first != 0.0 || (last - s_end).abs() > 1e-9 * (1.0 + s_end) || reserved.grid() != grid || wide.grid() != grid {
            return Err(Error::field("topp.range", format!("[{first}, {last}]"), format!("the whole path, [0, {s_end}], on one grid for every rotor range")));
        }
        let wide_sets = wide.controllable_sets(Interval { lo: 0.0, hi: 0.0 });
        // The backward pass stops at the last node it cannot get through: name that one.
        if let Some(i) = wide_sets.iter().rposition(Option::is_none) {
            return Err(Error::Infeasible(format!(
                "recovery-optimal: at s = {:.4} no speed lets the vehicle go on to the path's end within the rotor range of its speed cap (reserve {}); \
                 a gentler attitude profile, less wind or a wider [recovery_optimal] rotor_range",
                grid[i], options.reserve
            )));
        }
        let k_wide: Arc<[f64]> = wide_sets.iter().map(|k| k.expect("checked above").hi).collect();
        // Where the margin less the reserve lets no speed through, its cap is 0, and the
        // schedule's pace within the whole range is the floor (`acceleration`).
        let k_hi: Arc<[f64]> = reserved.controllable_sets(Interval { lo: 0.0, hi: 0.0 }).iter().map(|k| k.map_or(0.0, |k| k.hi)).collect();
        let (margin, physical) = (topp.facet_table(topp.wrench_set()), topp.facet_table_in_calm_air(&physical));
        Ok(Progress {
            topp: Arc::new(topp),
            k_hi,
            k_wide,
            law,
            options,
            state: Timing { s: 0.0, ds: 0.0, dds: 0.0 },
            last_t: None,
            extra: Vector6::zeros(),
            departure: 0.0,
            plan: Plan::Margin,
            margin,
            physical,
        })
    }

    /// The parameters.
    pub fn options(&self) -> &ProgressOptions {
        &self.options
    }

    /// The schedule.
    pub fn time_law(&self) -> &TimeLaw {
        &self.law
    }

    /// Where the last step's `s̈_r` was planned: within the margin, beyond it at the schedule's
    /// pace, or below the pace (module docs).
    pub fn plan(&self) -> Plan {
        self.plan
    }

    /// `K_hi(s)`, linear between the nodes, and its slope, linear between the intervals'
    /// midpoints: a slope constant on each interval would step at every node, and so would the
    /// s̈_r that rides the cap (a sawtooth at the rate the reference crosses nodes).
    fn speed_cap(&self, k: &[f64], s: f64) -> (f64, f64) {
        let grid = self.topp.grid();
        let i = self.topp.interval_of(s);
        let slope = |j: usize| (k[j + 1] - k[j]) / (grid[j + 1] - grid[j]);
        let mid = |j: usize| 0.5 * (grid[j] + grid[j + 1]);
        let j = if s < mid(i) { i.saturating_sub(1) } else { i.min(k.len() - 3) };
        let theta = ((s - mid(j)) / (mid(j + 1) - mid(j))).clamp(0.0, 1.0);
        (k[i] + slope(i) * (s - grid[i]), slope(j) + theta * (slope(j + 1) - slope(j)))
    }

    /// Advances the state to time `t` under the `s̈_r` of the previous step (exact for constant
    /// acceleration; the reference stops at the path's ends), then picks the `s̈_r` for the next
    /// step from the vehicle's own path point `s_v` and its speed `v_v`, and `extra`, the body
    /// wrench (force first) that the controller asked for at the previous step beyond the
    /// reference's own (feedback, the disturbance estimate): it is taken to be needed still, and
    /// the rotors' range left for `s̈_r` shrinks by it (low-passed). The first call starts on
    /// the schedule.
    ///
    /// Refused for a time that is not finite or goes back.
    pub fn step(&mut self, t: f64, s_v: f64, v_v: f64, extra: Option<&Vector6<f64>>) -> Result<Timing> {
        if !t.is_finite() || self.last_t.is_some_and(|t_prev| t < t_prev) {
            let previous = self.last_t.map_or(String::new(), |t_prev| format!(", at or after the previous step's {t_prev}"));
            return Err(Error::field("t", t, format!("a finite time{previous}")));
        }
        let dt = self.last_t.map(|t_prev| t - t_prev);
        if let (Some(w), Some(dt)) = (extra, dt) {
            self.extra += (w - self.extra) * -(-dt / EXTRA_TIME_CONSTANT).exp_m1();
        }
        let s_end = self.topp.grid()[self.k_hi.len() - 1];
        match dt {
            None => self.state = self.law.at(t),
            Some(dt) => {
                let Timing { s, ds, dds } = self.state;
                let (s, ds) = (s + ds * dt + 0.5 * dds * dt * dt, ds + dds * dt);
                self.state = match s {
                    s if s >= s_end => Timing { s: s_end, ds: ds.min(0.0), dds: 0.0 },
                    s if s <= 0.0 => Timing { s: 0.0, ds: ds.max(0.0), dds: 0.0 },
                    s => Timing { s, ds, dds },
                };
            }
        }
        self.last_t = Some(t);
        let (a, (lo, hi), schedule, capped, plan) = self.acceleration(t, dt, s_v, v_v);
        self.plan = plan;
        // Jerk-limited where the rotors leave the choice, so that a switch of target (at a cusp
        // of the controllable set, at the start of braking) is a ramp and not a step of μ_d; the
        // limit is on the departure from the schedule's σ'', so that on the schedule its own
        // steps (the ramps' ends) are followed exactly.
        // Above the maximum-velocity curve (the extra wrench shrinks the controllable set that
        // K describes, and the grid interpolates between nodes) no s̈ is admissible, and the
        // binding limits swing from step to step: the target, a lower speed, is followed at the
        // jerk limit alone.
        // Not on the speed cap: there the braking is what keeps the state controllable, and a
        // jerk limit would let it run past the maximum-velocity curve.
        let step = if capped { f64::INFINITY } else { self.options.jerk * dt.unwrap_or(f64::INFINITY) };
        let smooth = schedule + (a - schedule).max(self.departure - step).min(self.departure + step);
        let dds = if lo <= hi { smooth.max(lo).min(hi) } else { smooth };
        // At an end of the path the reference stands (the advance above stops it there): an
        // s̈_r pointing out of the path would feed forward an acceleration it cannot make.
        self.state.dds = match self.state {
            Timing { s, ds, .. } if s <= 0.0 && ds <= 0.0 => dds.max(0.0),
            Timing { s, ds, .. } if s >= s_end && ds >= 0.0 => dds.min(0.0),
            _ => dds,
        };
        self.departure = self.state.dds - schedule;
        if !self.state.dds.is_finite() {
            return Err(Error::NotFinite(format!("recovery-optimal: s̈_r at t = {t}, s_r = {}, ṡ_r = {}", self.state.s, self.state.ds)));
        }
        Ok(self.state)
    }

    /// `s̈_r` toward the smallest of the three target speeds (module docs), for a step as long
    /// as the last one, `dt`; the range the rotors allow; the schedule's mean σ'' over the step;
    /// whether the speed cap is the target; where the step is planned.
    fn acceleration(&self, t: f64, dt: Option<f64>, s_v: f64, v_v: f64) -> (f64, (f64, f64), f64, bool, Plan) {
        let ProgressOptions { leash, brake, gain, .. } = self.options;
        let (s, v) = (self.state.s, self.state.ds);
        let mut sched = self.law.at(t);
        // The schedule's mean σ'' over the coming step: on the schedule the state then follows
        // it across the ramps' ends, where σ'' jumps in the middle of a step.
        if let Some(h) = dt.filter(|h| *h > 0.0) {
            sched.dds = (self.law.at(t + h).ds - sched.ds) / h;
        }
        // The path's own wrench within the margin, and with the extra within the rotors' range:
        // the margin is the room kept for feedback, the extra is the feedback.
        // At the reference's speed, the schedule's and the vehicle's.
        let speeds = [v * v, sched.ds * sched.ds, v_v * v_v];
        let margin = self.topp.acceleration_ranges_in(&self.margin, s, speeds, &Vector6::zeros());
        let rotors = self.topp.acceleration_ranges_in(&self.physical, s, speeds, &self.extra);
        // Under the controllable set's upper end: d(√K)/dt = K'/2 on it. Where the margin's cap
        // holds the reference below the schedule's pace (a wind that leaves a rotor near the
        // margin's floor at hover, say), the whole rotor range less the reserve lifts it to that
        // pace, σ' then its rate: the margin is given up as far as the pace needs, no further,
        // and the rotors' range alone bounds s̈.
        let (k, dk) = self.speed_cap(&self.k_hi, s);
        let pace = sched.ds.max(0.0);
        let (path, plan) = if k >= pace * pace {
            ((k.max(0.0).sqrt(), 0.5 * dk), Plan::Margin)
        } else {
            match self.speed_cap(&self.k_wide, s) {
                (k, _) if k > pace * pace => ((pace, sched.dds), Plan::BeyondMargin),
                (k, dk) => ((k.max(0.0).sqrt(), 0.5 * dk), Plan::BelowPace),
            }
        };
        let within = plan == Plan::Margin;
        let [(lo, hi), (lo_s, hi_s), (lo_v, _)] = [0, 1, 2].map(|i| if within { (margin[i].0.max(rotors[i].0), margin[i].1.min(rotors[i].1)) } else { rotors[i] });
        let c = 0.25 * gain;
        // A braking curve plans with the deceleration the rotors give at the speed it brakes
        // to: at the reference's own speed it vanishes on the maximum-velocity curve, which the
        // reference may be riding far from the schedule.
        let planned = |room: f64| (brake * room).clamp(MIN_BRAKE, 1e3);
        // Toward the schedule: behind it, braking onto it; ahead, falling back to it.
        let e = sched.s - s;
        let (w, dw) = approach(e, planned(if e >= 0.0 { sched.dds - lo_s } else { hi_s - sched.dds }), c);
        let schedule = (sched.ds + w, sched.dds + dw * (sched.ds - v));
        // No further than the leash ahead of the vehicle.
        // The leash grows with the vehicle's pace, from `probe` standing still to `leash` at the
        // nominal pace: a held vehicle is pulled by the PD toward a point `probe` ahead only, and
        // at the release that pull, not a long one, starts it.
        // A vehicle moving backwards (pushed back) is waited for, not chased: its backward speed
        // fed forward would carry the reference, and with it the vehicle, further back.
        let forward = v_v.max(0.0);
        let leash = self.options.probe.max(leash * forward.min(1.0));
        let (w, dw) = approach(s_v + leash - s, planned(-lo_v), c);
        let vehicle = (forward + w, dw * (forward - v));
        let (target, ff) = [schedule, vehicle, path].into_iter().fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
        (ff + gain * (target - v), (lo, hi), sched.dds, target == path.0, plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::tests::paper_spiral;
    use crate::topp::{coefficients, Options, RotorMargin};
    use crate::vehicle::Vehicle;
    use nalgebra::Matrix6;

    const G: f64 = 9.81;
    const DT: f64 = 0.002;

    /// The paper's spiral and schedule on the 20° hexarotor: the governor with a vehicle that
    /// follows it exactly, held at `s_hold` over `[9, 16)` s. Returns (t, state, vehicle's s).
    fn fly(options: ProgressOptions) -> (Vehicle, crate::path::Path, TimeLaw, Vec<(f64, Timing)>) {
        let path = paper_spiral(40.0);
        let vehicle = Vehicle::preset("neo11-tilted").unwrap();
        let law = TimeLaw::new(5.0, 2.0, 1.0, 40.0).unwrap();
        let build = |margin| Topp::new(&path, &vehicle, G, 0.0, 40.0, &Options { margin, intervals: 2000, ..Options::default() }).unwrap();
        let (m, whole) = (RotorMargin::default(), RotorMargin { lo: 0.0, hi: 1.0 });
        let physical = WrenchSet::new(&vehicle, whole).unwrap();
        let mut progress = Progress::new(build(m), &build(m.reserve(options.reserve)), &build(whole.reserve(options.reserve)), physical, law, options).unwrap();
        let mut rows = Vec::new();
        let s_hold = law.at(9.0).s;
        let mut own = (0.0, 0.0);
        for k in 0..(55.0 / DT) as usize {
            let t = k as f64 * DT;
            let held = (9.0..16.0).contains(&t);
            let vehicle_point = if held { (s_hold, 0.0) } else { own };
            let state = progress.step(t, vehicle_point.0, vehicle_point.1, None).unwrap();
            own = (state.s, state.ds);
            rows.push((t, state));
        }
        (vehicle, path, law, rows)
    }

    #[test]
    fn follows_the_schedule_until_the_hold_and_waits_on_the_leash() {
        let options = ProgressOptions::default();
        let (_, _, law, rows) = fly(options);
        let s_hold = law.at(9.0).s;
        for (t, state) in &rows {
            let sched = law.at(*t);
            if *t < 9.0 {
                assert!((state.s - sched.s).abs() < 1e-6 && (state.ds - sched.ds).abs() < 1e-6, "t = {t}: {state:?} vs {sched:?}");
            }
            if (12.0..16.0).contains(t) {
                // Waiting: at the leash, still.
                assert!((state.s - (s_hold + options.probe)).abs() < 1e-3 && state.ds.abs() < 1e-3, "t = {t}: {state:?}");
            }
        }
    }

    #[test]
    fn catches_up_no_faster_than_the_bound_and_close_to_it() {
        let (vehicle, path, law, rows) = fly(ProgressOptions::default());
        // Independent: TOPP-RA's catch-up bound from the held state at release.
        let topp = Topp::new(&path, &vehicle, G, law.at(9.0).s + ProgressOptions::default().probe, 40.0, &Options { intervals: 2000, ..Options::default() }).unwrap();
        let bound = topp.catch_up(&law, 16.0, 0.0).unwrap().time - 16.0;
        // Back on schedule for good: |σ − s_r| < 0.05 from then on (5 cm on this stretch, where
        // the spiral flies 1.1 m per unit of s; the flights count 10 cm).
        let back = rows.iter().rev().find(|(t, s)| (law.at(*t).s - s.s).abs() >= 0.05).unwrap().0 - 16.0;
        assert!(back >= bound * 0.999, "back on schedule {back:.3} s after release, faster than the bound {bound:.3} s");
        eprintln!("back on schedule {back:.3} s after release, bound {bound:.3} s");
        assert!(back <= 1.25 * bound, "back on schedule {back:.3} s after release, bound {bound:.3} s");
    }

    #[test]
    fn keeps_every_rotor_within_the_margin() {
        let (vehicle, path, _, rows) = fly(ProgressOptions::default());
        let margin = RotorMargin::default();
        // Independent of the facets: w² = A⁻¹ W for the six rotors, W = a s̈ + b ṡ² + c.
        let a: Matrix6<f64> = vehicle.allocation_matrix().fixed_columns::<6>(0).into();
        let inverse = a.try_inverse().unwrap();
        let mut worst: f64 = 0.0;
        for (_, st) in rows.iter().filter(|(t, _)| *t > 5.0) {
            let k = coefficients(&path, &vehicle, G, st.s);
            let w2: Vector6<f64> = inverse * (k.a * st.dds + k.b * st.ds * st.ds + k.c);
            for (i, r) in vehicle.rotors().iter().enumerate() {
                let m2 = r.w_max * r.w_max;
                let v = ((margin.lo * m2 - w2[i]) / m2).max((w2[i] - margin.hi * m2) / m2);
                worst = worst.max(v);
            }
        }
        // The grid imposes the limits at the nodes: between them the excess is O(Δ²).
        eprintln!("worst excess {worst:.2e}");
        assert!(worst < 1e-3, "a rotor leaves the margin by {worst:.2e} of ω_max²");
    }
}
