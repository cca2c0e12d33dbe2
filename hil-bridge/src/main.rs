//! `hil-bridge`: the gateway as a stand-alone process, to attach to a running graph.

use clap::{Parser, Subcommand};
use skyloop_hil_bridge::gateway::{self, Setup};
use skyloop_types::Config;

#[derive(Parser)]
#[command(name = "hil-bridge", version, about = "skyloop's bridge between a graph's shared memory and Zenoh")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Republish a running graph's telemetry on Zenoh and take checked commands
    /// (`skyloop run` prints the prefix of its graph; a launch file can also start the gateway
    /// as a node: `kind = "gateway"`).
    Gateway {
        /// Vehicle name: the `<vehicle>` of `skyloop/<vehicle>/...`.
        #[arg(long, default_value = "uav1")]
        vehicle: String,
        /// The graph's iceoryx2 prefix (the `prefix` of the run folder's launch.toml).
        #[arg(long)]
        prefix: String,
        /// Configuration file (see `skyloop config`); its [gateway] and [commands] apply.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Overrides, e.g. --set 'gateway.listen=["tcp/127.0.0.1:7448"]'.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Stand in for the plant of a running graph: publish the vehicle's states as `state` and
    /// send the controllers' commands (attitude setpoints or actuators, `hil.cut`) to the vehicle
    /// over `hil.listen` (a serial device, TCP or UDP; docs/hil.md). A launch file starts it as
    /// `kind = "hil-bridge"` in place of the plant.
    Vehicle {
        /// Vehicle name: the `<vehicle>` of `skyloop/<vehicle>/...`.
        #[arg(long, default_value = "uav1")]
        vehicle: String,
        /// The graph's iceoryx2 prefix.
        #[arg(long)]
        prefix: String,
        /// Configuration file (see `skyloop config`); its [hil] and [scenario] apply.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Overrides, e.g. --set 'hil.listen="serial//dev/ttyUSB0#baudrate=921600"'.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Folder for the link report (link.json) at the end.
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
}

fn load(config: Option<std::path::PathBuf>, overrides: &[String]) -> anyhow::Result<Config> {
    let base = match config {
        Some(p) => Config::load(&p)?,
        None => Config::default(),
    };
    Ok(base.with_overrides(overrides)?)
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    skyloop_runtime::init_tracing("hil-bridge");
    let result = match cli.command {
        Cmd::Gateway { vehicle, prefix, config, overrides } => (|| {
            skyloop_runtime::install_shutdown_handler()?;
            gateway::run(&Setup { vehicle, prefix, config: load(config, &overrides)? })
        })(),
        Cmd::Vehicle { vehicle, prefix, config, overrides, out } => (|| {
            skyloop_runtime::install_shutdown_handler()?;
            skyloop_hil_bridge::vehicle::run(&skyloop_hil_bridge::vehicle::Setup { vehicle, prefix, config: load(config, &overrides)?, out_dir: out })
        })(),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
