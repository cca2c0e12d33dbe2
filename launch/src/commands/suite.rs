//! `skyloop suite`: every controller over the scenario suite.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use skyloop_types::SensorPreset;

#[derive(Args)]
pub struct SuiteArgs {
    /// Seeds of each case.
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub seeds: usize,
    /// The sensor presets to fly every case with, comma-separated: off (the exact state),
    /// mocap, gnss-imu (docs/sensors.md).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "off,gnss-imu"
    )]
    pub sensors: Vec<SensorPreset>,
    /// Cases flown at once (default: one per core).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub jobs: usize,
    /// The suite's folder (a sweep folder: results, summary.json, figures/, and suite.md, suite.json).
    #[arg(long, value_name = "DIR", default_value = "out/suite")]
    pub out: PathBuf,
    /// Print suite.json instead of the tables.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: SuiteArgs) -> anyhow::Result<()> {
    let binary = std::env::current_exe().context("finding this skyloop's path")?;
    let suite = skyloop_eval::suite::run(&a.out, &binary, a.seeds, &a.sensors, a.jobs, a.json)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&suite)?);
    } else {
        print!("{}", skyloop_eval::suite::markdown(&suite));
        println!("wrote {}", a.out.display());
    }
    Ok(())
}
