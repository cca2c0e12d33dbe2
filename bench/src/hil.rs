//! The HIL link's hop: `launch/hil.toml` (the ground graph, the bridge, the emulated 921600-baud
//! serial line and the vehicle emulator) as a child `skyloop run`, and the bridge's one-way
//! latency (half the round trip of a state and its command, the vehicle's hold taken out;
//! `skyloop_vehicle_link::stats`) from its report. The hop has no shared clock to stamp,
//! as a real vehicle's would not: the round trip is the measurement.

use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::Context;
use skyloop_vehicle_link::{LinkReport, REPORT_FILE};

use super::{Case, Group, Plan, VEHICLE};
use skyloop_runtime::stats::Latency;

/// The launch file measured: the one users run.
const LAUNCH: &str = include_str!("../../launch/hil.toml");
/// Seconds of the run before the link is up (the serial session takes about one).
const WARM_UP_S: f64 = 2.0;

pub fn case(plan: &Plan, under_load: bool) -> anyhow::Result<Case> {
    let latency = run(plan.opts.realtime_s, &plan.out.join("hil-run"))?;
    Ok(Case {
        group: Group::HilSerial,
        name: "state → bridge → setpoint → vehicle, one way (half the round trip)".into(),
        under_load,
        latency,
    })
}

fn run(seconds: f64, dir: &Path) -> anyhow::Result<Latency> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file = dir.join("hil-bench.toml");
    std::fs::write(&file, LAUNCH)?;
    let graph = dir.join("graph-run");
    let status = Command::new(std::env::current_exe()?)
        .args([
            "run",
            file.to_str().unwrap_or_default(),
            "--vehicle",
            &format!("{VEHICLE}hil"),
            "--duration",
            &format!("{}", seconds + WARM_UP_S),
            "--json",
            "--out",
        ])
        .arg(&graph)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .context("starting the HIL graph")?;
    anyhow::ensure!(status.success(), "the HIL graph failed ({status})");
    let path = graph.join(REPORT_FILE);
    let report: LinkReport = serde_json::from_str(
        &std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?,
    )?;
    // Its log is a few MB per second and of no use here.
    let _ = std::fs::remove_dir_all(dir);
    Ok(Latency::from_buckets_us(
        &report.one_way_us,
        report.states.lost,
    ))
}
