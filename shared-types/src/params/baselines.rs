//! Gains of the baseline controllers. The one rule that tunes them all lives with the laws
//! (`skyloop_control::tuning`; `docs/tuning.md` has the table and the poles).
//!
//! **The rule.** Per axis, linearise each baseline about hover (position: the double
//! integrator `ë = u − g + Δ`) or about `q̃ = 1` (attitude: `J θ̈ = Γ`, `θ ≈ 2 q̃_v`), with
//! `tanh(s/w) ≈ s/w` and the integral/adaptive states as linear states. Choose its linear
//! gains so that its closed-loop characteristic polynomial equals I&I-BSMC's (Table I):
//! `position_targets` and `attitude_targets`. Where the structure cannot realise that
//! polynomial (only the PID position cascade), take the nearest one it can, by a stated
//! sub-rule. Where the match leaves a discrete choice (RABC's c1, the cascade's zeros), take
//! the zeros nearest I&I-BSMC's (`position_numerators`). Terms with no linear counterpart
//! (switching amplitude, bound adaptation, leakage) take I&I-BSMC's own numbers. The `Default`
//! of every struct is `tuned_pid` & co. applied to Table I, written out as numbers; a test
//! keeps the two equal.

use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Cascaded PID: position P → velocity PID with acceleration feed-forward;
/// quaternion attitude P → body-rate PID. The rate loop's output is an angular acceleration,
/// multiplied by the model inertia Ĵ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidGains {
    /// Position P, 1/s: `v_cmd = v_d − k (p − p_d)`. Tuned: √(ki/kd) = 1.0800.
    pub position_p: [f64; 3],
    /// Velocity P, 1/s. Tuned: kd = 5.7.
    pub velocity_p: [f64; 3],
    /// Velocity I, 1/s². Tuned: √(kd ki) = 6.1556.
    pub velocity_i: [f64; 3],
    /// Velocity D (on the velocity error), dimensionless. Tuned: 0 (it would feed back the
    /// acceleration, which the law does not measure; the rule needs no D).
    pub velocity_d: [f64; 3],
    /// Attitude P, 1/s: `ω_cmd = −k · 2 q̃_v`. Tuned: 8.868, 8.868, 6.945.
    pub attitude_p: [f64; 3],
    /// Rate P, 1/s (per unit inertia). Tuned: 46.25, 46.25, 34.25.
    pub rate_p: [f64; 3],
    /// Rate I, 1/s² (per unit inertia). Tuned: 46.38, 46.38, 34.42.
    pub rate_i: [f64; 3],
    /// Rate D, dimensionless. Tuned: 0.
    pub rate_d: [f64; 3],
    /// Add the gyroscopic torque ω × Ĵω (as I&I's eq 49 does). Default true.
    pub gyroscopic_compensation: bool,
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            position_p: [1.0799610129415247; 3],
            velocity_p: [5.7; 3],
            velocity_i: [6.155777773766692; 3],
            velocity_d: [0.0; 3],
            attitude_p: [8.867522057877274, 8.867522057877274, 6.944555024801943],
            rate_p: [46.25, 46.25, 34.25],
            rate_i: [46.37710482317603, 46.37710482317603, 34.41822116976423],
            rate_d: [0.0; 3],
            gyroscopic_compensation: true,
        }
    }
}

/// Quaternion integral sliding mode for position and attitude. Per loop, the surface is
/// `s = ė + c1 e + c0 ∫e` and the equivalent control enforces the reaching law
/// `ṡ = −Q tanh(s/w) − k s`; the attitude loop uses `e = 2 q̃_v` and acts through Ĵ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QismGains {
    /// c1, 1/s. Tuned: 4.6356.
    pub position_slope: [f64; 3],
    /// c0, 1/s². Tuned: 6.2460.
    pub position_integral: [f64; 3],
    /// Switching amplitude Q, m/s². Tuned: I&I's Q1 = 1.6.
    pub position_switch: [f64; 3],
    /// Linear reaching gain k, 1/s. Tuned: Q2 K'/K = 0.0626.
    pub position_linear: [f64; 3],
    /// Boundary layer w of tanh(s/w), m/s. Tuned: w_T K/K' = 1.5972.
    pub position_boundary_layer: [f64; 3],
    /// c1, 1/s. Tuned: 45.25, 45.25, 33.25.
    pub attitude_slope: [f64; 3],
    /// c0, 1/s². Tuned: 411.25, 411.25, 239.02.
    pub attitude_integral: [f64; 3],
    /// Q, rad/s² (per unit inertia). Tuned: 1.6.
    pub attitude_switch: [f64; 3],
    /// k, 1/s. Tuned: 0.0588.
    pub attitude_linear: [f64; 3],
    /// w, rad/s. Tuned: 1.7.
    pub attitude_boundary_layer: [f64; 3],
}

impl Default for QismGains {
    fn default() -> Self {
        Self {
            position_slope: [4.635641401574412; 3],
            position_integral: [6.246015215016629; 3],
            position_switch: [1.6; 3],
            position_linear: [0.06260932931915227; 3],
            position_boundary_layer: [1.5972060567882476; 3],
            attitude_slope: [45.25, 45.25, 33.25],
            attitude_integral: [411.25, 411.25, 239.01923076923077],
            attitude_switch: [1.6; 3],
            attitude_linear: [0.058823529411764705; 3],
            attitude_boundary_layer: [1.7000000000000002; 3],
        }
    }
}

/// Robust adaptive backstepping. Per loop, `z2 = ė + c1 e` (attitude: `e = 2 q̃_v`) and
/// `u = … − c1 ė − e − c2 z2 − Δ̂ − ρ̂ tanh(z2/w)` with the adaptive estimate `Δ̂̇ = η z2` and
/// the adaptive bound `ρ̂̇ = η_ρ (|z2| − σ ρ̂)` (σ-modification). The attitude loop acts
/// through Ĵ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RabcGains {
    /// c1, 1/s. Tuned: 3.1203.
    pub position_c1: [f64; 3],
    /// c2, 1/s. Tuned: 2.5797.
    pub position_c2: [f64; 3],
    /// η of Δ̂, 1/s². Tuned: 2.1306.
    pub position_adaptation: [f64; 3],
    /// η_ρ of the bound ρ̂, 1/s. Tuned: λ_T = 1.2.
    pub position_bound_adaptation: [f64; 3],
    /// c1, 1/s. Tuned: 12.539, 12.539, 10.422.
    pub attitude_c1: [f64; 3],
    /// c2, 1/s. Tuned: 33.711, 33.711, 23.828.
    pub attitude_c2: [f64; 3],
    /// η of Δ̂ (per unit inertia), 1/s². Tuned: 32.80, 32.80, 22.93.
    pub attitude_adaptation: [f64; 3],
    /// η_ρ, 1/s. Tuned: λ_R = 1.
    pub attitude_bound_adaptation: [f64; 3],
    /// σ, s, for both loops. Tuned: w/Q1 = 0.3125, so that ρ̂ settles at Q1 while |z2| = w.
    pub leakage: [f64; 3],
    /// w of tanh(z2/w) for both loops (m/s, rad/s). Tuned: I&I's 0.5.
    pub boundary_layer: [f64; 3],
}

impl Default for RabcGains {
    fn default() -> Self {
        Self {
            position_c1: [3.120301862672826; 3],
            position_c2: [2.579698137327174; 3],
            position_adaptation: [2.1305630969643996; 3],
            position_bound_adaptation: [1.2; 3],
            attitude_c1: [12.539005374676975, 12.539005374676975, 10.421974198017276],
            attitude_c2: [33.710994625323025, 33.710994625323025, 23.828025801982726],
            attitude_adaptation: [32.79765720736797, 32.79765720736797, 22.934160671276935],
            attitude_bound_adaptation: [1.0; 3],
            leakage: [0.3125; 3],
            boundary_layer: [0.5; 3],
        }
    }
}

/// Geometric SE(3) tracking (Lee, Leok, McClamroch 2010) with integral terms. Gains are per
/// unit mass (multiplied by m̂) and per unit inertia (multiplied by Ĵ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometricGains {
    /// k_x / m, 1/s². Tuned: kp = 11.18.
    pub kx: [f64; 3],
    /// k_v / m, 1/s. Tuned: kd = 5.7.
    pub kv: [f64; 3],
    /// k_i / m, 1/s³. Tuned: ki = 6.648.
    pub ki: [f64; 3],
    /// k_R / J, 1/s². Tuned: 456.5, 456.5, 272.27.
    pub kr: [f64; 3],
    /// k_Ω / J, 1/s. Tuned: 46.25, 46.25, 34.25.
    pub kw: [f64; 3],
    /// k_I / J on ∫e_R, 1/s³. Tuned: 411.25, 411.25, 239.02.
    pub ki_r: [f64; 3],
}

impl Default for GeometricGains {
    fn default() -> Self {
        Self {
            kx: [11.180000000000001; 3],
            kv: [5.7; 3],
            ki: [6.648000000000001; 3],
            kr: [456.5, 456.5, 272.2692307692308],
            kw: [46.25, 46.25, 34.25],
            ki_r: [411.25, 411.25, 239.01923076923077],
        }
    }
}

impl Validate for PidGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("position_p", &self.position_p),
            ("velocity_p", &self.velocity_p),
            ("velocity_i", &self.velocity_i),
            ("velocity_d", &self.velocity_d),
            ("attitude_p", &self.attitude_p),
            ("rate_p", &self.rate_p),
            ("rate_i", &self.rate_i),
            ("rate_d", &self.rate_d),
        ] {
            check::all_non_negative(path, name, v)?;
        }
        Ok(())
    }
}

impl Validate for QismGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("position_slope", &self.position_slope),
            ("position_integral", &self.position_integral),
            ("position_switch", &self.position_switch),
            ("position_linear", &self.position_linear),
            ("attitude_slope", &self.attitude_slope),
            ("attitude_integral", &self.attitude_integral),
            ("attitude_switch", &self.attitude_switch),
            ("attitude_linear", &self.attitude_linear),
        ] {
            check::all_non_negative(path, name, v)?;
        }
        check::all_positive(
            path,
            "position_boundary_layer",
            &self.position_boundary_layer,
        )?;
        check::all_positive(
            path,
            "attitude_boundary_layer",
            &self.attitude_boundary_layer,
        )
    }
}

impl Validate for RabcGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("position_c1", &self.position_c1),
            ("position_c2", &self.position_c2),
            ("position_adaptation", &self.position_adaptation),
            ("position_bound_adaptation", &self.position_bound_adaptation),
            ("attitude_c1", &self.attitude_c1),
            ("attitude_c2", &self.attitude_c2),
            ("attitude_adaptation", &self.attitude_adaptation),
            ("attitude_bound_adaptation", &self.attitude_bound_adaptation),
            ("leakage", &self.leakage),
        ] {
            check::all_non_negative(path, name, v)?;
        }
        check::all_positive(path, "boundary_layer", &self.boundary_layer)
    }
}

impl Validate for GeometricGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("kx", &self.kx),
            ("kv", &self.kv),
            ("ki", &self.ki),
            ("kr", &self.kr),
            ("kw", &self.kw),
            ("ki_r", &self.ki_r),
        ] {
            check::all_non_negative(path, name, v)?;
        }
        Ok(())
    }
}
