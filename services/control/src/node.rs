//! The two controller nodes: the laws behind their samples. Position: state and reference of a
//! tick to the attitude setpoint of the tick. Attitude: state and setpoint to the actuator
//! command. Each runs every `ticks_per_update` ticks and holds its output in between.

use nalgebra::Vector3;
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::{arr3, arr4, quat, vec3};
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, Failsafe, Header, Measurement,
    ModelError, Reference, Vehicle, VehicleState, flags, source,
};

use crate::attitude_filter::AttitudeFilter;
use crate::estimator::Estimator;
use crate::failsafe::failsafe_setpoint;
use crate::{AttitudeLaw, Controller, Law, Model, PositionLaw, Reference as LawReference, State};

/// What the controllers believe about the vehicle at time `t`: the truth until the scenario's
/// model error sets in, then the wrong mass and inertia (docs/paper-notes.md (m)).
pub fn believed_model(vehicle: &Vehicle, error: &ModelError, t: f64) -> Model {
    let (mf, jf) = if t >= error.at_s {
        (error.mass_factor, error.inertia_factor)
    } else {
        (1.0, 1.0)
    };
    Model {
        mass: vehicle.mass_kg * mf,
        inertia: Vector3::from(vehicle.inertia_kgm2) * jf,
        gravity: vehicle.gravity_mps2,
    }
}

/// The exact state, as the laws fly on it with the sensor stage off.
fn law_state(truth: &VehicleState) -> State {
    State {
        p: vec3(truth.p),
        v: vec3(truth.v),
        q: quat(truth.q),
        omega: vec3(truth.omega),
        acceleration: None,
    }
}

/// The beliefs and rate both controller nodes share.
struct Belief {
    vehicle: Vehicle,
    model_error: ModelError,
    every: u64,
}

impl Belief {
    fn model(&self, clock: &Clock) -> Model {
        believed_model(&self.vehicle, &self.model_error, clock.t_s())
    }
}

/// The position controller node.
pub struct PositionNode {
    law: Box<dyn PositionLaw>,
    /// `[sensors]` on: the navigation filter the law flies on.
    estimator: Option<Estimator>,
    belief: Belief,
    non_finite: NonFinite,
    last: (AttitudeSetpoint, ControllerStatus),
}

/// A position step's input. The reference is `None` only in real time before the first one.
/// The state's header times the step; the law flies on the measurement when there is one.
#[derive(Debug, Clone, Copy, Default)]
pub struct PositionInput {
    pub state: VehicleState,
    /// `[sensors]` on: the tick's measurement.
    pub measured: Option<Measurement>,
    pub reference: Option<Reference>,
}

/// The attitude controller node, with the failsafe it flies when setpoints stop.
pub struct AttitudeNode {
    law: Box<dyn AttitudeLaw>,
    /// `[sensors]` on: the attitude filter the law flies on (the position node runs its own
    /// copy on the same measurements, so both see the same attitude).
    attitude_filter: Option<AttitudeFilter>,
    belief: Belief,
    failsafe: Failsafe,
    in_failsafe: bool,
    non_finite: NonFinite,
    last: (ActuatorCommand, [f64; 3], [f64; 3]),
}

/// Watches a node's outputs for NaN and infinity. A law that overflows (a reference beyond the
/// vehicle, an estimate that diverged) must not pass for a vehicle with its motors off: its
/// samples carry [`flags::NON_FINITE`], and the first one is logged with its node and tick.
#[derive(Debug, Default)]
struct NonFinite {
    seen: bool,
}

impl NonFinite {
    fn check(&mut self, node: &str, header: &mut Header, values: impl IntoIterator<Item = f64>) {
        if values.into_iter().all(f64::is_finite) {
            return;
        }
        header.flags |= flags::NON_FINITE;
        if !std::mem::replace(&mut self.seen, true) {
            tracing::error!(
                node,
                tick = header.seq,
                "the controller's output is not finite (NaN or infinity); flagged on every such sample"
            );
        }
    }
}

/// An attitude step's input. The setpoint is `None` only in real time before the first one.
#[derive(Debug, Clone, Copy, Default)]
pub struct AttitudeInput {
    pub state: VehicleState,
    /// `[sensors]` on: the tick's measurement.
    pub measured: Option<Measurement>,
    pub setpoint: Option<AttitudeSetpoint>,
}

/// Both controller nodes of `law`, configured from `cfg`.
pub fn controller_nodes(cfg: &Config, law: &Law) -> (PositionNode, AttitudeNode) {
    let Controller { position, attitude } = law.build(&cfg.controllers, &cfg.vehicle);
    (
        PositionNode::new(cfg, position),
        AttitudeNode::new(cfg, attitude),
    )
}

impl Belief {
    fn of(cfg: &Config, rate_hz: f64) -> Self {
        Self {
            vehicle: cfg.vehicle.clone(),
            model_error: cfg.scenario.model_error.clone(),
            every: cfg.scenario.ticks_per_update(rate_hz),
        }
    }
}

impl PositionNode {
    /// The position node of `cfg` flying `law`: a built-in's, or a law of your own.
    pub fn new(cfg: &Config, law: Box<dyn PositionLaw>) -> Self {
        let s = &cfg.scenario;
        Self {
            law,
            estimator: (cfg.sensors.model())
                .map(|m| Estimator::new(&m, s.dt_s, cfg.vehicle.gravity_mps2)),
            belief: Belief::of(cfg, s.position_rate_hz),
            non_finite: NonFinite::default(),
            last: Default::default(),
        }
    }
}

impl AttitudeNode {
    /// The attitude node of `cfg` flying `law`, with the failsafe around it.
    pub fn new(cfg: &Config, law: Box<dyn AttitudeLaw>) -> Self {
        let s = &cfg.scenario;
        Self {
            law,
            attitude_filter: cfg.sensors.model().map(|m| AttitudeFilter::new(&m, s.dt_s)),
            belief: Belief::of(cfg, s.attitude_rate_hz),
            failsafe: cfg.failsafe.clone(),
            in_failsafe: false,
            non_finite: NonFinite::default(),
            last: Default::default(),
        }
    }
}

impl Node for PositionNode {
    type Input = PositionInput;
    /// The setpoint and the position part of the controller status.
    type Output = (AttitudeSetpoint, ControllerStatus);

    fn step(&mut self, clock: &Clock, input: &PositionInput) -> Self::Output {
        let state = &input.state;
        // The filter follows every tick, armed or not, so that it has converged at take-off.
        let seen = match (&mut self.estimator, &input.measured) {
            (Some(estimator), Some(m)) => estimator.update(m),
            _ => law_state(state),
        };
        // Before any reference arrives, hold where the vehicle is.
        let reference = input.reference.unwrap_or(Reference {
            header: state.header,
            p: state.p,
            ..Default::default()
        });
        if reference.header.flags & flags::DISARMED != 0 {
            // Disarmed: no thrust, and the law stands still (no estimate winds up on the ground).
            let mut h = clock.header(source::POSITION);
            h.flags |= flags::DISARMED;
            let setpoint = AttitudeSetpoint {
                header: h,
                q_d: state.q,
                thrust: 0.0,
                omega_d: [0.0; 3],
            };
            return (
                setpoint,
                ControllerStatus {
                    header: h,
                    ..self.last.1
                },
            );
        }
        let every = self.belief.every;
        if clock.tick.is_multiple_of(every) {
            let r = LawReference {
                p: vec3(reference.p),
                v: vec3(reference.v),
                a: vec3(reference.a),
                yaw: reference.yaw,
            };
            let model = self.belief.model(clock);
            let out = self.law.step(&seen, &r, &model, clock.dt_s * every as f64);
            let setpoint = AttitudeSetpoint {
                header: Header::default(),
                q_d: arr4(&out.q_d),
                thrust: out.thrust,
                omega_d: arr3(&out.omega_d),
            };
            let status = ControllerStatus {
                header: Header::default(),
                delta_t_hat: arr3(&out.delta_hat),
                sliding_surface: arr3(&out.sliding_surface),
                // As the controller sees it.
                position_error: std::array::from_fn(|i| seen.p[i] - reference.p[i]),
                ..Default::default()
            };
            self.last = (setpoint, status);
        }
        let (mut sp, mut st) = self.last;
        sp.header = clock.header(source::POSITION);
        let values = sp.q_d.into_iter().chain(sp.omega_d).chain([sp.thrust]);
        self.non_finite.check("position", &mut sp.header, values);
        st.header = sp.header;
        (sp, st)
    }
}

impl AttitudeNode {
    /// The actuator command for `setpoint`, and the attitude part of the controller status
    /// (Δ̂_R, q̃_v), with no question of the setpoint's age: the on-board controller of a
    /// vehicle, which judges its commands' freshness itself, flies it this way. The law flies
    /// on `measured` when the sensor stage is on, on the exact `state` otherwise.
    pub fn command(
        &mut self,
        clock: &Clock,
        state: &VehicleState,
        measured: Option<&Measurement>,
        setpoint: &AttitudeSetpoint,
    ) -> (ActuatorCommand, ControllerStatus) {
        // The filter follows every tick, armed or not, as the navigation filter does.
        let seen = match (&mut self.attitude_filter, measured) {
            (Some(filter), Some(m)) => {
                let (q, omega) = filter.update(m.header.seq, &quat(m.q), &vec3(m.omega));
                State {
                    q,
                    omega,
                    ..law_state(state)
                }
            }
            _ => law_state(state),
        };
        let (mut cmd, delta_r_hat, attitude_error) = if setpoint.header.flags & flags::DISARMED != 0
        {
            let mut h = clock.header(source::ATTITUDE);
            h.flags |= flags::DISARMED;
            let off = ActuatorCommand {
                header: h,
                ..Default::default()
            };
            (off, [0.0; 3], [0.0; 3])
        } else {
            let every = self.belief.every;
            if clock.tick.is_multiple_of(every) {
                let model = self.belief.model(clock);
                let out = self.law.step(
                    &seen,
                    &quat(setpoint.q_d),
                    &vec3(setpoint.omega_d),
                    setpoint.thrust,
                    &model,
                    clock.dt_s * every as f64,
                );
                let cmd = ActuatorCommand {
                    header: Header::default(),
                    thrust: setpoint.thrust,
                    torque: arr3(&out.torque),
                    rotor_thrust: [0.0; 4],
                };
                self.last = (cmd, arr3(&out.delta_hat), arr3(&out.error));
            } else {
                // The thrust follows the latest setpoint even between attitude updates.
                self.last.0.thrust = setpoint.thrust;
            }
            let mut last = self.last;
            last.0.header = clock.header(source::ATTITUDE);
            last
        };
        if setpoint.header.flags & flags::FAILSAFE != 0 {
            cmd.header.flags |= flags::FAILSAFE;
        }
        let values = cmd.torque.into_iter().chain([cmd.thrust]);
        self.non_finite.check("attitude", &mut cmd.header, values);
        let status = ControllerStatus {
            header: cmd.header,
            delta_r_hat,
            attitude_error,
            ..Default::default()
        };
        (cmd, status)
    }

    /// The setpoint to fly: the newest, unless it is stale or missing, then the failsafe's.
    fn setpoint(&mut self, clock: &Clock, input: &AttitudeInput) -> AttitudeSetpoint {
        let s = &input.state;
        // A setpoint's age is the plant's time since the state it was computed from, not the
        // wall's: while the plant is down (restarting) no tick passes and no setpoint goes
        // stale, so the first states after it do not trip the failsafe.
        let stale_after_ns = (self.failsafe.setpoint_timeout_s * 1e9) as u64;
        let fresh = input
            .setpoint
            .filter(|sp| s.header.t_sim_ns.saturating_sub(sp.header.t_sim_ns) <= stale_after_ns);
        if fresh.is_none() != self.in_failsafe {
            self.in_failsafe = fresh.is_none();
            if self.in_failsafe {
                tracing::warn!(
                    tick = s.header.seq,
                    "setpoints stopped: failsafe, levelling and descending"
                );
            } else {
                tracing::warn!(tick = s.header.seq, "setpoints back: failsafe cleared");
            }
        }
        // The failsafe flies on what the vehicle measures, as the laws do.
        let seen = input.measured.map_or(*s, |m| VehicleState {
            header: s.header,
            p: m.p,
            v: m.v,
            q: m.q,
            omega: m.omega,
        });
        fresh.unwrap_or_else(|| failsafe_setpoint(&seen, &self.belief.model(clock), &self.failsafe))
    }
}

impl Node for AttitudeNode {
    type Input = AttitudeInput;
    type Output = (ActuatorCommand, ControllerStatus);

    fn step(&mut self, clock: &Clock, input: &AttitudeInput) -> Self::Output {
        let setpoint = self.setpoint(clock, input);
        self.command(clock, &input.state, input.measured.as_ref(), &setpoint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_types::convert::{euler_zyx, quat_from_euler_zyx};

    /// With sensors on, the failsafe levels at the heading the vehicle measures, not the truth's.
    #[test]
    fn the_failsafe_flies_on_the_measurement() {
        let cfg = Config::default();
        let (_, mut attitude) = controller_nodes(&cfg, &crate::iibsmc::LAW);
        let truth = VehicleState {
            q: arr4(&quat_from_euler_zyx(0.0, 0.0, 0.3)),
            ..Default::default()
        };
        let measured = Measurement {
            q: arr4(&quat_from_euler_zyx(0.0, 0.0, 0.5)),
            ..Default::default()
        };
        let input = AttitudeInput {
            state: truth,
            measured: Some(measured),
            setpoint: None,
        };
        let sp = attitude.setpoint(&Clock::tick(0, cfg.scenario.dt_s), &input);
        assert!(sp.header.flags & flags::FAILSAFE != 0);
        assert!((euler_zyx(&quat(sp.q_d))[2] - 0.5).abs() < 1e-12);
    }
}
