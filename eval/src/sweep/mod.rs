//! Sweeps (docs/sweeps.md): a spec expanded into a plan in a folder (`plan`), each task flown
//! on its own (`task`: a Slurm array job, or a thread of the local runner), the results
//! aggregated (`collect`). One code path serves a laptop and a cluster: the same plan gives
//! the same summary, byte for byte, wherever its tasks flew.

pub mod collect;
pub mod manifest;
pub mod spec;
pub mod task;

use std::path::{Path, PathBuf};

use skyloop_types::Config;

use collect::{SweepSummary, Timing};
use manifest::Manifest;
use spec::Spec;

/// What `skyloop sweep` flies when given no spec: what the paper leaves open.
pub const DEFAULT_SPEC: &str = include_str!("../../sweeps/paper-gaps.toml");

/// A spec and where it came from.
pub struct SpecSource {
    pub spec: Spec,
    /// The folder a spec's `config` is relative to.
    pub dir: PathBuf,
}

impl SpecSource {
    /// The file at `path`, or the embedded default spec.
    pub fn load(path: Option<&Path>) -> anyhow::Result<Self> {
        Ok(match path {
            Some(p) => Self {
                spec: Spec::load(p)?,
                dir: p.parent().map_or_else(PathBuf::new, Path::to_path_buf),
            },
            None => Self {
                spec: Spec::parse(DEFAULT_SPEC, "the embedded eval/sweeps/paper-gaps.toml")?,
                dir: PathBuf::new(),
            },
        })
    }
}

/// Expands `spec` on `base` and writes the plan into `dir`; `binary` is the skyloop the
/// array jobs run.
pub fn plan(
    spec: &Spec,
    base: Config,
    dir: &Path,
    binary: &Path,
    force: bool,
) -> anyhow::Result<Manifest> {
    let (studies, tasks) = spec.expand(&base)?;
    let m = Manifest::new(
        &spec.name,
        base,
        spec.failure.clone(),
        spec.slurm.clone(),
        studies,
        tasks,
    )?;
    m.write(dir, binary, force)?;
    Ok(m)
}

/// The sweep on this machine: the plan, its pending tasks on `jobs` threads (0: all cores),
/// then `collect`.
pub fn run_local(
    spec: &Spec,
    base: Config,
    dir: &Path,
    binary: &Path,
    force: bool,
    jobs: usize,
    quiet: bool,
) -> anyhow::Result<(SweepSummary, Timing)> {
    let m = plan(spec, base, dir, binary, force)?;
    task::run_pending(&m, dir, jobs, quiet)?;
    collect::command(dir)
}

/// What `plan` says it did.
pub fn plan_text(m: &Manifest, dir: &Path) -> String {
    let k = m.slurm.chunk(m.tasks.len()).expect("checked when planned");
    let studies: Vec<String> = m
        .studies
        .iter()
        .map(|s| {
            let n = m.tasks.iter().filter(|t| t.planned.study == s.name).count();
            format!("{} ({n})", s.name)
        })
        .collect();
    let d = dir.display();
    format!(
        "planned `{}`: {} tasks in {} (studies: {}), plan {}\n\
         on a Slurm cluster: sbatch {d}/{} ({} array jobs of {k} task(s), at most {} at once)\n\
         on this machine:    skyloop sweep run (same spec and options) --out {d}\n\
         then:               skyloop sweep collect {d}\n",
        m.name,
        m.tasks.len(),
        d,
        studies.join(", "),
        m.hash,
        manifest::SBATCH,
        m.tasks.len().div_ceil(k),
        m.slurm.throttle,
    )
}

/// What `collect` and the local runner print: the tables, what is missing, the cost.
pub fn summary_text(s: &SweepSummary, t: &Timing, dir: &Path) -> String {
    let mut out = collect::markdown(s);
    if !s.missing.is_empty() {
        out += &format!(
            "missing: {} tasks without a result: {}\n",
            s.missing.len(),
            collect::first_of(&s.missing, 20)
        );
    }
    if let Some(w) = &t.task_wall_s {
        out += &format!(
            "cost: {} tasks of {:.1} s simulated, {:.2} s each (median; p95 {:.2} s), {:.1} core-minutes\n",
            t.flown,
            t.task_sim_s,
            w.median,
            w.p95,
            t.cpu_s / 60.0
        );
    }
    out += &format!("wrote {}\n", dir.display());
    out
}
