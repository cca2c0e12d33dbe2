//! `skyloop cmd`: one command to a vehicle's gateway over Zenoh, and its answer.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use skyloop_bridge::command::{Arm, Mode, Setpoint};
use skyloop_zenoh_bridge::gateway::station::{Reply, Station};

/// Where the gateway is and who we are: shared by `skyloop cmd` and `skyloop monitor`.
#[derive(Args, Clone)]
pub struct Connection {
    /// The gateway's Zenoh endpoint.
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub connect: String,
    /// Vehicle name: the `<vehicle>` of `skyloop/<vehicle>/...`.
    #[arg(long, default_value = "uav1")]
    pub vehicle: String,
    /// TOML file of Zenoh settings for this station: TLS trust, user and password (see
    /// launch/remote.toml and the README's "Remote access").
    #[arg(long, value_name = "FILE")]
    pub zenoh: Option<PathBuf>,
}

impl Connection {
    pub fn open(&self, station: &str) -> anyhow::Result<Station> {
        let extra = match &self.zenoh {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| anyhow::anyhow!("reading {}: {e}", p.display()))?;
                toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
            }
            None => toml::Table::new(),
        };
        Station::connect(&self.connect, &self.vehicle, station, &extra)
    }
}

#[derive(Args)]
pub struct CmdArgs {
    #[command(flatten)]
    connection: Connection,
    /// This station's name (its sequence numbers count per name).
    #[arg(long, default_value = "skyloop-cmd")]
    station: String,
    /// The command expires this long after it is sent, ms.
    #[arg(long, value_name = "MS", default_value_t = 2000)]
    ttl_ms: u32,
    /// Keep a liveliness token for this long after the answer, s: while it lives, losing it
    /// makes the vehicle hold (commands.on_station_loss). Without it the command is one-shot.
    #[arg(long, value_name = "S")]
    stay: Option<f64>,
    #[command(subcommand)]
    what: What,
}

#[derive(Subcommand)]
enum What {
    /// Fly to a position and heading, or switch to a named trajectory.
    Setpoint {
        /// Target position in the world frame, m: X,Y,Z.
        #[arg(
            long,
            value_name = "X,Y,Z",
            value_delimiter = ',',
            num_args = 3,
            allow_negative_numbers = true,
            conflicts_with = "trajectory",
            required_unless_present = "trajectory"
        )]
        position: Option<Vec<f64>>,
        /// Target heading, rad.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        yaw: f64,
        /// hover, square, circle or figure-eight, flown from where the reference is.
        #[arg(long)]
        trajectory: Option<String>,
    },
    /// Climb straight up to height Z (world frame, m) where the reference is, then hold.
    Takeoff {
        #[arg(value_name = "Z")]
        z: f64,
    },
    /// hold, land, mission (track the configured mission), resume (what was flown before the
    /// last hold) or rtl (return above home at the current height, then land).
    Mode { mode: ModeArg },
    /// Arm (on) or disarm (off; only on the ground).
    Arm { state: OnOff },
}

#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    Hold,
    Land,
    Mission,
    Resume,
    Rtl,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

/// Sends the command; the exit code tells the answer (0 accepted, 1 rejected, 3 no answer;
/// 2 is every other error, as for all of skyloop).
pub fn cmd(a: CmdArgs) -> anyhow::Result<std::process::ExitCode> {
    let mut station = a.connection.open(&a.station)?;
    if a.stay.is_some() {
        station.declare_alive()?;
    }
    let reply = match a.what {
        What::Setpoint {
            position: Some(p),
            yaw,
            ..
        } => station.send(
            "setpoint",
            Setpoint::Position {
                p: [p[0], p[1], p[2]],
                yaw,
            },
            a.ttl_ms,
        )?,
        What::Setpoint {
            trajectory: Some(name),
            ..
        } => station.send("setpoint", Setpoint::Trajectory { name }, a.ttl_ms)?,
        What::Setpoint { .. } => {
            anyhow::bail!("setpoint needs --position X,Y,Z or --trajectory NAME")
        }
        What::Takeoff { z } => station.send("setpoint", Setpoint::Takeoff { z }, a.ttl_ms)?,
        What::Mode { mode } => {
            let m = match mode {
                ModeArg::Hold => Mode::Hold,
                ModeArg::Land => Mode::Land,
                ModeArg::Mission => Mode::Mission,
                ModeArg::Resume => Mode::Resume,
                ModeArg::Rtl => Mode::Rtl,
            };
            station.send("mode", m, a.ttl_ms)?
        }
        What::Arm { state } => station.send(
            "arm",
            Arm {
                armed: matches!(state, OnOff::On),
            },
            a.ttl_ms,
        )?,
    };
    println!("{reply}");
    if let Some(s) = a.stay {
        std::thread::sleep(std::time::Duration::from_secs_f64(s.max(0.0)));
    }
    Ok(std::process::ExitCode::from(match reply {
        Reply::Accepted => 0,
        Reply::Rejected(_) => 1,
        Reply::NoReply => 3,
    }))
}
