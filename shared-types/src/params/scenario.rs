use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// The evaluation scenario of Section V, with the readings of docs/paper-notes.md (m, n).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Length of the run, s. docs/paper-notes.md (n): 30 s hover plus one 80 s lap.
    pub duration_s: f64,
    /// Physics step of the plant, s (1 kHz).
    pub dt_s: f64,
    /// Rate of the position controller, Hz; must divide 1/dt_s.
    pub position_rate_hz: f64,
    /// Rate of the attitude controller, Hz; must divide 1/dt_s.
    pub attitude_rate_hz: f64,
    /// Initial position p0, m (Section V).
    pub initial_position_m: [f64; 3],
    /// Initial attitude as ZYX Euler angles (roll, pitch, yaw), degrees (Section V).
    pub initial_euler_deg: [f64; 3],
    /// When the controllers' model turns wrong, and how (docs/paper-notes.md (m)).
    pub model_error: ModelError,
    /// Start of the second RMS window, s (docs/paper-notes.md (n)).
    pub rms_window_start_s: f64,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            duration_s: 110.0,
            dt_s: 0.001,
            position_rate_hz: 1000.0,
            attitude_rate_hz: 1000.0,
            initial_position_m: [1.0, -1.0, 2.0],
            initial_euler_deg: [2.0, -2.0, -15.0],
            model_error: ModelError::default(),
            rms_window_start_s: 15.0,
        }
    }
}

/// From `at_s` on, the controllers use `mass_factor · m` and `inertia_factor · J`;
/// the plant keeps the true values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelError {
    pub at_s: f64,
    /// m̂ / m after `at_s`. docs/paper-notes.md (m): 0.8.
    pub mass_factor: f64,
    /// Ĵ / J after `at_s`. docs/paper-notes.md (m): 1.2.
    pub inertia_factor: f64,
}

impl Default for ModelError {
    fn default() -> Self {
        Self {
            at_s: 15.0,
            mass_factor: 0.8,
            inertia_factor: 1.2,
        }
    }
}

impl Scenario {
    /// Number of physics steps in the run.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.dt_s).round() as u64
    }
    /// Physics steps between two updates of a node running at `rate_hz`.
    pub fn ticks_per_update(&self, rate_hz: f64) -> u64 {
        (1.0 / (rate_hz * self.dt_s)).round().max(1.0) as u64
    }
}

impl Validate for Scenario {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::positive(path, "duration_s", self.duration_s)?;
        check::positive(path, "dt_s", self.dt_s)?;
        check::in_range(path, "dt_s", self.dt_s, 1e-6, 0.1)?;
        check::rate_dividing(path, "position_rate_hz", self.position_rate_hz, self.dt_s)?;
        check::rate_dividing(path, "attitude_rate_hz", self.attitude_rate_hz, self.dt_s)?;
        check::all_finite(path, "initial_position_m", &self.initial_position_m)?;
        check::all_finite(path, "initial_euler_deg", &self.initial_euler_deg)?;
        let mp = format!("{path}.model_error");
        check::non_negative(&mp, "at_s", self.model_error.at_s)?;
        // A model off by more than ten times either way is a typo, not a robustness study.
        check::in_range(&mp, "mass_factor", self.model_error.mass_factor, 0.1, 10.0)?;
        check::in_range(
            &mp,
            "inertia_factor",
            self.model_error.inertia_factor,
            0.1,
            10.0,
        )?;
        check::non_negative(path, "rms_window_start_s", self.rms_window_start_s)
    }
}
