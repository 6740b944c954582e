//! The one error type of the core. Every variant names what was wrong and what was expected, so
//! that the Python layer can pass the message through unchanged.

use thiserror::Error;

/// Errors of the dqmr core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A value given by the user (scenario, vehicle file, API argument) is out of its domain.
    #[error("{field} = {value}: expected {expected}")]
    InvalidField {
        /// Dotted path of the field, e.g. `vehicle.rotors[2].axis`.
        field: String,
        /// The offending value, as given.
        value: String,
        /// What the field accepts.
        expected: String,
    },
    /// A controller needs a wrench the vehicle cannot produce in every direction.
    #[error(
        "vehicle '{vehicle}' is not fully actuated: allocation matrix rank {rank} < 6 \
         (smallest singular value {sigma_min:.3e}); {needed_by} needs independent force and torque"
    )]
    NotFullyActuated {
        /// Vehicle name.
        vehicle: String,
        /// Numerical rank of the 6×n allocation matrix.
        rank: usize,
        /// Its smallest singular value.
        sigma_min: f64,
        /// What asked for full actuation.
        needed_by: String,
    },
    /// The attitude is too close to a half turn from the outputs' frame (the world frame, or a
    /// chart's anchor), where det E(x) = q_r0²/(64 m³ det J) vanishes.
    #[error(
        "attitude at the feedback-linearization singularity: q_r0 = {q_r0:.3e} (|q_r0| must exceed \
         {limit:.0e}; the rotation from the outputs' frame is within a hair of 180°)"
    )]
    Singular {
        /// Scalar part of the attitude quaternion.
        q_r0: f64,
        /// The threshold below which the linearization is refused.
        limit: f64,
    },
    /// A state with NaN or infinite entries, which no linearization can use.
    #[error("the state is not finite ({0})")]
    NotFinite(String),
    /// The vehicle cannot produce the wrench asked for (e.g. it cannot hover).
    #[error("{0}")]
    Infeasible(String),
    /// A simulation left the domain where it means anything (NaN, singular attitude, ...).
    #[error("flight diverged at t = {t:.4} s: {reason}")]
    Diverged {
        /// Simulation time of the failure, s.
        t: f64,
        /// What happened.
        reason: String,
    },
    /// The vehicle left the scenario's `[limits]`: the ground, the region around the path, the
    /// largest tilt.
    #[error("flight crashed at t = {t:.4} s: {reason}")]
    Crashed {
        /// Simulation time of the crash, s.
        t: f64,
        /// Which limit, and where.
        reason: String,
    },
    /// A file could not be read or parsed.
    #[error("{0}")]
    Parse(String),
}

impl Error {
    /// Shorthand for [`Error::InvalidField`].
    pub fn field(field: impl Into<String>, value: impl std::fmt::Display, expected: impl Into<String>) -> Self {
        Error::InvalidField { field: field.into(), value: value.to_string(), expected: expected.into() }
    }
}

/// Result with the core's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// A finite, strictly positive number, or an error naming `field`.
pub(crate) fn positive(field: &str, x: f64) -> Result<f64> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(Error::field(field, x, "a finite number > 0"))
    }
}

/// A finite, non-negative number, or an error naming `field`.
pub(crate) fn non_negative(field: &str, x: f64) -> Result<f64> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(Error::field(field, x, "a finite number >= 0"))
    }
}

/// Every entry finite, or an error naming `field`.
pub(crate) fn finite(field: &str, xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::field(format!("{field}[{i}]"), xs[i], "a finite number (no NaN or infinity)")),
    }
}
