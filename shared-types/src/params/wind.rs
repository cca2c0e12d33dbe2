use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Mean wind plus MIL-F-8785C low-altitude Dryden turbulence (docs/paper-notes.md (p)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindParams {
    /// Wind and turbulence on at all.
    pub enabled: bool,
    /// Time the wind switches on, s (Section V: 15 s).
    pub on_at_s: f64,
    /// Mean wind, world frame, m/s. docs/paper-notes.md (p): 2 m/s along +x.
    pub mean_mps: [f64; 3],
    /// Wind speed at 20 ft, knots: 15 light, 30 moderate, 45 severe. 0 turns turbulence off.
    pub w20_kt: f64,
    /// Floor of the airspeed V used in the frozen-turbulence hypothesis, m/s (V → 0 is singular).
    pub airspeed_floor_mps: f64,
    /// Floor of the altitude used for the scale lengths, ft (JSBSim clamps at 10 ft).
    pub altitude_floor_ft: f64,
}

impl Default for WindParams {
    fn default() -> Self {
        Self {
            enabled: true,
            on_at_s: 15.0,
            mean_mps: [2.0, 0.0, 0.0],
            w20_kt: 15.0,
            airspeed_floor_mps: 1.0,
            altitude_floor_ft: 10.0,
        }
    }
}

/// Named turbulence intensities of MIL-F-8785C, as W20 in knots.
pub const W20_LIGHT_KT: f64 = 15.0;
pub const W20_MODERATE_KT: f64 = 30.0;
pub const W20_SEVERE_KT: f64 = 45.0;

impl Validate for WindParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::non_negative(path, "on_at_s", self.on_at_s)?;
        check::all_finite(path, "mean_mps", &self.mean_mps)?;
        check::in_range(path, "w20_kt", self.w20_kt, 0.0, 100.0)?;
        check::positive(path, "airspeed_floor_mps", self.airspeed_floor_mps)?;
        check::in_range(
            path,
            "altitude_floor_ft",
            self.altitude_floor_ft,
            1.0,
            1000.0,
        )
    }
}
