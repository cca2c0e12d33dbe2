//! The plant node: owns time. It gives the state of a tick (and, with the sensor stage on,
//! what the sensors make of it) and steps on the tick's actuator command and wind to the next.
//! In process it can fly a fleet ([`PlantNode::fleet`]): copies of the vehicle in one world,
//! each with its own sensors, on one clock and one wind.

use nalgebra::Vector3;
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::{arr3, arr4, quat, quat_from_euler_zyx, vec3};
use skyloop_types::{ActuatorCommand, Config, Measurement, VehicleState, Wind, flags, source};

use crate::sensors::SensorStage;
use crate::{Command, Plant, PlantState};

pub struct PlantNode {
    plant: Plant,
    /// `[sensors]` on: one stage per vehicle, measuring its state each tick; none when off.
    sensors: Vec<SensorStage>,
    dt: f64,
    seq: u64,
    /// Real time: a state is flagged STALE_INPUT when no new command came for this long, ns.
    stale_after_ns: u64,
    /// Real time: the newest command seen (its publish stamp) and when it was new (wall, ns).
    fresh: Option<(u64, u64)>,
    stale: bool,
}

/// A plant step's input. `None` in real time before the first sample (motors off, still air),
/// and for the wind when the graph has no wind node.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlantInput {
    pub actuator: Option<ActuatorCommand>,
    pub wind: Option<Wind>,
}

/// The state sample of a plant state at `clock`'s tick (`stale`: no fresh command came).
pub fn state_sample(st: &PlantState, clock: &Clock, stale: bool) -> VehicleState {
    let mut h = clock.header(source::PLANT);
    if st.on_ground {
        h.flags |= flags::ON_GROUND;
    }
    if stale {
        h.flags |= flags::STALE_INPUT;
    }
    VehicleState {
        header: h,
        p: arr3(&st.p),
        v: arr3(&st.v),
        q: arr4(&st.q),
        omega: arr3(&st.omega),
    }
}

/// What `stage` measures of `state`, stamped as the state is. Once per tick: the stage draws
/// its noise as it measures.
pub fn measure(stage: &mut SensorStage, state: &VehicleState) -> Measurement {
    let r = stage.measure(
        vec3(state.p),
        vec3(state.v),
        quat(state.q),
        vec3(state.omega),
    );
    Measurement {
        header: state.header,
        p: arr3(&r.p),
        v: arr3(&r.v),
        q: arr4(&r.q),
        omega: arr3(&r.omega),
        specific_force: arr3(&r.specific_force),
        fix_tick: state.header.seq.saturating_sub(stage.fix_age()),
    }
}

impl PlantNode {
    pub fn new(cfg: &Config) -> anyhow::Result<Self> {
        Self::fleet(cfg, 1)
    }

    /// `n` copies of the scenario's vehicle in one world, each with its own sensor stage (all
    /// seeded alike: each draws what it would draw flying alone).
    pub fn fleet(cfg: &Config, n: usize) -> anyhow::Result<Self> {
        let s = &cfg.scenario;
        let [r, p, y] = s.initial_euler_deg.map(f64::to_radians);
        let initial = PlantState {
            p: vec3(s.initial_position_m),
            v: Vector3::zeros(),
            q: quat_from_euler_zyx(r, p, y),
            omega: Vector3::zeros(),
            on_ground: false,
        };
        Self::at(cfg, &initial, 0, n)
    }

    /// A plant that continues from `last`, a state its crashed predecessor published: the
    /// flight goes on from there at the next tick. (The rigid body is all of the plant's state
    /// but the optional rotor model's, which starts over.)
    pub fn resume(cfg: &Config, last: &VehicleState) -> anyhow::Result<Self> {
        let initial = PlantState {
            p: vec3(last.p),
            v: vec3(last.v),
            q: quat(last.q),
            omega: vec3(last.omega),
            on_ground: false,
        };
        Self::at(cfg, &initial, last.header.seq + 1, 1)
    }

    fn at(cfg: &Config, initial: &PlantState, seq: u64, n: usize) -> anyhow::Result<Self> {
        let plant = Plant::fleet(&cfg.vehicle, initial, cfg.scenario.dt_s, n)?;
        let sensors = match cfg.sensors.model() {
            Some(m) => (0..n)
                .map(|_| {
                    SensorStage::new(&m, cfg.scenario.dt_s, cfg.vehicle.gravity_mps2, cfg.seed)
                })
                .collect(),
            None => Vec::new(),
        };
        Ok(Self {
            plant,
            sensors,
            dt: cfg.scenario.dt_s,
            seq,
            stale_after_ns: (cfg.failsafe.command_timeout_s * 1e9) as u64,
            fresh: None,
            stale: false,
        })
    }

    /// The current tick.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// The state sample of the current tick.
    pub fn state(&self) -> VehicleState {
        self.state_of(0)
    }

    /// Vehicle `i`'s state sample of the current tick.
    pub fn state_of(&self, i: usize) -> VehicleState {
        state_sample(
            &self.plant.state_of(i),
            &Clock::tick(self.seq, self.dt),
            self.stale,
        )
    }

    /// The current tick's state and, with the sensor stage on, its measurement. Once per tick:
    /// the stage draws its noise as it measures.
    pub fn output(&mut self) -> (VehicleState, Option<Measurement>) {
        self.output_of(0)
    }

    /// Vehicle `i`'s [`PlantNode::output`].
    pub fn output_of(&mut self, i: usize) -> (VehicleState, Option<Measurement>) {
        let state = self.state_of(i);
        let measurement = self.sensors.get_mut(i).map(|stage| measure(stage, &state));
        (state, measurement)
    }

    /// A tick in which the vehicle is held still (on its stand, before its first command).
    pub fn hold(&mut self) {
        self.seq += 1;
    }

    /// Applies the command and wind of the current tick and advances to the next.
    pub fn apply(&mut self, cmd: &ActuatorCommand, wind: &Wind) {
        self.apply_fleet(std::slice::from_ref(cmd), wind);
    }

    /// Applies vehicle `i`'s command `cmds[i]` (one per vehicle) and the wind, and advances
    /// every vehicle to the next tick.
    pub fn apply_fleet(&mut self, cmds: &[ActuatorCommand], wind: &Wind) {
        let cmds = cmds.iter().map(|c| Command {
            thrust: c.thrust,
            torque: vec3(c.torque),
        });
        self.plant.step_fleet(cmds, &vec3(wind.velocity));
        self.seq += 1;
    }

    /// Real time: whether the command has gone stale by `now_ns`, logged when that changes.
    fn watch_command(&mut self, cmd: Option<&ActuatorCommand>, now_ns: u64) {
        let stamp = cmd.map_or(0, |c| c.header.t_pub_ns);
        let fresh_at = match self.fresh {
            Some((seen, at)) if seen == stamp => at,
            _ => now_ns,
        };
        self.fresh = Some((stamp, fresh_at));
        let stale = now_ns.saturating_sub(fresh_at) > self.stale_after_ns;
        if stale != self.stale {
            tracing::warn!(
                tick = self.seq,
                stale,
                "actuator command {}",
                if stale {
                    "stale: holding the last one"
                } else {
                    "fresh again"
                }
            );
            self.stale = stale;
        }
    }
}

impl Node for PlantNode {
    type Input = PlantInput;
    /// The state of the next tick, and its measurement.
    type Output = (VehicleState, Option<Measurement>);

    fn step(&mut self, clock: &Clock, input: &PlantInput) -> Self::Output {
        self.apply(
            &input.actuator.unwrap_or_default(),
            &input.wind.unwrap_or_default(),
        );
        if let Some(now_ns) = clock.wall_ns {
            self.watch_command(input.actuator.as_ref(), now_ns);
        }
        self.output()
    }
}
