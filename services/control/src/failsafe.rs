//! The attitude controller's failsafe law, for when setpoints stop: level at the current
//! heading and hold a gentle descent with a vertical-speed loop on the believed mass.

use skyloop_types::convert::{arr4, euler_zyx, quat, quat_from_euler_zyx};
use skyloop_types::{AttitudeSetpoint, Failsafe, VehicleState, flags};

use crate::Model;

/// The setpoint the failsafe flies from `state`, flagged FAILSAFE.
pub fn failsafe_setpoint(state: &VehicleState, model: &Model, fs: &Failsafe) -> AttitudeSetpoint {
    let yaw = euler_zyx(&quat(state.q))[2];
    let accel = model.gravity + fs.vertical_speed_gain * (-fs.descent_rate_mps - state.v[2]);
    let mut h = state.header;
    h.flags |= flags::FAILSAFE;
    AttitudeSetpoint {
        header: h,
        q_d: arr4(&quat_from_euler_zyx(0.0, 0.0, yaw)),
        thrust: model.mass * accel.max(0.0),
        omega_d: [0.0; 3],
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;

    #[test]
    fn failsafe_levels_and_descends() {
        let model = Model {
            mass: 0.65,
            inertia: Vector3::new(0.0075, 0.0075, 0.013),
            gravity: 9.81,
        };
        let fs = Failsafe::default();
        let mut s = VehicleState {
            q: arr4(&quat_from_euler_zyx(0.3, -0.2, 1.0)),
            ..Default::default()
        };
        s.v[2] = -fs.descent_rate_mps;
        let sp = failsafe_setpoint(&s, &model, &fs);
        let e = euler_zyx(&quat(sp.q_d));
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-12 && (e[2] - 1.0).abs() < 1e-12);
        assert!(
            (sp.thrust - model.mass * model.gravity).abs() < 1e-12,
            "at the descent rate it holds the weight"
        );
        s.v[2] = 0.0;
        assert!(
            failsafe_setpoint(&s, &model, &fs).thrust < model.mass * model.gravity,
            "from hover it starts down"
        );
        assert!(sp.header.flags & flags::FAILSAFE != 0);
    }
}
