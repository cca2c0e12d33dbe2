//! The one place where sample arrays become nalgebra types and back.
//! Quaternions are stored `[w, x, y, z]` (Hamilton, body to world).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

pub fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

pub fn arr3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// `[w, x, y, z]` to a unit quaternion (renormalised, so a slightly drifted sample is accepted).
pub fn quat(a: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(a[0], a[1], a[2], a[3]))
}

pub fn arr4(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Attitude from ZYX Euler angles (roll φ, pitch θ, yaw ψ), radians: R = Rz(ψ) Ry(θ) Rx(φ).
pub fn quat_from_euler_zyx(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// ZYX Euler angles (roll, pitch, yaw) of an attitude, radians.
pub fn euler_zyx(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (r, p, y) = q.euler_angles();
    [r, p, y]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn storage_order_is_w_first() {
        let q = quat_from_euler_zyx(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let a = arr4(&q);
        assert!((a[0] - a[3]).abs() < 1e-12 && a[0] > 0.7);
        assert!((quat(a).angle_to(&q)).abs() < 1e-12);
        let e = euler_zyx(&quat_from_euler_zyx(0.1, -0.2, 0.3));
        assert!(
            (e[0] - 0.1).abs() < 1e-12 && (e[1] + 0.2).abs() < 1e-12 && (e[2] - 0.3).abs() < 1e-12
        );
    }
}
