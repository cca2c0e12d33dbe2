use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Real-time failsafes: when inputs go stale, what the nodes do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Failsafe {
    /// The attitude controller levels and descends when its newest attitude setpoint was computed
    /// from a state this much older than the state at hand (the plant's time: a paused plant
    /// ages nothing), s.
    pub setpoint_timeout_s: f64,
    /// The plant flags its command stale (STALE_INPUT) when no new actuator command came for this long, s.
    pub command_timeout_s: f64,
    /// Descent rate the attitude controller's failsafe holds, m/s.
    pub descent_rate_mps: f64,
    /// Gain of the failsafe's vertical-speed loop, 1/s.
    pub vertical_speed_gain: f64,
}

impl Default for Failsafe {
    fn default() -> Self {
        Self {
            setpoint_timeout_s: 0.05,
            command_timeout_s: 0.02,
            descent_rate_mps: 0.5,
            vertical_speed_gain: 2.0,
        }
    }
}

impl Validate for Failsafe {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::positive(path, "setpoint_timeout_s", self.setpoint_timeout_s)?;
        check::positive(path, "command_timeout_s", self.command_timeout_s)?;
        check::non_negative(path, "descent_rate_mps", self.descent_rate_mps)?;
        check::positive(path, "vertical_speed_gain", self.vertical_speed_gain)
    }
}
