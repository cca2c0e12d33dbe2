//! Case 5, second half: a Monte Carlo sweep of N seeds of the scenario, in parallel on all
//! cores (`sim::run_batch`), in runs per minute.

use std::time::Instant;

use serde::Serialize;
use skyloop_control::Law;
use skyloop_types::Config;

use skyloop_eval::sim::{Job, run_batch};

#[derive(Debug, Clone, Serialize)]
pub struct MonteCarlo {
    pub runs: usize,
    pub workers: usize,
    pub controller: String,
    /// Simulated seconds of each run.
    pub sim_s: f64,
    pub wall_s: f64,
    pub runs_per_minute: f64,
    /// 3D RMS error over the whole run, across the seeds: min, mean, max (m).
    pub rms_3d_m: [f64; 3],
}

/// Seeds `cfg.seed`, `cfg.seed + 1`, … of `law` on `cfg`.
pub fn run(cfg: &Config, law: &'static Law, runs: usize) -> anyhow::Result<MonteCarlo> {
    let jobs = (0..runs as u64)
        .map(|i| {
            let mut cfg = cfg.clone();
            cfg.seed += i;
            Job {
                label: format!("seed {}", cfg.seed),
                cfg,
                law,
            }
        })
        .collect();
    let started = Instant::now();
    let results = run_batch(jobs, true)?;
    let wall_s = started.elapsed().as_secs_f64();
    let rms: Vec<f64> = results.iter().map(|r| r.summary.rms.xyz).collect();
    let fold = |f: fn(f64, f64) -> f64, init| rms.iter().copied().fold(init, f);
    Ok(MonteCarlo {
        runs,
        workers: std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(runs),
        controller: law.name.into(),
        sim_s: cfg.scenario.duration_s,
        wall_s,
        runs_per_minute: runs as f64 * 60.0 / wall_s,
        rms_3d_m: [
            fold(f64::min, f64::INFINITY),
            rms.iter().sum::<f64>() / runs as f64,
            fold(f64::max, f64::NEG_INFINITY),
        ],
    })
}
