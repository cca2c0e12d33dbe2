//! One environment of the batch: a vehicle's episode in its own wind, with its own sensors and,
//! for the actions that need them, its own copy of the law's controllers.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skyloop_plant::node::{measure, state_sample};
use skyloop_plant::sensors::SensorStage;
use skyloop_plant::{Command, Plant, PlantState};
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::{arr3, quat, vec3};
use skyloop_types::{Measurement, Reference, Targets, VehicleState, source};
use skyloop_wind::Dryden;

use crate::Ground;
use crate::act::{self, Controls, View};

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
    controls: Controls,
    /// Sum of the squared position errors of the episode's ticks flown, and how many.
    squares: f64,
    ticks_seen: u64,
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
            controls: Controls::new(g),
            squares: 0.0,
            ticks_seen: 0,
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
        self.controls = Controls::new(g);
        (self.squares, self.ticks_seen) = (0.0, 0);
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
        let (state, measured) = &self.out;
        self.squares += (vec3(state.p) - vec3(self.reference.p)).norm_squared();
        self.ticks_seen += 1;
        let view = View {
            state,
            measured: measured.as_ref(),
            reference: &self.reference,
            wind: self.wind_now.into(),
        };
        let cmd = self.controls.command(g, self.tick, &view, action);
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
        let (state, measured) = &self.out;
        let view = View {
            state,
            measured: measured.as_ref(),
            reference: &self.reference,
            wind: self.wind_now.into(),
        };
        act::observe(g, &view, obs);
    }

    /// The RMS of the 3D position error over every tick flown in the episode so far, m (as a
    /// run's summary counts it: each commanded tick's state against its reference).
    pub fn rms(&self) -> f64 {
        (self.squares / self.ticks_seen.max(1) as f64).sqrt()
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
