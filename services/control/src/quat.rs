//! Quaternion relations of Section II (eqs 1–5) and a branch-safe rotation-to-quaternion.
//! Hamilton convention, `q = (q0, q_v)`, R(q) rotates body to world.

use nalgebra::{Matrix3, Matrix4x3, Quaternion, UnitQuaternion, Vector3};

/// `[v×]`, the skew-symmetric matrix with `[v×] w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Ξ(q) of eq 3: `q̇ = ½ Ξ(q) ω` with ω in the body frame.
pub fn xi(q: &Quaternion<f64>) -> Matrix4x3<f64> {
    let qv = q.imag();
    let lower = Matrix3::identity() * q.w + skew(&qv);
    Matrix4x3::new(
        -qv.x,
        -qv.y,
        -qv.z, //
        lower[(0, 0)],
        lower[(0, 1)],
        lower[(0, 2)],
        lower[(1, 0)],
        lower[(1, 1)],
        lower[(1, 2)],
        lower[(2, 0)],
        lower[(2, 1)],
        lower[(2, 2)],
    )
}

/// R(q) of eq 4: `(q0² − q_vᵀq_v) I + 2 q_v q_vᵀ + 2 q0 [q_v×]`.
pub fn rotation(q: &Quaternion<f64>) -> Matrix3<f64> {
    let qv = q.imag();
    Matrix3::identity() * (q.w * q.w - qv.dot(&qv))
        + 2.0 * qv * qv.transpose()
        + 2.0 * q.w * skew(&qv)
}

/// The attitude error of eq 5, `q̃ = q_d* ⊗ q`, flipped into the hemisphere `q̃0 ≥ 0`
/// (docs/paper-notes.md (j)) so that the law never unwinds the long way round.
pub fn error(q_d: &UnitQuaternion<f64>, q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let e = q_d.conjugate() * q;
    if e.w < 0.0 {
        UnitQuaternion::new_unchecked(-e.into_inner())
    } else {
        e
    }
}

/// T(q̃) of eq 32: `½ (q̃0 I + [q̃_v×])`, so that `q̃̇_v = T(q̃) ω` for a constant q_d.
pub fn t_matrix(q: &Quaternion<f64>) -> Matrix3<f64> {
    0.5 * (Matrix3::identity() * q.w + skew(&q.imag()))
}

/// The attitude error as the baselines linearise it: θ = 2 q̃_v (≈ the rotation vector), the
/// body-rate error ω_e = ω − q̃⁻¹ ω_d (q̃ maps body to desired axes, so its inverse brings ω_d
/// into the body frame), and the exact kinematics θ̇ = 2 T(q̃) ω_e.
#[derive(Debug, Clone, Copy)]
pub struct AngleError {
    pub q: UnitQuaternion<f64>,
    pub theta: Vector3<f64>,
    pub rate: Vector3<f64>,
    pub theta_dot: Vector3<f64>,
}

pub fn angle_error(
    q_d: &UnitQuaternion<f64>,
    q: &UnitQuaternion<f64>,
    omega: &Vector3<f64>,
    omega_d: &Vector3<f64>,
) -> AngleError {
    let q_err = error(q_d, q);
    let rate = omega - q_err.inverse() * omega_d;
    AngleError {
        q: q_err,
        theta: 2.0 * q_err.imag(),
        rate,
        theta_dot: 2.0 * t_matrix(q_err.quaternion()) * rate,
    }
}

/// Which branch of Shepperd's method converts a rotation matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShepperdBranch {
    Trace,
    X,
    Y,
    Z,
}

/// Shepperd's method: picks the largest of `tr R, R11, R22, R33` so that the square root is
/// never taken of a small number. Returns the quaternion with the sign its branch gives
/// (the scalar part may be negative on the X, Y, Z branches) and the branch used.
pub fn from_rotation_shepperd(r: &Matrix3<f64>) -> (UnitQuaternion<f64>, ShepperdBranch) {
    let tr = r.trace();
    let (d0, d1, d2) = (r[(0, 0)], r[(1, 1)], r[(2, 2)]);
    let (q, branch) = if tr >= d0 && tr >= d1 && tr >= d2 {
        let s = 2.0 * (1.0 + tr).sqrt();
        (
            Quaternion::new(
                0.25 * s,
                (r[(2, 1)] - r[(1, 2)]) / s,
                (r[(0, 2)] - r[(2, 0)]) / s,
                (r[(1, 0)] - r[(0, 1)]) / s,
            ),
            ShepperdBranch::Trace,
        )
    } else if d0 >= d1 && d0 >= d2 {
        let s = 2.0 * (1.0 + d0 - d1 - d2).sqrt();
        (
            Quaternion::new(
                (r[(2, 1)] - r[(1, 2)]) / s,
                0.25 * s,
                (r[(0, 1)] + r[(1, 0)]) / s,
                (r[(0, 2)] + r[(2, 0)]) / s,
            ),
            ShepperdBranch::X,
        )
    } else if d1 >= d2 {
        let s = 2.0 * (1.0 - d0 + d1 - d2).sqrt();
        (
            Quaternion::new(
                (r[(0, 2)] - r[(2, 0)]) / s,
                (r[(0, 1)] + r[(1, 0)]) / s,
                0.25 * s,
                (r[(1, 2)] + r[(2, 1)]) / s,
            ),
            ShepperdBranch::Y,
        )
    } else {
        let s = 2.0 * (1.0 - d0 - d1 + d2).sqrt();
        (
            Quaternion::new(
                (r[(1, 0)] - r[(0, 1)]) / s,
                (r[(0, 2)] + r[(2, 0)]) / s,
                (r[(1, 2)] + r[(2, 1)]) / s,
                0.25 * s,
            ),
            ShepperdBranch::Z,
        )
    };
    (UnitQuaternion::from_quaternion(q), branch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn any_quat() -> impl Strategy<Value = UnitQuaternion<f64>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("non-degenerate", |(w, x, y, z)| {
                w * w + x * x + y * y + z * z > 1e-3
            })
            .prop_map(|(w, x, y, z)| UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)))
    }

    proptest! {
        /// Eq 4 is the rotation nalgebra applies, and it is orthonormal with det 1.
        #[test]
        fn eq4_is_a_rotation(q in any_quat()) {
            let r = rotation(q.quaternion());
            prop_assert!((r - q.to_rotation_matrix().into_inner()).norm() < 1e-12);
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        }

        /// Eq 3: ½ Ξ(q) ω is the derivative of q under body rate ω (finite difference of exp map).
        #[test]
        fn eq3_matches_body_rate_kinematics(q in any_quat(), wx in -5.0..5.0f64, wy in -5.0..5.0f64, wz in -5.0..5.0f64) {
            let w = Vector3::new(wx, wy, wz);
            let h = 1e-6;
            let q_next = q * UnitQuaternion::from_scaled_axis(w * h);
            let fd = (q_next.into_inner() - q.into_inner()) / h;
            let analytic = 0.5 * xi(q.quaternion()) * w;
            let fd = nalgebra::Vector4::new(fd.w, fd.i, fd.j, fd.k);
            prop_assert!((fd - analytic).norm() < 1e-4 * (1.0 + w.norm_squared()));
            // Ξ(q)ᵀ q = 0: the kinematics keep |q| = 1.
            let qv = nalgebra::Vector4::new(q.w, q.i, q.j, q.k);
            prop_assert!((xi(q.quaternion()).transpose() * qv).norm() < 1e-12);
        }

        /// Eq 5: q̃ = q_d* ⊗ q is the identity exactly when q = ±q_d, lies in q̃0 ≥ 0,
        /// and R(q̃) = R(q_d)ᵀ R(q).
        #[test]
        fn eq5_error_quaternion(q in any_quat(), qd in any_quat()) {
            let e = error(&qd, &q);
            prop_assert!(e.w >= 0.0);
            let re = rotation(e.quaternion());
            let expect = rotation(qd.quaternion()).transpose() * rotation(q.quaternion());
            prop_assert!((re - expect).norm() < 1e-12);
            let flipped = UnitQuaternion::new_unchecked(-q.into_inner());
            prop_assert!((error(&q, &flipped).into_inner() - Quaternion::identity()).norm() < 1e-12);
        }

        /// Shepperd recovers ±q for any rotation, whichever branch it takes.
        #[test]
        fn shepperd_round_trip(q in any_quat()) {
            let (back, _) = from_rotation_shepperd(&rotation(q.quaternion()));
            let d = (back.into_inner() - q.into_inner()).norm().min((back.into_inner() + q.into_inner()).norm());
            prop_assert!(d < 1e-12, "d = {d}");
        }
    }

    /// Every branch of Shepperd's method, including the 180° rotations where the
    /// trace formula alone divides by zero.
    #[test]
    fn shepperd_every_branch() {
        use std::f64::consts::PI;
        let cases = [
            (
                UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
                ShepperdBranch::Trace,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
                ShepperdBranch::X,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI),
                ShepperdBranch::Y,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI),
                ShepperdBranch::Z,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 2.9),
                ShepperdBranch::X,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -2.9),
                ShepperdBranch::Y,
            ),
            (
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 3.1),
                ShepperdBranch::Z,
            ),
        ];
        for (q, want) in cases {
            let (back, branch) = from_rotation_shepperd(&rotation(q.quaternion()));
            assert_eq!(branch, want, "{q:?}");
            assert!(back.angle_to(&q) < 1e-9, "{q:?} -> {back:?}");
        }
    }
}
