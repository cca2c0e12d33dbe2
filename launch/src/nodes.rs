//! Each node's core behind its samples: the pure step a process shell calls between reading and
//! writing shared memory, and that the in-process runner composes in one loop. Because both
//! paths move the same sample bytes through the same functions, they give the same bits.

use nalgebra::Vector3;
use skyloop_control::{Controller, Model, Reference as CtrlReference, State};
use skyloop_mission::guidance::{Guidance, GuidanceError};
use skyloop_types::convert::{arr3, arr4, quat, quat_from_euler_zyx, vec3};
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerKind, ControllerStatus, GuidanceCommand,
    Header, ModelError, Reference, Vehicle, VehicleState, Wind, flags, source,
};

/// Simulated time of lockstep tick `seq`.
pub fn tick_time(seq: u64, dt: f64) -> f64 {
    seq as f64 * dt
}

fn header(seq: u64, dt: f64, source: u32) -> Header {
    Header {
        seq,
        t_sim_ns: (tick_time(seq, dt) * 1e9).round() as u64,
        t_pub_ns: 0,
        source,
        flags: flags::VALID,
    }
}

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

fn controller_state(s: &VehicleState) -> State {
    State {
        p: vec3(s.p),
        v: vec3(s.v),
        q: quat(s.q),
        omega: vec3(s.omega),
    }
}

/// The plant node: owns time, publishes the state of each tick, steps on the actuator command.
pub struct PlantNode {
    plant: skyloop_plant::Plant,
    dt: f64,
    seq: u64,
}

impl PlantNode {
    pub fn new(cfg: &Config) -> anyhow::Result<Self> {
        let s = &cfg.scenario;
        let [r, p, y] = s.initial_euler_deg.map(f64::to_radians);
        let initial = skyloop_plant::PlantState {
            p: vec3(s.initial_position_m),
            v: Vector3::zeros(),
            q: quat_from_euler_zyx(r, p, y),
            omega: Vector3::zeros(),
            on_ground: false,
        };
        Self::at(cfg, &initial, 0)
    }

    /// A plant that continues from `last`, a state its crashed predecessor published: the
    /// flight goes on from there at the next tick. (The rigid body is all of the plant's state
    /// but the optional rotor model's, which starts over.)
    pub fn resume(cfg: &Config, last: &VehicleState) -> anyhow::Result<Self> {
        let initial = skyloop_plant::PlantState {
            p: vec3(last.p),
            v: vec3(last.v),
            q: quat(last.q),
            omega: vec3(last.omega),
            on_ground: false,
        };
        Self::at(cfg, &initial, last.header.seq + 1)
    }

    fn at(cfg: &Config, initial: &skyloop_plant::PlantState, seq: u64) -> anyhow::Result<Self> {
        let plant = skyloop_plant::Plant::new(&cfg.vehicle, initial, cfg.scenario.dt_s)?;
        Ok(Self {
            plant,
            dt: cfg.scenario.dt_s,
            seq,
        })
    }

    /// The current tick.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// The state sample of the current tick.
    pub fn state(&self) -> VehicleState {
        let st = self.plant.state();
        let mut h = header(self.seq, self.dt, source::PLANT);
        if st.on_ground {
            h.flags |= flags::ON_GROUND;
        }
        VehicleState {
            header: h,
            p: arr3(&st.p),
            v: arr3(&st.v),
            q: arr4(&st.q),
            omega: arr3(&st.omega),
        }
    }

    /// A tick in which the vehicle is held still (on its stand, before its first command).
    pub fn hold(&mut self) {
        self.seq += 1;
    }

    /// Applies the command and wind of the current tick and advances to the next.
    pub fn step(&mut self, cmd: &ActuatorCommand, wind: &Wind) {
        self.plant.step(
            &skyloop_plant::Command {
                thrust: cmd.thrust,
                torque: vec3(cmd.torque),
            },
            &vec3(wind.velocity),
        );
        self.seq += 1;
    }
}

/// The wind node: a function of the tick alone, so it can run ahead of the control path.
pub struct WindNode {
    dryden: skyloop_wind::Dryden,
    dt: f64,
    seq: u64,
}

impl WindNode {
    pub fn new(cfg: &Config) -> Self {
        let dryden = skyloop_wind::Dryden::new(
            &cfg.wind,
            cfg.scenario.dt_s,
            cfg.mission.hover_position_m[2],
            cfg.seed,
        );
        Self {
            dryden,
            dt: cfg.scenario.dt_s,
            seq: 0,
        }
    }

    /// The wind of the next tick.
    pub fn step(&mut self) -> Wind {
        let w = self.dryden.step();
        let out = Wind {
            header: header(self.seq, self.dt, source::WIND),
            velocity: arr3(&w.velocity),
            gust: arr3(&w.gust),
        };
        self.seq += 1;
        out
    }
}

/// The mission node: the reference of a tick, under remote command (see `Guidance`).
pub struct MissionNode {
    guidance: Guidance,
    dt: f64,
}

impl MissionNode {
    pub fn new(cfg: &Config) -> Self {
        Self {
            guidance: Guidance::new(&cfg.mission, &cfg.commands),
            dt: cfg.scenario.dt_s,
        }
    }

    pub fn reference(&self, seq: u64) -> Reference {
        let r = self.guidance.reference(tick_time(seq, self.dt));
        let mut h = header(seq, self.dt, source::MISSION);
        if !self.guidance.armed() {
            h.flags |= flags::DISARMED;
        }
        Reference {
            header: h,
            p: arr3(&r.p),
            v: arr3(&r.v),
            a: arr3(&r.a),
            yaw: r.yaw,
        }
    }

    /// Flies a command the gateway accepted, from tick `seq` on.
    pub fn apply(&mut self, cmd: &GuidanceCommand, seq: u64) -> Result<(), GuidanceError> {
        self.guidance.apply(cmd, tick_time(seq, self.dt))
    }
}

/// Position controller node: state and reference of tick k to the attitude setpoint of tick k.
/// Runs every `ticks_per_update` ticks and holds its output in between.
pub struct PositionNode {
    law: Box<dyn skyloop_control::PositionLaw>,
    vehicle: Vehicle,
    model_error: ModelError,
    dt: f64,
    every: u64,
    last: (AttitudeSetpoint, ControllerStatus),
}

/// Attitude controller node: state and setpoint of tick k to the actuator command of tick k.
pub struct AttitudeNode {
    law: Box<dyn skyloop_control::AttitudeLaw>,
    vehicle: Vehicle,
    model_error: ModelError,
    dt: f64,
    every: u64,
    last: (ActuatorCommand, [f64; 3], [f64; 3]),
}

/// Both controller nodes of `kind`, configured from `cfg`.
pub fn controller_nodes(cfg: &Config, kind: ControllerKind) -> (PositionNode, AttitudeNode) {
    let Controller { position, attitude } = skyloop_control::build(kind, &cfg.controllers);
    let s = &cfg.scenario;
    (
        PositionNode {
            law: position,
            vehicle: cfg.vehicle.clone(),
            model_error: s.model_error.clone(),
            dt: s.dt_s,
            every: s.ticks_per_update(s.position_rate_hz),
            last: Default::default(),
        },
        AttitudeNode {
            law: attitude,
            vehicle: cfg.vehicle.clone(),
            model_error: s.model_error.clone(),
            dt: s.dt_s,
            every: s.ticks_per_update(s.attitude_rate_hz),
            last: Default::default(),
        },
    )
}

impl PositionNode {
    /// The setpoint and the position part of the controller status for tick `state.header.seq`.
    pub fn step(
        &mut self,
        state: &VehicleState,
        reference: &Reference,
    ) -> (AttitudeSetpoint, ControllerStatus) {
        let seq = state.header.seq;
        if reference.header.flags & flags::DISARMED != 0 {
            // Disarmed: no thrust, and the law stands still (no estimate winds up on the ground).
            let mut h = header(seq, self.dt, source::POSITION);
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
        if seq.is_multiple_of(self.every) {
            let t = tick_time(seq, self.dt);
            let model = believed_model(&self.vehicle, &self.model_error, t);
            let r = CtrlReference {
                p: vec3(reference.p),
                v: vec3(reference.v),
                a: vec3(reference.a),
                yaw: reference.yaw,
            };
            let out = self.law.step(
                &controller_state(state),
                &r,
                &model,
                self.dt * self.every as f64,
            );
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
                position_error: [
                    state.p[0] - reference.p[0],
                    state.p[1] - reference.p[1],
                    state.p[2] - reference.p[2],
                ],
                ..Default::default()
            };
            self.last = (setpoint, status);
        }
        let (mut sp, mut st) = self.last;
        sp.header = header(seq, self.dt, source::POSITION);
        st.header = sp.header;
        (sp, st)
    }
}

impl AttitudeNode {
    /// The actuator command for tick `state.header.seq`; also fills the attitude part of `status`.
    pub fn step(
        &mut self,
        state: &VehicleState,
        setpoint: &AttitudeSetpoint,
        status: &mut ControllerStatus,
    ) -> ActuatorCommand {
        let seq = state.header.seq;
        if setpoint.header.flags & flags::DISARMED != 0 {
            let mut h = header(seq, self.dt, source::ATTITUDE);
            h.flags |= flags::DISARMED;
            return ActuatorCommand {
                header: h,
                ..Default::default()
            };
        }
        if seq.is_multiple_of(self.every) {
            let t = tick_time(seq, self.dt);
            let model = believed_model(&self.vehicle, &self.model_error, t);
            let out = self.law.step(
                &controller_state(state),
                &quat(setpoint.q_d),
                &vec3(setpoint.omega_d),
                &model,
                self.dt * self.every as f64,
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
        let (mut cmd, delta_r_hat, attitude_error) = self.last;
        cmd.header = header(seq, self.dt, source::ATTITUDE);
        status.delta_r_hat = delta_r_hat;
        status.attitude_error = attitude_error;
        cmd
    }
}

/// The attitude controller's failsafe when setpoints stop: level at the current heading and
/// hold a gentle descent with a vertical-speed loop on the believed mass.
pub fn failsafe_setpoint(
    state: &VehicleState,
    model: &Model,
    fs: &skyloop_types::Failsafe,
) -> AttitudeSetpoint {
    let yaw = skyloop_types::convert::euler_zyx(&quat(state.q))[2];
    let accel = model.gravity + fs.vertical_speed_gain * (-fs.descent_rate_mps - state.v[2]);
    let mut h = state.header;
    h.flags |= flags::FAILSAFE;
    AttitudeSetpoint {
        header: h,
        q_d: arr4(&quat_from_euler_zyx(0.0, 0.0, yaw)),
        thrust: model.mass * accel.max(0.0),
        omega_d: [0.0; 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failsafe_levels_and_descends() {
        let model = Model {
            mass: 0.65,
            inertia: Vector3::new(0.0075, 0.0075, 0.013),
            gravity: 9.81,
        };
        let fs = skyloop_types::Failsafe::default();
        let mut s = VehicleState {
            q: arr4(&quat_from_euler_zyx(0.3, -0.2, 1.0)),
            ..Default::default()
        };
        s.v[2] = -fs.descent_rate_mps;
        let sp = failsafe_setpoint(&s, &model, &fs);
        let e = skyloop_types::convert::euler_zyx(&quat(sp.q_d));
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-12 && (e[2] - 1.0).abs() < 1e-12);
        assert!(
            (sp.thrust - model.mass * model.gravity).abs() < 1e-12,
            "at the descent rate it holds the weight"
        );
        s.v[2] = 0.0;
        assert!(
            failsafe_setpoint(&s, &model, &fs).thrust < model.mass * model.gravity,
            "from hover it starts down"
        );
        assert!(sp.header.flags & flags::FAILSAFE != 0);
    }
}
