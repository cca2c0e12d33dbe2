use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// What a policy's action is, each component in [-1, 1] (docs/training.md, "Actions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Collective thrust and body torques: `[thrust, τx, τy, τz]`.
    ThrustTorque,
    /// Attitude and thrust setpoint, flown by the law's attitude controller: `[roll, pitch,
    /// yaw, thrust]`.
    Attitude,
    /// Position setpoint about the target, flown by the law's position and attitude
    /// controllers: `[x, y, z]`.
    Position,
    /// The law flies the reference and the action is added to its command, `[thrust, τx, τy,
    /// τz]` scaled by `residual_fraction`: a zero action is the law alone.
    Residual,
}

/// What the vehicle part of an observation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observe {
    /// The exact state.
    State,
    /// What the sensors measure of it (needs `[sensors]` on).
    Measurement,
}

/// Where an episode's reference comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Targets {
    /// The configured mission from its start, from the scenario's initial state.
    Mission,
    /// Hover at a point drawn about the mission's hover point, from a start drawn about it.
    Random,
}

/// The reward's weights (docs/training.md, "Reward"). Per step the reward is
/// `dt · (alive − position·|e_p| − velocity·|e_v| − tilt·(1 − cos θ) − rate·|ω| − effort·|a|²)`,
/// `dt` the action period, so that a return is an integral over the episode whatever the
/// action rate; a terminated episode gets `−crash` on its last step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardWeights {
    /// Per second alive.
    pub alive: f64,
    /// Per metre of position error, per second.
    pub position: f64,
    /// Per m/s of velocity error, per second.
    pub velocity: f64,
    /// Per unit of `1 − cos(tilt)`, per second.
    pub tilt: f64,
    /// Per rad/s of body rate, per second.
    pub rate: f64,
    /// Per unit of the squared action norm, per second.
    pub effort: f64,
    /// Once, on the step that terminates an episode.
    pub crash: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            alive: 1.0,
            position: 1.0,
            velocity: 0.1,
            tilt: 0.5,
            rate: 0.05,
            effort: 0.01,
            crash: 5.0,
        }
    }
}

/// The training ground: a batch of vehicles as a vector environment (docs/training.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainParams {
    /// What an action is.
    pub action: ActionKind,
    /// The built-in law inside the attitude, position and residual actions (a name of
    /// `skyloop sim --controller`'s list).
    pub law: String,
    /// Steps of the environment per second, Hz: the policy's rate; must divide 1/dt_s. Each
    /// step holds its action over 1/(action_rate_hz · dt_s) physics ticks.
    pub action_rate_hz: f64,
    /// Length of an episode, s; an episode still flying then is truncated.
    pub episode_s: f64,
    /// What the vehicle part of an observation is.
    pub observe: Observe,
    /// Whether an observation ends with the wind's velocity (world frame, m/s).
    pub observe_wind: bool,
    /// Where an episode's reference comes from.
    pub targets: Targets,
    /// Random targets: each start is drawn uniformly within this distance of the hover point, m.
    pub start_spread_m: f64,
    /// Random targets: its largest tilt at the start, degrees.
    pub start_tilt_deg: f64,
    /// Random targets: its heading at the start is drawn within ± this, degrees.
    pub start_heading_deg: f64,
    /// Random targets: the target is drawn uniformly within this distance of the hover point, m.
    pub target_spread_m: f64,
    /// Thrust actions: thrust = m g (1 + a · thrust_range).
    pub thrust_range: f64,
    /// Thrust-and-torque actions: the torques at a = ±1, N·m.
    pub max_torque_nm: [f64; 3],
    /// Attitude actions: roll and pitch at a = ±1, degrees (yaw spans ±180°).
    pub max_tilt_deg: f64,
    /// Position actions: the setpoint is the target plus a · position_span_m.
    pub position_span_m: f64,
    /// Residual actions: thrust and torques at a = ±1 as a fraction of m g and `max_torque_nm`.
    pub residual_fraction: f64,
    /// An episode terminates when the position error exceeds this, m.
    pub max_distance_m: f64,
    /// An episode terminates when the tilt exceeds this, degrees.
    pub max_tilt_terminate_deg: f64,
    /// Random targets: an episode terminates when the vehicle touches the ground.
    pub terminate_on_ground: bool,
    pub reward: RewardWeights,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            action: ActionKind::ThrustTorque,
            law: "iibsmc".into(),
            action_rate_hz: 100.0,
            episode_s: 5.0,
            observe: Observe::State,
            observe_wind: false,
            targets: Targets::Random,
            start_spread_m: 0.5,
            start_tilt_deg: 10.0,
            start_heading_deg: 180.0,
            target_spread_m: 1.0,
            thrust_range: 1.0,
            max_torque_nm: [0.2, 0.2, 0.05],
            max_tilt_deg: 30.0,
            position_span_m: 2.0,
            residual_fraction: 0.2,
            max_distance_m: 5.0,
            max_tilt_terminate_deg: 80.0,
            terminate_on_ground: true,
            reward: RewardWeights::default(),
        }
    }
}

impl Validate for TrainParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::positive(path, "action_rate_hz", self.action_rate_hz)?;
        check::positive(path, "episode_s", self.episode_s)?;
        check::non_negative(path, "start_spread_m", self.start_spread_m)?;
        check::in_range(path, "start_tilt_deg", self.start_tilt_deg, 0.0, 90.0)?;
        check::in_range(
            path,
            "start_heading_deg",
            self.start_heading_deg,
            0.0,
            180.0,
        )?;
        check::non_negative(path, "target_spread_m", self.target_spread_m)?;
        check::in_range(path, "thrust_range", self.thrust_range, 0.0, 10.0)?;
        for (i, t) in self.max_torque_nm.iter().enumerate() {
            check::non_negative(path, &format!("max_torque_nm[{i}]"), *t)?;
        }
        check::in_range(path, "max_tilt_deg", self.max_tilt_deg, 0.0, 90.0)?;
        check::non_negative(path, "position_span_m", self.position_span_m)?;
        check::in_range(path, "residual_fraction", self.residual_fraction, 0.0, 1.0)?;
        check::positive(path, "max_distance_m", self.max_distance_m)?;
        check::in_range(
            path,
            "max_tilt_terminate_deg",
            self.max_tilt_terminate_deg,
            0.0,
            180.0,
        )?;
        let w = &self.reward;
        let rp = format!("{path}.reward");
        for (name, v) in [
            ("alive", w.alive),
            ("position", w.position),
            ("velocity", w.velocity),
            ("tilt", w.tilt),
            ("rate", w.rate),
            ("effort", w.effort),
            ("crash", w.crash),
        ] {
            check::finite(&rp, name, v)?;
        }
        Ok(())
    }
}
