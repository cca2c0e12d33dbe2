//! `skyloop._skyloop.Batch`: the training ground's batch ([`skyloop_train::Batch`]) behind
//! numpy arrays the caller allocates once. `skyloop.VectorEnv` (skyloop/training.py) is the
//! Gymnasium face of it.

use std::path::Path;
use std::sync::Mutex;

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pythonize::{depythonize, pythonize};
use skyloop_train::act::{Controls, View, observe};
use skyloop_train::{Autoreset, Batch, Env, Ground, Outputs, Seeds};
use skyloop_types::{ActionKind, Config, Measurement, Observe, Reference, VehicleState};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn anyhow_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

/// The batch behind a lock: a Python object may be shared between threads, the batch's
/// threads are its own.
#[pyclass(name = "Batch")]
pub struct PyBatch {
    batch: Mutex<Batch>,
}

impl PyBatch {
    fn with_env<T>(&self, i: usize, f: impl FnOnce(&Env) -> T) -> PyResult<T> {
        let batch = self.batch();
        if i >= batch.num_envs() {
            return Err(value_error(format!(
                "env {i}: the batch has {} envs",
                batch.num_envs()
            )));
        }
        Ok(f(batch.env(i)))
    }

    fn batch(&self) -> std::sync::MutexGuard<'_, Batch> {
        // A step that panicked left the batch mid-step: refuse it rather than fly on.
        self.batch.lock().expect("a step of this batch panicked")
    }
}

#[pymethods]
impl PyBatch {
    /// `num_envs` envs of the configuration in `config` (a TOML file; the defaults without
    /// one) with `overrides` (`key=value`, as `--set` takes them), on `threads` threads;
    /// `autoreset` is "next_step" or "disabled".
    #[new]
    #[pyo3(signature = (num_envs, config = None, overrides = Vec::new(), threads = 1, autoreset = "next_step"))]
    fn new(
        num_envs: usize,
        config: Option<&str>,
        overrides: Vec<String>,
        threads: usize,
        autoreset: &str,
    ) -> PyResult<Self> {
        let base = match config {
            Some(path) => Config::load(Path::new(path)).map_err(value_error)?,
            None => Config::default(),
        };
        let cfg = base.with_overrides(&overrides).map_err(value_error)?;
        let autoreset = match autoreset {
            "next_step" => Autoreset::NextStep,
            "disabled" => Autoreset::Disabled,
            other => {
                return Err(value_error(format!(
                    "autoreset = {other:?}: one of \"next_step\", \"disabled\""
                )));
            }
        };
        let batch = Batch::new(&cfg, num_envs, threads, autoreset).map_err(anyhow_error)?;
        Ok(Self {
            batch: Mutex::new(batch),
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch().num_envs()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch().ground().obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.batch().ground().act_dim()
    }

    /// Seconds an action is held.
    #[getter]
    fn action_dt(&self) -> f64 {
        self.batch().ground().action_dt
    }

    /// Steps of a full episode.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.batch().ground().episode_steps
    }

    /// The configuration in effect, as TOML.
    fn config(&self) -> String {
        self.batch().ground().cfg.to_toml()
    }

    /// Begins new episodes (those `mask` selects, or all), writing their observations into
    /// `obs`; `seed` seeds env i with seed + i, `seeds` each env with its own. The GIL is
    /// released meanwhile.
    #[pyo3(signature = (obs, seed = None, mask = None, seeds = None))]
    fn reset(
        &self,
        py: Python<'_>,
        mut obs: PyReadwriteArray2<'_, f32>,
        seed: Option<u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        seeds: Option<PyReadonlyArray1<'_, u64>>,
    ) -> PyResult<()> {
        let obs = obs.as_slice_mut().map_err(value_error)?;
        let seeds = match (seed, &seeds) {
            (Some(_), Some(_)) => return Err(value_error("seed or seeds, not both")),
            (Some(s), None) => Some(Seeds::Base(s)),
            (None, Some(each)) => Some(Seeds::Each(each.as_slice().map_err(value_error)?)),
            (None, None) => None,
        };
        let mask = match &mask {
            Some(m) => Some(m.as_slice().map_err(value_error)?),
            None => None,
        };
        let mut guard = self.batch();
        let batch: &mut Batch = &mut guard;
        py.detach(|| batch.reset(seeds, mask, obs))
            .map_err(anyhow_error)
    }

    /// One step of every env, its outputs written into the arrays given; the GIL is released
    /// for the whole batch.
    fn step(
        &self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let actions = actions.as_slice().map_err(value_error)?;
        let out = Outputs {
            obs: obs.as_slice_mut().map_err(value_error)?,
            reward: reward.as_slice_mut().map_err(value_error)?,
            terminated: terminated.as_slice_mut().map_err(value_error)?,
            truncated: truncated.as_slice_mut().map_err(value_error)?,
        };
        let mut guard = self.batch();
        let batch: &mut Batch = &mut guard;
        py.detach(|| batch.step(actions, out)).map_err(anyhow_error)
    }

    /// Env `i`'s current state as `skyloop sim`'s summary hashes a final state.
    fn state_hash(&self, i: usize) -> PyResult<String> {
        self.with_env(i, |e| skyloop_logger::state_hash(e.state()))
    }

    /// The RMS of env `i`'s 3D position error over every tick of its episode so far, m, as a
    /// run's summary counts it (`rms.xyz`).
    fn rms(&self, i: usize) -> PyResult<f64> {
        self.with_env(i, Env::rms)
    }

    /// Seconds spent so far in each part of a step, summed over the threads.
    fn timing<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.batch().timing();
        let d = PyDict::new(py);
        for (name, v) in [
            ("wind", t.wind),
            ("control", t.control),
            ("physics", t.physics),
            ("sensors", t.sensors),
            ("observe", t.observe),
        ] {
            d.set_item(name, v.as_secs_f64())?;
        }
        Ok(d)
    }
}

/// `skyloop._skyloop.Interface`: the training ground's observation and action for a node of the
/// graph ([`skyloop_train::act`]), so that a trained policy flown in the graph (`skyloop.fly`)
/// sees what it saw in the env and commands what it commanded there.
#[pyclass(name = "Interface")]
pub struct PyInterface {
    ground: Ground,
    controls: Mutex<Controls>,
}

/// A dict of a sample's fields as the sample (`what` names it in the error).
fn sample<T: serde::de::DeserializeOwned>(what: &str, d: &Bound<'_, PyAny>) -> PyResult<T> {
    depythonize(d).map_err(|e| value_error(format!("{what}: {e}")))
}

/// The reference a node has, or, before the mission's first, one that holds the vehicle where
/// it is.
fn reference_or_here(
    reference: Option<&Bound<'_, PyAny>>,
    state: &VehicleState,
) -> PyResult<Reference> {
    match reference {
        Some(r) if !r.is_none() => sample("reference", r),
        _ => Ok(Reference {
            p: state.p,
            ..Default::default()
        }),
    }
}

#[pymethods]
impl PyInterface {
    /// The interface of the run `node` is in: its configuration's `[train]` section.
    #[new]
    fn new(node: PyRef<'_, crate::PyNode>) -> PyResult<Self> {
        let ground = Ground::new(&node.launch.config).map_err(anyhow_error)?;
        if ground.cfg.train.observe_wind {
            return Err(value_error(
                "train.observe_wind = true: a node of the graph is not handed the wind; train without it to fly in the graph",
            ));
        }
        if !matches!(
            ground.cfg.train.action,
            ActionKind::Attitude | ActionKind::Position
        ) {
            return Err(value_error(
                "train.action: a policy flies as the graph's position node with the \"attitude\" or \"position\" action (\"thrust_torque\" and \"residual\" command the motors, the attitude node's place)",
            ));
        }
        let controls = Mutex::new(Controls::new(&ground));
        Ok(Self { ground, controls })
    }

    /// Physics ticks an action is held (`train.action_rate_hz`).
    #[getter]
    fn ticks_per_action(&self) -> u64 {
        self.ground.ticks_per_action
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.ground.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.ground.act_dim()
    }

    /// The observation of a tick's `state` and `reference` (and, observing measurements, its
    /// `measured`), as the env gives it.
    #[pyo3(signature = (state, reference, measured = None))]
    fn observe<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'_, PyAny>,
        reference: Option<&Bound<'_, PyAny>>,
        measured: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let handed = self.handed(state, reference, measured)?;
        let mut obs = vec![0.0f32; self.ground.obs_dim()];
        observe(&self.ground, &handed.view(), &mut obs);
        Ok(PyArray1::from_vec(py, obs))
    }

    /// The attitude setpoint (a dict of its fields, no header) that `action` asks for at tick
    /// `tick`, as the env flies it: call it every tick with the action held, since the position
    /// action's law keeps its state from tick to tick.
    #[pyo3(signature = (tick, state, reference, action, measured = None))]
    fn setpoint<'py>(
        &self,
        py: Python<'py>,
        tick: u64,
        state: &Bound<'_, PyAny>,
        reference: Option<&Bound<'_, PyAny>>,
        action: PyReadonlyArray1<'_, f32>,
        measured: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let action = action.as_slice().map_err(value_error)?;
        let want = self.ground.act_dim();
        if action.len() != want || !action.iter().all(|a| a.is_finite()) {
            return Err(value_error(format!(
                "action {action:?}: {want} finite values (each clamped to [-1, 1])"
            )));
        }
        let handed = self.handed(state, reference, measured)?;
        let mut controls = self
            .controls
            .lock()
            .expect("a setpoint of this node panicked");
        let sp = (controls.setpoint(&self.ground, tick, &handed.view(), action))
            .expect("new() admits only the actions flown through a setpoint");
        let d = pythonize(py, &sp).map_err(value_error)?;
        d.cast::<PyDict>()?.del_item("header")?;
        Ok(d)
    }
}

/// A tick's samples as a node is handed them, parsed.
struct Handed {
    state: VehicleState,
    reference: Reference,
    measured: Option<Measurement>,
}

impl Handed {
    /// What the env's code reads of them; a node of the graph is not handed the wind.
    fn view(&self) -> View<'_> {
        View {
            state: &self.state,
            measured: self.measured.as_ref(),
            reference: &self.reference,
            wind: [0.0; 3],
        }
    }
}

impl PyInterface {
    fn handed(
        &self,
        state: &Bound<'_, PyAny>,
        reference: Option<&Bound<'_, PyAny>>,
        measured: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Handed> {
        let state: VehicleState = sample("state", state)?;
        let reference = reference_or_here(reference, &state)?;
        let measured = match (self.ground.cfg.train.observe, measured) {
            (_, Some(m)) if !m.is_none() => Some(sample("measured", m)?),
            (Observe::Measurement, _) => {
                return Err(value_error(
                    "train.observe = \"measurement\": give the tick's measurement",
                ));
            }
            _ => None,
        };
        Ok(Handed {
            state,
            reference,
            measured,
        })
    }
}
