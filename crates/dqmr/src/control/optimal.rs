//! Time-optimal delay recovery (`recovery-optimal`): the PD law (Observation 1) on the
//! reference `z_d(s_r)` with its full feedforward, `ż_d = z_d' ṡ_r`,
//! `z̈_d = z_d'' ṡ_r² + z_d' s̈_r`, where the progress `(s_r, ṡ_r)` is the controller's own state,
//! governed by the TOPP sets ([`Progress`]) and leashed to the vehicle's own path point `s_v`.
//!
//! `s_v` is the closest point of the path's pose to the vehicle's, `argmin_s ‖y − y_d(s)‖²_W`
//! with `W` the position block of the Lyapunov matrix P (the weights of (28) without the
//! velocities, which depend on ṡ and are the governor's to choose), found like τ* by warm-started
//! Newton steps in a window; its speed `v_v = ⟨y_d', ẏ⟩_W / (⟨y_d', y_d'⟩_W − ⟨e, y_d''⟩_W)`
//! (the derivative of the minimizer) is the rate at which the vehicle moves along the path.

use super::{local_minimum, lyapunov_p, ChartedPd, Command, Controller, Gains, Linearizing, Observer, Progress, Search};
use crate::allocation::AllocationOptions;
use crate::chart::{Atlas, Chart};
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::path::JetMemo;
use crate::reference::{PoseJet, Reference};
use crate::vehicle::Vehicle;
use nalgebra::Vector6;

/// Half width of the window, in path parameter, in which `s_v` is searched around its last value:
/// as regulation's τ* window.
const WINDOW: f64 = 0.5;

/// Path speed under which the vehicle counts as standing still, (path parameter)/s.
const STALLED: f64 = 0.05;

/// Newton steps per control step for `s_v`: warm from the previous step's, which is within
/// ṡ·dt of it, two suffice: the paper flight is the same with three to every digit reported.
const NEWTON_STEPS: usize = 2;

/// The time-optimal recovery controller (module docs).
#[derive(Clone, Debug)]
pub struct RecoveryOptimal {
    pd: ChartedPd,
    reference: Reference,
    progress: Progress,
    weights: Vector6<f64>,
    s_v: Option<f64>,
    /// The search's last exact evaluation of the path.
    memo: JetMemo,
    /// What the previous step asked of the rotors beyond the reference's own wrench (feedback,
    /// the disturbance estimate), force first.
    extra: Option<Vector6<f64>>,
}

impl RecoveryOptimal {
    /// The controller for `reference` on `vehicle` (refused unless fully actuated), its progress
    /// governed by `progress` (built on the same path and schedule), with a disturbance `observer`.
    pub fn new(vehicle: &Vehicle, gravity: f64, weights: AllocationOptions, gains: Gains, observer: Option<Observer>, reference: Reference, progress: Progress) -> Result<Self> {
        if reference.time_law() != progress.time_law() {
            return Err(Error::field("recovery_optimal.progress", "another schedule", "the progress governor of this reference's schedule"));
        }
        let tail = Linearizing::new(vehicle, gravity, weights, "time-optimal recovery")?;
        Ok(RecoveryOptimal { pd: ChartedPd::new(tail, gains, observer), reference, progress, weights: lyapunov_p(&gains).a, s_v: None, memo: JetMemo::default(), extra: None })
    }

    /// The same, starting in `atlas` (its distance; see [`crate::chart`]).
    pub fn with_atlas(mut self, atlas: Atlas) -> Self {
        self.pd.atlas = atlas;
        self
    }

    /// The vehicle's own path point `s_v` and its speed `v_v`, with the outputs read in `chart`.
    fn path_point(&mut self, chart: &Chart, x: &State, start: f64) -> (f64, f64) {
        let z = chart.z(x);
        let (y, y_dot) = (z.fixed_rows::<6>(0).into_owned(), z.fixed_rows::<6>(6).into_owned());
        let path = self.reference.path();
        let w = &self.weights;
        let dot = |a: &Vector6<f64>, b: &Vector6<f64>| a.component_mul(w).dot(b);
        let mut search = Search::new(&mut self.memo, path, NEWTON_STEPS);
        let phi = |s: f64| {
            search.eval(s, |jet| {
                let yd = chart.output_jet(&jet);
                let e = y - yd.value;
                (dot(&e, &e), -2.0 * dot(&e, &yd.d1), 2.0 * (dot(&yd.d1, &yd.d1) - dot(&e, &yd.d2)))
            })
        };
        let prev = self.s_v.unwrap_or(start).clamp(0.0, path.duration());
        let s = local_minimum(prev, (prev - WINDOW).max(0.0), (prev + WINDOW).min(path.duration()), NEWTON_STEPS, phi);
        self.s_v = Some(s);
        // ds/dt of the minimizer: ⟨y_d', ẏ⟩ / (⟨y_d', y_d'⟩ − ⟨e, y_d''⟩) = 2⟨y_d', ẏ⟩ / φ''.
        let yd = chart.output_jet(&self.memo.at(path, s));
        let e = y - yd.value;
        let curvature = dot(&yd.d1, &yd.d1) - dot(&e, &yd.d2);
        (s, if curvature > 0.0 { dot(&yd.d1, &y_dot) / curvature } else { 0.0 })
    }
}

impl Controller for RecoveryOptimal {
    fn command(&mut self, t: f64, x: &State) -> Result<Command> {
        let law = *self.progress.time_law();
        let chart = *self.pd.atlas.chart();
        let (s_v, v_v) = self.path_point(&chart, x, law.at(t).s);
        let timing = self.progress.step(t, s_v, v_v, self.extra.as_ref())?;
        let jet = PoseJet { timing, pose: self.memo.pose_jet(self.reference.path(), timing.s) };
        // A vehicle that stands still with the reference half a leash ahead is held: what stops
        // it is no disturbance to learn. (A vehicle that lags an accelerating reference is
        // following.) The reference waits only `probe` ahead of a held vehicle since the leash
        // grows with the pace, so this no longer fires in a hold and the observer keeps its
        // estimate through it: measured, that is better in steady wind (back on schedule 1.20×
        // the bound against 1.27× with the test at half the probe), so it is kept as it is.
        let following = v_v.abs() > STALLED || timing.s - s_v < 0.5 * self.progress.options().leash;
        let (mut cmd, mu_d) = self.pd.command(t, x, &jet, law.time_of(timing.s), following)?;
        cmd.tau_star = law.time_of(s_v);
        cmd.plan = self.progress.plan();
        let own = self.pd.tail.wrench(&cmd.chart, x, &mu_d)?;
        self.extra = Some(cmd.allocation.requested.force_first() - own.force_first());
        Ok(cmd)
    }

    fn fork(&self) -> Option<Box<dyn Controller>> {
        Some(Box::new(self.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::Disturbances;
    use crate::dynamics::Environment;
    use crate::path::Path;
    use crate::reference::TimeLaw;
    use crate::sim::{fly_on, Limits, NativePlant, Plant, Rates};
    use crate::topp::{Options, RotorMargin, Topp, WrenchSet};
    use crate::vehicle::RotorVector;
    use nalgebra::Vector3;

    /// The native plant with a steady push along world x that the controller does not know of.
    struct Pushed(NativePlant, f64);
    impl Plant for Pushed {
        fn state(&self) -> State {
            self.0.state()
        }
        fn speeds(&self) -> RotorVector {
            self.0.speeds()
        }
        fn step(&mut self, cmd: &RotorVector, env: &Environment, held: bool, dt: f64) -> Result<()> {
            let env = Environment { force: env.force + Vector3::x() * self.1, ..*env };
            self.0.step(cmd, &env, held, dt)
        }
    }

    /// Hovering at the start of a segment (the schedule starts at 10⁶ s) under a 1 N push:
    /// the steady offset along x, and the largest offset met in the last second.
    fn hover_offset(observer: Option<Observer>) -> (f64, f64) {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [1, 0, 0]\nspeed = 1.0").unwrap();
        let law = TimeLaw::new(1e6, 1.0, 1.0, 1.0).unwrap();
        let build = |margin| Topp::new(&path, &v, 9.81, 0.0, 1.0, &Options { margin, intervals: 50, ..Options::default() }).unwrap();
        let m = RotorMargin::default();
        let whole = RotorMargin { lo: 0.0, hi: 1.0 };
        let progress = Progress::new(build(m), &build(m.reserve(0.02)), &build(whole.reserve(0.02)), WrenchSet::new(&v, whole).unwrap(), law, Default::default()).unwrap();
        let gains = Gains::uniform(4.0, 4.0).unwrap();
        let mut c = RecoveryOptimal::new(&v, 9.81, Default::default(), gains, observer, Reference::new(path, law), progress).unwrap();
        let mut plant = Pushed(NativePlant::new(&v, 9.81, State::at_rest(Vector3::zeros())), 1.0);
        let flight = fly_on(&mut plant, &mut c, &Rates::default(), 10.0, &mut Disturbances::none(), &Limits::none());
        flight.outcome.unwrap();
        let x: Vec<f64> = flight.log.t.iter().zip(&flight.log.states).filter(|(t, _)| **t > 9.0).map(|(_, s)| s.position().x).collect();
        (x[x.len() - 1], x.iter().fold(0.0f64, |a, b| a.max(b.abs())))
    }

    #[test]
    fn the_observer_removes_the_offset_that_the_pd_keeps() {
        let v = Vehicle::preset("neo11-tilted").unwrap();
        // Without it, k_p e balances the push: e = F / (m k_p), as the PD alone (the leash keeps
        // the reference at the path's start, which is where the vehicle hovers).
        let (pd, _) = hover_offset(None);
        assert!((pd - 1.0 / (v.mass() * 4.0)).abs() < 1e-3, "{pd}");
        let (_, with) = hover_offset(Some(Observer::new(10.0, 0.5).unwrap()));
        assert!(with < 1e-4, "{with}");
    }
}
