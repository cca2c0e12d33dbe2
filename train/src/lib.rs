//! The training ground: a batch of vehicles on the plant, the wind, the sensors and the laws that
//! the graph flies, stepped as one vector environment (docs/training.md; the Python binding is
//! `skyloop.VectorEnv`).
//!
//! The batch is split into shards, one rapier world each, stepped side by side on a pool of
//! threads. Each vehicle is collision-filtered from the others, so its flight is bit for bit the
//! one it would fly alone ([`skyloop_plant`]'s "Fleets"), and each env draws its wind, sensor
//! noise, start and target from its own seed ([`env::episode_seed`]): the same seed and actions
//! give the same observations whatever the batch size and the number of threads.

#![forbid(unsafe_code)]

pub mod act;
pub mod env;

use std::time::{Duration, Instant};

use anyhow::Context as _;
use nalgebra::Vector3;
use rayon::prelude::*;
use skyloop_control::Law;
use skyloop_plant::{Command, Plant, PlantState};
use skyloop_types::convert::{quat_from_euler_zyx, vec3};
use skyloop_types::{ActionKind, Config, Observe};
use skyloop_wind::Dryden;

pub use env::{Ending, Env, episode_seed};

/// Observation width without the wind: position and velocity error, the attitude as a
/// rotation matrix (row-major, body to world), the body rate.
pub const OBS_STATE: usize = 3 + 3 + 9 + 3;

/// What every env of the batch shares: the configuration and what follows from it.
pub struct Ground {
    pub cfg: Config,
    pub law: &'static Law,
    pub dt: f64,
    /// Seconds an action is held.
    pub action_dt: f64,
    pub ticks_per_action: u64,
    pub episode_steps: u64,
    pub hover_thrust: f64,
    /// The scenario's initial state (the start of mission episodes).
    pub initial: PlantState,
}

impl Ground {
    /// What `cfg` makes of the training ground, checked.
    pub fn new(cfg: &Config) -> anyhow::Result<Self> {
        let t = &cfg.train;
        if t.observe == Observe::Measurement && cfg.sensors.model().is_none() {
            anyhow::bail!(
                "train.observe = \"measurement\" needs the sensor stage: set sensors.preset (\"mocap\" or \"gnss-imu\")"
            );
        }
        let law = skyloop_control::laws::named(&t.law).context("train.law")?;
        let s = &cfg.scenario;
        let [r, p, y] = s.initial_euler_deg.map(f64::to_radians);
        let ticks_per_action = s.ticks_per_update(t.action_rate_hz);
        Ok(Self {
            cfg: cfg.clone(),
            law,
            dt: s.dt_s,
            action_dt: ticks_per_action as f64 * s.dt_s,
            ticks_per_action,
            episode_steps: ((t.episode_s * t.action_rate_hz).round() as u64).max(1),
            hover_thrust: cfg.vehicle.mass_kg * cfg.vehicle.gravity_mps2,
            initial: PlantState {
                p: vec3(s.initial_position_m),
                v: Vector3::zeros(),
                q: quat_from_euler_zyx(r, p, y),
                omega: Vector3::zeros(),
                on_ground: false,
            },
        })
    }

    /// The collective thrust of a thrust action `x` ∈ [−1, 1]: hover thrust at 0.
    pub fn thrust(&self, x: f64) -> f64 {
        self.hover_thrust * (1.0 + x * self.cfg.train.thrust_range)
    }

    fn dryden(&self, seed: u64) -> Dryden {
        Dryden::new(
            &self.cfg.wind,
            self.dt,
            self.cfg.mission.hover_position_m[2],
            seed,
        )
    }

    pub fn obs_dim(&self) -> usize {
        OBS_STATE + if self.cfg.train.observe_wind { 3 } else { 0 }
    }

    pub fn act_dim(&self) -> usize {
        match self.cfg.train.action {
            ActionKind::Position => 3,
            ActionKind::ThrustTorque | ActionKind::Attitude | ActionKind::Residual => 4,
        }
    }
}

/// One rapier world's envs.
struct Shard {
    plant: Plant,
    /// The first env's index in the batch.
    first: usize,
    envs: Vec<Env>,
    loads: Vec<(Command, Vector3<f64>)>,
    timing: Timing,
}

/// Where a batch's time went, summed over its threads (so, with two, up to twice the wall time).
#[derive(Debug, Clone, Copy, Default)]
pub struct Timing {
    /// Dryden wind.
    pub wind: Duration,
    /// Actions to commands (the law, when the action needs it).
    pub control: Duration,
    /// rapier's step.
    pub physics: Duration,
    /// States, sensors and references of the new tick.
    pub sensors: Duration,
    /// Rewards, endings, observations and resets.
    pub observe: Duration,
}

impl std::ops::AddAssign for Timing {
    fn add_assign(&mut self, o: Timing) {
        self.wind += o.wind;
        self.control += o.control;
        self.physics += o.physics;
        self.sensors += o.sensors;
        self.observe += o.observe;
    }
}

/// A step's outputs, one row (or value) per env.
pub struct Outputs<'a> {
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
}

/// What to do with an env whose episode ended (Gymnasium's autoreset modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// The next step begins a new episode, ignoring its action (reward 0, neither ended).
    NextStep,
    /// Only [`Batch::reset`] begins a new episode.
    Disabled,
}

/// How [`Batch::reset`] seeds its envs; env `i`'s `e`-th episode since flies
/// [`episode_seed`]`(its seed, e)`.
#[derive(Debug, Clone, Copy)]
pub enum Seeds<'a> {
    /// Env `i` gets `s + i` (Gymnasium's convention for one seed).
    Base(u64),
    /// One seed an env.
    Each(&'a [u64]),
}

/// The batch.
pub struct Batch {
    ground: Ground,
    shards: Vec<Shard>,
    pool: rayon::ThreadPool,
    autoreset: Autoreset,
    num_envs: usize,
}

impl Batch {
    /// `num_envs` envs of `cfg` on `threads` threads (each a rapier world of its share), seeded
    /// with `cfg.seed`; [`Batch::reset`] begins their first episodes.
    pub fn new(
        cfg: &Config,
        num_envs: usize,
        threads: usize,
        autoreset: Autoreset,
    ) -> anyhow::Result<Self> {
        if num_envs == 0 {
            anyhow::bail!("num_envs = 0: a batch needs at least one env");
        }
        if threads == 0 {
            anyhow::bail!("threads = 0: a batch needs at least one thread");
        }
        let ground = Ground::new(cfg)?;
        let s = &cfg.scenario;
        let threads = threads.min(num_envs);
        let shards = (0..threads)
            .map(|k| {
                let (first, end) = (k * num_envs / threads, (k + 1) * num_envs / threads);
                let plant = Plant::fleet(&cfg.vehicle, &ground.initial, s.dt_s, end - first)
                    .map_err(|e| anyhow::anyhow!("train: the batch's vehicles: {e}"))?;
                Ok(Shard {
                    plant,
                    first,
                    envs: (first..end)
                        .map(|i| Env::new(&ground, cfg.seed.wrapping_add(i as u64)))
                        .collect(),
                    loads: Vec::with_capacity(end - first),
                    timing: Timing::default(),
                })
            })
            .collect::<anyhow::Result<_>>()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("skyloop-train-{i}"))
            .build()
            .context("starting the batch's threads")?;
        Ok(Self {
            ground,
            shards,
            pool,
            autoreset,
            num_envs,
        })
    }

    pub fn ground(&self) -> &Ground {
        &self.ground
    }

    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Begins a new episode in every env `mask` selects (all without one), writing their
    /// observations into `obs` (the others' rows are left as they are). With `seeds`, those envs
    /// are seeded anew ([`Seeds`]).
    pub fn reset(
        &mut self,
        seeds: Option<Seeds<'_>>,
        mask: Option<&[bool]>,
        obs: &mut [f32],
    ) -> anyhow::Result<()> {
        let width = self.ground.obs_dim();
        self.check_len("obs", obs.len(), width)?;
        if let Some(m) = mask {
            self.check_len("reset_mask", m.len(), 1)?;
        }
        if let Some(Seeds::Each(s)) = seeds {
            self.check_len("seed", s.len(), 1)?;
        }
        let ground = &self.ground;
        let rows = split(obs, &self.shards, width);
        self.pool.install(|| {
            self.shards
                .par_iter_mut()
                .zip(rows)
                .try_for_each(|(shard, obs)| {
                    for (j, env) in shard.envs.iter_mut().enumerate() {
                        if mask.is_some_and(|m| !m[shard.first + j]) {
                            continue;
                        }
                        let i = shard.first + j;
                        if let Some(seeds) = seeds {
                            env.seed = match seeds {
                                Seeds::Base(s) => s.wrapping_add(i as u64),
                                Seeds::Each(s) => s[i],
                            };
                            env.episode = 0;
                        }
                        env.begin(ground, &mut shard.plant, j)?;
                        env.observe(ground, &mut obs[j * width..(j + 1) * width]);
                    }
                    Ok(())
                })
        })
    }

    /// One step of every env on its row of `actions`, each held for the action period.
    pub fn step(&mut self, actions: &[f32], out: Outputs<'_>) -> anyhow::Result<()> {
        let (width, act) = (self.ground.obs_dim(), self.ground.act_dim());
        self.check_len("actions", actions.len(), act)?;
        self.check_len("obs", out.obs.len(), width)?;
        self.check_len("rewards", out.reward.len(), 1)?;
        self.check_len("terminated", out.terminated.len(), 1)?;
        self.check_len("truncated", out.truncated.len(), 1)?;
        if let Some(at) = actions.iter().position(|a| !a.is_finite()) {
            anyhow::bail!(
                "actions[{}][{}] = {}: every action must be finite",
                at / act,
                at % act,
                actions[at]
            );
        }
        let ground = &self.ground;
        let autoreset = self.autoreset;
        let parts = split(out.obs, &self.shards, width)
            .into_iter()
            .zip(split(out.reward, &self.shards, 1))
            .zip(split(out.terminated, &self.shards, 1))
            .zip(split(out.truncated, &self.shards, 1));
        let parts: Vec<_> = parts.collect();
        self.pool.install(|| {
            self.shards.par_iter_mut().zip(parts).try_for_each(
                |(shard, (((obs, reward), terminated), truncated))| {
                    let rows = shard.first * act..(shard.first + shard.envs.len()) * act;
                    shard.step(
                        ground,
                        autoreset,
                        &actions[rows],
                        Outputs {
                            obs,
                            reward,
                            terminated,
                            truncated,
                        },
                    )
                },
            )
        })
    }

    /// Env `i` (its state, its episode's tracking error).
    pub fn env(&self, i: usize) -> &Env {
        let shard = self
            .shards
            .iter()
            .rfind(|s| s.first <= i)
            .expect("env index");
        &shard.envs[i - shard.first]
    }

    /// Where the batch's time went since it was made.
    pub fn timing(&self) -> Timing {
        let mut t = Timing::default();
        for s in &self.shards {
            t += s.timing;
        }
        t
    }

    fn check_len(&self, name: &str, len: usize, width: usize) -> anyhow::Result<()> {
        let want = self.num_envs * width;
        if len != want {
            anyhow::bail!(
                "{name}: {len} values, but {} envs × {width} are {want}",
                self.num_envs
            );
        }
        Ok(())
    }
}

impl Shard {
    fn step(
        &mut self,
        g: &Ground,
        autoreset: Autoreset,
        actions: &[f32],
        out: Outputs<'_>,
    ) -> anyhow::Result<()> {
        let (width, act) = (g.obs_dim(), g.act_dim());
        // Envs that begin a new episode this step still ride through the world's ticks, idle;
        // they are placed anew after them.
        let resetting: Vec<bool> = self
            .envs
            .iter()
            .map(|e| e.ended && autoreset == Autoreset::NextStep)
            .collect();
        for _ in 0..g.ticks_per_action {
            let t0 = Instant::now();
            self.loads.clear();
            self.loads
                .extend(self.envs.iter_mut().map(|e| (Command::default(), e.blow())));
            let t1 = Instant::now();
            for (j, env) in self.envs.iter_mut().enumerate() {
                if !resetting[j] {
                    self.loads[j].0 = env.command(g, &actions[j * act..(j + 1) * act]);
                }
            }
            let t2 = Instant::now();
            self.plant.step_each(self.loads.iter().copied());
            let t3 = Instant::now();
            for (j, env) in self.envs.iter_mut().enumerate() {
                env.advance(g, &self.plant, j);
            }
            let t4 = Instant::now();
            self.timing.wind += t1 - t0;
            self.timing.control += t2 - t1;
            self.timing.physics += t3 - t2;
            self.timing.sensors += t4 - t3;
        }
        let t4 = Instant::now();
        for (j, env) in self.envs.iter_mut().enumerate() {
            let ending = if resetting[j] {
                env.begin(g, &mut self.plant, j)?;
                out.reward[j] = 0.0;
                Ending::default()
            } else {
                let (reward, ending) = env.finish(g, &actions[j * act..(j + 1) * act]);
                out.reward[j] = reward;
                ending
            };
            out.terminated[j] = ending.terminated;
            out.truncated[j] = ending.truncated;
            env.observe(g, &mut out.obs[j * width..(j + 1) * width]);
        }
        self.timing.observe += t4.elapsed();
        Ok(())
    }
}

/// `rows`, `width` values an env, cut into each shard's share.
fn split<'a, T>(mut rows: &'a mut [T], shards: &[Shard], width: usize) -> Vec<&'a mut [T]>
where
    T: 'a,
{
    shards
        .iter()
        .map(|s| {
            let (head, tail) = std::mem::take(&mut rows).split_at_mut(s.envs.len() * width);
            rows = tail;
            head
        })
        .collect()
}
