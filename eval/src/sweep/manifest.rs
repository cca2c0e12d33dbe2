//! A sweep's folder: `manifest.json` (every task, what it sets on the base configuration and
//! the hash of what it flies), `sweep.sbatch` (a Slurm array over the tasks), `results/`
//! (one file per finished task) and `logs/` (the array jobs' output).

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow, bail};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use skyloop_types::Config;

use super::spec::{Failure, PlannedTask, Slurm, StudyAxes};

pub const MANIFEST: &str = "manifest.json";
pub const SBATCH: &str = "sweep.sbatch";
pub const RESULTS: &str = "results";
pub const LOGS: &str = "logs";
/// The manifest's layout; a reader refuses others.
const FORMAT: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub name: String,
    /// Over every task's hash, in order: it changes exactly when some task would fly otherwise.
    pub hash: String,
    pub base: Config,
    pub failure: Failure,
    pub slurm: Slurm,
    pub studies: Vec<StudyAxes>,
    pub tasks: Vec<Task>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    pub index: usize,
    #[serde(flatten)]
    pub planned: PlannedTask,
    /// SHA-256 (first 16 bytes, hex) of the controller, the resolved configuration and the
    /// failure criteria: what decides the task's result.
    pub hash: String,
}

fn hex16(digest: &[u8]) -> String {
    digest[..16].iter().map(|b| format!("{b:02x}")).collect()
}

impl Manifest {
    /// Resolves and hashes every task; a configuration a task cannot take is refused here,
    /// naming the task, so that no array job fails on it.
    pub fn new(
        name: &str,
        base: Config,
        failure: Failure,
        slurm: Slurm,
        studies: Vec<StudyAxes>,
        planned: Vec<PlannedTask>,
    ) -> anyhow::Result<Self> {
        let mut all = Sha256::new();
        let mut tasks = Vec::with_capacity(planned.len());
        for (index, planned) in planned.into_iter().enumerate() {
            let cfg = resolve(&base, index, &planned)?;
            let hash = task_hash(&planned.controller, &cfg, &failure);
            all.update(hash.as_bytes());
            tasks.push(Task {
                index,
                planned,
                hash,
            });
        }
        slurm.chunk(tasks.len())?;
        Ok(Self {
            format: FORMAT,
            name: name.into(),
            hash: hex16(&all.finalize()),
            base,
            failure,
            slurm,
            studies,
            tasks,
        })
    }

    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "reading {} (is {} a sweep folder? `skyloop sweep plan` makes one)",
                path.display(),
                dir.display()
            )
        })?;
        let m: Self = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep manifest", path.display()))?;
        if m.format != FORMAT {
            bail!(
                "{}: manifest format {} is not this skyloop's ({FORMAT}): plan the sweep again",
                path.display(),
                m.format
            );
        }
        Ok(m)
    }

    /// The configuration task `index` flies.
    pub fn config(&self, index: usize) -> anyhow::Result<Config> {
        resolve(&self.base, index, &self.tasks[index].planned)
    }

    /// The task at `index`, or why there is none.
    pub fn task(&self, index: usize) -> anyhow::Result<&Task> {
        self.tasks.get(index).ok_or_else(|| {
            anyhow!(
                "task index {index} is out of range: the sweep `{}` has {} tasks (0..={})",
                self.name,
                self.tasks.len(),
                self.tasks.len().saturating_sub(1)
            )
        })
    }

    /// Writes the plan into `dir`. A folder holding results of another plan is refused
    /// unless `force` (whose stale results are then flown again, task by task).
    pub fn write(&self, dir: &Path, binary: &Path, force: bool) -> anyhow::Result<()> {
        // `#SBATCH --output=` takes no quotes.
        if dir.to_string_lossy().chars().any(char::is_whitespace) {
            bail!(
                "{}: a sweep folder's path may not hold spaces (Slurm's #SBATCH --output line cannot quote them)",
                dir.display()
            );
        }
        if let Ok(old) = Self::read(dir)
            && old.hash != self.hash
        {
            let finished = result_files(dir)?;
            if finished > 0 && !force {
                bail!(
                    "{} holds {finished} finished results of another plan of `{}` (manifest {} there, {} now): \
                     plan into a new folder, or pass --force to replace the plan (each task whose hash changed flies again)",
                    dir.display(),
                    old.name,
                    old.hash,
                    self.hash
                );
            }
        }
        for sub in [RESULTS, LOGS] {
            let d = dir.join(sub);
            std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        }
        write_atomic(&dir.join(MANIFEST), serde_json::to_string(self)?.as_bytes())?;
        write_atomic(
            &dir.join(SBATCH),
            self.sbatch(&std::path::absolute(dir)?, binary)?.as_bytes(),
        )
    }

    /// The Slurm array: job j runs tasks j·k … j·k + k − 1, one after the other, with the
    /// manifest's hash, so that a job of an older plan refuses to run against a newer one.
    pub fn sbatch(&self, dir: &Path, binary: &Path) -> anyhow::Result<String> {
        let n = self.tasks.len();
        let k = self.slurm.chunk(n)?;
        let jobs = n.div_ceil(k).max(1);
        let q = |p: &Path| shell_quote(&p.display().to_string());
        let mut s = format!(
            "#!/bin/sh\n\
             # skyloop sweep `{name}`: {n} tasks, {k} per array job. Submit with\n\
             #   sbatch {script}\n\
             # then, when it is done: skyloop sweep collect {dir_q}\n\
             #SBATCH --job-name=skyloop-{name}\n\
             #SBATCH --array=0-{last}%{throttle}\n\
             #SBATCH --cpus-per-task=1\n\
             #SBATCH --output={logs}/%A_%a.out\n",
            name = self.name,
            script = q(&dir.join(SBATCH)),
            dir_q = q(dir),
            last = jobs - 1,
            throttle = self.slurm.throttle,
            logs = dir.join(LOGS).display(),
        );
        if let Some(p) = &self.slurm.partition {
            s += &format!("#SBATCH --partition={p}\n");
        }
        if let Some(t) = &self.slurm.time {
            s += &format!("#SBATCH --time={t}\n");
        }
        for e in &self.slurm.extra {
            s += &format!("#SBATCH {e}\n");
        }
        s += &format!(
            "set -eu\n\
             exec {bin} sweep task {dir_q} --index $((SLURM_ARRAY_TASK_ID * {k})) --count {k} --manifest-hash {hash}\n",
            bin = q(binary),
            dir_q = q(dir),
            hash = self.hash,
        );
        Ok(s)
    }
}

fn resolve(base: &Config, index: usize, t: &PlannedTask) -> anyhow::Result<Config> {
    let origin = format!("study `{}`, task {index} ({})", t.study, point_text(t));
    Ok(base.with_values(&t.set, &origin)?)
}

/// `mass_factor = 0.7, seed = 3`: a task's point as people read it (its controller aside).
pub fn point_text(t: &PlannedTask) -> String {
    t.point
        .iter()
        .filter(|(k, _)| *k != "controller")
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn task_hash(controller: &str, cfg: &Config, failure: &Failure) -> String {
    let bytes = serde_json::to_vec(&(controller, cfg, failure)).expect("a config is JSON");
    hex16(&Sha256::digest(&bytes))
}

/// How many results `dir` holds.
fn result_files(dir: &Path) -> anyhow::Result<usize> {
    let d = dir.join(RESULTS);
    if !d.exists() {
        return Ok(0);
    }
    Ok(std::fs::read_dir(&d)
        .with_context(|| format!("reading {}", d.display()))?
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "json"))
        .count())
}

/// Writes beside `path`, then renames over it: a reader (or a killed writer) never leaves or
/// sees half a file, on a local or a shared filesystem.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let name = path
        .file_name()
        .expect("a file path")
        .to_string_lossy()
        .into_owned();
    let tmp: PathBuf = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

/// `'…'` for sh, with `'` as `'\''`.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}
