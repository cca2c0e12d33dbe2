//! `skyloop node`: one built-in node of a graph, as the launcher starts it.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

#[derive(Args)]
pub struct NodeArgs {
    /// plant, wind, mission, position, attitude, logger, gateway, hil-bridge or vehicle-emulator.
    pub kind: String,
    /// The resolved launch file of the run (the launcher writes it into the run folder).
    #[arg(long, value_name = "FILE")]
    pub launch: PathBuf,
    /// The run folder (the logger writes the log and the summary there).
    #[arg(long, value_name = "DIR")]
    pub run_dir: PathBuf,
    /// Plant or vehicle emulator: continue the flight from this state (JSON; the launcher's
    /// record of the last state published before the crash) instead of starting it at the
    /// scenario's initial state.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// Vehicle emulator: keep every state sent, in the run folder (vehicle-sent-<boot>.postcard).
    #[arg(long)]
    pub record: bool,
}

pub fn run(a: NodeArgs) -> anyhow::Result<()> {
    use skyloop_launcher::registry;
    let built_in = registry::find(&a.kind).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown node kind {:?}: one of {} (a node of your own is an executable of its own)",
            a.kind,
            registry::names()
        )
    })?;
    let name = skyloop_runtime::launch::node_name(built_in.kind.name);
    skyloop_runtime::init_tracing(&name);
    let launch = skyloop_launcher::launchfile::Launch::from_resolved(&a.launch)?;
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
