//! The fault campaign (issue 7): the real graph in real time, one injected fault per test.
//! Each test states the behaviour it expects and its bounds, asserts both, prints one line
//! `FAULT <name> detect_ms=… recover_ms=… lost=… excursion_m=…` (the README's reliability
//! table is made of them: `cargo test --release -p skyloop --test faults -- --nocapture`), and
//! checks that no process and no shared-memory file is left behind.
//!
//! Bounds come from the configured timeouts, with margins for a loaded 2-core host; the
//! measured figures are printed, never asserted against a benchmark. Two faults of the campaign
//! live in `graph.rs`, since they shaped the graph's design: a second launcher for a flown
//! vehicle (`a_second_launcher_for_the_same_vehicle_is_refused`) and a logger killed in
//! lockstep (`a_killed_logger_leaves_a_readable_log`).

use std::path::Path;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use skyloop_logger::{RunLog, read_log};
use skyloop_types::{Header, VehicleState, flags, topics};

mod common;
use common::*;

/// The nodes of every graph here.
const NODES: [&str; 6] = ["plant", "wind", "mission", "position", "attitude", "logger"];
/// `supervision.startup_timeout_ms` of [`graph`]: the launcher reports a node that sends no
/// first heartbeat within it.
const STARTUP_S: f64 = 2.0;
/// `supervision.backoff_ms` (default): the delay before a first restart.
const BACKOFF_S: f64 = 0.2;
/// `supervision.heartbeat_timeout_ms` (default).
const HEARTBEAT_TIMEOUT_S: f64 = 0.5;
/// `failsafe.setpoint_timeout_s` and `failsafe.descent_rate_mps` (defaults).
const SETPOINT_TIMEOUT_S: f64 = 0.05;
const DESCENT_MPS: f64 = 0.5;
/// How late a reaction may come beyond its configured timeout: the launcher looks at its
/// children every 20 ms, and the rest is margin for a host shared with compilers.
const MARGIN_S: f64 = 0.5;
/// What the vehicle moves in a real-time hover with nothing wrong (late ticks on a busy host).
const HOVER_M: f64 = 0.05;
/// Simulated seconds of each flight.
const DURATION: &str = "5";

/// Real-time graphs share two cores: one at a time, so that one's load is not another's fault.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static ONE: Mutex<()> = Mutex::new(());
    ONE.lock().unwrap_or_else(|e| e.into_inner())
}

/// The six-node graph in real time, plus `extra` launch-file text.
fn graph(extra: &str) -> String {
    let nodes: String = NODES.iter().map(|k| format!("[[nodes]]\nkind = \"{k}\"\n")).collect();
    format!("mode = \"realtime\"\n[supervision]\nstartup_timeout_ms = {}\n{nodes}{extra}", STARTUP_S * 1e3)
}

/// Waits until every node of [`NODES`] sent its first heartbeat; returns when the last did.
fn all_up(flight: &Flight) -> u64 {
    NODES.iter().map(|n| flight.wait_line(0, &["up: first heartbeat", &format!("node={n}")], Duration::from_secs(30))).max().unwrap()
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Every log of a run folder: run.mcap, then those of restarted loggers, in order.
fn logs(dir: &Path) -> Vec<RunLog> {
    std::iter::once(dir.join("run.mcap"))
        .chain((1..).map(|n| dir.join(format!("run-{n}.mcap"))))
        .take_while(|p| p.exists())
        .map(|p| read_log(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .collect()
}

fn headers(logs: &[RunLog], topic: &str) -> Vec<Header> {
    logs.iter()
        .flat_map(|l| -> Vec<Header> {
            match topic {
                topics::STATE => l.states.iter().map(|s| s.header).collect(),
                topics::WIND => l.winds.iter().map(|s| s.header).collect(),
                topics::REFERENCE => l.references.iter().map(|s| s.header).collect(),
                topics::ATTITUDE_SETPOINT => l.setpoints.iter().map(|s| s.header).collect(),
                topics::ACTUATOR => l.actuators.iter().map(|s| s.header).collect(),
                _ => panic!("{topic} is not a logged topic"),
            }
        })
        .collect()
}

/// Ticks of `topic` missing after `since` (CLOCK_MONOTONIC ns): its largest gap in `seq`.
fn ticks_lost(logs: &[RunLog], topic: &str, since: u64) -> u64 {
    headers(logs, topic).windows(2).filter(|w| w[1].t_pub_ns >= since).map(|w| w[1].seq.saturating_sub(w[0].seq + 1)).max().unwrap_or(0)
}

/// Samples of `topic` published after `since` that carry `flag`.
fn flagged(logs: &[RunLog], topic: &str, flag: u32, since: u64) -> usize {
    headers(logs, topic).iter().filter(|h| h.t_pub_ns >= since && h.flags & flag != 0).count()
}

/// Farthest the vehicle went, after `at`, from where it was at `at`.
fn excursion(logs: &[RunLog], at: u64) -> f64 {
    let states: Vec<&VehicleState> = logs.iter().flat_map(|l| &l.states).collect();
    let p0 = states.iter().rev().find(|s| s.header.t_pub_ns <= at).expect("a state logged before the fault").p;
    let dist = |p: [f64; 3]| p.iter().zip(p0).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    states.iter().filter(|s| s.header.t_pub_ns >= at).map(|s| dist(s.p)).fold(0.0, f64::max)
}

/// Every log of the run folder is read by `skyloop report`; returns the ticks each holds.
fn reported_ticks(dir: &Path) -> Vec<u64> {
    std::iter::once("run.mcap".to_string())
        .chain((1..).map(|n| format!("run-{n}.mcap")))
        .take_while(|f| dir.join(f).exists())
        .map(|f| json(&skyloop().arg("report").arg(dir.join(&f)).arg("--json").output().unwrap(), &f)["steps"].as_u64().unwrap())
        .collect()
}

/// The state's `seq` only goes forward: no node restart sets the flight back.
fn assert_time_goes_forward(logs: &[RunLog]) {
    let h = headers(logs, topics::STATE);
    let back = h.windows(2).find(|w| w[1].seq <= w[0].seq);
    assert!(back.is_none(), "the state went from tick {} back to tick {}", back.unwrap()[0].seq, back.unwrap()[1].seq);
}

/// SIGKILL of one node in flight.
struct Kill {
    node: &'static str,
    /// The topic it publishes, whose gap in the log is what its death cost.
    output: &'static str,
    /// What the graph flags while it is down (topic, flag); None: nothing is flagged at all.
    flag: Option<(&'static str, u32)>,
    /// Bound on the vehicle's excursion, given how long the node was down (s).
    excursion_m: fn(f64) -> f64,
}

/// Expected: the launcher reports the death (node, pid, signal) within `MARGIN_S`, reclaims the
/// dead node's shared memory, and restarts it after the backoff; the new process beats within
/// its start-up timeout (recovery ≤ MARGIN_S + BACKOFF_S + STARTUP_S). Meanwhile the graph
/// flags the gap where the node is on the control path, and the vehicle stays within the
/// case's bound. Every log file reads; the flight's time never goes back.
fn sigkill(case: Kill) {
    let _one = one_at_a_time();
    let vehicle = format!("kill{}", case.node);
    let flight = Flight::start(&vehicle, Some(&graph("")), &["--duration", DURATION]);
    all_up(&flight);
    std::thread::sleep(Duration::from_millis(1500));
    let pid = node_pid(&flight.dir, case.node).unwrap();
    kill(pid, "-KILL");
    let t0 = now_ns();
    let detected = flight.wait_line(t0, &[&format!("node {} (pid {pid}) was killed by signal 9", case.node)], Duration::from_secs(10));
    let node = format!("node={}", case.node);
    let recovered = flight.wait_line(t0, &["up: first heartbeat", &node], Duration::from_secs(20));
    let dir = flight.dir.clone();
    let landed = flight.land();
    landed.summary();
    let (detect_s, recover_s) = (secs(detected - t0), secs(recovered - t0));
    let logs = logs(&dir);
    let lost = ticks_lost(&logs, case.output, t0);
    let moved = excursion(&logs, t0);
    println!("FAULT sigkill-{} detect_ms={:.0} recover_ms={:.0} lost={lost}_ticks_of_{} excursion_m={moved:.3}", case.node, detect_s * 1e3, recover_s * 1e3, case.output);

    assert!(detect_s <= MARGIN_S, "detected after {detect_s:.3} s");
    assert!(recover_s <= MARGIN_S + BACKOFF_S + STARTUP_S, "recovered after {recover_s:.3} s");
    assert_eq!(landed.count(&["restarted", &node]), 1, "{}", landed.log());
    assert_eq!(landed.count(&["dead node resources reclaimed", "cleaned=1"]), 1, "{}", landed.log());
    assert!(moved <= (case.excursion_m)(recover_s), "the vehicle went {moved:.3} m from where it was");
    match case.flag {
        Some((topic, flag)) => assert!(flagged(&logs, topic, flag, t0) > 0, "no {topic} sample flagged {flag:#x} while {} was down", case.node),
        None => {
            assert_eq!(flagged(&logs, topics::STATE, flags::STALE_INPUT, t0), 0, "stale commands");
            assert_eq!(flagged(&logs, topics::ACTUATOR, flags::FAILSAFE, t0), 0, "failsafe");
        }
    }
    assert_time_goes_forward(&logs);
    let ticks = reported_ticks(&dir);
    assert!(ticks.iter().all(|&t| t > 100), "ticks per log file: {ticks:?}");
    assert_clean(&vehicle, &dir);
}

/// One test per row; a node added to the graph (the Zenoh gateway) is one more row.
macro_rules! sigkill_cases {
    ($($name:ident: $case:expr,)*) => {
        $(#[test] fn $name() { sigkill($case) })*
    };
}

sigkill_cases! {
    // The restarted plant resumes from the last state it published: the simulated vehicle
    // waits where it was, and no tick of the flight is lost or repeated.
    sigkill_plant: Kill { node: "plant", output: topics::STATE, flag: None, excursion_m: |_| HOVER_M },
    // The plant holds the last wind; the turbulence starts at 15 s, after these flights.
    sigkill_wind: Kill { node: "wind", output: topics::WIND, flag: None, excursion_m: |_| HOVER_M },
    // The position controller holds the last reference (a hover).
    sigkill_mission: Kill { node: "mission", output: topics::REFERENCE, flag: None, excursion_m: |_| HOVER_M },
    // The attitude node's failsafe levels and descends at DESCENT_MPS until setpoints return.
    sigkill_position: Kill { node: "position", output: topics::ATTITUDE_SETPOINT, flag: Some((topics::ACTUATOR, flags::FAILSAFE)), excursion_m: |down| DESCENT_MPS * down + HOVER_M },
    // Nothing below the attitude controller can fly: the plant holds its last command (a
    // hover's thrust and a near-zero torque) and flags STALE_INPUT.
    sigkill_attitude: Kill { node: "attitude", output: topics::ACTUATOR, flag: Some((topics::STATE, flags::STALE_INPUT)), excursion_m: |_| 0.5 },
    // Not on the control path. Its log keeps every complete chunk, its successor starts run-1.mcap,
    // and the samples of the gap are lost to the log.
    sigkill_logger: Kill { node: "logger", output: topics::STATE, flag: None, excursion_m: |_| HOVER_M },
}

/// SIGSTOP of the position controller for 1.5 s, then SIGCONT.
/// Expected: the attitude node's failsafe takes over within the setpoint timeout (+ margin) and
/// levels and descends at no more than DESCENT_MPS; the launcher reports the stall within the
/// heartbeat timeout (+ margin) and restarts nothing; after SIGCONT the controller's setpoints
/// clear the failsafe at once (≤ MARGIN_S) and the launcher hears its heartbeats again.
#[test]
fn a_stalled_controller_is_covered_by_the_failsafe_and_resumes_without_a_restart() {
    let _one = one_at_a_time();
    let flight = Flight::start("stall", Some(&graph("")), &["--duration", DURATION]);
    all_up(&flight);
    std::thread::sleep(Duration::from_millis(1500));
    let pid = node_pid(&flight.dir, "position").unwrap();
    kill(pid, "-STOP");
    let t0 = now_ns();
    let failsafe = flight.wait_line(t0, &["[attitude]", "setpoints stopped: failsafe"], Duration::from_secs(5));
    let reported = flight.wait_line(t0, &["stalled: no heartbeat", "node=position"], Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(1500).saturating_sub(Duration::from_nanos(now_ns() - t0)));
    kill(pid, "-CONT");
    let t1 = now_ns();
    let cleared = flight.wait_line(t1, &["[attitude]", "setpoints back: failsafe cleared"], Duration::from_secs(5));
    let heard = flight.wait_line(t1, &["heartbeats back", "node=position"], Duration::from_secs(5));
    let dir = flight.dir.clone();
    let landed = flight.land();
    landed.summary();
    let logs = logs(&dir);
    let (stall_s, moved) = (secs(t1 - t0), excursion(&logs, t0));
    println!(
        "FAULT sigstop-position detect_ms={:.0} (failsafe; launcher {:.0}) recover_ms={:.0} (failsafe cleared; launcher {:.0}) lost={}_ticks_of_attitude_setpoint excursion_m={moved:.3} stalled_ms={:.0}",
        ms(failsafe - t0),
        ms(reported - t0),
        ms(cleared - t1),
        ms(heard - t1),
        ticks_lost(&logs, topics::ATTITUDE_SETPOINT, t0),
        stall_s * 1e3
    );

    assert!(secs(failsafe - t0) <= SETPOINT_TIMEOUT_S + MARGIN_S, "failsafe after {:.3} s", secs(failsafe - t0));
    assert!(secs(reported - t0) <= HEARTBEAT_TIMEOUT_S + MARGIN_S, "stall reported after {:.3} s", secs(reported - t0));
    assert!(secs(cleared - t1) <= MARGIN_S && secs(heard - t1) <= MARGIN_S, "back after {:.3} s / {:.3} s", secs(cleared - t1), secs(heard - t1));
    assert!(flagged(&logs, topics::ACTUATOR, flags::FAILSAFE, t0) > 0);
    assert!(moved <= DESCENT_MPS * stall_s + HOVER_M, "the vehicle went {moved:.3} m in a {stall_s:.2} s stall");
    assert_eq!(landed.count(&["restarting in"]), 0, "a stall is not a crash:\n{}", landed.log());
    assert_time_goes_forward(&logs);
    assert_clean("stall", &dir);
}
