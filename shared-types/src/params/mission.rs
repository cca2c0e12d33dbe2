use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Which reference the mission flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trajectory {
    /// Hold `hover_position_m`.
    Hover,
    /// The paper's periodic 3D square (Section V).
    Square,
    /// A horizontal circle about `center_m`.
    Circle,
    /// A horizontal figure-eight (lemniscate of Gerono) about `center_m`.
    FigureEight,
}

impl Trajectory {
    pub const ALL: [Trajectory; 4] = [
        Trajectory::Hover,
        Trajectory::Square,
        Trajectory::Circle,
        Trajectory::FigureEight,
    ];

    /// The name used in TOML and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Trajectory::Hover => "hover",
            Trajectory::Square => "square",
            Trajectory::Circle => "circle",
            Trajectory::FigureEight => "figure-eight",
        }
    }

    /// The number that stands for it in a [`crate::GuidanceCommand`].
    pub fn code(self) -> u32 {
        Self::ALL.iter().position(|t| *t == self).expect("listed") as u32
    }

    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }
}

impl std::str::FromStr for Trajectory {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown trajectory `{s}`: expected one of {}",
                    Self::ALL.map(Trajectory::name).join(", ")
                )
            })
    }
}

/// The reference trajectory. Before `start_s` every trajectory hovers at `hover_position_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionParams {
    pub trajectory: Trajectory,
    /// Hover point before the trajectory starts, m. Section V: p_d = (1, -1, 2).
    pub hover_position_m: [f64; 3],
    /// Start of the trajectory, s. Section V: 30 s.
    pub start_s: f64,
    /// Desired heading ψ_d, rad (docs/paper-notes.md (j): 0).
    pub yaw_rad: f64,
    /// Square: duration of one edge, s (Section V: 20 s, so one lap is 80 s).
    pub leg_s: f64,
    /// Square: the vertices C1..C4; the lap closes back to C1.
    pub vertices_m: [[f64; 3]; 4],
    /// Circle and figure-eight: centre, m.
    pub center_m: [f64; 3],
    /// Circle and figure-eight: radius (half width), m.
    pub radius_m: f64,
    /// Circle and figure-eight: period of one lap, s.
    pub period_s: f64,
    /// What the reference may ask of the vehicle; a mission beyond them is refused before it
    /// flies (`skyloop_mission::feasibility`).
    pub limits: MissionLimits,
    /// Start disarmed and landed at `hover_position_m`, holding there until a station arms the
    /// vehicle and takes off (as an autopilot waits on the ground), instead of flying the
    /// trajectory armed from the first tick (the paper's flights). Put `hover_position_m` and
    /// `scenario.initial_position_m` on the ground for it.
    pub start_landed: bool,
}

/// The feasibility limits of a mission. The reference alone sets the demand (no drag, no
/// wind), so it is a lower bound of what the vehicle must give: the limits leave the margin
/// the controller needs to reject disturbances. Thrust is checked against the rotors'
/// capacity, 4 × `vehicle.rotors.thrust_max_n`, whether or not the rotor layer is on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionLimits {
    /// Largest speed, m/s.
    pub max_speed_mps: f64,
    /// Largest acceleration, m/s² (2 g: a racing quadrotor's, far beyond the paper's 0.065).
    pub max_accel_mps2: f64,
    /// Largest tilt of the thrust the reference asks for from the vertical, degrees.
    pub max_tilt_deg: f64,
}

impl Default for MissionLimits {
    fn default() -> Self {
        Self {
            max_speed_mps: 20.0,
            max_accel_mps2: 19.6,
            max_tilt_deg: 60.0,
        }
    }
}

impl Validate for MissionLimits {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::positive(path, "max_speed_mps", self.max_speed_mps)?;
        check::positive(path, "max_accel_mps2", self.max_accel_mps2)?;
        check::in_range(path, "max_tilt_deg", self.max_tilt_deg, 0.0, 90.0)
    }
}

impl Default for MissionParams {
    fn default() -> Self {
        Self {
            trajectory: Trajectory::Square,
            hover_position_m: [1.0, -1.0, 2.0],
            start_s: 30.0,
            yaw_rad: 0.0,
            leg_s: 20.0,
            vertices_m: [
                [1.0, -1.0, 2.0],
                [5.0, -1.0, 4.0],
                [5.0, 3.0, 2.0],
                [1.0, 3.0, 4.0],
            ],
            center_m: [3.0, 1.0, 3.0],
            radius_m: 2.0,
            period_s: 20.0,
            limits: MissionLimits::default(),
            start_landed: false,
        }
    }
}

impl Validate for MissionParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::all_finite(path, "hover_position_m", &self.hover_position_m)?;
        check::non_negative(path, "start_s", self.start_s)?;
        check::finite(path, "yaw_rad", self.yaw_rad)?;
        check::positive(path, "leg_s", self.leg_s)?;
        for (i, v) in self.vertices_m.iter().enumerate() {
            check::all_finite(path, &format!("vertices_m[{i}]"), v)?;
        }
        check::all_finite(path, "center_m", &self.center_m)?;
        check::positive(path, "radius_m", self.radius_m)?;
        check::positive(path, "period_s", self.period_s)?;
        self.limits.validate(&format!("{path}.limits"))
    }
}
