//! The process graph itself, launched as `skyloop run` launches it: case 2 (the control loop
//! in real time at 1 kHz, and the soak) and the lockstep half of case 5 (the graph's
//! real-time factor against the in-process run). Hop latencies come from the `t_pub_ns`
//! stamps of the run's MCAP log and, in real time, from the plant's own account of the
//! commands it received (`plant-loop.json`).

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use skyloop_launcher::supervisor::Supervisor;
use skyloop_logger::{RunLog, read_log};
use skyloop_types::Header;

use super::rt::FifoGuard;
use super::{Case, Group, Plan};
use skyloop_logger::node::LOG_FILE;
use skyloop_plant::process::{LOOP_FILE, STARTUP_TICKS};
use skyloop_runtime::launch::{Launch, Mode};
use skyloop_runtime::stats::{IpcCounts, Latency, LoopReturns};

/// Publication stamps by tick of one topic.
fn stamps(headers: impl Iterator<Item = Header>) -> HashMap<u64, u64> {
    headers.map(|h| (h.seq, h.t_pub_ns)).collect()
}

/// The stamps of the control path in a run's log.
struct PathStamps {
    state: HashMap<u64, u64>,
    setpoint: HashMap<u64, u64>,
    actuator: HashMap<u64, u64>,
}

impl PathStamps {
    fn of(log: &RunLog) -> Self {
        Self {
            state: stamps(log.states.iter().map(|s| s.header)),
            setpoint: stamps(log.setpoints.iter().map(|s| s.header)),
            actuator: stamps(log.actuators.iter().map(|s| s.header)),
        }
    }
}

/// From each tick's `from` sample to the `to` sample of tick + `shift`, into `latency`.
fn hop(
    mut latency: Latency,
    from: &HashMap<u64, u64>,
    to: &HashMap<u64, u64>,
    shift: u64,
) -> Latency {
    for (k, t0) in from {
        if let Some(t1) = to.get(&(k + shift)) {
            latency.record_stamps(*k, *t0, *t1);
        }
    }
    latency
}

/// From each `from` sample to the first `to` sample published after it: how long a sample
/// waits for a consumer that takes the newest one whenever something else wakes it.
fn next_after(mut latency: Latency, from: &HashMap<u64, u64>, to: &HashMap<u64, u64>) -> Latency {
    let mut later: Vec<u64> = to.values().copied().collect();
    later.sort_unstable();
    for (k, t0) in from {
        if let Some(t1) = later.get(later.partition_point(|t| t <= t0)) {
            latency.record_stamps(*k, *t0, *t1);
        }
    }
    latency
}

/// What a graph run leaves: its wall time, log, the plant's loop statistics (real time) and
/// every node's port counts.
struct GraphRun {
    wall_s: f64,
    log: RunLog,
    returns: Option<LoopReturns>,
    ipc: Vec<(String, IpcCounts)>,
}

/// Runs the graph of `launch` in `dir` (removed afterwards) as `skyloop run` does, the bench's
/// run folders being its scratch space (a crashed bench's are replaced); with `--rt` the
/// launcher and the nodes it starts run SCHED_FIFO.
fn run_graph(plan: &Plan, launch: Launch, dir: &Path, what: &str) -> anyhow::Result<GraphRun> {
    let ids: Vec<String> = launch.nodes.iter().map(|n| n.id.clone()).collect();
    let guard = plan.opts.rt.then(|| {
        FifoGuard::new(&format!(
            "{what} (the launcher, whose nodes inherit SCHED_FIFO)"
        ))
    });
    let started = Instant::now();
    let outcome = Supervisor::prepare(launch, dir, true).and_then(|mut s| s.run(|_| {}));
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(g) = guard {
        plan.note(g.status.clone());
    }
    outcome.with_context(|| format!("the {what}"))?;
    let log =
        read_log(dir.join(LOG_FILE)).with_context(|| format!("reading the log of the {what}"))?;
    let returns = match std::fs::read_to_string(dir.join(LOOP_FILE)) {
        Ok(text) => {
            Some(serde_json::from_str(&text).context("reading the plant's loop statistics")?)
        }
        Err(_) => None,
    };
    let ipc = ids
        .iter()
        .filter_map(|k| {
            let text = std::fs::read_to_string(dir.join(IpcCounts::file(k))).ok()?;
            Some(serde_json::from_str(&text).map(|c| (k.clone(), c)))
        })
        .collect::<Result<_, _>>()
        .context("reading the nodes' port counts")?;
    std::fs::remove_dir_all(dir).ok();
    Ok(GraphRun {
        wall_s,
        log,
        returns,
        ipc,
    })
}

/// Case 2: the graph of `launch` in real time for `seconds` (and, as `Group::Soak`, the soak).
pub fn realtime(
    plan: &Plan,
    seconds: f64,
    group: Group,
    under_load: bool,
) -> anyhow::Result<Vec<Case>> {
    let mut launch = plan.launch.clone();
    launch.mode = Mode::Realtime;
    launch.config.scenario.duration_s = seconds;
    let steps = launch.config.scenario.steps();
    let GraphRun { log, returns, .. } = run_graph(
        plan,
        launch,
        &plan.out.join("realtime-run"),
        "real-time graph",
    )?;
    let returns = returns.context("the real-time plant wrote no loop statistics")?;
    let counted = || Latency::expecting(STARTUP_TICKS..=steps.saturating_sub(1));
    let p = PathStamps::of(&log);
    let case = |name: &str, latency| Case {
        group,
        name: name.into(),
        under_load,
        latency,
    };
    Ok(vec![
        case(
            "state → position (setpoint published)",
            hop(counted(), &p.state, &p.setpoint, 0),
        ),
        case(
            "setpoint → attitude (next actuator published)",
            next_after(counted(), &p.setpoint, &p.actuator),
        ),
        case(SENSOR_TO_ACTUATOR, returns.sensor_to_actuator),
        case("actuator → plant (received)", returns.command),
        case(CLOSED_LOOP, returns.closed_loop),
    ])
}

/// The lockstep graph's tick series.
pub const TICK: &str = "tick (state → next state published)";
/// The graph's sensor-to-actuator series (the aim's).
pub const SENSOR_TO_ACTUATOR: &str = "sensor-to-actuator (state → actuator published)";
/// The real-time graph's series whose drops are the loop's: ticks whose command never reached the plant.
pub const CLOSED_LOOP: &str = "loop (state published → actuator at the plant)";

/// The lockstep graph against the in-process run.
#[derive(Debug, Clone, Serialize)]
pub struct Lockstep {
    pub sim_s: f64,
    pub in_process_wall_s: f64,
    pub graph_wall_s: f64,
    pub in_process_rtf: f64,
    pub graph_rtf: f64,
    /// Per tick, the critical path (plant, position, attitude): listeners notified per sample
    /// (event `sendto`s) and waits that blocked (wake-ups), as the nodes counted them.
    pub critical_notified_per_tick: f64,
    pub critical_wakeups_per_tick: f64,
    /// Node by node, per-batch notifications too.
    pub nodes: Vec<NodeIpc>,
}

/// One node's port counts per tick of the lockstep run.
#[derive(Debug, Clone, Serialize)]
pub struct NodeIpc {
    pub node: String,
    pub critical: bool,
    pub notified_per_tick: f64,
    pub batch_notified_per_tick: f64,
    pub wakeups_per_tick: f64,
}

/// The lockstep graph flying the PID with its position law built in, and in Python, back to back.
#[derive(Debug, Clone, Serialize)]
pub struct PythonLaw {
    pub sim_s: f64,
    pub ticks: u64,
    pub built_in_wall_s: f64,
    pub python_wall_s: f64,
    /// What the Python node adds to a tick: the difference of the two walls, per tick.
    pub extra_per_tick_us: f64,
    /// Both flights end in the same state, bit for bit.
    pub same_hash: bool,
}

/// The Python position law, as the bench writes it into its run folder (the binary carries it).
const PYTHON_POSITION: &str = include_str!("../../examples/python/pid_position.py");

/// `SKYLOOP_PYTHON`, else `python3`, if it imports the skyloop package.
pub fn python_with_skyloop() -> Option<String> {
    let python = std::env::var("SKYLOOP_PYTHON").unwrap_or_else(|_| "python3".into());
    imports_skyloop(&python).then_some(python)
}

pub fn imports_skyloop(python: &str) -> bool {
    std::process::Command::new(python)
        .args(["-c", "import skyloop"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Case 5, the Python law: the PID's lockstep graph as built, then with `python` flying its
/// position law in the built-in position node's place.
pub fn python_law(plan: &Plan, sim_s: f64, python: &str) -> anyhow::Result<PythonLaw> {
    let mut launch = plan.launch.clone();
    launch.mode = Mode::Lockstep;
    launch.controller = "pid".into();
    launch.config.scenario.duration_s = sim_s;
    let dir = plan.out.join("python-law");
    std::fs::create_dir_all(&dir)?;
    let script = dir.join("pid_position.py");
    std::fs::write(&script, PYTHON_POSITION)?;
    let ticks = launch.config.scenario.steps();
    let built_in = run_graph(plan, launch.clone(), &dir.join("built-in"), "PID graph")?;
    let position = (launch.nodes.iter_mut())
        .find(|n| n.kind.as_deref() == Some("position"))
        .context("the bench's launch has no position node")?;
    // The role's ports are the built-in's, already resolved.
    position.kind = None;
    position.role = Some("position".into());
    position.exec = Some(python.into());
    position.args = vec![script.to_string_lossy().into_owned()];
    let own = run_graph(
        plan,
        launch,
        &dir.join("python"),
        "PID graph with the Python law",
    )?;
    let hash = |run: &GraphRun| run.log.states.last().map(skyloop_logger::state_hash);
    Ok(PythonLaw {
        sim_s,
        ticks,
        built_in_wall_s: built_in.wall_s,
        python_wall_s: own.wall_s,
        extra_per_tick_us: (own.wall_s - built_in.wall_s) / ticks as f64 * 1e6,
        same_hash: hash(&built_in) == hash(&own),
    })
}

/// The nodes a lockstep tick waits for, one after the other.
const CRITICAL_PATH: [&str; 3] = ["plant", "position", "attitude"];

/// Case 5, first half: the same scenario in one process and as the lockstep graph, with the
/// graph's per-hop latencies.
pub fn lockstep(plan: &Plan, sim_s: f64) -> anyhow::Result<(Lockstep, Vec<Case>)> {
    let mut launch = plan.launch.clone();
    launch.mode = Mode::Lockstep;
    launch.config.scenario.duration_s = sim_s;
    let inproc = skyloop_eval::sim::run(
        &launch.config,
        skyloop_control::laws::named(&launch.controller)?,
        |_| {},
    )?;
    let ticks = launch.config.scenario.steps() as f64;
    let GraphRun {
        wall_s: graph_wall_s,
        log,
        ipc,
        ..
    } = run_graph(
        plan,
        launch,
        &plan.out.join("lockstep-run"),
        "lockstep graph",
    )?;
    let nodes: Vec<NodeIpc> = ipc
        .iter()
        .map(|(node, c)| NodeIpc {
            node: node.clone(),
            critical: CRITICAL_PATH.contains(&node.as_str()),
            notified_per_tick: c.notified as f64 / ticks,
            batch_notified_per_tick: c.batch_notified as f64 / ticks,
            wakeups_per_tick: c.blocked as f64 / ticks,
        })
        .collect();
    let p = PathStamps::of(&log);
    let case = |name: &str, latency| Case {
        group: Group::Lockstep,
        name: name.into(),
        under_load: false,
        latency,
    };
    let cases = vec![
        case(
            "state → position (setpoint published)",
            hop(Latency::new(), &p.state, &p.setpoint, 0),
        ),
        case(
            "setpoint → attitude (actuator published)",
            hop(Latency::new(), &p.setpoint, &p.actuator, 0),
        ),
        case(
            "actuator → plant (next state published)",
            hop(Latency::new(), &p.actuator, &p.state, 1),
        ),
        case(
            SENSOR_TO_ACTUATOR,
            hop(Latency::new(), &p.state, &p.actuator, 0),
        ),
        case(TICK, hop(Latency::new(), &p.state, &p.state, 1)),
    ];
    let sim_s = inproc.summary.sim_s;
    let critical = nodes.iter().filter(|n| n.critical);
    let throughput = Lockstep {
        sim_s,
        in_process_wall_s: inproc.summary.wall_s,
        graph_wall_s,
        in_process_rtf: sim_s / inproc.summary.wall_s,
        graph_rtf: sim_s / graph_wall_s,
        critical_notified_per_tick: critical.clone().map(|n| n.notified_per_tick).sum(),
        critical_wakeups_per_tick: critical.map(|n| n.wakeups_per_tick).sum(),
        nodes,
    };
    Ok((throughput, cases))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hops_join_by_tick_with_a_shift() {
        let a: HashMap<u64, u64> = [(0, 100), (1, 200), (2, 300)].into();
        let b: HashMap<u64, u64> = [(1, 150), (2, 260), (3, 390)].into();
        let l = hop(Latency::new(), &a, &b, 1);
        assert_eq!(
            (l.count(), l.quantile_ns(0.5), l.quantile_ns(1.0)),
            (3, Some(60), Some(90))
        );
        // Tick 0 has no partner without the shift: a drop when expected.
        let l = hop(Latency::expecting(0..=2), &a, &b, 0);
        assert_eq!((l.count(), l.dropped()), (2, 1));
    }

    #[test]
    fn next_after_takes_the_first_later_sample() {
        let sp: HashMap<u64, u64> = [(0, 100), (1, 1_100), (2, 2_100)].into();
        let act: HashMap<u64, u64> = [(0, 90), (1, 1_050), (2, 1_090), (3, 3_000)].into();
        let l = next_after(Latency::new(), &sp, &act);
        // 100 → 1 050, 1 100 → 3 000, 2 100 → 3 000.
        assert_eq!(
            (l.count(), l.quantile_ns(0.0), l.quantile_ns(1.0)),
            (3, Some(900), Some(1_900))
        );
    }
}
