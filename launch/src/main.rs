//! `skyloop`: fly the paper's controller and its baselines on the paper's scenario.

// The one unsafe call of the command line is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

use skyloop_eval::{figures, output, sim, sweep, table2};

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use skyloop::graph::launcher::Interrupted;
use skyloop_control::{Law, laws};
use skyloop_types::{Config, SensorPreset, Validate};

#[derive(Parser)]
#[command(
    name = "skyloop",
    version,
    about = "Zero-copy HIL stack for multirotor control: the quaternion I&I adaptive SMC of Alvarez-Munoz et al. and its baselines.",
    after_help = "With no command, skyloop runs `skyloop run`: the paper's scenario as a graph of six processes (launch/sim.toml)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Fly one controller on the scenario in one process (all cores in one loop at the physics rate) and print the summary.
    Sim(SimArgs),
    /// Fly every controller on the same scenario and seed and print Table II beside the paper's.
    Table2(Table2Args),
    /// Sweeps, here or on a cluster: plan a spec into a folder, fly its tasks (on all cores, or as a Slurm array), collect the results. With no subcommand: `sweep run` (default: the paper's open questions).
    Sweep(SweepCli),
    /// Fly every controller over the scenario suite (turbulence, model errors, aggressive trajectories, the rotor profile; eval/sweeps/suite.toml), each on the exact state and on the gnss-imu sensors, over several seeds, on all cores, and print one table.
    Suite(SuiteArgs),
    /// Launch the process graph of a launch file (default: launch/sim.toml, embedded): every node its own process over iceoryx2 shared memory.
    Run(RunArgs),
    /// Check a launch file's graph and print it resolved, without starting anything: every node
    /// with the inputs (and how each wakes it) and outputs its kind, role and declarations give
    /// it (TOML, or JSON with --json). A graph that cannot fly is refused, naming its nodes and topics.
    Graph(RunArgs),
    /// The latency and performance suite: the iceoryx2 floor, the control loop at 1 kHz, the same chain over Zenoh TCP and UDP, throughput, each latency under a CPU hog, and floods of commands over the secure transports.
    Bench(BenchArgs),
    /// Recompute a run's summary (and with --out its figures) from its MCAP log alone.
    Report(ReportArgs),
    /// Live terminal dashboard of a vehicle, from its Zenoh gateway (position, attitude, tracking error, I&I estimates, rates, link health); exit code 0, 2 bad input, 4 not connected (the likely cause said).
    Monitor(skyloop::monitor::MonitorArgs),
    /// Send one command (setpoint, mode, arm) to a vehicle's Zenoh gateway and print the answer; exit code 0 accepted, 1 rejected, 2 bad input, 3 no answer, 4 not connected (the likely cause said: unreachable, untrusted certificate, name mismatch, certificate refused, authentication refused).
    Cmd(skyloop::remote::CmdArgs),
    /// Run one node of a graph (the launcher starts these; see `skyloop run`).
    Node(NodeArgs),
    /// Print the default configuration (the paper's scenario) as TOML, to copy and edit.
    Config,
    /// One measuring process of `skyloop bench` (the bench starts these).
    #[command(hide = true)]
    BenchPeer {
        /// The peer's role, as JSON.
        spec: String,
    },
}

#[derive(Args, Clone, Default)]
struct RunArgs {
    /// Launch file (TOML); default: the embedded launch/sim.toml.
    file: Option<PathBuf>,
    /// Controller, overriding the launch file's.
    #[arg(long, value_parser = law_arg())]
    controller: Option<&'static Law>,
    #[command(flatten)]
    overrides: Overrides,
    /// Run on the wall clock instead of in lockstep.
    #[arg(long)]
    realtime: bool,
    /// Vehicle name: prefixes every service (skyloop/<vehicle>/<topic>).
    #[arg(long)]
    vehicle: Option<String>,
    /// Run folder (launch, config, MCAP log, summary); default a new runs/<vehicle>-<controller>-<time>.
    /// A folder in use by another run is refused, and one holding an earlier run unless --force.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace the earlier run in the --out folder (its files are removed first).
    #[arg(long)]
    force: bool,
    /// Print the summary as one JSON object (same keys as `skyloop sim --json`).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(
    after_help = "Cases: (1) the floor, a raw iceoryx2 hop between two processes, busy-poll and WaitSet, 64 B to 64 KiB; \
(2) the control loop, the graph in real time at 1 kHz, hop by hop and sensor to actuator; \
(3) the same three-process chain over iceoryx2, Zenoh TCP and UDP on 127.0.0.1, with the ratios; \
(4) the Zenoh gateway and HIL serial hops (not measured until they land); \
(5) the lockstep graph against the in-process run, and a Monte Carlo sweep on all cores; \
(6) every latency case again with a CPU hog on the last CPU. \
Writes latency.md, latency.json and percentile figures (SVG, PNG) to --out."
)]
struct BenchArgs {
    /// Launch file of the graph cases; default: the embedded launch/sim.toml (the paper's scenario).
    file: Option<PathBuf>,
    #[command(flatten)]
    overrides: Overrides,
    /// Fewer sizes, samples, ticks and runs, floods over QUIC alone: about two minutes on two cores.
    #[arg(long)]
    quick: bool,
    /// Instead of the suite, the zero-drop soak: the real-time graph at 1 kHz for S seconds.
    #[arg(long, value_name = "S", num_args = 0..=1, default_missing_value = "600")]
    soak: Option<f64>,
    /// SCHED_FIFO, mlockall and CPU pinning for the measuring processes; what is refused is reported and the run carries on.
    #[arg(long)]
    rt: bool,
    /// Only these parts (comma-separated).
    #[arg(long, value_delimiter = ',', value_name = "PART")]
    only: Vec<skyloop_bench::Section>,
    /// Skip the repetition of each latency case under a CPU hog.
    #[arg(long)]
    no_load: bool,
    /// Samples measured per floor case (default 10000; --quick 500).
    #[arg(long, value_name = "N")]
    samples: Option<u64>,
    /// Ticks measured per transport chain (default 10000; --quick 1000).
    #[arg(long, value_name = "N")]
    ticks: Option<u64>,
    /// Seconds of the real-time graph (default 30; --quick 3).
    #[arg(long, value_name = "S")]
    seconds: Option<f64>,
    /// Seeds of the Monte Carlo sweep (default 32; --quick 4).
    #[arg(long, value_name = "N")]
    runs: Option<usize>,
    /// A Python with the skyloop package (pip install ./python), which flies the position law in
    /// Python for the throughput part (default: SKYLOOP_PYTHON, else python3, if it has it).
    #[arg(long, value_name = "PATH")]
    python: Option<String>,
    /// Write latency.md, latency.json and the figures here.
    #[arg(long, value_name = "DIR", default_value = "out/bench")]
    out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ReportArgs {
    /// The run's MCAP log (run.mcap in its run folder).
    log: PathBuf,
    /// Also write the figures (Figs 3–8) and the time series here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct NodeArgs {
    /// plant, wind, mission, position, attitude, logger, gateway, hil-bridge or vehicle-emulator.
    kind: String,
    /// The resolved launch file of the run (the launcher writes it into the run folder).
    #[arg(long, value_name = "FILE")]
    launch: PathBuf,
    /// The run folder (the logger writes the log and the summary there).
    #[arg(long, value_name = "DIR")]
    run_dir: PathBuf,
    /// Plant or vehicle emulator: continue the flight from this state (JSON; the launcher's
    /// record of the last state published before the crash) instead of starting it at the
    /// scenario's initial state.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    /// Vehicle emulator: keep every state sent, in the run folder (vehicle-sent-<boot>.postcard).
    #[arg(long)]
    record: bool,
}

/// Command-line changes to a configuration, applied after the file it comes from.
#[derive(Args, Clone, Default)]
struct Overrides {
    /// Seed of every random stream (wind turbulence, sensor noise).
    #[arg(long)]
    seed: Option<u64>,
    /// Length of the run, s (default 110: 30 s hover and one lap of the square).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Override any field, e.g. --set vehicle.mass_kg=0.7 --set wind.w20_kt=30 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl Overrides {
    /// `base` with the `--set` fields, then `--seed` and `--duration`, re-validated, and its
    /// mission checked against the vehicle (`skyloop_mission::feasibility`).
    fn apply(&self, base: &Config) -> anyhow::Result<Config> {
        let mut cfg = base.with_overrides(&self.set)?;
        if let Some(seed) = self.seed {
            cfg.seed = seed;
        }
        if let Some(d) = self.duration {
            cfg.scenario.duration_s = d;
        }
        cfg.validate("")
            .map_err(|e| anyhow::anyhow!("{e} (from the command line)"))?;
        skyloop_mission::feasibility::check(&cfg)?;
        Ok(cfg)
    }
}

/// Where the configuration comes from; later sources override earlier ones.
#[derive(Args, Clone)]
struct ConfigArgs {
    /// TOML file with any subset of the configuration (see `skyloop config`); defaults fill the rest.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(flatten)]
    overrides: Overrides,
}

#[derive(Args)]
struct SimArgs {
    /// The controller.
    #[arg(long, default_value = "iibsmc", value_parser = law_arg())]
    controller: &'static Law,
    #[command(flatten)]
    config: ConfigArgs,
    /// Also write the time series (CSV), the summary (JSON) and the figures here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct Table2Args {
    #[command(flatten)]
    config: ConfigArgs,
    /// Also write the table (markdown, JSON) and Figs 3–8 for all controllers (SVG and PNG) here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print {"controllers": [...]} as JSON instead of the markdown table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    after_help = "A spec (TOML) names the sweep and its studies: each a grid of axes (controller, seed, turbulence, \
mass_factor, inertia_factor, trajectory or any configuration key), crossed with N random draws from stated ranges. \
With no spec: the embedded eval/sweeps/paper-gaps.toml (boundary-layer width, mass error, turbulence). \
A folder holds the plan (manifest.json, sweep.sbatch), results/<index>.json and, after collect, summary.json, \
sweep.csv, sweep.md, timing.json and figures/. docs/sweeps.md tells how to run one on a cluster."
)]
struct SweepCli {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    #[command(flatten)]
    run: SweepRunArgs,
}

#[derive(Subcommand)]
enum SweepCommand {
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
struct SweepPlanCommon {
    /// The sweep spec (TOML); default: the embedded eval/sweeps/paper-gaps.toml.
    spec: Option<PathBuf>,
    /// The base configuration instead of the spec's `config`; --set, --seed and --duration apply after the spec's `set`.
    #[command(flatten)]
    config: ConfigArgs,
    /// Replace a different plan whose results the folder holds (a task whose hash changed flies again).
    #[arg(long)]
    force: bool,
}

#[derive(Args)]
struct SweepPlanArgs {
    #[command(flatten)]
    common: SweepPlanCommon,
    /// The sweep folder (made if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// At most N array jobs at once (the `%` of --array), instead of the spec's slurm.throttle.
    #[arg(long, value_name = "N")]
    throttle: Option<usize>,
    /// Tasks per array job, instead of the spec's slurm.tasks_per_job (0: the fewest that fit slurm.max_array_size).
    #[arg(long, value_name = "K")]
    tasks_per_job: Option<usize>,
    /// The Slurm partition, instead of the spec's slurm.partition.
    #[arg(long)]
    partition: Option<String>,
    /// The skyloop the array jobs run (default: this one); on a cluster, a path every node sees.
    #[arg(long, value_name = "FILE")]
    binary: Option<PathBuf>,
}

#[derive(Args)]
struct SweepRunArgs {
    #[command(flatten)]
    common: SweepPlanCommon,
    /// The sweep folder.
    #[arg(long, value_name = "DIR", default_value = "out/sweep")]
    out: PathBuf,
    /// Tasks flown at once (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    jobs: usize,
    /// Print summary.json instead of the tables.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SuiteArgs {
    /// Seeds of each case.
    #[arg(long, value_name = "N", default_value_t = 3)]
    seeds: usize,
    /// The sensor presets to fly every case with, comma-separated: off (the exact state),
    /// mocap, gnss-imu (docs/sensors.md).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "off,gnss-imu"
    )]
    sensors: Vec<SensorPreset>,
    /// Cases flown at once (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    jobs: usize,
    /// The suite's folder (a sweep folder: results, summary.json, figures/, and suite.md, suite.json).
    #[arg(long, value_name = "DIR", default_value = "out/suite")]
    out: PathBuf,
    /// Print suite.json instead of the tables.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SweepTaskArgs {
    /// The sweep folder (its manifest.json).
    dir: PathBuf,
    /// The task to fly (0-based, as in the manifest).
    #[arg(long, value_name = "I")]
    index: usize,
    /// Fly tasks I .. I+K−1 (clipped to the plan), one after the other.
    #[arg(long, value_name = "K", default_value_t = 1)]
    count: usize,
    /// Refuse unless the folder's plan is this one (the array script passes its own).
    #[arg(long, value_name = "HASH")]
    manifest_hash: Option<String>,
}

#[derive(Args)]
struct SweepCollectArgs {
    /// The sweep folder.
    dir: PathBuf,
    /// Print summary.json instead of the tables.
    #[arg(long)]
    json: bool,
}

impl ConfigArgs {
    fn load(&self) -> anyhow::Result<Config> {
        let base = match &self.config {
            Some(path) => Config::load(path)?,
            None => Config::default(),
        };
        self.overrides.apply(&base)
    }
}

/// The exit code of `skyloop cmd` and `skyloop monitor` when no session to the gateway opened.
const NOT_CONNECTED: u8 = 4;

/// `--controller`: one of the laws, each with its line in `--help`.
fn law_arg() -> impl clap::builder::TypedValueParser<Value = &'static Law> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(laws::ALL.map(|l| PossibleValue::new(l.name).help(l.about)))
        .map(|name| laws::named(&name).expect("clap admits only the laws' names"))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // With no subcommand: the main job, the paper's scenario as a process graph.
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Sim(a) => cmd_sim(a),
        Command::Table2(a) => table2::command(a.config.load(), a.out, a.json),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Suite(a) => cmd_suite(a),
        Command::Run(a) => cmd_run(a),
        Command::Graph(a) => cmd_graph(a),
        Command::Node(a) => cmd_node(a),
        Command::Monitor(a) => skyloop::monitor::monitor(a),
        Command::Cmd(a) => match skyloop::remote::cmd(a) {
            Ok(code) => return code,
            Err(e) => Err(e),
        },
        Command::Report(a) => cmd_report(a),
        Command::Bench(a) => cmd_bench(a),
        Command::BenchPeer { spec } => skyloop_bench::peer(&spec),
        Command::Config => {
            print!("{}", Config::default().to_toml());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A stop asked for is no error.
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("{e}");
            e.downcast_ref::<Interrupted>()
                .map_or(ExitCode::from(2), |stop| ExitCode::from(stop.exit_code()))
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.is::<skyloop_hil_bridge::gateway::station::NotConnected>() {
                ExitCode::from(NOT_CONNECTED)
            } else {
                ExitCode::from(2)
            }
        }
    }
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

fn cmd_sweep(a: SweepCli) -> anyhow::Result<()> {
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

fn cmd_suite(a: SuiteArgs) -> anyhow::Result<()> {
    let binary = std::env::current_exe().context("finding this skyloop's path")?;
    let suite = skyloop_eval::suite::run(&a.out, &binary, a.seeds, &a.sensors, a.jobs, a.json)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&suite)?);
    } else {
        print!("{}", skyloop_eval::suite::markdown(&suite));
        println!("wrote {}", a.out.display());
    }
    Ok(())
}

fn cmd_sim(a: SimArgs) -> anyhow::Result<()> {
    let law = a.controller;
    let cfg = a.config.load()?;
    let bar = output::progress_bar(&format!("sim {law}"), a.json);
    let result = sim::run(&cfg, law, |f| bar.set_position((f * 1000.0) as u64))?;
    bar.finish_and_clear();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        result.write(dir, &cfg)?;
        figures::paper_figures(&[&result.trace], dir)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&result.summary)?);
    } else {
        print!("{}", output::summary_text(&result.summary));
        if let Some(dir) = &a.out {
            println!("wrote {}", dir.display());
        }
    }
    sound(&result.summary)
}

/// A run that ended with non-finite controller output failed, though it has a summary.
fn sound(summary: &skyloop_logger::Summary) -> anyhow::Result<()> {
    match output::non_finite_error(summary) {
        Some(e) => Err(anyhow::anyhow!(e)),
        None => Ok(()),
    }
}

/// The launch of `skyloop run`: its file (or the embedded default), then the command line.
fn resolve_launch(a: &RunArgs) -> anyhow::Result<skyloop::graph::launchfile::Launch> {
    use skyloop::graph::launchfile::{Launch, LaunchFile, Mode};
    let mut launch = Launch::load(a.file.as_deref())?;
    if let Some(c) = &a.controller {
        launch.controller = c.name.to_string();
    }
    if let Some(v) = &a.vehicle {
        skyloop_runtime::names::validate_vehicle(v)?;
        launch.vehicle = v.clone();
    }
    if a.realtime {
        launch.mode = Mode::Realtime;
    }
    launch.config = a.overrides.apply(&launch.config)?;
    launch
        .settle()
        .map_err(|e| anyhow::anyhow!("{e} (from the command line)"))
}

fn cmd_run(a: RunArgs) -> anyhow::Result<()> {
    skyloop_runtime::init_tracing("launcher");
    let launch = resolve_launch(&a)?;
    let run_dir = a.out.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let stem = format!("{}-{}-{secs}", launch.vehicle, launch.controller);
        // Two runs in one second get folders of their own.
        std::iter::once(stem.clone())
            .chain((2..).map(|n| format!("{stem}-{n}")))
            .map(|name| PathBuf::from("runs").join(name))
            .find(|dir| !dir.exists())
            .expect("an unbounded sequence of names")
    });
    let steps = launch.config.scenario.steps();
    let dt = launch.config.scenario.dt_s;
    // A graph without a logger (the vehicle's side of a HIL link, on its own host) has no summary.
    let logged = launch.has_kind(skyloop_logger::process::NODE.name);
    let mut sup = skyloop::graph::launcher::Supervisor::prepare(launch, &run_dir, a.force)?;
    if a.file.is_some() {
        let args = a.clone();
        sup.reload_with(move || resolve_launch(&args));
    }
    let bar = output::progress_bar("run", a.json);
    let started = std::time::Instant::now();
    let ran = sup.run(|ticks| {
        bar.set_position(ticks * 1000 / steps.max(1));
        let rtf = ticks as f64 * dt / started.elapsed().as_secs_f64().max(1e-9);
        bar.set_message(format!(
            "{:.1} s sim, {rtf:.0}x real time",
            ticks as f64 * dt
        ));
    });
    bar.finish_and_clear();
    // A run stopped by a signal still reports what flew, then says it was stopped.
    let interrupted = match ran {
        Err(e) if e.is::<Interrupted>() && logged => Some(e),
        other => {
            other?;
            None
        }
    };
    if !logged {
        println!(
            "run folder {} (no logger node, so no log or summary: the nodes' own reports)",
            run_dir.display()
        );
        return Ok(());
    }
    // Stopped before the logger could write it: the stop is the news.
    let mut summary = match sup.summary() {
        Ok(s) => s,
        Err(e) => return Err(interrupted.unwrap_or(e)),
    };
    summary.wall_s = started.elapsed().as_secs_f64();
    std::fs::write(
        run_dir.join(skyloop_logger::node::SUMMARY_FILE),
        serde_json::to_string_pretty(&summary)?,
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", output::summary_text(&summary));
        println!("run folder {}", run_dir.display());
    }
    match interrupted {
        Some(e) => Err(e),
        None => sound(&summary),
    }
}

fn cmd_graph(a: RunArgs) -> anyhow::Result<()> {
    #[derive(serde::Serialize)]
    struct Graph {
        nodes: Vec<skyloop_runtime::launch::NodeSpec>,
    }
    let graph = Graph {
        nodes: resolve_launch(&a)?.nodes,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&graph)?);
    } else {
        print!("{}", toml::to_string(&graph)?);
    }
    Ok(())
}

fn cmd_node(a: NodeArgs) -> anyhow::Result<()> {
    use skyloop::graph::registry;
    let built_in = registry::find(&a.kind).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown node kind {:?}: one of {} (a node of your own is an executable of its own)",
            a.kind,
            registry::names()
        )
    })?;
    let name = skyloop_runtime::launch::node_name(built_in.kind.name);
    skyloop_runtime::init_tracing(&name);
    let launch = skyloop::graph::launchfile::Launch::from_resolved(&a.launch)?;
    let resume = match &a.resume {
        None => None,
        Some(p) if built_in.resumes => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Some(
                serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a state sample", p.display()))?,
            )
        }
        Some(_) => anyhow::bail!("--resume is for the plant and the vehicle emulator only"),
    };
    (built_in.run)(&registry::NodeRun {
        launch: &launch,
        run_dir: &a.run_dir,
        resume,
        record: a.record,
    })
    // The launcher's stderr interleaves every node's: say whose error it is.
    .with_context(|| format!("node {name}"))
    .inspect_err(|e| skyloop_runtime::launch::report_failure(&a.run_dir, &name, e))
}

fn cmd_report(a: ReportArgs) -> anyhow::Result<()> {
    let log = skyloop_logger::read_log(&a.log)?;
    if !log.recovery.complete {
        eprintln!(
            "warning: {} is incomplete (the logger stopped early); reporting what its complete chunks hold",
            a.log.display()
        );
    }
    let window = log
        .config()
        .map_or(skyloop_types::Scenario::default().rms_window_start_s, |c| {
            c.scenario.rms_window_start_s
        });
    let (summary, trace) =
        skyloop_logger::replay(&log, window, &log.meta.controller, log.meta.seed);
    if !summary.log_lost.is_empty() {
        eprintln!(
            "warning: the recording of {} lost samples (log_lost, below): the figures are of what it holds",
            a.log.display()
        );
    }
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(
            dir.join(format!("{}.csv", summary.controller)),
            trace.to_csv(),
        )?;
        figures::paper_figures(&[&trace], dir)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", output::summary_text(&summary));
    }
    Ok(())
}

fn cmd_bench(a: BenchArgs) -> anyhow::Result<()> {
    use skyloop_bench::{BenchOptions, Plan, run};
    // The graphs' start-up lines would bury the table; warnings and errors still show.
    if std::env::var_os("RUST_LOG").is_none() {
        // The bench's peers and nodes inherit the variable.
        sys::set_rust_log_while_single_threaded("warn");
    }
    skyloop_runtime::init_tracing("bench");
    let mut launch =
        <skyloop::graph::launchfile::Launch as skyloop::graph::launchfile::LaunchFile>::load(
            a.file.as_deref(),
        )?;
    launch.config = a.overrides.apply(&launch.config)?;
    let scenario_s = launch.config.scenario.duration_s;
    let mut opts = if a.quick {
        BenchOptions::quick(scenario_s)
    } else {
        BenchOptions::full(scenario_s)
    };
    if a.overrides.duration.is_some() {
        opts.lockstep_s = scenario_s;
    }
    opts.rt = a.rt;
    opts.soak_s = a.soak;
    opts.under_load &= !a.no_load;
    if !a.only.is_empty() {
        opts.sections = a.only;
    }
    opts.floor_samples = a.samples.unwrap_or(opts.floor_samples);
    opts.chain_ticks = a.ticks.unwrap_or(opts.chain_ticks);
    opts.realtime_s = a.seconds.unwrap_or(opts.realtime_s);
    opts.monte_carlo_runs = a.runs.unwrap_or(opts.monte_carlo_runs);
    if a.python.is_some() {
        opts.python = a.python;
    }
    opts.validate()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // The bench's run folders are its own scratch space: a crashed bench's are replaced.
    let run_graph: skyloop_bench::RunGraph =
        |launch, dir| skyloop::graph::launcher::Supervisor::prepare(launch, dir, true)?.run(|_| {});
    let plan = Plan::new(opts, launch, run_graph, a.out.clone());
    let report = run(&plan, a.json)?;
    report.write(&a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.markdown());
        println!("\nwrote {}", a.out.display());
    }
    Ok(())
}

#[allow(unsafe_code)]
mod sys {
    /// Sets RUST_LOG for this process and the ones it starts. Only for `cmd_bench`, its one
    /// caller, before it starts any thread.
    pub(super) fn set_rust_log_while_single_threaded(filter: &str) {
        // SAFETY: setting the environment races with any other thread reading it (getenv in
        // libc, std::env). Its caller runs before tracing, the bench or any runtime exists,
        // on the main thread, with no other thread yet.
        unsafe { std::env::set_var("RUST_LOG", filter) };
    }
}
