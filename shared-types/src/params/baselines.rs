//! Gains of the baseline controllers. Tuned by one rule for all (see README, "Tuning").

use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Cascaded PID: position P → velocity PID with acceleration feed-forward;
/// quaternion attitude P → body-rate PID.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidGains {
    pub position_p: [f64; 3],
    pub velocity_p: [f64; 3],
    pub velocity_i: [f64; 3],
    pub velocity_d: [f64; 3],
    pub attitude_p: [f64; 3],
    pub rate_p: [f64; 3],
    pub rate_i: [f64; 3],
    pub rate_d: [f64; 3],
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            position_p: [1.0; 3],
            velocity_p: [3.0; 3],
            velocity_i: [1.0; 3],
            velocity_d: [0.0; 3],
            attitude_p: [10.0; 3],
            rate_p: [0.3; 3],
            rate_i: [0.0; 3],
            rate_d: [0.0; 3],
        }
    }
}

/// Quaternion integral sliding mode for position and attitude.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QismGains {
    pub position_slope: [f64; 3],
    pub position_integral: [f64; 3],
    pub position_switch: [f64; 3],
    pub position_linear: [f64; 3],
    pub attitude_slope: [f64; 3],
    pub attitude_integral: [f64; 3],
    pub attitude_switch: [f64; 3],
    pub attitude_linear: [f64; 3],
    /// Width of the tanh boundary layer.
    pub boundary_layer: f64,
}

impl Default for QismGains {
    fn default() -> Self {
        Self {
            position_slope: [1.0; 3],
            position_integral: [0.5; 3],
            position_switch: [0.5; 3],
            position_linear: [2.0; 3],
            attitude_slope: [10.0; 3],
            attitude_integral: [1.0; 3],
            attitude_switch: [0.01; 3],
            attitude_linear: [0.2; 3],
            boundary_layer: 0.5,
        }
    }
}

/// Robust adaptive backstepping with adaptive disturbance-bound laws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabcGains {
    pub position_c1: [f64; 3],
    pub position_c2: [f64; 3],
    pub position_adaptation: [f64; 3],
    pub attitude_c1: [f64; 3],
    pub attitude_c2: [f64; 3],
    pub attitude_adaptation: [f64; 3],
    /// σ-modification leakage of the bound estimates.
    pub leakage: f64,
    /// Width of the tanh boundary layer.
    pub boundary_layer: f64,
}

impl Default for RabcGains {
    fn default() -> Self {
        Self {
            position_c1: [1.0; 3],
            position_c2: [2.0; 3],
            position_adaptation: [0.5; 3],
            attitude_c1: [10.0; 3],
            attitude_c2: [20.0; 3],
            attitude_adaptation: [0.01; 3],
            leakage: 0.01,
            boundary_layer: 0.5,
        }
    }
}

/// Geometric SE(3) tracking (Lee, Leok, McClamroch 2010) with an integral term.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometricGains {
    /// k_x, N/m per kg (multiplied by m̂).
    pub kx: [f64; 3],
    /// k_v, N·s/m per kg.
    pub kv: [f64; 3],
    /// k_i, N/(m·s) per kg.
    pub ki: [f64; 3],
    /// k_R, N·m per kg·m² (multiplied by Ĵ).
    pub kr: [f64; 3],
    /// k_Ω, N·m·s per kg·m².
    pub kw: [f64; 3],
}

impl Default for GeometricGains {
    fn default() -> Self {
        Self { kx: [4.0; 3], kv: [3.0; 3], ki: [1.0; 3], kr: [400.0; 3], kw: [40.0; 3] }
    }
}

macro_rules! validate_non_negative_arrays {
    ($ty:ty { $($field:ident),* } $(; $scalar:ident)*) => {
        impl Validate for $ty {
            fn validate(&self, path: &str) -> Result<(), ConfigError> {
                $( check::all_non_negative(path, stringify!($field), &self.$field)?; )*
                $( check::positive(path, stringify!($scalar), self.$scalar)?; )*
                Ok(())
            }
        }
    };
}

validate_non_negative_arrays!(PidGains { position_p, velocity_p, velocity_i, velocity_d, attitude_p, rate_p, rate_i, rate_d });
validate_non_negative_arrays!(QismGains { position_slope, position_integral, position_switch, position_linear, attitude_slope, attitude_integral, attitude_switch, attitude_linear }; boundary_layer);
validate_non_negative_arrays!(RabcGains { position_c1, position_c2, position_adaptation, attitude_c1, attitude_c2, attitude_adaptation }; boundary_layer);
validate_non_negative_arrays!(GeometricGains { kx, kv, ki, kr, kw });
