//! skyloop's frames and MAVLink's.
//!
//! skyloop flies in a world frame with z up, read as ENU (x east, y north) wherever a map or an
//! autopilot is involved, and a body frame FLU (x forward, y left, z up). MAVLink, PX4 and
//! ArduPilot use NED (x north, y east, z down) and FRD (x forward, y right, z down). Both changes
//! of frame are half-turns, so each conversion is its own inverse; the attitude changes at both
//! ends, world and body.

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};

use nalgebra::{Quaternion, UnitQuaternion};
use skyloop_types::convert::{arr4, euler_zyx, quat};

/// A world vector (position, velocity, acceleration), ENU ↔ NED.
pub fn world(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// A body vector (angular rate, force, torque), FLU ↔ FRD.
pub fn body(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// The half-turn about (1, 1, 0)/√2 that takes ENU coordinates to NED.
fn ned_from_enu() -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(0.0, FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0))
}

/// The half-turn about x that takes FRD coordinates to FLU.
fn flu_from_frd() -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0))
}

/// An attitude `[w, x, y, z]`, body FLU → world ENU to body FRD → world NED, or back (the same
/// map: both half-turns are their own inverses). The result has `w ≥ 0`.
pub fn attitude(q: [f64; 4]) -> [f64; 4] {
    let q = ned_from_enu() * quat(q) * flu_from_frd();
    let q = if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    };
    arr4(&q)
}

/// Roll, pitch and yaw (ZYX Euler angles, rad) of an attitude body FLU → world ENU, as MAVLink
/// reports them: FRD in NED, yaw from north towards east.
pub fn euler_ned(q_enu_flu: [f64; 4]) -> [f64; 3] {
    euler_zyx(&quat(attitude(q_enu_flu)))
}

/// A heading, ENU (from east towards north) ↔ NED (from north towards east), in (−π, π].
pub fn yaw(yaw: f64) -> f64 {
    let y = (FRAC_PI_2 - yaw).rem_euclid(2.0 * PI);
    if y > PI { y - 2.0 * PI } else { y }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;
    use skyloop_types::convert::{arr3, quat_from_euler_zyx, vec3};

    const EPS: f64 = 1e-12;

    fn close(a: &[f64], b: &[f64], what: &str) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-9, "{what}: {a:?} against {b:?}");
        }
    }

    /// Whether two angles are the same direction.
    fn same_angle(a: f64, b: f64) -> bool {
        let d = (a - b).rem_euclid(2.0 * PI);
        d.min(2.0 * PI - d) < 1e-9
    }

    fn any_attitude() -> impl Strategy<Value = [f64; 4]> {
        (-PI..PI, -1.5..1.5f64, -PI..PI).prop_map(|(r, p, y)| arr4(&quat_from_euler_zyx(r, p, y)))
    }

    fn any_vector() -> impl Strategy<Value = [f64; 3]> {
        [-1e3..1e3f64, -1e3..1e3f64, -1e3..1e3f64]
    }

    proptest! {
        #[test]
        fn every_conversion_is_its_own_inverse(q in any_attitude(), v in any_vector(), h in -PI..PI) {
            prop_assert_eq!(world(world(v)), v);
            prop_assert_eq!(body(body(v)), v);
            prop_assert!(quat(attitude(attitude(q))).angle_to(&quat(q)) < EPS);
            prop_assert!(same_angle(yaw(yaw(h)), h));
        }

        /// The defining property: a body vector rotated into the world and then converted is the
        /// converted body vector rotated by the converted attitude.
        #[test]
        fn the_attitude_maps_converted_body_vectors_to_converted_world_vectors(
            q in any_attitude(), b in any_vector()
        ) {
            let in_enu: Vector3<f64> = quat(q) * vec3(b);
            let in_ned: Vector3<f64> = quat(attitude(q)) * vec3(body(b));
            let want = world(arr3(&in_enu));
            for i in 0..3 {
                prop_assert!((in_ned[i] - want[i]).abs() < 1e-9 * (1.0 + want[i].abs()));
            }
        }

        /// MAVLink's yaw is the heading of the converted attitude.
        #[test]
        fn a_heading_converts_like_the_attitude_it_belongs_to(h in -PI..PI) {
            let [_, _, y] = euler_ned(arr4(&quat_from_euler_zyx(0.0, 0.0, h)));
            prop_assert!(same_angle(y, yaw(h)), "{} against {}", y, yaw(h));
        }
    }

    #[test]
    fn known_attitudes_read_as_an_autopilot_reads_them() {
        let deg = PI / 180.0;
        let level_east = arr4(&UnitQuaternion::identity());
        close(
            &euler_ned(level_east),
            &[0.0, 0.0, 90.0 * deg],
            "level, nose east",
        );
        let level_north = arr4(&quat_from_euler_zyx(0.0, 0.0, 90.0 * deg));
        close(
            &euler_ned(level_north),
            &[0.0, 0.0, 0.0],
            "level, nose north",
        );
        // FLU: a positive turn about y (left) lowers the nose; FRD: about y (right) raises it.
        let nose_up = arr4(&quat_from_euler_zyx(0.0, -10.0 * deg, 90.0 * deg));
        close(
            &euler_ned(nose_up),
            &[0.0, 10.0 * deg, 0.0],
            "nose 10° up, north",
        );
        // Both: a positive turn about x (forward) lowers the right wing.
        let right_down = arr4(&quat_from_euler_zyx(10.0 * deg, 0.0, 90.0 * deg));
        close(
            &euler_ned(right_down),
            &[10.0 * deg, 0.0, 0.0],
            "right wing 10° down",
        );
        close(
            &world([1.0, 2.0, 3.0]),
            &[2.0, 1.0, -3.0],
            "3 m up, 1 m east, 2 m north",
        );
        close(&body([0.1, 0.2, 0.3]), &[0.1, -0.2, -0.3], "rates");
        assert!((yaw(0.0) - FRAC_PI_2).abs() < EPS && yaw(FRAC_PI_2).abs() < EPS);
        assert!(
            (yaw(-FRAC_PI_2) - PI).abs() < EPS,
            "nose south is ±π, reported as +π"
        );
    }
}
