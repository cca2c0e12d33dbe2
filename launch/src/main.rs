//! `skyloop`: fly the paper's controller and its baselines on the paper's scenario.

use skyloop::{figures, output, sim, sweep, table2};

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use skyloop_types::{Config, ControllerKind, Validate};

#[derive(Parser)]
#[command(name = "skyloop", version, about = "Zero-copy HIL stack for multirotor control: the quaternion I&I adaptive SMC of Alvarez-Munoz et al. and its baselines.", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Fly one controller on the scenario in one process (all cores in one loop at the physics rate) and print the summary.
    Sim(SimArgs),
    /// Fly every controller on the same scenario and seed and print Table II beside the paper's.
    Table2(Table2Args),
    /// Sweep the boundary-layer width, the model mass error and the turbulence intensity.
    Sweep(SweepArgs),
    /// Print the default configuration (the paper's scenario) as TOML, to copy and edit.
    Config,
}

/// Where the configuration comes from; later sources override earlier ones.
#[derive(Args, Clone, Default)]
struct ConfigArgs {
    /// TOML file with any subset of the configuration (see `skyloop config`); defaults fill the rest.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Seed of every random stream (wind turbulence).
    #[arg(long)]
    seed: Option<u64>,
    /// Length of the run, s (default 110: 30 s hover and one lap of the square).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Override any field, e.g. --set vehicle.mass_kg=0.7 --set wind.w20_kt=30 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

#[derive(Args, Default)]
struct SimArgs {
    /// iibsmc, pid, qism, rabc, geometric or iibsmc-pid.
    #[arg(long, default_value = "iibsmc")]
    controller: String,
    #[command(flatten)]
    config: ConfigArgs,
    /// Also write the time series (CSV), the summary (JSON) and the figures here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct Table2Args {
    #[command(flatten)]
    config: ConfigArgs,
    /// Also write the table (markdown, JSON) and Figs 3–8 for all controllers (SVG and PNG) here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print {"controllers": [...]} as JSON instead of the markdown table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SweepArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Write the sweep tables (markdown, JSON) and plots here.
    #[arg(long, value_name = "DIR", default_value = "out/sweep")]
    out: PathBuf,
    /// Print the results as JSON instead of markdown.
    #[arg(long)]
    json: bool,
}

impl ConfigArgs {
    fn load(&self) -> anyhow::Result<Config> {
        let base = match &self.config {
            Some(path) => Config::load(path)?,
            None => Config::default(),
        };
        let mut cfg = base.with_overrides(&self.overrides)?;
        if let Some(seed) = self.seed {
            cfg.seed = seed;
        }
        if let Some(d) = self.duration {
            cfg.scenario.duration_s = d;
        }
        cfg.validate("").map_err(|e| anyhow::anyhow!("{e} (from --duration)"))?;
        Ok(cfg)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Sim(SimArgs { controller: "iibsmc".into(), ..Default::default() })) {
        Command::Sim(a) => cmd_sim(a),
        Command::Table2(a) => table2::command(a.config.load(), a.out, a.json),
        Command::Sweep(a) => sweep::command(a.config.load(), &a.out, a.json),
        Command::Config => {
            print!("{}", Config::default().to_toml());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn cmd_sim(a: SimArgs) -> anyhow::Result<()> {
    let kind: ControllerKind = a.controller.parse()?;
    let cfg = a.config.load()?;
    let bar = output::progress_bar(&format!("sim {kind}"), a.json);
    let result = sim::run(&cfg, kind, |f| bar.set_position((f * 1000.0) as u64))?;
    bar.finish_and_clear();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        output::write_run(dir, &cfg, &result)?;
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
    Ok(())
}
