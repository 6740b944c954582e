//! A flight measured as it flies ([`Meter`]): the report's numbers of [`super::FlightMetrics`]
//! from one sample at a time, in memory that does not grow with the flight.

use super::{counted_from, last_release, moving_on, Bound, FlightMetrics, Summary};
use crate::control::{Command, Plan};
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::path::{Decided, FootSearch, Path, MAX_COORDINATE};
use crate::reference::TimeLaw;
use crate::sim::{Recorder, Stepper};
use crate::vehicle::{RotorVector, Vehicle};
use nalgebra::{UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// A flight measured as it flies: λ, Δ and the report's numbers in memory that does not grow
/// with the flight's duration. The foot points come from [`FootSearch`], which gives each
/// sample out as soon as no later sample can change it; the numbers are those of
/// [`super::path_errors`] and [`FlightMetrics::compute`] on the whole log, to the bit.
///
/// ```
/// use dqmr::{metrics::{self, FlightMetrics, Meter}, path::Path, reference::TimeLaw, Vehicle};
/// use dqmr::{control::Plan, dynamics::State, sim::Log, vehicle::RotorVector};
/// use nalgebra::Vector3;
/// let path = Path::from_toml("shape = \"segment\"\nstart = [0, 0, 0]\nend = [10, 0, 0]\nspeed = 1").unwrap();
/// let (law, vehicle) = (TimeLaw::new(1.0, 1.0, 1.0, 10.0).unwrap(), Vehicle::preset("neo11").unwrap());
/// let mut log = Log::default();
/// let mut meter = Meter::new(&path, &law, &[], &vehicle, 1.0);
/// for k in 0..500 {
///     let (t, w) = (k as f64 * 0.01, RotorVector::from_element(500.0));
///     // Half a metre beside the segment, a metre behind the schedule once it moves.
///     let x = State::at_rest(Vector3::new((law.at(t).s - 1.0).max(0.0), 0.5, 0.0));
///     meter.record(t, &x, &w, false, Plan::Margin);
///     (log.t.push(t), log.states.push(x), log.speeds.push(w), log.saturated.push(false));
/// }
/// let streamed = meter.finish().unwrap().with_bound(None);
/// let positions: Vec<_> = log.states.iter().map(State::position).collect();
/// let s_d: Vec<_> = log.t.iter().map(|t| law.at(*t).s).collect();
/// let errors = metrics::path_errors(&path, &log.t, &positions, &s_d, 1.0).unwrap();
/// assert_eq!(streamed, FlightMetrics::compute(&log, &errors, &path, &law, &[], &vehicle, None));
/// assert!((streamed.lambda_max_m - 0.5).abs() < 1e-12 && (streamed.delta_final_m - 1.0).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
pub struct Meter<'a> {
    path: &'a Path,
    law: TimeLaw,
    window: f64,
    search: Option<FootSearch<'a>>,
    summary: Summary,
    /// Time, `L(s_d)` and velocity of the samples whose foot point is not decided yet, oldest
    /// first.
    pending: VecDeque<Pending>,
    rows: usize,
    last_t: Option<f64>,
    /// The release (the end of the last setback), and the flight's state at the first sample
    /// from then on.
    release_time: Option<f64>,
    release: Option<Release>,
    failed: Option<Error>,
}

/// The flight's state at its release, the first sample after the end of the last setback at
/// which it does not move backwards along the path: where the catch-up bound starts
/// (`Scenario::bound_after`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Release {
    /// The sample's index.
    pub index: usize,
    /// Its time, s.
    pub t: f64,
    /// Its foot point's parameter s⊥.
    pub s: f64,
    /// The vehicle's velocity then, world frame, m/s.
    pub velocity: Vector3<f64>,
}

impl<'a> Meter<'a> {
    /// A flight on `path` scheduled by `law`, set back over the windows `setbacks` (holds,
    /// pulses, gusts: [`crate::disturbance::setback_windows`]), by `vehicle`; `window` is the
    /// foot-point search window ([`super::path_errors`]).
    pub fn new(path: &'a Path, law: &TimeLaw, setbacks: &[(f64, f64)], vehicle: &Vehicle, window: f64) -> Self {
        Meter {
            path,
            law: *law,
            window,
            search: None,
            summary: Summary::new(path, law, setbacks, vehicle),
            pending: VecDeque::new(),
            rows: 0,
            last_t: None,
            release_time: last_release(setbacks),
            release: None,
            failed: None,
        }
    }

    /// The same flight measured as one set back over `setbacks` instead: a flight continued as
    /// another that agrees with it so far (`dqmr::flight::batch`), which must be released when
    /// this one is or be continued before either's release (only samples from there on read the
    /// setbacks, and samples before the schedule's start where there is none).
    pub(crate) fn rescheduled(&mut self, setbacks: &[(f64, f64)]) {
        let (release, t0) = (last_release(setbacks), self.law.t0());
        let before = |r: Option<f64>| self.last_t.map_or(true, |t| t < r.unwrap_or(t0));
        debug_assert!(release == self.release_time || (before(self.release_time) && before(release)));
        self.summary.setback_end = counted_from(release, t0);
        self.release_time = release;
    }

    /// One control step: its time (not before the previous one's), the true state, the rotor
    /// speeds, whether the allocation saturated and where the step was planned. A bad sample
    /// is kept as the error [`Meter::finish`] returns, naming it as [`super::path_errors`] would.
    pub fn record(&mut self, t: f64, x: &State, speeds: &RotorVector, saturated: bool, plan: Plan) {
        if self.failed.is_some() {
            return;
        }
        let k = self.rows;
        let p = x.position();
        if !p.iter().all(|c| c.abs() <= MAX_COORDINATE) {
            self.failed = Some(Error::field(format!("positions[{k}]"), format!("{:?}", p.as_slice()), format!("finite coordinates within ±{MAX_COORDINATE:e} m")));
            return;
        }
        if !t.is_finite() || self.last_t.is_some_and(|last| t < last) {
            self.failed = Some(Error::field(format!("t[{k}]"), t, "a finite time, at least the previous one"));
            return;
        }
        (self.rows, self.last_t) = (k + 1, Some(t));
        self.summary.rotors(speeds);
        self.summary.saturated += usize::from(saturated);
        self.summary.plan(t, plan);
        let (path, window) = (self.path, self.window);
        let s_d = self.law.at(t).s;
        self.pending.push_back((t, path.arc_length(s_d), x.velocity_world(), x.attitude()));
        let search = self.search.get_or_insert_with(|| FootSearch::new(path, s_d, window));
        let (pending, summary, release) = (&mut self.pending, &mut self.summary, &mut self.release);
        let set_back = self.release_time.is_some();
        search.push(t, &p, |d| decide(path, pending, summary, set_back.then_some(release), d));
    }

    /// The flight measured to its end: its numbers once its catch-up bound is known, and its
    /// state at the last release where the bound starts (if it was held and got there).
    pub fn finish(mut self) -> Result<Measured> {
        if let Some(e) = self.failed {
            return Err(e);
        }
        if let Some(search) = self.search.take() {
            let (pending, summary, release) = (&mut self.pending, &mut self.summary, &mut self.release);
            let set_back = self.release_time.is_some();
            search.finish(|d| decide(self.path, pending, summary, set_back.then_some(release), d));
        }
        Ok(Measured { summary: self.summary, rows: self.rows, release: self.release })
    }
}

/// A flight measured to its end, before its catch-up bound ([`Meter::finish`]): the bound
/// starts from the flight's state at its release, and flights released alike share the
/// bound's TOPP, so the metrics are made whole with it ([`Measured::with_bound`]).
#[derive(Clone, Debug)]
pub struct Measured {
    summary: Summary,
    rows: usize,
    /// The flight's state at the first sample at or after the last release, if any.
    pub release: Option<Release>,
}

impl Measured {
    /// The flight's metrics, with its catch-up bound.
    pub fn with_bound(self, bound: Option<Bound>) -> FlightMetrics {
        self.summary.finish(self.rows, bound)
    }
}

impl Recorder for Meter<'_> {
    fn record(&mut self, t: f64, loop_: &Stepper, cmd: &Command) {
        Meter::record(self, t, &loop_.state(), &loop_.plant().speeds(), cmd.allocation.saturated, cmd.plan);
    }
}

/// A decided sample into the summary (its time, `L(s_d)` and velocity the oldest pending), and
/// into `release` if it is the release of a flight set back.
fn decide(path: &Path, pending: &mut VecDeque<Pending>, summary: &mut Summary, release: Option<&mut Option<Release>>, d: Decided) {
    let (t, arc_desired, velocity, attitude) = pending.pop_front().expect("a decided sample was pushed");
    let released = summary.release.is_some();
    summary.path_sample(t, d.foot.distance, arc_desired - d.arc, d.arc, d.jump, || moving_on(path, d.foot.s, &velocity));
    summary.attitude_sample(t, path.attitude_error(d.foot.s, &attitude));
    if let Some(release) = release.filter(|_| !released && summary.release.is_some()) {
        *release = Some(Release { index: d.index, t, s: d.foot.s, velocity });
    }
}

/// A sample waiting for its foot point: its time, `L(s_d)`, velocity and attitude.
type Pending = (f64, f64, Vector3<f64>, UnitQuaternion<f64>);
