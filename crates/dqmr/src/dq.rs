//! Quaternion and dual-quaternion algebra of the paper's section 2, on nalgebra.
//!
//! nalgebra's [`Quaternion`] is the Hamilton product (4) and its [`DualQuaternion`] product is
//! (7); its unit dual quaternion built from a pose is exactly (8), `q_d = ½ p ⊗ q_r`. Those types
//! are used as they are; this module adds what the paper uses and nalgebra lacks: the cross
//! product (3), the swap, the matrix `G(a)` of `vec(a ⊗ [0, w])`, the kinematics (9)/(11), the
//! renormalization that keeps a pose on the unit dual quaternions, and exp/log for integration.
//!
//! Conventions (docs/model.md): scalar first `[q0, qv]` in every flat array, `q_r` maps body to world,
//! twists are in the body frame, and `q_r0 >= 0` is kept by flipping the whole dual quaternion.
//!
//! ```
//! use dqmr::dq;
//! use nalgebra::{UnitQuaternion, Vector3};
//! let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
//! let p = Vector3::new(1.0, 2.0, 3.0);
//! let pose = dq::from_pose(&p, &q);
//! assert!((dq::position(&pose) - p).norm() < 1e-14);
//! assert!(dq::is_unit(&pose, 1e-12));
//! ```

pub use nalgebra::{DualQuaternion, Quaternion, UnitQuaternion};
use nalgebra::{Matrix3, Vector3, Vector4};

/// The pure quaternion `[0, v]`.
#[inline]
pub fn pure(v: &Vector3<f64>) -> Quaternion<f64> {
    Quaternion::from_parts(0.0, *v)
}

/// Eq. (3): the quaternion cross product `[0, p0 qv + q0 pv + pv × qv]`.
#[inline]
pub fn cross(p: &Quaternion<f64>, q: &Quaternion<f64>) -> Quaternion<f64> {
    pure(&(p.w * q.imag() + q.w * p.imag() + p.imag().cross(&q.imag())))
}

/// The dual cross product, as (7) with (3) in place of (4).
#[inline]
pub fn dual_cross(p: &DualQuaternion<f64>, q: &DualQuaternion<f64>) -> DualQuaternion<f64> {
    DualQuaternion::from_real_and_dual(cross(&p.real, &q.real), cross(&p.real, &q.dual) + cross(&p.dual, &q.real))
}

/// The swap `(q_r + ε q_d)^S = q_d + ε q_r` used in (13).
#[inline]
pub fn swap(q: &DualQuaternion<f64>) -> DualQuaternion<f64> {
    DualQuaternion::from_real_and_dual(q.dual, q.real)
}

/// `[q0, q1, q2, q3]`, scalar first, as the paper writes a quaternion.
#[inline]
pub fn to_wxyz(q: &Quaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// Inverse of [`to_wxyz`].
#[inline]
pub fn from_wxyz(a: &[f64]) -> Quaternion<f64> {
    Quaternion::new(a[0], a[1], a[2], a[3])
}

/// `G(a) = a0 I + [a_v]×`, so that `vec(a ⊗ [0, w]) = G(a) w` (docs/model.md).
#[inline]
pub fn g_matrix(a: &Quaternion<f64>) -> Matrix3<f64> {
    Matrix3::from_diagonal_element(a.w) + a.imag().cross_matrix()
}

/// `G(a)⁻¹`, closed form: `(a0² I − a0 [a_v]× + a_v a_vᵀ) / (a0 |a|²)`. For a unit `a` this is
/// the familiar `a0 I − [a_v]× + a_v a_vᵀ / a0`. The caller guarantees `a0 != 0`.
#[inline]
pub fn g_matrix_inverse(a: &Quaternion<f64>) -> Matrix3<f64> {
    let v = a.imag();
    let num = Matrix3::from_diagonal_element(a.w * a.w) - a.w * v.cross_matrix() + v * v.transpose();
    num / (a.w * a.norm_squared())
}

/// Eq. (8): the unit dual quaternion of position `p` (world) and attitude `q` (body to world).
#[inline]
pub fn from_pose(p: &Vector3<f64>, q: &UnitQuaternion<f64>) -> DualQuaternion<f64> {
    DualQuaternion::from_real_and_dual(*q.quaternion(), pure(p) * q.quaternion() * 0.5)
}

/// The position back out of (8): `p = 2 vec(q_d ⊗ q_r*)`.
#[inline]
pub fn position(q: &DualQuaternion<f64>) -> Vector3<f64> {
    (q.dual * q.real.conjugate()).imag() * 2.0
}

/// The attitude (body to world) of a pose. Normalizes, so a slightly off-unit `q_r` is tolerated.
#[inline]
pub fn attitude(q: &DualQuaternion<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(q.real)
}

/// Both unit conditions of a pose: `|q_r| = 1` and `q_r · q_d = 0`, each within `tol`.
#[inline]
pub fn is_unit(q: &DualQuaternion<f64>, tol: f64) -> bool {
    (q.real.norm() - 1.0).abs() <= tol && q.real.dot(&q.dual).abs() <= tol
}

/// Projects onto the unit dual quaternions (`q_r` unit, `q_d ⟂ q_r`) and flips the whole dual
/// quaternion so that `q_r0 >= 0`; the pose it describes is unchanged by the flip.
#[inline]
pub fn renormalize(q: &DualQuaternion<f64>) -> DualQuaternion<f64> {
    let n = q.real.norm();
    let sign = if q.real.w < 0.0 { -1.0 } else { 1.0 };
    let r = q.real / n;
    let d = q.dual / n;
    let d = d - r * r.dot(&d);
    DualQuaternion::from_real_and_dual(r * sign, d * sign)
}

/// Eq. (9)/(11): `d/dt q̂ = ½ q̂ ⊗ ω̂` with the body twist `ω̂ = ω + ε v`.
#[inline]
pub fn kinematics(q: &DualQuaternion<f64>, omega: &Vector3<f64>, v: &Vector3<f64>) -> DualQuaternion<f64> {
    DualQuaternion::from_real_and_dual(times_pure(&q.real, omega) * 0.5, (times_pure(&q.real, v) + times_pure(&q.dual, omega)) * 0.5)
}

/// `q ⊗ [0, v]`: the full product with its terms in `0` left out, in the same order, so the
/// same numbers (the plant's RK4 takes three at every stage).
#[inline]
fn times_pure(q: &Quaternion<f64>, v: &Vector3<f64>) -> Quaternion<f64> {
    let (w, i, j, k) = (q.w, q.i, q.j, q.k);
    Quaternion::new(-i * v.x - j * v.y - k * v.z, w * v.x + j * v.z - k * v.y, w * v.y - i * v.z + k * v.x, w * v.z + i * v.y - j * v.x)
}

/// `(sin θ / θ, (cos θ − sin θ / θ) / θ²)`, with their series near θ = 0.
#[inline]
fn sinc_terms(theta: f64) -> (f64, f64) {
    if theta < 1e-4 {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, -1.0 / 3.0 + t2 / 30.0)
    } else {
        let s = theta.sin() / theta;
        (s, (theta.cos() - s) / (theta * theta))
    }
}

/// Exponential of the pure dual quaternion `[0, φ] + ε [0, β]`.
///
/// Since ε² = 0, `exp(a + ε b) = exp(a) + ε Dexp(a)[b]`, with `Dexp` the derivative of the
/// quaternion exponential, in closed form. `exp(½ ω̂ dt)` is the displacement of a body that
/// keeps the body twist `ω̂` for `dt`, so `q̂(t + dt) = q̂(t) ⊗ exp(½ ω̂ dt)`.
pub fn exp(phi: &Vector3<f64>, beta: &Vector3<f64>) -> DualQuaternion<f64> {
    let theta = phi.norm();
    let (sinc, c) = sinc_terms(theta);
    let pb = phi.dot(beta);
    let real = Quaternion::from_parts(theta.cos(), phi * sinc);
    let dual = Quaternion::from_parts(-sinc * pb, beta * sinc + phi * (c * pb));
    DualQuaternion::from_real_and_dual(real, dual)
}

/// Logarithm of a unit dual quaternion with `q_r0 >= 0`: the `(φ, β)` with `exp(φ, β) = q`.
///
/// `φ` is the half rotation vector (|φ| <= π/2). The dual part inverts [`exp`]'s `Dexp`: along
/// `n = φ/|φ|` the two equations are combined with weights cos θ and −sin θ so no division by a
/// small number occurs; across `n` it divides by sinc θ >= 2/π.
pub fn log(q: &DualQuaternion<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let qv = q.real.imag();
    let s = qv.norm();
    let theta = s.atan2(q.real.w);
    let (sinc, _) = sinc_terms(theta);
    let phi = qv / sinc;
    let dv = q.dual.imag();
    if s < 1e-12 {
        return (phi, dv);
    }
    let n = qv / s;
    let par = theta.cos() * n.dot(&dv) - theta.sin() * q.dual.w;
    let perp = (dv - n * n.dot(&dv)) / sinc;
    (phi, perp + n * par)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Isometry3, Matrix4, Translation3};
    use proptest::prelude::*;

    fn homogeneous(p: &Vector3<f64>, q: &UnitQuaternion<f64>) -> Matrix4<f64> {
        let mut t = Matrix4::identity();
        t.fixed_view_mut::<3, 3>(0, 0).copy_from(&q.to_rotation_matrix().into_inner());
        t.fixed_view_mut::<3, 1>(0, 3).copy_from(p);
        t
    }

    fn homogeneous_of(q: &DualQuaternion<f64>) -> Matrix4<f64> {
        homogeneous(&position(q), &attitude(q))
    }

    prop_compose! {
        fn arb_pose()(e in prop::array::uniform3(-3.0..3.0f64), p in prop::array::uniform3(-5.0..5.0f64))
            -> (Vector3<f64>, UnitQuaternion<f64>) {
            (Vector3::from(p), UnitQuaternion::from_euler_angles(e[0], e[1], e[2]))
        }
    }

    prop_compose! {
        fn arb_dq()(a in prop::array::uniform8(-2.0..2.0f64)) -> DualQuaternion<f64> {
            DualQuaternion::from_real_and_dual(from_wxyz(&a[..4]), from_wxyz(&a[4..]))
        }
    }

    fn dq_close(a: &DualQuaternion<f64>, b: &DualQuaternion<f64>, tol: f64) -> bool {
        (to_wxyz(&a.real) - to_wxyz(&b.real)).norm() <= tol && (to_wxyz(&a.dual) - to_wxyz(&b.dual)).norm() <= tol
    }

    proptest! {
        #[test]
        fn pose_round_trip((p, q) in arb_pose()) {
            let d = from_pose(&p, &q);
            prop_assert!((position(&d) - p).norm() < 1e-12);
            prop_assert!(attitude(&d).angle_to(&q) < 1e-7);
            prop_assert!(is_unit(&d, 1e-12));
            // Independent: nalgebra's isometry applied to a point.
            let pt = Vector3::new(0.3, -0.7, 1.1);
            let iso = Isometry3::from_parts(Translation3::from(p), q);
            let world = (homogeneous_of(&d) * pt.push(1.0)).xyz();
            prop_assert!((world - iso.transform_point(&pt.into()).coords).norm() < 1e-12);
        }

        #[test]
        fn product_composes_transforms(a in arb_pose(), b in arb_pose()) {
            let (da, db) = (from_pose(&a.0, &a.1), from_pose(&b.0, &b.1));
            let t = homogeneous(&a.0, &a.1) * homogeneous(&b.0, &b.1);
            prop_assert!((homogeneous_of(&(da * db)) - t).norm() < 1e-11);
        }

        #[test]
        fn conjugate_inverts_transform(a in arb_pose()) {
            let d = from_pose(&a.0, &a.1);
            let inv = homogeneous(&a.0, &a.1).try_inverse().unwrap();
            prop_assert!((homogeneous_of(&d.conjugate()) - inv).norm() < 1e-11);
            prop_assert!(dq_close(&(d * d.conjugate()), &DualQuaternion::identity(), 1e-12));
        }

        #[test]
        fn product_is_associative(a in arb_dq(), b in arb_dq(), c in arb_dq()) {
            prop_assert!(dq_close(&((a * b) * c), &(a * (b * c)), 1e-11));
        }

        #[test]
        fn norm_of_product_is_product_of_norms(a in arb_dq(), b in arb_dq()) {
            // Real parts multiply as quaternions; the dual part of |q̂|² = q̂* q̂ is 2 q_r·q_d.
            let n = |q: &DualQuaternion<f64>| (q.real.norm_squared(), 2.0 * q.real.dot(&q.dual));
            let (na, nb, nab) = (n(&a), n(&b), n(&(a * b)));
            prop_assert!((nab.0 - na.0 * nb.0).abs() < 1e-10 * (1.0 + nab.0));
            prop_assert!((nab.1 - (na.0 * nb.1 + na.1 * nb.0)).abs() < 1e-10 * (1.0 + nab.0));
        }

        #[test]
        fn products_of_unit_stay_unit(a in arb_pose(), b in arb_pose()) {
            let d = from_pose(&a.0, &a.1) * from_pose(&b.0, &b.1);
            prop_assert!(is_unit(&d, 1e-12));
        }

        #[test]
        fn renormalize_is_a_projection(a in arb_dq()) {
            prop_assume!(a.real.norm() > 0.1);
            let r = renormalize(&a);
            prop_assert!(is_unit(&r, 1e-12) && r.real.w >= 0.0);
            prop_assert!(dq_close(&renormalize(&r), &r, 1e-14));
        }

        #[test]
        fn exp_log_round_trip((p, q) in arb_pose()) {
            let d = renormalize(&from_pose(&p, &q));
            let (phi, beta) = log(&d);
            prop_assert!(dq_close(&exp(&phi, &beta), &d, 1e-11));
        }

        #[test]
        fn g_matrix_and_inverse(a in prop::array::uniform4(-1.0..1.0f64), w in prop::array::uniform3(-3.0..3.0f64)) {
            let q = from_wxyz(&a);
            prop_assume!(q.w.abs() > 0.05);
            let w = Vector3::from(w);
            prop_assert!((g_matrix(&q) * w - (q * pure(&w)).imag()).norm() < 1e-12);
            prop_assert!((g_matrix_inverse(&q) * g_matrix(&q) - Matrix3::identity()).norm() < 1e-9);
        }
    }

    #[test]
    fn cross_product_matches_its_definition() {
        let p = Quaternion::new(0.5, 1.0, -2.0, 0.3);
        let q = Quaternion::new(-1.5, 0.2, 0.7, 1.1);
        // Eq. (3) is (4) without its scalar part.
        let full = p * q;
        assert_relative_eq!(cross(&p, &q), Quaternion::from_parts(0.0, full.imag()), epsilon = 1e-15);
        let s = swap(&DualQuaternion::from_real_and_dual(p, q));
        assert_eq!((s.real, s.dual), (q, p));
    }

    #[test]
    fn exp_of_constant_twist_is_the_screw_motion() {
        // Body twist: yaw rate w, forward speed u. World path: a circle of radius u/w.
        let (w, u, t) = (0.7, 2.0, 1.9);
        let step = exp(&(Vector3::z() * (0.5 * w * t)), &(Vector3::x() * (0.5 * u * t)));
        let p = position(&step);
        let r = u / w;
        assert_relative_eq!(p, Vector3::new(r * (w * t).sin(), r * (1.0 - (w * t).cos()), 0.0), epsilon = 1e-13);
        assert_relative_eq!(attitude(&step).angle(), w * t, epsilon = 1e-13);
        // Small-angle branch agrees with the general one across the switch.
        let (a, b) = (Vector3::new(3e-5, -4e-5, 2e-5), Vector3::new(0.3, 0.1, -0.2));
        let small = exp(&a, &b);
        let big = exp(&(a * 10.0), &b);
        assert!(is_unit(&small, 1e-14) && is_unit(&big, 1e-14));
        let (pa, pb) = log(&small);
        assert_relative_eq!(pa, a, epsilon = 1e-15);
        assert_relative_eq!(pb, b, epsilon = 1e-12);
    }

    #[test]
    fn kinematics_matches_world_velocity() {
        let q = UnitQuaternion::from_euler_angles(0.4, -0.3, 1.2);
        let p = Vector3::new(0.5, -1.0, 2.0);
        let (omega, v) = (Vector3::new(0.3, -0.2, 0.9), Vector3::new(1.0, 0.5, -0.4));
        let d = from_pose(&p, &q);
        let dd = kinematics(&d, &omega, &v);
        // d/dt of p = 2 vec(q_d q_r*) must be R v; d/dt q_r must be ½ q_r ω.
        let pdot = (dd.dual * d.real.conjugate() + d.dual * dd.real.conjugate()).imag() * 2.0;
        assert_relative_eq!(pdot, q * v, epsilon = 1e-14);
        assert_relative_eq!(dd.real, q.quaternion() * pure(&omega) * 0.5, epsilon = 1e-15);
    }
}
