//! `skyloop sim`: one controller on the scenario, in one process.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use skyloop_control::Law;
use skyloop_eval::{figures, output, sim};

use super::args::{ConfigArgs, law_arg};
use super::sound;

#[derive(Args)]
pub struct SimArgs {
    /// The controller.
    #[arg(long, default_value = "iibsmc", value_parser = law_arg())]
    pub controller: &'static Law,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Also write the time series (CSV), the summary (JSON) and the figures here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: SimArgs) -> anyhow::Result<()> {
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
