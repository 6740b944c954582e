//! Output charts: the paper's outputs (18) taken relative to an anchor frame, and the atlas
//! that re-anchors them so that the linearization (20) exists at every attitude.
//!
//! The outputs `y = [vec q_r; vec q_d]` are coordinates on the pose manifold that break down a
//! half turn from the world frame: `det E ∝ q_r0²` (see [`crate::linearize`]). No three numbers
//! describe every rotation without such a point, so the outputs are read in a chart: for an
//! anchor rotation `c`, `y_c = vec(c* ⊗ q̂)`, the same outputs in a world frame turned by `c`.
//! Because `c` is constant while a chart is in use:
//!
//! - the kinematics (11) and dynamics (13) keep their form in the turned frame (the body twist
//!   and the body-frame wrench do not change), so `E`, `D` are the paper's expressions at the
//!   chart pose `c* ⊗ q̂` and `ÿ_c = μ` holds exactly under the linearizing input;
//! - gravity is a body-frame force computed from the true attitude, whatever the chart;
//! - the reference's outputs and all their derivatives follow by the same left product
//!   (`(c* ⊗ q̂_d)^{(k)} = c* ⊗ q̂_d^{(k)}`), so `z_d`, `μ_d` and the jerk are exact too;
//! - τ* (28) still minimizes a distance between the state and the whole trajectory, both read
//!   in the same chart.
//!
//! [`Atlas`] keeps the chart while the vehicle's attitude and the reference's are within 90° of
//! its anchor and otherwise re-anchors at the midpoint of the two. Any two rotations are at
//! most 180° apart, so after a re-anchoring both are within 90°: at every control step
//! `|q_r0| >= cos 45°` in the chart in use, hence `det E >= ½ · max det E` everywhere.
//!
//! The anchor is a pose, not only a rotation: `vec q_d = ½ (q_r0 p + p × q_rv)` grows with the
//! distance `|p|` from the chart's origin, a lever arm through which an attitude error becomes a
//! position error for the PD law. The atlas also re-anchors when the vehicle or the reference is
//! farther than [`Atlas::new`]'s distance from the origin ([`DEFAULT_MAX_DISTANCE`] by default).
//!
//! ```
//! use dqmr::chart::{Atlas, Chart};
//! use nalgebra::{UnitQuaternion, Vector3};
//! let half_turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
//! // In the world chart a half turn of yaw is the singular point q_r0 = 0 ...
//! assert!(Chart::world().cos_half_angle(&half_turn) < 1e-12);
//! // ... the atlas moves to a chart in which it is no rotation at all.
//! let mut atlas = Atlas::default();
//! let pose = (Vector3::new(1.0, 2.0, 0.0), half_turn);
//! assert!(atlas.update(&pose, &pose));
//! assert!((atlas.chart().cos_half_angle(&half_turn) - 1.0).abs() < 1e-12);
//! ```

use crate::dq;
use crate::dynamics::State;
use crate::error::{Error, Result};
use crate::jet::Jet;
use crate::outputs::ZVector;
use nalgebra::{DualQuaternion, UnitQuaternion, Vector3, Vector6};

/// A frame fixed in the world (its origin and attitude, the anchor), in which the outputs are
/// read: `y_c = vec(c* ⊗ q̂)` is the pose relative to the anchor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chart {
    origin: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
    /// `c*`, applied on the left.
    left: DualQuaternion<f64>,
    /// Whether `c*` is the identity (the world chart): then the product is skipped, known
    /// once here instead of by eight comparisons at each of a step's ten reads (3% of a flight).
    world: bool,
}

impl Default for Chart {
    fn default() -> Self {
        Self::world()
    }
}

impl Chart {
    /// The paper's outputs, in the world frame.
    pub fn world() -> Self {
        Self::anchored(Vector3::zeros(), UnitQuaternion::identity())
    }

    /// The outputs relative to the frame at `origin` with `attitude` (to world).
    pub fn anchored(origin: Vector3<f64>, attitude: UnitQuaternion<f64>) -> Self {
        let c = dq::from_pose(&origin, &attitude);
        let left = DualQuaternion::from_real_and_dual(c.real.conjugate(), c.dual.conjugate());
        Chart { origin, attitude, left, world: left == DualQuaternion::identity() }
    }

    /// The anchor's origin, world, m.
    pub fn origin(&self) -> &Vector3<f64> {
        &self.origin
    }

    /// The anchor's attitude (to world).
    pub fn attitude(&self) -> &UnitQuaternion<f64> {
        &self.attitude
    }

    /// `|(c* ⊗ q)_0|`, the cosine of half the angle between `q` and the anchor: the chart's
    /// `q_r0` for attitude `q`.
    #[inline]
    pub fn cos_half_angle(&self, q: &UnitQuaternion<f64>) -> f64 {
        self.attitude.coords.dot(&q.coords).abs()
    }

    /// `c* ⊗ q̂`, with the sign that keeps the chart's `q_r0 >= 0`.
    #[inline]
    pub fn pose(&self, pose: &DualQuaternion<f64>) -> DualQuaternion<f64> {
        let p = self.read(pose);
        if p.real.w < 0.0 {
            -p
        } else {
            p
        }
    }

    /// The state as seen in this chart: pose relative to the anchor, body twist unchanged.
    #[inline]
    pub fn state(&self, x: &State) -> State {
        State { pose: self.pose(&x.pose), ..*x }
    }

    /// The linear coordinates `z = [y; ẏ]` of `x` in this chart.
    #[inline]
    pub fn z(&self, x: &State) -> ZVector {
        crate::outputs::z_coordinates(&self.state(x))
    }

    /// A pose and its derivatives (in s or in time) as outputs of this chart and their
    /// derivatives, all with the sign of the value's chart `q_r0 >= 0`.
    #[inline]
    pub fn output_jet(&self, jet: &Jet<DualQuaternion<f64>>) -> Jet<Vector6<f64>> {
        let value = self.read(&jet.value);
        let sign = if value.real.w < 0.0 { -1.0 } else { 1.0 };
        let y = |q: &DualQuaternion<f64>| crate::outputs::output(q) * sign;
        Jet { value: y(&value), d1: y(&self.read(&jet.d1)), d2: y(&self.read(&jet.d2)), d3: y(&self.read(&jet.d3)) }
    }

    /// `c* ⊗ q`, without the product in the world chart, whose `c*` is the identity (the
    /// product is exact there).
    #[inline]
    fn read(&self, q: &DualQuaternion<f64>) -> DualQuaternion<f64> {
        if self.world {
            *q
        } else {
            self.left * *q
        }
    }
}

/// Bumpless transfer at a re-anchoring: the linear law is chart-dependent beyond first order
/// in the error (its `ė` and `ÿ` terms carry the chart's `G(q)`), so the same law read in the
/// new chart asks for a slightly different wrench. At the switch the difference
/// `Δμ = μ_equivalent − μ_law` (the μ that gives the old chart's wrench in the new chart, minus
/// the law's) is added to μ and decays as `e^{−(t − t_s)/T}`: the wrench is continuous, `ÿ_c = μ`
/// still holds exactly, and the error obeys `ë + K_d ė + K_p e = Δμ e^{−(t−t_s)/T}`, which
/// vanishes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Transfer {
    start: f64,
    offset: Vector6<f64>,
}

/// Time constant of [`Transfer`]'s decay, s: half the PD's error time constant at the paper's
/// gains (k_p = 4), so the wrench moves to the new chart's law within a second.
pub const TRANSFER_TIME_CONSTANT: f64 = 0.25;

impl Transfer {
    /// `offset` added from `start` on, decaying.
    pub fn new(start: f64, offset: Vector6<f64>) -> Self {
        Transfer { start, offset }
    }

    /// The term to add to μ at `t`.
    #[inline]
    pub fn at(&self, t: f64) -> Vector6<f64> {
        // No transfer (a flight in one chart): no exponential at every step.
        if self.offset == Vector6::zeros() {
            return self.offset;
        }
        self.offset * (-(t - self.start).max(0.0) / TRANSFER_TIME_CONSTANT).exp()
    }
}

/// `cos 45°`: an attitude farther than 90° from the anchor triggers a re-anchoring.
pub const REANCHOR_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// `cos 67.5°`: a reference 135° from the anchor is re-anchored for even within a control step
/// (a safety net for reference times that move fast, such as (32)'s τ_ref).
pub const SAFETY_COS: f64 = 0.382_683_432_365_089_8;

/// Default [`Atlas`] distance, m: farther than the paper's spiral (radius up to 3 m about the
/// world origin) ever takes the vehicle, so the paper's experiment stays in the world chart.
pub const DEFAULT_MAX_DISTANCE: f64 = 4.0;

/// The chart a controller is in, re-anchored as the flight needs (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Atlas {
    chart: Chart,
    max_distance: f64,
    switches: usize,
}

impl Default for Atlas {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_DISTANCE).expect("the default distance is valid")
    }
}

impl Atlas {
    /// Starts in the world chart; re-anchors also when the vehicle or the reference is more than
    /// `max_distance` (m, `inf` for never) from the anchor's origin, which bounds the lever arm
    /// `|p|` through which `vec q_d` couples attitude errors into position.
    pub fn new(max_distance: f64) -> Result<Self> {
        if max_distance.is_nan() || max_distance <= 0.0 {
            return Err(Error::field("charts.max_distance", max_distance, "a distance > 0 m (inf: re-anchor on attitude only)"));
        }
        Ok(Atlas { chart: Chart::world(), max_distance, switches: 0 })
    }

    /// The chart in use.
    #[inline]
    pub fn chart(&self) -> &Chart {
        &self.chart
    }

    /// How many times the chart has been re-anchored.
    pub fn switches(&self) -> usize {
        self.switches
    }

    /// Keeps the chart while the vehicle's and the reference's attitudes are both within 90° of
    /// its anchor and their positions within the distance (plus half their separation) of its
    /// origin. Otherwise the attitude, or the origin, or both, move to the two's midpoint, where
    /// both conditions hold; what is still near stays, so a circle about the world origin keeps
    /// it. Returns whether it re-anchored.
    #[inline]
    pub fn update(&mut self, vehicle: &(Vector3<f64>, UnitQuaternion<f64>), reference: &(Vector3<f64>, UnitQuaternion<f64>)) -> bool {
        self.update_beyond(REANCHOR_COS, vehicle, reference)
    }

    /// [`Atlas::update`] with another angle: re-anchors when an attitude's cosine of half its
    /// angle to the anchor is below `cos_limit`.
    #[inline]
    pub fn update_beyond(&mut self, cos_limit: f64, vehicle: &(Vector3<f64>, UnitQuaternion<f64>), reference: &(Vector3<f64>, UnitQuaternion<f64>)) -> bool {
        let c = &self.chart;
        let turned = c.cos_half_angle(&vehicle.1) < cos_limit || c.cos_half_angle(&reference.1) < cos_limit;
        // Half the separation is added so that two poses far apart, which no origin can bring
        // within the distance, do not re-anchor every step.
        let reach = self.max_distance + 0.5 * (vehicle.0 - reference.0).norm();
        let moved = (vehicle.0 - c.origin).norm() > reach || (reference.0 - c.origin).norm() > reach;
        if !(turned || moved) {
            return false;
        }
        // Exactly opposite attitudes have no unique midpoint; the reference's is then as good.
        let attitude = if turned { vehicle.1.try_slerp(&reference.1, 0.5, 1e-9).unwrap_or(reference.1) } else { c.attitude };
        let origin = if moved { (vehicle.0 + reference.0) * 0.5 } else { c.origin };
        self.chart = Chart::anchored(origin, attitude);
        self.switches += 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dq;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    fn rotation(a: [f64; 3]) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(a[0], a[1], a[2])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// The chart pose is the pose seen from the turned frame: position `R_cᵀ p`, attitude
        /// `c* q`, and it is a unit dual quaternion.
        #[test]
        fn chart_pose_is_the_pose_in_the_turned_frame(c in prop::array::uniform3(-3.0..3.0f64), e in prop::array::uniform3(-3.0..3.0f64),
                                                      p in prop::array::uniform3(-5.0..5.0f64)) {
            let origin = Vector3::new(c[2], -c[0], c[1]);
            let chart = Chart::anchored(origin, rotation(c));
            let (p, q) = (Vector3::from(p), rotation(e));
            let seen = chart.pose(&dq::from_pose(&p, &q));
            prop_assert!(seen.real.w >= 0.0 && dq::is_unit(&seen, 1e-12));
            prop_assert!((dq::position(&seen) - rotation(c).inverse() * (p - origin)).norm() < 1e-10);
            prop_assert!(dq::attitude(&seen).angle_to(&(rotation(c).inverse() * q)) < 1e-7);
        }

        /// Whatever the two attitudes, after an update both are within 90° of the anchor.
        #[test]
        fn after_an_update_both_poses_are_in_the_chart(a in prop::array::uniform3(-3.2..3.2f64), b in prop::array::uniform3(-3.2..3.2f64),
                                                      c in prop::array::uniform3(-3.2..3.2f64), pa in prop::array::uniform3(-5.0..5.0f64),
                                                      pb in prop::array::uniform3(-5.0..5.0f64)) {
            let mut atlas = Atlas::new(4.0).unwrap();
            atlas.chart = Chart::anchored(Vector3::from(c), rotation(c));
            let (va, vb) = ((Vector3::from(pa), rotation(a)), (Vector3::from(pb) * 0.5, rotation(b)));
            atlas.update(&va, &vb);
            let reach = 4.0 + 0.5 * (va.0 - vb.0).norm();
            for (p, q) in [va, vb] {
                prop_assert!(atlas.chart().cos_half_angle(&q) >= REANCHOR_COS - 1e-12);
                prop_assert!((p - atlas.chart().origin()).norm() <= reach + 1e-12);
            }
            // And it stays there: the same poses again do not re-anchor.
            prop_assert!(!atlas.update(&va, &vb));
        }
    }

    #[test]
    fn the_world_chart_changes_nothing() {
        let x = State::from_pose(&Vector3::new(1.0, -2.0, 0.5), &rotation([0.3, -0.2, 1.0]), Vector3::new(0.1, 0.2, 0.3), Vector3::new(-1.0, 0.5, 0.0));
        assert_eq!(Chart::world().z(&x), crate::outputs::z_coordinates(&x));
        let mut atlas = Atlas::default();
        let here = (x.position(), x.attitude());
        assert!(!atlas.update(&here, &(Vector3::new(3.9, 0.0, 0.0), rotation([0.0, 0.0, 1.5]))));
        assert!(atlas.update(&here, &(Vector3::zeros(), rotation([0.0, 0.0, -1.6]))) && atlas.switches() == 1);
        assert!(atlas.update(&here, &(Vector3::new(0.0, 0.0, 9.0), x.attitude())) && atlas.switches() == 2);
        assert!(Atlas::new(0.0).unwrap_err().to_string().contains("charts.max_distance = 0"));
    }
}
