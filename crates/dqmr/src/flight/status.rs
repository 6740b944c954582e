//! How a flight ended, in one word that metrics.json, the report, sweeps and Python share.

use crate::error::{Error, Result};
use crate::metrics::FlightMetrics;

/// A flight that stood still behind its schedule, never arriving, for longer than this (s) is
/// [`Status::Stalled`]: its reference stopped advancing, and nothing else would say so.
pub const STALL_S: f64 = 1.0;

/// How a flight ended.
///
/// ```
/// use dqmr::error::Error;
/// use dqmr::flight::Status;
/// use dqmr::metrics::FlightMetrics;
///
/// let arrived = FlightMetrics { completion_time_s: Some(47.0), ..FlightMetrics::default() };
/// assert_eq!(Status::of(&Ok(()), &arrived), Status::Ok);
/// let stuck = FlightMetrics { stalled_s: 12.0, ..FlightMetrics::default() };
/// assert_eq!(Status::of(&Ok(()), &stuck).name(), "stalled");
/// let crash = Error::Crashed { t: 3.0, reason: "below the ground".into() };
/// assert_eq!(Status::of(&Err(crash), &arrived), Status::Crashed);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Flown to its end.
    Ok,
    /// Flown to its end without arriving, after standing still behind its schedule for more
    /// than [`STALL_S`] (a progress governor that found no pace the rotors hold, for one).
    Stalled,
    /// Stopped where it left its `[limits]`: the ground, the region around the path, the tilt.
    Crashed,
    /// Stopped where its numbers left the finite ones or the linearization's domain.
    Diverged,
    /// Stopped by a request the vehicle cannot serve (a wrench beyond its rotors).
    Infeasible,
}

impl Status {
    /// The status of a flight that ended with `outcome` and measured `metrics`.
    pub fn of(outcome: &Result<()>, metrics: &FlightMetrics) -> Status {
        match outcome {
            Err(Error::Crashed { .. }) => Status::Crashed,
            Err(Error::Infeasible(_)) => Status::Infeasible,
            Err(_) => Status::Diverged,
            Ok(()) if metrics.completion_time_s.is_none() && metrics.stalled_s > STALL_S => Status::Stalled,
            Ok(()) => Status::Ok,
        }
    }

    /// Its word: "ok", "stalled", "crashed", "diverged" or "infeasible".
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Stalled => "stalled",
            Status::Crashed => "crashed",
            Status::Diverged => "diverged",
            Status::Infeasible => "infeasible",
        }
    }
}
