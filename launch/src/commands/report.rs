//! `skyloop report`: a run's summary (and figures) again, from its MCAP log alone.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use skyloop_eval::{figures, output};

#[derive(Args)]
pub struct ReportArgs {
    /// The run's MCAP log (run.mcap in its run folder).
    pub log: PathBuf,
    /// Also write the figures (Figs 3–8) and the time series here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: ReportArgs) -> anyhow::Result<()> {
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
