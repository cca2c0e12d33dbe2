//! `skyloop`: fly the paper's controller and its baselines on the paper's scenario.

// The one unsafe call of the command line is wrapped once, in `commands::bench::sys`; nowhere
// else.
#![deny(unsafe_code)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use skyloop_launcher::supervisor::Interrupted;
use skyloop_types::Config;

mod commands;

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
    Sim(commands::sim::SimArgs),
    /// Fly every controller on the same scenario and seed and print Table II beside the paper's.
    Table2(commands::table2::Table2Args),
    /// Sweeps, here or on a cluster: plan a spec into a folder, fly its tasks (on all cores, or as a Slurm array), collect the results. With no subcommand: `sweep run` (default: the paper's open questions).
    Sweep(commands::sweep::SweepCli),
    /// Fly every controller over the scenario suite (turbulence, model errors, aggressive trajectories, the rotor profile; eval/sweeps/suite.toml), each on the exact state and on the gnss-imu sensors, over several seeds, on all cores, and print one table.
    Suite(commands::suite::SuiteArgs),
    /// Launch the process graph of a launch file (default: launch/sim.toml, embedded): every node its own process over iceoryx2 shared memory.
    Run(commands::run::RunArgs),
    /// Check a launch file's graph and print it resolved, without starting anything: every node
    /// with the inputs (and how each wakes it) and outputs its kind, role and declarations give
    /// it (TOML, or JSON with --json). A graph that cannot fly is refused, naming its nodes and topics.
    Graph(commands::run::RunArgs),
    /// The latency and performance suite: the iceoryx2 floor, the control loop at 1 kHz, the same chain over Zenoh TCP and UDP, throughput, each latency under a CPU hog, and floods of commands over the secure transports.
    Bench(commands::bench::BenchArgs),
    /// Recompute a run's summary (and with --out its figures) from its MCAP log alone.
    Report(commands::report::ReportArgs),
    /// Live terminal dashboard of a vehicle, from its Zenoh gateway (position, attitude, tracking error, I&I estimates, rates, link health); exit code 0, 2 bad input, 4 not connected (the likely cause said).
    Monitor(skyloop::monitor::MonitorArgs),
    /// Send one command (setpoint, mode, arm) to a vehicle's Zenoh gateway and print the answer; exit code 0 accepted, 1 rejected, 2 bad input, 3 no answer, 4 not connected (the likely cause said: unreachable, untrusted certificate, name mismatch, certificate refused, authentication refused).
    Cmd(skyloop::remote::CmdArgs),
    /// Run one node of a graph (the launcher starts these; see `skyloop run`).
    Node(commands::node::NodeArgs),
    /// Print the default configuration (the paper's scenario) as TOML, to copy and edit.
    Config,
    /// One measuring process of `skyloop bench` (the bench starts these).
    #[command(hide = true)]
    BenchPeer {
        /// The peer's role, as JSON.
        spec: String,
    },
}

/// The exit code of `skyloop cmd` and `skyloop monitor` when no session to the gateway opened.
const NOT_CONNECTED: u8 = 4;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // With no subcommand: the main job, the paper's scenario as a process graph.
    let result = match cli
        .command
        .unwrap_or(Command::Run(commands::run::RunArgs::default()))
    {
        Command::Sim(a) => commands::sim::run(a),
        Command::Table2(a) => commands::table2::run(a),
        Command::Sweep(a) => commands::sweep::run(a),
        Command::Suite(a) => commands::suite::run(a),
        Command::Run(a) => commands::run::run(a),
        Command::Graph(a) => commands::graph::run(a),
        Command::Node(a) => commands::node::run(a),
        Command::Monitor(a) => skyloop::monitor::monitor(a),
        Command::Cmd(a) => match skyloop::remote::cmd(a) {
            Ok(code) => return code,
            Err(e) => Err(e),
        },
        Command::Report(a) => commands::report::run(a),
        Command::Bench(a) => commands::bench::run(a),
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
            if e.is::<skyloop_zenoh_bridge::gateway::station::NotConnected>() {
                ExitCode::from(NOT_CONNECTED)
            } else {
                ExitCode::from(2)
            }
        }
    }
}
