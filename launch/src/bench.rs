//! `skyloop bench`: the lockstep graph against the in-process run, side by side in one
//! invocation, and the per-hop latencies of the graph from the samples' header stamps.

use std::collections::HashMap;
use std::path::Path;

use anyhow::Context;
use serde::Serialize;
use skyloop_logger::read_log;
use skyloop_types::Header;

use crate::graph::launcher::Supervisor;
use crate::graph::launchfile::Launch;
use crate::graph::shells::LOG_FILE;

/// A latency distribution, µs.
#[derive(Debug, Clone, Serialize)]
pub struct Distribution {
    pub name: String,
    pub count: usize,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Distribution {
    /// Exact order statistics (nearest rank) of `samples_ns`.
    pub fn of(name: &str, mut samples_ns: Vec<u64>) -> Self {
        samples_ns.sort_unstable();
        let q = |p: f64| {
            if samples_ns.is_empty() {
                return f64::NAN;
            }
            let rank = ((p * samples_ns.len() as f64).ceil() as usize).clamp(1, samples_ns.len());
            samples_ns[rank - 1] as f64 / 1e3
        };
        Self { name: name.into(), count: samples_ns.len(), p50_us: q(0.5), p90_us: q(0.9), p99_us: q(0.99), p999_us: q(0.999), max_us: q(1.0) }
    }
}

#[derive(Debug, Serialize)]
pub struct GraphBench {
    pub sim_s: f64,
    pub in_process_wall_s: f64,
    pub graph_wall_s: f64,
    pub in_process_rtf: f64,
    pub graph_rtf: f64,
    pub hops: Vec<Distribution>,
}

/// Publication stamps by tick of one topic.
fn stamps(headers: impl Iterator<Item = Header>) -> HashMap<u64, u64> {
    headers.map(|h| (h.seq, h.t_pub_ns)).collect()
}

fn hop(name: &str, from: &HashMap<u64, u64>, to: &HashMap<u64, u64>, shift: u64) -> Distribution {
    let samples = from.iter().filter_map(|(k, t0)| to.get(&(k + shift)).and_then(|t1| t1.checked_sub(*t0))).collect();
    Distribution::of(name, samples)
}

pub fn run(launch: Launch, dir: &Path) -> anyhow::Result<GraphBench> {
    let cfg = launch.config.clone();
    let inproc = crate::sim::run(&cfg, launch.controller, |_| {})?;
    let graph_dir = dir.join("graph-run");
    let mut sup = Supervisor::prepare(launch, &graph_dir)?;
    let started = std::time::Instant::now();
    sup.run(|_| {})?;
    let graph_wall_s = started.elapsed().as_secs_f64();
    let log = read_log(graph_dir.join(LOG_FILE)).context("reading the graph run's log")?;
    let state = stamps(log.states.iter().map(|s| s.header));
    let setpoint = stamps(log.setpoints.iter().map(|s| s.header));
    let actuator = stamps(log.actuators.iter().map(|s| s.header));
    let sim_s = inproc.summary.sim_s;
    let hops = vec![
        hop("state -> position (attitude setpoint)", &state, &setpoint, 0),
        hop("setpoint -> attitude (actuator)", &setpoint, &actuator, 0),
        hop("actuator -> plant (next state)", &actuator, &state, 1),
        hop("sensor-to-actuator (state -> actuator)", &state, &actuator, 0),
        hop("tick (state -> next state)", &state, &state, 1),
    ];
    std::fs::remove_dir_all(&graph_dir).ok();
    Ok(GraphBench {
        sim_s,
        in_process_wall_s: inproc.summary.wall_s,
        graph_wall_s,
        in_process_rtf: sim_s / inproc.summary.wall_s,
        graph_rtf: sim_s / graph_wall_s,
        hops,
    })
}

pub fn markdown(b: &GraphBench) -> String {
    let mut s = format!(
        "| run | wall s | real-time factor |\n|---|---|---|\n| in-process | {:.2} | {:.0}x |\n| lockstep graph (6 processes) | {:.2} | {:.1}x |\n\nThe graph runs at {:.1} % of the in-process speed.\n\n",
        b.in_process_wall_s,
        b.in_process_rtf,
        b.graph_wall_s,
        b.graph_rtf,
        100.0 * b.graph_rtf / b.in_process_rtf
    );
    s += "| hop (lockstep, from header stamps) | count | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs |\n|---|---|---|---|---|---|---|\n";
    for h in &b.hops {
        s += &format!("| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n", h.name, h.count, h.p50_us, h.p90_us, h.p99_us, h.p999_us, h.max_us);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nearest-rank percentiles of 1..=1000 µs are known exactly.
    #[test]
    fn percentiles_of_a_known_distribution() {
        let d = Distribution::of("u", (1..=1000u64).rev().map(|x| x * 1000).collect());
        assert_eq!((d.count, d.p50_us, d.p90_us, d.p99_us, d.p999_us, d.max_us), (1000, 500.0, 900.0, 990.0, 999.0, 1000.0));
        assert!(Distribution::of("e", vec![]).p50_us.is_nan());
    }

    #[test]
    fn hops_join_by_tick_with_a_shift() {
        let a: HashMap<u64, u64> = [(0, 100), (1, 200), (2, 300)].into();
        let b: HashMap<u64, u64> = [(1, 150), (2, 260), (3, 390)].into();
        let d = hop("x", &a, &b, 1);
        assert_eq!((d.count, d.p50_us * 1e3, d.max_us * 1e3), (3, 60.0, 90.0));
    }
}
