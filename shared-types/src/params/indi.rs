use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Incremental nonlinear dynamic inversion (Smeur, Chu & de Croon 2016, cascaded for position as
/// in Smeur, de Croon & Chu 2018), with the reference's acceleration fed forward (differential
/// flatness, Tal & Karaman 2018). Each loop asks for an acceleration and corrects the last
/// command by the difference between that and the acceleration it measures; both measurements
/// and the commands they are compared with pass through the same low-pass filter.
/// Gains: `docs/tuning.md`, "INDI".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IndiGains {
    /// Position: `ν = ẍ_d + kp e + kd ė`, so that `ë + kd ė + kp e = 0`, 1/s². The tuning rule's
    /// target with its slow (integral) root taken out: the increment is the integral action.
    pub position_kp: [f64; 3],
    /// Position, 1/s.
    pub position_kd: [f64; 3],
    /// Attitude: `ν_ω = −kp θ − kd ω_e` with θ = 2 q̃_v, per unit inertia, 1/s².
    pub attitude_kp: [f64; 3],
    /// Attitude, 1/s.
    pub attitude_kd: [f64; 3],
    /// Cut-off of the second-order Butterworth filter on the measured linear and angular
    /// accelerations and on the commands compared with them, Hz.
    pub filter_cutoff_hz: f64,
    /// Time constant of the motors as the law models them (0: thrust and torque act at once, as
    /// without the rotor profile), s.
    pub actuator_time_constant_s: f64,
}

impl Default for IndiGains {
    fn default() -> Self {
        Self {
            position_kp: [6.24601521501663; 3],
            position_kd: [4.635641401574412; 3],
            attitude_kp: [411.25, 411.25, 239.01923076923077],
            attitude_kd: [45.25, 45.25, 33.25],
            filter_cutoff_hz: 40.0,
            actuator_time_constant_s: 0.0,
        }
    }
}

impl Validate for IndiGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("position_kp", &self.position_kp),
            ("position_kd", &self.position_kd),
            ("attitude_kp", &self.attitude_kp),
            ("attitude_kd", &self.attitude_kd),
        ] {
            check::all_positive(path, name, v)?;
        }
        check::in_range(path, "filter_cutoff_hz", self.filter_cutoff_hz, 0.1, 400.0)?;
        check::non_negative(
            path,
            "actuator_time_constant_s",
            self.actuator_time_constant_s,
        )
    }
}
