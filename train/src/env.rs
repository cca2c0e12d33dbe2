//! One environment of the batch: a vehicle's episode in its own wind, with its own sensors and,
//! for the actions that need them, its own copy of the law's controllers.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skyloop_control::node::{AttitudeInput, AttitudeNode, PositionInput, PositionNode};
use skyloop_plant::node::{measure, state_sample};
use skyloop_plant::sensors::SensorStage;
use skyloop_plant::{Command, Plant, PlantState};
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::{arr3, quat, quat_from_euler_zyx, vec3};
use skyloop_types::{
    ActionKind, ActuatorCommand, AttitudeSetpoint, Measurement, Observe, Reference, Targets,
    VehicleState, source,
};
use skyloop_wind::Dryden;

use crate::Ground;

/// The ChaCha8 stream of an episode's seed that draws its start and target (the wind draws
/// stream 0, the sensors stream 1).
pub const START_STREAM: u64 = 2;

/// The seed of an env's `episode`-th episode since it was seeded with `seed`: its first episode
/// flies the seed itself, as `skyloop sim` does.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    seed.wrapping_add(episode.wrapping_shl(32))
}

/// How an episode's last step ended it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Ending {
    pub terminated: bool,
    pub truncated: bool,
}

pub struct Env {
    /// The env's seed (a batch seeded with `s` gives env `i` the seed `s + i`), and how many
    /// episodes it has begun since.
    pub(crate) seed: u64,
    pub(crate) episode: u64,
    /// The tick within the episode, and the steps taken.
    tick: u64,
    steps: u64,
    wind: Dryden,
    wind_now: Vector3<f64>,
    sensors: Option<SensorStage>,
    mission: Option<skyloop_mission::node::MissionNode>,
    laws: Option<(PositionNode, AttitudeNode)>,
    target: Vector3<f64>,
    reference: Reference,
    /// The current tick's state and, with sensors on, its measurement.
    out: (VehicleState, Option<Measurement>),
    /// The last step ended the episode; with autoreset the next step begins a new one.
    pub(crate) ended: bool,
}

impl Env {
    /// An env seeded with `seed`, its first episode not yet begun.
    pub fn new(g: &Ground, seed: u64) -> Self {
        Self {
            seed,
            episode: 0,
            tick: 0,
            steps: 0,
            wind: g.dryden(seed),
            wind_now: Vector3::zeros(),
            sensors: None,
            mission: None,
            laws: None,
            target: Vector3::zeros(),
            reference: Reference::default(),
            out: Default::default(),
            ended: true,
        }
    }

    /// Begins the next episode as vehicle `slot` of `plant`: a new vehicle at its start, new
    /// wind, sensors and controllers, all drawn from the episode's seed.
    pub fn begin(&mut self, g: &Ground, plant: &mut Plant, slot: usize) -> anyhow::Result<()> {
        let cfg = &g.cfg;
        let seed = episode_seed(self.seed, self.episode);
        self.episode += 1;
        let start = match cfg.train.targets {
            Targets::Mission => {
                self.target = vec3(cfg.mission.hover_position_m);
                g.initial
            }
            Targets::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(START_STREAM);
                let t = &cfg.train;
                let hover = vec3(cfg.mission.hover_position_m);
                let p = hover + in_ball(&mut rng) * t.start_spread_m;
                let heading = rng.random_range(-1.0..=1.0) * t.start_heading_deg.to_radians();
                let azimuth = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                let tilt = rng.random_range(0.0..=1.0) * t.start_tilt_deg.to_radians();
                self.target = hover + in_ball(&mut rng) * t.target_spread_m;
                let axis = Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
                PlantState {
                    p,
                    v: Vector3::zeros(),
                    q: UnitQuaternion::from_euler_angles(0.0, 0.0, heading)
                        * UnitQuaternion::from_scaled_axis(axis * tilt),
                    omega: Vector3::zeros(),
                    on_ground: false,
                }
            }
        };
        plant
            .place(slot, &start)
            .map_err(|e| anyhow::anyhow!("train: an episode's start: {e}"))?;
        self.wind = g.dryden(seed);
        self.wind_now = Vector3::zeros();
        self.sensors = cfg
            .sensors
            .model()
            .map(|m| SensorStage::new(&m, cfg.scenario.dt_s, cfg.vehicle.gravity_mps2, seed));
        self.mission = (cfg.train.targets == Targets::Mission)
            .then(|| skyloop_mission::node::MissionNode::new(cfg));
        self.laws = (cfg.train.action != ActionKind::ThrustTorque)
            .then(|| skyloop_control::node::controller_nodes(cfg, g.law));
        self.tick = 0;
        self.steps = 0;
        self.ended = false;
        self.observe_plant(g, plant, slot);
        Ok(())
    }

    /// The wind of the current tick, drawn once per tick.
    pub fn blow(&mut self) -> Vector3<f64> {
        self.wind_now = self.wind.step().velocity;
        self.wind_now
    }

    /// The command of the current tick for `action`.
    pub fn command(&mut self, g: &Ground, action: &[f32]) -> Command {
        let a = |i: usize| f64::from(action[i]).clamp(-1.0, 1.0);
        let t = &g.cfg.train;
        let clock = Clock::tick(self.tick, g.dt);
        let (state, measured) = self.out;
        let thrust = |x: f64| g.hover_thrust * (1.0 + x * t.thrust_range);
        let attitude = |laws: &mut (PositionNode, AttitudeNode), sp: AttitudeSetpoint| {
            laws.1
                .step(
                    &clock,
                    &AttitudeInput {
                        state,
                        measured,
                        setpoint: Some(sp),
                    },
                )
                .0
        };
        let position = |laws: &mut (PositionNode, AttitudeNode), reference: Reference| {
            let (sp, _) = laws.0.step(
                &clock,
                &PositionInput {
                    state,
                    measured,
                    reference: Some(reference),
                },
            );
            attitude(laws, sp)
        };
        let cmd = match t.action {
            ActionKind::ThrustTorque => ActuatorCommand {
                thrust: thrust(a(0)).max(0.0),
                torque: [0, 1, 2].map(|i| a(i + 1) * t.max_torque_nm[i]),
                ..Default::default()
            },
            ActionKind::Attitude => {
                let tilt = t.max_tilt_deg.to_radians();
                let q = quat_from_euler_zyx(a(0) * tilt, a(1) * tilt, a(2) * std::f64::consts::PI);
                let sp = AttitudeSetpoint {
                    header: clock.header(source::POSITION),
                    q_d: skyloop_types::convert::arr4(&q),
                    thrust: thrust(a(3)).max(0.0),
                    omega_d: [0.0; 3],
                };
                attitude(self.laws.as_mut().expect("laws"), sp)
            }
            ActionKind::Position => {
                let offset = Vector3::new(a(0), a(1), a(2)) * t.position_span_m;
                let reference = Reference {
                    p: arr3(&(vec3(self.reference.p) + offset)),
                    ..self.reference
                };
                position(self.laws.as_mut().expect("laws"), reference)
            }
            ActionKind::Residual => {
                let mut cmd = position(self.laws.as_mut().expect("laws"), self.reference);
                let f = t.residual_fraction;
                cmd.thrust += a(0) * f * g.hover_thrust;
                for i in 0..3 {
                    cmd.torque[i] += a(i + 1) * f * t.max_torque_nm[i];
                }
                cmd
            }
        };
        Command {
            thrust: cmd.thrust,
            torque: vec3(cmd.torque),
        }
    }

    /// After the plant's step: the next tick's state, measurement and reference.
    pub fn advance(&mut self, g: &Ground, plant: &Plant, slot: usize) {
        self.tick += 1;
        self.observe_plant(g, plant, slot);
    }

    fn observe_plant(&mut self, g: &Ground, plant: &Plant, slot: usize) {
        let clock = Clock::tick(self.tick, g.dt);
        let state = state_sample(&plant.state_of(slot), &clock, false);
        let measured = self.sensors.as_mut().map(|s| measure(s, &state));
        self.out = (state, measured);
        self.reference = match &mut self.mission {
            Some(m) => m.step(&clock, &Vec::new()),
            None => Reference {
                header: clock.header(source::MISSION),
                p: arr3(&self.target),
                ..Default::default()
            },
        };
    }

    /// Ends a step: its reward for `action` and whether the episode ended.
    pub fn finish(&mut self, g: &Ground, action: &[f32]) -> (f64, Ending) {
        self.steps += 1;
        let t = &g.cfg.train;
        let w = &t.reward;
        let s = &self.out.0;
        let e_p = (vec3(s.p) - vec3(self.reference.p)).norm();
        let e_v = (vec3(s.v) - vec3(self.reference.v)).norm();
        // cos(tilt): the body's z axis seen from the world's z.
        let cos_tilt = (quat(s.q) * Vector3::z()).z;
        let rate = vec3(s.omega).norm();
        let effort: f64 = action.iter().map(|x| f64::from(*x).powi(2)).sum();
        let finite = [e_p, e_v, cos_tilt, rate].iter().all(|x| x.is_finite());
        let terminated = !finite
            || e_p > t.max_distance_m
            || cos_tilt < t.max_tilt_terminate_deg.to_radians().cos()
            || (t.terminate_on_ground
                && t.targets == Targets::Random
                && s.header.flags & skyloop_types::flags::ON_GROUND != 0);
        let mut reward = g.action_dt
            * (w.alive
                - w.position * e_p
                - w.velocity * e_v
                - w.tilt * (1.0 - cos_tilt)
                - w.rate * rate
                - w.effort * effort);
        if terminated {
            reward -= w.crash;
        }
        if !reward.is_finite() {
            reward = -w.crash;
        }
        let ending = Ending {
            terminated,
            truncated: !terminated && self.steps >= g.episode_steps,
        };
        self.ended = ending.terminated || ending.truncated;
        (reward, ending)
    }

    /// The observation of the current tick (docs/training.md, "Observations").
    pub fn observe(&self, g: &Ground, obs: &mut [f32]) {
        let (p, v, q, omega) = match (g.cfg.train.observe, &self.out.1) {
            (Observe::Measurement, Some(m)) => (m.p, m.v, m.q, m.omega),
            _ => {
                let s = &self.out.0;
                (s.p, s.v, s.q, s.omega)
            }
        };
        let r = quat(q).to_rotation_matrix();
        let mut at = 0;
        let mut put = |x: f64| {
            obs[at] = x as f32;
            at += 1;
        };
        for (x, r) in p
            .iter()
            .zip(self.reference.p)
            .chain(v.iter().zip(self.reference.v))
        {
            put(x - r);
        }
        for i in 0..3 {
            for j in 0..3 {
                put(r.matrix()[(i, j)]);
            }
        }
        omega.iter().for_each(|x| put(*x));
        if g.cfg.train.observe_wind {
            self.wind_now.iter().for_each(|x| put(*x));
        }
    }

    /// The current tick's state.
    pub fn state(&self) -> &VehicleState {
        &self.out.0
    }
}

/// A point drawn uniformly in the unit ball.
fn in_ball(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let p = Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0));
        if p.norm_squared() <= 1.0 {
            return p;
        }
    }
}
