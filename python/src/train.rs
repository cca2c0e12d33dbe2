//! `skyloop._skyloop.Batch`: the training ground's batch ([`skyloop_train::Batch`]) behind
//! numpy arrays the caller allocates once. `skyloop.VectorEnv` (skyloop/training.py) is the
//! Gymnasium face of it.

use std::path::Path;
use std::sync::Mutex;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skyloop_train::{Autoreset, Batch, Outputs, Seeds};
use skyloop_types::Config;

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
        if i >= self.batch().num_envs() {
            return Err(value_error(format!(
                "env {i}: the batch has {} envs",
                self.batch().num_envs()
            )));
        }
        Ok(skyloop_logger::state_hash(self.batch().state(i)))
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
