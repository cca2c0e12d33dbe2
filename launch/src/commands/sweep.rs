//! `skyloop sweep`: plan a spec into a folder, fly its tasks (here or as a Slurm array), collect.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use skyloop_eval::sweep;
use skyloop_types::Config;

use super::args::ConfigArgs;

#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    after_help = "A spec (TOML) names the sweep and its studies: each a grid of axes (controller, seed, turbulence, \
mass_factor, inertia_factor, trajectory or any configuration key), crossed with N random draws from stated ranges. \
With no spec: the embedded eval/sweeps/paper-gaps.toml (boundary-layer width, mass error, turbulence). \
A folder holds the plan (manifest.json, sweep.sbatch), results/<index>.json and, after collect, summary.json, \
sweep.csv, sweep.md, timing.json and figures/. docs/sweeps.md tells how to run one on a cluster."
)]
pub struct SweepCli {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    #[command(flatten)]
    pub run: SweepRunArgs,
}

#[derive(Subcommand)]
pub enum SweepCommand {
    /// Expand a spec into DIR/manifest.json (every task, its configuration changes, their hash) and DIR/sweep.sbatch (a Slurm array over the tasks).
    Plan(SweepPlanArgs),
    /// Fly tasks of a planned sweep in this process and write DIR/results/<index>.json (what each array job runs); a task whose result is up to date is not flown again.
    Task(SweepTaskArgs),
    /// Aggregate a sweep folder's results per study, controller and axis value: summary.json, sweep.csv, sweep.md, timing.json, figures/.
    Collect(SweepCollectArgs),
    /// Plan, fly every pending task on all cores of this machine, collect.
    Run(SweepRunArgs),
}

/// What `plan` and `run` share: the spec, the base configuration, the folder.
#[derive(Args)]
pub struct SweepPlanCommon {
    /// The sweep spec (TOML); default: the embedded eval/sweeps/paper-gaps.toml.
    pub spec: Option<PathBuf>,
    /// The base configuration instead of the spec's `config`; --set, --seed and --duration apply after the spec's `set`.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Replace a different plan whose results the folder holds (a task whose hash changed flies again).
    #[arg(long)]
    pub force: bool,
}

impl SweepPlanCommon {
    /// The spec, and its base: the spec's (or --config's) configuration, the spec's `set`,
    /// then the command line's.
    fn load(&self) -> anyhow::Result<(sweep::spec::Spec, Config)> {
        let source = sweep::SpecSource::load(self.spec.as_deref())?;
        let base = source
            .spec
            .base(&source.dir, self.config.config.as_deref())?;
        Ok((source.spec, self.config.overrides.apply(&base)?))
    }
}

#[derive(Args)]
pub struct SweepPlanArgs {
    #[command(flatten)]
    pub common: SweepPlanCommon,
    /// The sweep folder (made if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// At most N array jobs at once (the `%` of --array), instead of the spec's slurm.throttle.
    #[arg(long, value_name = "N")]
    pub throttle: Option<usize>,
    /// Tasks per array job, instead of the spec's slurm.tasks_per_job (0: the fewest that fit slurm.max_array_size).
    #[arg(long, value_name = "K")]
    pub tasks_per_job: Option<usize>,
    /// The Slurm partition, instead of the spec's slurm.partition.
    #[arg(long)]
    pub partition: Option<String>,
    /// The skyloop the array jobs run (default: this one); on a cluster, a path every node sees.
    #[arg(long, value_name = "FILE")]
    pub binary: Option<PathBuf>,
}

#[derive(Args)]
pub struct SweepRunArgs {
    #[command(flatten)]
    pub common: SweepPlanCommon,
    /// The sweep folder.
    #[arg(long, value_name = "DIR", default_value = "out/sweep")]
    pub out: PathBuf,
    /// Tasks flown at once (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub jobs: usize,
    /// Print summary.json instead of the tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct SweepTaskArgs {
    /// The sweep folder (its manifest.json).
    pub dir: PathBuf,
    /// The task to fly (0-based, as in the manifest).
    #[arg(long, value_name = "I")]
    pub index: usize,
    /// Fly tasks I .. I+K−1 (clipped to the plan), one after the other.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub count: usize,
    /// Refuse unless the folder's plan is this one (the array script passes its own).
    #[arg(long, value_name = "HASH")]
    pub manifest_hash: Option<String>,
}

#[derive(Args)]
pub struct SweepCollectArgs {
    /// The sweep folder.
    pub dir: PathBuf,
    /// Print summary.json instead of the tables.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: SweepCli) -> anyhow::Result<()> {
    let this = || std::env::current_exe().context("finding this skyloop's path");
    let print =
        |(summary, timing): (sweep::collect::SweepSummary, _), dir: &std::path::Path, json| {
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{}", sweep::summary_text(&summary, &timing, dir));
            }
            anyhow::Ok(())
        };
    match a.command.unwrap_or(SweepCommand::Run(a.run)) {
        SweepCommand::Run(r) => {
            let (spec, base) = r.common.load()?;
            let result = sweep::run_local(
                &spec,
                base,
                &r.out,
                &this()?,
                r.common.force,
                r.jobs,
                r.json,
            )?;
            print(result, &r.out, r.json)
        }
        SweepCommand::Plan(p) => {
            let (mut spec, base) = p.common.load()?;
            let slurm = &mut spec.slurm;
            slurm.throttle = p.throttle.unwrap_or(slurm.throttle);
            slurm.tasks_per_job = p.tasks_per_job.unwrap_or(slurm.tasks_per_job);
            slurm.partition = p.partition.or(slurm.partition.take());
            let binary = match p.binary {
                Some(b) => std::path::absolute(b)?,
                None => this()?,
            };
            let m = sweep::plan(&spec, base, &p.out, &binary, p.common.force)?;
            print!("{}", sweep::plan_text(&m, &p.out));
            Ok(())
        }
        SweepCommand::Task(t) => {
            sweep::task::command(&t.dir, t.index, t.count, t.manifest_hash.as_deref())
        }
        SweepCommand::Collect(c) => print(sweep::collect::command(&c.dir)?, &c.dir, c.json),
    }
}
