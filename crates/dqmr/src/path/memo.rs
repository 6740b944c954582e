//! The pose jets a search evaluated last, kept to warm-start the next one.

use super::Path;
use crate::jet::Jet;
use nalgebra::DualQuaternion;

/// How far along s (path parameter) [`JetMemo::at`] carries a jet instead of evaluating the
/// path: its second derivative is then off by `Δs² q⁗ / 2`, below rounding (docs/control.md).
pub const CARRY_REACH: f64 = 1e-7;

/// The pose jet of a search's last exact evaluation. A warm-started search (τ*, a vehicle's path
/// point) takes its first Newton step on it, carried to where the step starts
/// ([`Jet::shifted`]), and its result is read off it where that is within [`CARRY_REACH`] of the
/// last evaluation: the last Newton step moves by far less than that (docs/control.md).
///
/// It also keeps the last two jets it evaluated, by their parameter, and hands one back where
/// the same parameter is asked again: where the schedule rests (before t0, past its end) the
/// reference, and τ*'s search at the end, ask for the same one or two `s` at every step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JetMemo {
    last: Option<(f64, Jet<DualQuaternion<f64>>)>,
    pub(super) repeats: [Option<(f64, Jet<DualQuaternion<f64>>)>; 2],
    /// The slot of `repeats` the next evaluation replaces (the older one).
    older: usize,
}

impl JetMemo {
    /// The remembered jet carried to `s`, if it was evaluated within `reach` of it.
    #[inline]
    pub fn near(&self, s: f64, reach: f64) -> Option<Jet<DualQuaternion<f64>>> {
        match &self.last {
            Some((at, jet)) if (s - at).abs() <= reach => Some(if s == *at { *jet } else { jet.shifted(s - at) }),
            _ => None,
        }
    }

    /// [`Path::pose_jet`] at `s`, remembered.
    #[inline]
    pub fn evaluate(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        let jet = self.pose_jet(path, s);
        self.last = Some((s, jet));
        jet
    }

    /// The pose jet at `s`: the remembered one carried there within [`CARRY_REACH`], else
    /// [`Path::pose_jet`].
    #[inline]
    pub fn at(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        match self.near(s, CARRY_REACH) {
            Some(jet) => jet,
            None => self.pose_jet(path, s),
        }
    }

    /// [`Path::pose_jet`] at `s`, the one kept where `s` is one of the last two evaluated.
    #[inline]
    pub fn pose_jet(&mut self, path: &Path, s: f64) -> Jet<DualQuaternion<f64>> {
        // By the bits: −0 and +0 are one number but not one jet (the sines keep the sign).
        if let Some((_, jet)) = self.repeats.iter().flatten().find(|(at, _)| at.to_bits() == s.to_bits()) {
            return *jet;
        }
        let jet = path.pose_jet(s);
        self.repeats[self.older] = Some((s, jet));
        self.older ^= 1;
        jet
    }
}
