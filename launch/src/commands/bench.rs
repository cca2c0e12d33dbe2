//! `skyloop bench`: the latency and performance suite.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::args::Overrides;

#[derive(Args)]
#[command(
    after_help = "Cases: (1) the floor, a raw iceoryx2 hop between two processes, busy-poll and WaitSet, 64 B to 64 KiB; \
(2) the control loop, the graph in real time at 1 kHz, hop by hop and sensor to actuator; \
(3) the same three-process chain over iceoryx2, Zenoh TCP and UDP on 127.0.0.1, with the ratios; \
(4) the Zenoh gateway and HIL serial hops (not measured until they land); \
(5) the lockstep graph against the in-process run, and a Monte Carlo sweep on all cores; \
(6) every latency case again with a CPU hog on the last CPU. \
Writes latency.md, latency.json and percentile figures (SVG, PNG) to --out."
)]
pub struct BenchArgs {
    /// Launch file of the graph cases; default: the embedded launch/sim.toml (the paper's scenario).
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Fewer sizes, samples, ticks and runs, floods over QUIC alone: about two minutes on two cores.
    #[arg(long)]
    pub quick: bool,
    /// Instead of the suite, the zero-drop soak: the real-time graph at 1 kHz for S seconds.
    #[arg(long, value_name = "S", num_args = 0..=1, default_missing_value = "600")]
    pub soak: Option<f64>,
    /// SCHED_FIFO, mlockall and CPU pinning for the measuring processes; what is refused is reported and the run carries on.
    #[arg(long)]
    pub rt: bool,
    /// Only these parts (comma-separated).
    #[arg(long, value_delimiter = ',', value_name = "PART")]
    pub only: Vec<skyloop_bench::Section>,
    /// Skip the repetition of each latency case under a CPU hog.
    #[arg(long)]
    pub no_load: bool,
    /// Samples measured per floor case (default 10000; --quick 500).
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Ticks measured per transport chain (default 10000; --quick 1000).
    #[arg(long, value_name = "N")]
    pub ticks: Option<u64>,
    /// Seconds of the real-time graph (default 30; --quick 3).
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Seeds of the Monte Carlo sweep (default 32; --quick 4).
    #[arg(long, value_name = "N")]
    pub runs: Option<usize>,
    /// A Python with the skyloop package (pip install ./python), which flies the position law in
    /// Python for the throughput part (default: SKYLOOP_PYTHON, else python3, if it has it).
    #[arg(long, value_name = "PATH")]
    pub python: Option<String>,
    /// Write latency.md, latency.json and the figures here.
    #[arg(long, value_name = "DIR", default_value = "out/bench")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    use skyloop_bench::{BenchOptions, Plan, run};
    // The graphs' start-up lines would bury the table; warnings and errors still show.
    if std::env::var_os("RUST_LOG").is_none() {
        // The bench's peers and nodes inherit the variable.
        sys::set_rust_log_while_single_threaded("warn");
    }
    skyloop_runtime::init_tracing("bench");
    let mut launch =
        <skyloop_launcher::launchfile::Launch as skyloop_launcher::launchfile::LaunchFile>::load(
            a.file.as_deref(),
        )?;
    launch.config = a.overrides.apply(&launch.config)?;
    let scenario_s = launch.config.scenario.duration_s;
    let mut opts = if a.quick {
        BenchOptions::quick(scenario_s)
    } else {
        BenchOptions::full(scenario_s)
    };
    if a.overrides.duration.is_some() {
        opts.lockstep_s = scenario_s;
    }
    opts.rt = a.rt;
    opts.soak_s = a.soak;
    opts.under_load &= !a.no_load;
    if !a.only.is_empty() {
        opts.sections = a.only;
    }
    opts.floor_samples = a.samples.unwrap_or(opts.floor_samples);
    opts.chain_ticks = a.ticks.unwrap_or(opts.chain_ticks);
    opts.realtime_s = a.seconds.unwrap_or(opts.realtime_s);
    opts.monte_carlo_runs = a.runs.unwrap_or(opts.monte_carlo_runs);
    if a.python.is_some() {
        opts.python = a.python;
    }
    opts.validate()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let plan = Plan::new(opts, launch, a.out.clone());
    let report = run(&plan, a.json)?;
    report.write(&a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.markdown());
        println!("\nwrote {}", a.out.display());
    }
    Ok(())
}

#[allow(unsafe_code)]
mod sys {
    /// Sets RUST_LOG for this process and the ones it starts. Only for `cmd_bench`, its one
    /// caller, before it starts any thread.
    pub(super) fn set_rust_log_while_single_threaded(filter: &str) {
        // SAFETY: setting the environment races with any other thread reading it (getenv in
        // libc, std::env). Its caller runs before tracing, the bench or any runtime exists,
        // on the main thread, with no other thread yet.
        unsafe { std::env::set_var("RUST_LOG", filter) };
    }
}
