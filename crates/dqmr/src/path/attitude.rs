//! Attitude profiles along a path, separate from the geometry: roll and pitch sinusoids in `s`
//! and a yaw that is constant, follows the path's tangent, or comes from spline waypoints, plus
//! an optional ramp (`yaw_rate`).
//! The attitude is `R = R_z(ψ) R_y(θ) R_x(φ)` (ZYX), body to world.

use super::Scalar;
use crate::error::{finite, Error, Result};
use serde::{Deserialize, Serialize};
use std::ops::Mul;

/// `amp sin(freq s + phase)`, rad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sinusoid {
    /// Amplitude, rad.
    pub amp: f64,
    /// Frequency, rad per unit of s (rad/s at nominal speed).
    pub freq: f64,
    /// Phase, rad.
    pub phase: f64,
}

impl Sinusoid {
    #[inline]
    fn at<T: Scalar>(&self, s: T) -> T {
        (s * self.freq + self.phase).sin() * self.amp
    }
}

/// Where the yaw comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Yaw {
    /// Fixed yaw, rad.
    Constant(f64),
    /// `atan2(α'_y, α'_x)` plus an offset, rad. The body x axis points along the path.
    Tangent(f64),
    /// The yaw column of a spline's waypoints.
    Waypoints,
}

/// A validated attitude profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeProfile {
    /// Roll φ(s).
    pub roll: Sinusoid,
    /// Pitch θ(s).
    pub pitch: Sinusoid,
    /// Yaw ψ(s).
    pub yaw: Yaw,
    /// Added to the yaw per unit of s, rad: a yaw ramp.
    pub yaw_rate: f64,
}

impl Default for AttitudeProfile {
    /// Level, yaw 0.
    fn default() -> Self {
        AttitudeProfile { roll: Sinusoid::default(), pitch: Sinusoid::default(), yaw: Yaw::Constant(0.0), yaw_rate: 0.0 }
    }
}

impl AttitudeProfile {
    /// The unit quaternion `[w, x, y, z]` for roll and pitch at `s` and the yaw ψ given as
    /// `(sin ψ/2, cos ψ/2)`, in `T` or, for a yaw that does not depend on `s`, in `f64`.
    #[inline]
    pub(super) fn quaternion<T: Scalar + Mul<Y, Output = T>, Y: Copy>(&self, s: T, (sy, cy): (Y, Y)) -> [T; 4] {
        let (sr, cr) = (self.roll.at(s) * 0.5).sin_cos();
        // Roll and pitch alike (the paper's profile) share their sines.
        let (sp, cp) = if self.pitch == self.roll { (sr, cr) } else { (self.pitch.at(s) * 0.5).sin_cos() };
        let (cc, ss, sc, cs) = (cr * cp, sr * sp, sr * cp, cr * sp);
        [cc * cy + ss * sy, sc * cy - cs * sy, cs * cy + sc * sy, cc * sy - ss * cy]
    }
}

/// How yaw is given in a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum YawMode {
    /// `yaw_deg` throughout.
    #[default]
    Constant,
    /// Along the tangent, plus `yaw_deg`.
    Tangent,
    /// From the waypoints' fifth column (spline paths only).
    Waypoints,
}

/// An attitude profile as written in TOML (`[path.attitude]`); every key is optional.
///
/// Roll and pitch are sinusoids in the path parameter s, `amp sin(freq s + phase)`; yaw is
/// constant, along the tangent, or from a spline's waypoints, plus a ramp.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeSpec {
    /// Roll amplitude.
    #[schemars(extend("unit" = "deg", "exclusiveMaximum" = 90.0, "exclusiveMinimum" = -90.0))]
    pub roll_amp_deg: f64,
    /// Roll frequency, per unit of s (seconds of nominal flight).
    #[schemars(extend("unit" = "rad/s"))]
    pub roll_freq: f64,
    /// Roll phase at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub roll_phase_deg: f64,
    /// Pitch amplitude.
    #[schemars(extend("unit" = "deg", "exclusiveMaximum" = 90.0, "exclusiveMinimum" = -90.0))]
    pub pitch_amp_deg: f64,
    /// Pitch frequency, per unit of s.
    #[schemars(extend("unit" = "rad/s"))]
    pub pitch_freq: f64,
    /// Pitch phase at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub pitch_phase_deg: f64,
    /// How yaw is given: "constant" (`yaw_deg`), "tangent" (along the path's horizontal
    /// tangent, plus `yaw_deg`), "waypoints" (a spline's fifth column).
    pub yaw: YawMode,
    /// Constant yaw, or the offset from the tangent.
    #[schemars(extend("unit" = "deg"))]
    pub yaw_deg: f64,
    /// Yaw added per unit of s (a yaw ramp), whatever the mode.
    #[schemars(extend("unit" = "deg/s"))]
    pub yaw_rate_deg: f64,
}

impl AttitudeSpec {
    /// Validates and converts to radians. `has_yaw_waypoints` says whether the path can supply
    /// `yaw = "waypoints"`.
    pub fn build(&self, has_yaw_waypoints: bool) -> Result<AttitudeProfile> {
        let numbers = [self.roll_amp_deg, self.roll_freq, self.roll_phase_deg, self.pitch_amp_deg, self.pitch_freq, self.pitch_phase_deg, self.yaw_deg, self.yaw_rate_deg];
        finite("path.attitude", &numbers)?;
        for (field, amp) in [("path.attitude.roll_amp_deg", self.roll_amp_deg), ("path.attitude.pitch_amp_deg", self.pitch_amp_deg)] {
            if amp.abs() >= 90.0 {
                return Err(Error::field(field, amp, "an amplitude below 90 degrees"));
            }
        }
        let sinusoid = |amp: f64, freq: f64, phase: f64| Sinusoid { amp: amp.to_radians(), freq, phase: phase.to_radians() };
        let yaw = match self.yaw {
            YawMode::Constant => Yaw::Constant(self.yaw_deg.to_radians()),
            YawMode::Tangent => Yaw::Tangent(self.yaw_deg.to_radians()),
            YawMode::Waypoints if has_yaw_waypoints => Yaw::Waypoints,
            YawMode::Waypoints => {
                return Err(Error::field("path.attitude.yaw", "\"waypoints\"", "\"constant\" or \"tangent\" (only a spline with a yaw column has yaw waypoints)"))
            }
        };
        Ok(AttitudeProfile {
            roll: sinusoid(self.roll_amp_deg, self.roll_freq, self.roll_phase_deg),
            pitch: sinusoid(self.pitch_amp_deg, self.pitch_freq, self.pitch_phase_deg),
            yaw,
            yaw_rate: self.yaw_rate_deg.to_radians(),
        })
    }
}
