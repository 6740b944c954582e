//! A scenario's flight stepped from outside, one control period per call, for a controller that
//! is not a [`crate::control::Controller`] (a learning agent behind an environment's `step`):
//! the scenario's plant, disturbances, sensor noise and limits, with the path errors λ and Δ
//! measured causally as it goes. [`Episodes`] steps many at once across threads.
//!
//! ```
//! use dqmr::control::Output;
//! use dqmr::flight::Episode;
//! use dqmr::scenario::Scenario;
//!
//! let text = "duration = 1.0\n[vehicle]\npreset = \"neo11-tilted\"\n[path]\nshape = \"circle\"\nradius = 1.0\nzeta = 0.5\nduration = 5.0\n";
//! let s = Scenario::from_toml(text).unwrap();
//! let mut e = Episode::new(&s, 7).unwrap();
//! let hover = s.vehicle().hover_speeds_with_gravity(s.spec().gravity).unwrap();
//! while !e.done() {
//!     e.step(Output::Speeds(hover)).unwrap();
//! }
//! assert_eq!(e.steps(), 500);
//! assert!(e.errors().lambda < 1e-9); // hovering where the schedule waits
//! ```

use crate::control::{Command, Output, Tail};
use crate::disturbance::Disturbances;
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::path::{ClosestTracker, Path};
use crate::reference::TimeLaw;
use crate::scenario::Scenario;
use crate::sim::{Limits, NativePlant, Plant, Rates, Stepper};
use rayon::prelude::*;
use rayon::ThreadPool;
use std::sync::Arc;

/// λ and Δ now (m), and the foot point's path parameter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepErrors {
    /// Distance from the vehicle to its foot point on the path (34).
    pub lambda: f64,
    /// Arc length from the foot point to the schedule's point, positive when behind (35).
    pub delta: f64,
    /// The foot point's path parameter.
    pub s_closest: f64,
}

/// Entries of [`Episode::observation`] before the rotor speeds.
pub const OBSERVED: usize = 16;

/// One flight of a scenario, stepped from outside.
#[derive(Clone, Debug)]
pub struct Episode {
    plant: NativePlant,
    disturbances: Disturbances,
    rates: Rates,
    limits: Limits,
    tail: Arc<Tail>,
    path: Path,
    law: TimeLaw,
    tracker: ClosestTracker,
    length: usize,
    k: usize,
    estimate: State,
    errors: StepErrors,
    ended: Option<Error>,
}

impl Episode {
    /// `scenario`'s flight to step from outside, its random draws (turbulence, sensor noise)
    /// from `seed` instead of the file's.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self> {
        let (plant, disturbances) = (scenario.plant(), scenario.disturbances_seeded(seed)?);
        let (rates, limits, reference) = (*scenario.rates(), *scenario.limits(), scenario.reference());
        let (tail, path, law, steps) = (scenario.shared_tail(), reference.path().clone(), *reference.time_law(), rates.steps(scenario.duration()));
        let x = plant.state();
        let mut e = Episode {
            plant,
            disturbances,
            rates,
            limits,
            tail,
            path,
            law,
            tracker: ClosestTracker::new(1.0)?,
            length: steps,
            k: 0,
            estimate: x,
            errors: StepErrors::default(),
            ended: None,
        };
        e.observe();
        Ok(e)
    }

    fn stepper(&mut self) -> Stepper<'_> {
        Stepper::resume(&mut self.plant, &mut self.disturbances, &self.rates, &self.limits, self.k)
    }

    /// The state estimate of this step, and λ, Δ of the true state; ends the episode where the
    /// state is out of the limits.
    fn observe(&mut self) {
        match self.stepper().observe() {
            Ok(x) => self.estimate = x,
            Err(e) => self.ended = Some(e),
        }
        let p = self.plant.state().position();
        let c = self.tracker.update_near(&self.path, &p);
        let scheduled = self.law.at(self.time()).s;
        self.errors = StepErrors { lambda: c.distance, delta: self.path.arc_length(scheduled) - self.path.arc_length(c.s), s_closest: c.s };
    }

    /// Applies `output` for one control period (dqmr's [`Tail`] completes it) and observes the
    /// next step; the command applied. An error ends the episode (its reason is
    /// [`Episode::ended`]).
    pub fn step(&mut self, output: Output) -> Result<Command> {
        if let Some(e) = &self.ended {
            return Err(e.clone());
        }
        if self.k >= self.length {
            return Err(Error::Infeasible(format!("the episode is over: {} control steps flown", self.length)));
        }
        let t = self.time();
        let cmd = match self.tail.command(t, &self.estimate, output) {
            Ok(c) => c,
            Err(e) => return Err(self.end(Error::Diverged { t, reason: e.to_string() })),
        };
        let mut stepper = self.stepper();
        let advanced = stepper.advance(&cmd.speeds);
        self.k += 1;
        if let Err(e) = advanced {
            return Err(self.end(e));
        }
        self.observe();
        Ok(cmd)
    }

    fn end(&mut self, e: Error) -> Error {
        self.ended = Some(e.clone());
        e
    }

    /// Time of this step, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.rates.control_dt()
    }
    /// Control steps flown.
    pub fn steps(&self) -> usize {
        self.k
    }
    /// Control steps of the whole episode.
    pub fn length(&self) -> usize {
        self.length
    }
    /// Whether the episode has ended: all its steps flown, or stopped ([`Episode::ended`]).
    pub fn done(&self) -> bool {
        self.ended.is_some() || self.k >= self.length
    }
    /// Why it stopped early (crashed, diverged), if it did.
    pub fn ended(&self) -> Option<&Error> {
        self.ended.as_ref()
    }
    /// What the controller sees this step (sensor noise included, through the scenario's
    /// estimator if it has one).
    pub fn estimate(&self) -> &State {
        &self.estimate
    }
    /// The true state.
    pub fn state(&self) -> State {
        self.plant.state()
    }
    /// The rotor speeds now, rad/s.
    pub fn speeds(&self) -> crate::vehicle::RotorVector {
        self.plant.speeds()
    }
    /// λ and Δ of the true state now.
    pub fn errors(&self) -> StepErrors {
        self.errors
    }
    /// Whether the vehicle is held now.
    pub fn held(&self) -> bool {
        self.disturbances.held(self.time())
    }

    /// What an agent sees, from the state estimate against the schedule's reference at σ(t),
    /// into `out` ([`OBSERVED`] + n entries): position error p − p_d (world, m), velocity error
    /// v − v_d (world, m/s), attitude error (vector part of q_d* q, scalar part made positive),
    /// body rate (rad/s), λ and Δ (m, of the true state), the schedule's and the foot point's
    /// progress σ/S and s/S along the path, and each rotor's speed over its w_max.
    pub fn observation(&self, out: &mut [f64]) {
        let x = &self.estimate;
        let timing = self.law.at(self.time());
        let jet = self.path.position_jet(timing.s);
        let (ep, ev) = (x.position() - jet.value, x.velocity_world() - jet.d1 * timing.ds);
        let q = self.path.attitude(timing.s).inverse() * x.attitude();
        let eq = q.vector() * q.w.signum();
        let end = self.path.duration();
        let head = [
            ep.x,
            ep.y,
            ep.z,
            ev.x,
            ev.y,
            ev.z,
            eq.x,
            eq.y,
            eq.z,
            x.omega.x,
            x.omega.y,
            x.omega.z,
            self.errors.lambda,
            self.errors.delta,
            timing.s / end,
            self.errors.s_closest / end,
        ];
        out[..OBSERVED].copy_from_slice(&head);
        let w = self.plant.speeds();
        for (i, r) in self.tail.vehicle().rotors().iter().enumerate() {
            out[OBSERVED + i] = w[i] / r.w_max;
        }
    }
}

/// How an episode stands after [`Episodes::step`].
#[derive(Clone, Debug, PartialEq)]
pub enum Standing {
    /// Still flying, or over before this step.
    Flying,
    /// Ended, at this step or before: why (a crash, a command that is not finite, ...).
    Ended(Error),
    /// Flew its last control step at this one.
    Truncated,
}

/// Many episodes stepped together on a pool of threads kept between steps.
#[derive(Clone, Debug)]
pub struct Episodes {
    /// The episodes, in order.
    pub episodes: Vec<Episode>,
    pool: Arc<ThreadPool>,
}

/// Fewest episodes per task: a step is about a microsecond, a task hand-over a few.
const PER_TASK: usize = 32;

impl Episodes {
    /// `episodes` stepped on a pool of `threads` threads (0: one per core).
    pub fn new(episodes: Vec<Episode>, threads: usize) -> Result<Self> {
        Ok(Episodes { episodes, pool: Arc::new(crate::pool::pool(threads)?) })
    }

    /// Steps every episode that is not done with its output (`outputs[i]` for episode i); how
    /// each stands after it, in order (read while its memory is at hand: a pass over a
    /// thousand episodes afterwards costs as much as a tenth of their steps).
    pub fn step(&mut self, outputs: &[Output]) -> Vec<Standing> {
        assert_eq!(outputs.len(), self.episodes.len(), "one output per episode");
        let mut results = vec![Standing::Flying; self.episodes.len()];
        let step = |((e, o), r): ((&mut Episode, &Output), &mut Standing)| {
            let flying = !e.done();
            // An error is the episode's end, kept in it: read back below.
            let _ = e.step(*o);
            *r = match e.ended() {
                Some(why) => Standing::Ended(why.clone()),
                None if flying && e.done() => Standing::Truncated,
                None => Standing::Flying,
            };
        };
        if self.serial() {
            self.episodes.iter_mut().zip(outputs).zip(&mut results).for_each(step);
        } else {
            let episodes = &mut self.episodes;
            self.pool.install(|| episodes.par_iter_mut().zip(outputs).zip(&mut results).with_min_len(PER_TASK).for_each(step));
        }
        results
    }

    /// Whether to step on the calling thread: too few episodes to share (the hand-over to the
    /// pool would cost more than the steps), or a pool of one thread.
    fn serial(&self) -> bool {
        self.episodes.len() <= PER_TASK || self.pool.current_num_threads() == 1
    }

    /// Every episode's [`Episode::observation`] into `out`, one row of `width` entries each.
    pub fn observations(&self, out: &mut [f64], width: usize) {
        assert_eq!(out.len(), width * self.episodes.len(), "one row per episode");
        let observe = |(e, row): (&Episode, &mut [f64])| e.observation(row);
        if self.serial() {
            self.episodes.iter().zip(out.chunks_mut(width)).for_each(observe);
        } else {
            self.pool.install(|| self.episodes.par_iter().zip(out.par_chunks_mut(width)).with_min_len(PER_TASK).for_each(observe));
        }
    }
}
