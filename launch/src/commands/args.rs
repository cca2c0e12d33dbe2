//! Arguments several subcommands share: where a configuration comes from and its overrides, and the controller.

use std::path::PathBuf;

use clap::Args;
use skyloop_control::{Law, laws};
use skyloop_types::{Config, Validate};

/// Command-line changes to a configuration, applied after the file it comes from.
#[derive(Args, Clone, Default)]
pub struct Overrides {
    /// Seed of every random stream (wind turbulence, sensor noise).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Length of the run, s (default 110: 30 s hover and one lap of the square).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Override any field, e.g. --set vehicle.mass_kg=0.7 --set wind.w20_kt=30 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl Overrides {
    /// `base` with the `--set` fields, then `--seed` and `--duration`, re-validated, and its
    /// mission checked against the vehicle (`skyloop_mission::feasibility`).
    pub fn apply(&self, base: &Config) -> anyhow::Result<Config> {
        let mut cfg = base.with_overrides(&self.set)?;
        if let Some(seed) = self.seed {
            cfg.seed = seed;
        }
        if let Some(d) = self.duration {
            cfg.scenario.duration_s = d;
        }
        cfg.validate("")
            .map_err(|e| anyhow::anyhow!("{e} (from the command line)"))?;
        skyloop_mission::feasibility::check(&cfg)?;
        Ok(cfg)
    }
}

/// Where the configuration comes from; later sources override earlier ones.
#[derive(Args, Clone)]
pub struct ConfigArgs {
    /// TOML file with any subset of the configuration (see `skyloop config`); defaults fill the rest.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: Overrides,
}

impl ConfigArgs {
    pub fn load(&self) -> anyhow::Result<Config> {
        let base = match &self.config {
            Some(path) => Config::load(path)?,
            None => Config::default(),
        };
        self.overrides.apply(&base)
    }
}

/// `--controller`: one of the laws, each with its line in `--help`.
pub fn law_arg() -> impl clap::builder::TypedValueParser<Value = &'static Law> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(laws::ALL.map(|l| PossibleValue::new(l.name).help(l.about)))
        .map(|name| laws::named(&name).expect("clap admits only the laws' names"))
}
