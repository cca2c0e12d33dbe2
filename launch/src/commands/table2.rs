//! `skyloop table2`: every controller on the same scenario and seed, beside the paper's Table II.

use std::path::PathBuf;

use clap::Args;
use skyloop_eval::table2;

use super::args::ConfigArgs;

#[derive(Args)]
pub struct Table2Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Also write the table (markdown, JSON) and Figs 3–8 for all controllers (SVG and PNG) here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print {"controllers": [...]} as JSON instead of the markdown table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Table2Args) -> anyhow::Result<()> {
    table2::command(a.config.load(), a.out, a.json)
}
