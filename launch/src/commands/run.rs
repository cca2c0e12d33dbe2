//! `skyloop run`: a launch file's process graph, supervised, to its summary.

use std::path::PathBuf;

use clap::Args;
use skyloop_control::Law;
use skyloop_eval::output;
use skyloop_launcher::supervisor::Interrupted;

use super::args::{Overrides, law_arg};
use super::sound;

#[derive(Args, Clone, Default)]
pub struct RunArgs {
    /// Launch file (TOML); default: the embedded launch/sim.toml.
    pub file: Option<PathBuf>,
    /// Controller, overriding the launch file's.
    #[arg(long, value_parser = law_arg())]
    pub controller: Option<&'static Law>,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Run on the wall clock instead of in lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Vehicle name: prefixes every service (skyloop/<vehicle>/<topic>).
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Run folder (launch, config, MCAP log, summary); default a new runs/<vehicle>-<controller>-<time>.
    /// A folder in use by another run is refused, and one holding an earlier run unless --force.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the earlier run in the --out folder (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Print the summary as one JSON object (same keys as `skyloop sim --json`).
    #[arg(long)]
    pub json: bool,
}

/// The launch of `skyloop run`: its file (or the embedded default), then the command line.
pub fn resolve_launch(a: &RunArgs) -> anyhow::Result<skyloop_launcher::launchfile::Launch> {
    use skyloop_launcher::launchfile::{Launch, LaunchFile, Mode};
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

pub fn run(a: RunArgs) -> anyhow::Result<()> {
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
    let mut sup = skyloop_launcher::supervisor::Supervisor::prepare(launch, &run_dir, a.force)?;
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
