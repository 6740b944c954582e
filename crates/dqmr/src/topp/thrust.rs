//! TOPP for a vehicle whose attitude is its force direction (a quadrotor, a coplanar airframe,
//! or any airframe flown by SE(3) control): the path's *position* followed exactly, the attitude
//! free to point the thrust.
//!
//! Following `p(s)` needs the world-frame force `f = m (p'' ṡ² + p' s̈ + g e_z)`, so the
//! "wrench" of [`super::Coefficients`] is `[f; 0]` here ([`coefficients`]), still linear in
//! `(s̈, ṡ²)`. The rotors give any direction of a pure thrust `T ∈ [T_lo, T_hi]` along body z
//! ([`Vehicle::thrust_range`] on the margin's range); the set of forces is the shell
//! `T_lo <= |f| <= T_hi`, taken inside as a convex polytope ([`WrenchSet::thrust`]): the hull of
//! points on the sphere `|f| = T_hi` (so never more than the rotors give, and at most 1.7% less
//! in any direction), and `f_z >= T_lo` (which implies `|f| >= T_lo`).
//!
//! What this leaves out, and why it holds here: the torque that turns the attitude toward each
//! new force direction, and the time that takes (the attitude loop is taken to follow at once;
//! the margin's `hi` < 1 leaves every rotor the rest of its range for those torques), and the
//! rotor drag of the vehicle's own motion (as the pose model leaves it out).

use super::wrench_set::RotorMargin;
use super::{Air, Coefficients, WrenchSet};
use crate::error::{Error, Result};
use crate::path::Path;
use crate::vehicle::{RotorVector, Vehicle};
use nalgebra::{UnitQuaternion, Vector3, Vector6};

/// Rings of the sphere's hull from the pole to the equator (15° apart), and points per ring (15°
/// apart): 144 facets on the upper half, within 1.7% of the sphere.
const RINGS: usize = 6;
const MERIDIANS: usize = 24;

/// `W(s) = a s̈ + b ṡ² + c` with `W = [f; 0]`, `f` the world-frame force that moves the vehicle
/// along `p(s)`: `a = [m p'; 0]`, `b = [m p''; 0]`, `c = [m g e_z; 0]`.
pub fn coefficients(path: &Path, vehicle: &Vehicle, gravity: f64, s: f64) -> Coefficients {
    let p = path.position_jet(s);
    let m = vehicle.mass();
    let stack = |f: Vector3<f64>| Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
    Coefficients { a: stack(p.d1 * m), b: stack(p.d2 * m), c: stack(Vector3::z() * (m * gravity)) }
}

/// The steady wind's force on `vehicle` at `s`, world frame, as `[f; 0]`: the pose model's drag
/// ([`super::air_wrench`]) at the path's attitude (the attitude flown differs from it by the
/// tilt the acceleration needs, which turns the drag by as much).
pub(super) fn air_force(air: &Air, path: &Path, vehicle: &Vehicle, gravity: f64, s: f64) -> Vector6<f64> {
    let body = air.at(path, s, &super::coefficients(path, vehicle, gravity, s));
    let attitude = UnitQuaternion::new_unchecked(path.pose_jet(s).value.real);
    let f = attitude * Vector3::new(body[0], body[1], body[2]);
    Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0)
}

impl WrenchSet {
    /// The forces `[f; 0]` a vehicle that turns its thrust can make within `margin`: inside the
    /// hull of the sphere `|f| = T_hi` (its upper half: with `f_z >= T_lo >= 0` the lower
    /// facets are each weaker than their mirror image), and `f_z >= T_lo`. Refused for rotors
    /// that cannot thrust along body z and turn about each axis on their own.
    pub fn thrust(vehicle: &Vehicle, margin: RotorMargin) -> Result<Self> {
        vehicle.require_thrust_and_torques("the TOPP bound of a vehicle turning its thrust")?;
        let (w2_min, w2_max) = vehicle.squared_speed_bounds();
        let lo = RotorVector::from_fn(|i, _| if i < vehicle.n_rotors() { (margin.lo * w2_max[i]).max(w2_min[i]) } else { 0.0 });
        let hi = RotorVector::from_fn(|i, _| if i < vehicle.n_rotors() { margin.hi * w2_max[i] } else { 0.0 });
        let range = (0..vehicle.n_rotors()).all(|i| lo[i] < hi[i]).then(|| vehicle.thrust_range(&lo, &hi)).flatten();
        let Some((t_lo, t_hi)) = range.filter(|(lo, hi)| *hi > 0.0 && lo < hi) else {
            return Err(Error::field("topp.margin", format!("[{}, {}]", margin.lo, margin.hi), "a rotor range in which the rotors make a pure thrust along body z"));
        };
        let point = |ring: usize, k: usize| {
            let (theta, phi) = (std::f64::consts::FRAC_PI_2 * ring as f64 / RINGS as f64, std::f64::consts::TAU * k as f64 / MERIDIANS as f64);
            Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * t_hi
        };
        let (mut normals, mut offsets) = (Vec::new(), Vec::new());
        for ring in 0..RINGS {
            for k in 0..MERIDIANS {
                // The band's face between two rings and two meridians (a triangle at the pole):
                // three of its corners that are apart.
                let (a, b, c) = if ring == 0 { (point(0, 0), point(1, k), point(1, k + 1)) } else { (point(ring, k), point(ring + 1, k), point(ring + 1, k + 1)) };
                let n = (b - a).cross(&(c - a)).normalize();
                let n = if n.dot(&a) < 0.0 { -n } else { n };
                normals.push(Vector6::new(n.x, n.y, n.z, 0.0, 0.0, 0.0));
                offsets.push(n.dot(&a));
            }
        }
        normals.push(Vector6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0));
        offsets.push(-t_lo.max(0.0));
        Ok(WrenchSet::from_facets(normals, offsets))
    }
}
