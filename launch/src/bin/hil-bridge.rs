//! `hil-bridge`: the gateway, or the vehicle link in the plant's place, as a stand-alone
//! process attached to a running graph.

#![forbid(unsafe_code)]

use clap::{Args, Parser, Subcommand};
use skyloop_bridge::Setup;
use skyloop_launcher::link;
use skyloop_types::Config;
use skyloop_zenoh_bridge::gateway;

#[derive(Parser)]
#[command(
    name = "hil-bridge",
    version,
    about = "skyloop's bridge between a graph's shared memory and Zenoh: ground stations (gateway) and vehicles (vehicle)"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// What joining a running graph takes.
#[derive(Args)]
struct Join {
    /// Vehicle name: the `<vehicle>` of `skyloop/<vehicle>/...`.
    #[arg(long, default_value = "uav1")]
    vehicle: String,
    /// The graph's iceoryx2 prefix (the `prefix` of the run folder's launch.toml).
    #[arg(long)]
    prefix: String,
    /// Configuration file (see `skyloop config`).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Overrides, e.g. --set 'gateway.listen=["tcp/127.0.0.1:7448"]' or
    /// --set 'hil.listen="serial//dev/ttyUSB0#baudrate=921600"'.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl Join {
    fn config(&self) -> anyhow::Result<Config> {
        let base = match &self.config {
            Some(p) => Config::load(p)?,
            None => Config::default(),
        };
        Ok(base.with_overrides(&self.overrides)?)
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Republish a running graph's telemetry on Zenoh and take checked commands ([gateway] and
    /// [commands] apply; a launch file can also start it as a node: `kind = "gateway"`).
    Gateway(Join),
    /// Stand in for the plant of a running graph: publish the vehicle's states as `state` and
    /// send the controllers' commands (attitude setpoints or actuators, `hil.cut`) to the vehicle
    /// over `hil.listen` (a serial device, TCP or UDP; docs/hil.md). A launch file starts it as
    /// `kind = "hil-bridge"` in place of the plant.
    Vehicle {
        #[command(flatten)]
        join: Join,
        /// Folder for the link report (link.json) at the end.
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
}

fn run(cmd: Cmd) -> anyhow::Result<()> {
    skyloop_runtime::install_shutdown_handler()?;
    match cmd {
        Cmd::Gateway(j) => gateway::run(&Setup {
            config: j.config()?,
            vehicle: j.vehicle,
            prefix: j.prefix,
            report_dir: None,
        }),
        Cmd::Vehicle { join: j, out } => link::run(&Setup {
            config: j.config()?,
            vehicle: j.vehicle,
            prefix: j.prefix,
            report_dir: out,
        }),
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    skyloop_runtime::init_tracing("hil-bridge");
    match run(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
