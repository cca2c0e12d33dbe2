use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// The vehicle the plant simulates. Mass, arm and inertia: Table I. Drag: docs/paper-notes.md (l).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vehicle {
    /// Mass m, kg. Table I: 650 g.
    pub mass_kg: f64,
    /// Arm length d (rotor to centre), m. Table I: 20 cm.
    pub arm_m: f64,
    /// Principal inertia diag(J_φ, J_θ, J_ψ), kg·m². Table I: 0.0075, 0.0075, 0.013.
    pub inertia_kgm2: [f64; 3],
    /// Gravity g, m/s².
    pub gravity_mps2: f64,
    /// Translational drag K_dT (diagonal), N·s/m, acting on the air-relative velocity.
    /// Not given by the paper; docs/paper-notes.md (l): diag(0.25, 0.25, 0.5).
    pub drag_translational: [f64; 3],
    /// Rotational drag K_dR (diagonal), N·m·s; the torque is `-l K_dR ω`. docs/paper-notes.md (l): 0.01.
    pub drag_rotational: [f64; 3],
    /// The radius l in `-l K_dR ω`, m. docs/paper-notes.md (l): l = d = 0.2 m.
    pub drag_radius_m: f64,
    /// Height of the aerodynamic centre of pressure above the centre of mass, m. The air-relative
    /// drag acting there is the wind torque disturbance d_R. 0 removes it.
    pub center_of_pressure_m: f64,
    /// Half extents of the collision box (x, y, z), m; the ground contact uses it.
    pub collision_half_extents_m: [f64; 3],
    /// Optional rotor layer; off by default to match the paper (docs/paper-notes.md (k)).
    pub rotors: Rotors,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self {
            mass_kg: 0.65,
            arm_m: 0.2,
            inertia_kgm2: [0.0075, 0.0075, 0.013],
            gravity_mps2: 9.81,
            drag_translational: [0.25, 0.25, 0.5],
            drag_rotational: [0.01, 0.01, 0.01],
            drag_radius_m: 0.2,
            center_of_pressure_m: 0.02,
            collision_half_extents_m: [0.2, 0.2, 0.05],
            rotors: Rotors::default(),
        }
    }
}

/// Rotor fidelity profile: mixer to four rotors in an X at arm d, first-order motor lag,
/// thrust limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rotors {
    /// Apply thrust and torque through four rotors instead of directly.
    pub enabled: bool,
    /// Motor time constant, s.
    pub time_constant_s: f64,
    /// Least thrust of one rotor, N.
    pub thrust_min_n: f64,
    /// Greatest thrust of one rotor, N (4 × 4 N ≈ 2.5 × the weight of 0.65 kg).
    pub thrust_max_n: f64,
    /// Reaction torque per newton of thrust (k_M / k_F), m.
    pub yaw_moment_per_thrust_m: f64,
}

impl Default for Rotors {
    fn default() -> Self {
        Self {
            enabled: false,
            time_constant_s: 0.02,
            thrust_min_n: 0.0,
            thrust_max_n: 4.0,
            yaw_moment_per_thrust_m: 0.016,
        }
    }
}

impl Validate for Vehicle {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::positive(path, "mass_kg", self.mass_kg)?;
        check::positive(path, "arm_m", self.arm_m)?;
        check::all_positive(path, "inertia_kgm2", &self.inertia_kgm2)?;
        check::positive(path, "gravity_mps2", self.gravity_mps2)?;
        check::all_non_negative(path, "drag_translational", &self.drag_translational)?;
        check::all_non_negative(path, "drag_rotational", &self.drag_rotational)?;
        check::non_negative(path, "drag_radius_m", self.drag_radius_m)?;
        check::finite(path, "center_of_pressure_m", self.center_of_pressure_m)?;
        check::all_positive(
            path,
            "collision_half_extents_m",
            &self.collision_half_extents_m,
        )?;
        let r = &self.rotors;
        let rp = format!("{path}.rotors");
        check::positive(&rp, "time_constant_s", r.time_constant_s)?;
        check::non_negative(&rp, "thrust_min_n", r.thrust_min_n)?;
        check::positive(&rp, "thrust_max_n", r.thrust_max_n)?;
        if r.thrust_max_n <= r.thrust_min_n {
            return Err(ConfigError::OutOfRange {
                field: format!("{rp}.thrust_max_n"),
                value: format!("{}", r.thrust_max_n),
                limit: format!("> thrust_min_n = {}", r.thrust_min_n),
            });
        }
        check::non_negative(&rp, "yaw_moment_per_thrust_m", r.yaw_moment_per_thrust_m)
    }
}
