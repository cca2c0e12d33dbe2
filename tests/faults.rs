//! The fault campaign (issue 7): the real graph in real time, one injected fault per test.
//! Each test states the behaviour it expects and its bounds, asserts both, prints one line
//! `FAULT <name> detect_ms=… recover_ms=… lost=… excursion_m=…` (the README's reliability
//! table is made of them: `cargo test --release -p skyloop-tests --test faults -- --nocapture`), and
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

use rustix::process::{Pid, Resource, Rlimit, prlimit};
use skyloop_logger::{RunLog, read_log};
use skyloop_types::{Header, VehicleState, flags, topics};

use skyloop_tests::*;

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
/// Simulated seconds of each flight, and its ticks at 1 kHz.
const DURATION: &str = "5";
const TICKS: u64 = 5000;

/// The plant kept its rate: at least 90 % of its ticks made it into the flight's wall time (the
/// summary counts the ticks the logger saw).
fn assert_full_rate(summary: &serde_json::Value) {
    let steps = summary["steps"].as_u64().unwrap();
    assert!(
        steps as f64 >= 0.9 * TICKS as f64,
        "the plant made {steps} ticks of {TICKS}"
    );
}

/// Real-time graphs share two cores: one at a time, so that one's load is not another's fault.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static ONE: Mutex<()> = Mutex::new(());
    ONE.lock().unwrap_or_else(|e| e.into_inner())
}

/// The six-node graph in real time, plus `extra` launch-file text.
fn graph(extra: &str) -> String {
    let nodes: String = NODES
        .iter()
        .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n"))
        .collect();
    format!(
        "mode = \"realtime\"\n[supervision]\nstartup_timeout_ms = {}\n{nodes}{extra}",
        STARTUP_S * 1e3
    )
}

/// Waits until every node of [`NODES`] sent its first heartbeat; returns when the last did.
fn all_up(flight: &Flight) -> u64 {
    NODES
        .iter()
        .map(|n| {
            flight.wait_line(
                0,
                &["up: first heartbeat", &format!("node={n}")],
                Duration::from_secs(30),
            )
        })
        .max()
        .unwrap()
}

/// The six-node graph in real time for `DURATION`, returned once every node is up and it has
/// hovered for a second: when a fault is injected.
fn hovering(vehicle: &str) -> Flight {
    hovering_in(vehicle, &graph(""), &[])
}

/// [`hovering`] for the graph of `launch`, also waiting for the `more` nodes beyond [`NODES`].
fn hovering_in(vehicle: &str, launch: &str, more: &[&str]) -> Flight {
    let flight = Flight::start(vehicle, Some(launch), &["--duration", DURATION]);
    all_up(&flight);
    for n in more {
        flight.wait_line(
            0,
            &["up: first heartbeat", &format!("node={n}")],
            Duration::from_secs(30),
        );
    }
    std::thread::sleep(Duration::from_secs(1));
    flight
}

/// [`graph`] plus the Zenoh gateway, listening on a loopback port of its own.
fn graph_with_gateway() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    graph(&format!(
        "[[nodes]]\nkind = \"gateway\"\n[config.gateway]\nlisten = [\"tcp/127.0.0.1:{port}\"]\n"
    ))
}

/// [`all_up`], plus 0.1 s: from then on a flight with nothing wrong loses no sample and flags
/// nothing. (Before, the controllers' first outputs may come late, and a sample published
/// while the logger's subscriber connects can miss it.)
fn settled(flight: &Flight) -> u64 {
    all_up(flight) + 100_000_000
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
            let of = |t: &str| t == topic;
            if of(&topics::STATE) {
                l.states.iter().map(|s| s.header).collect()
            } else if of(&topics::WIND) {
                l.winds.iter().map(|s| s.header).collect()
            } else if of(&topics::REFERENCE) {
                l.references.iter().map(|s| s.header).collect()
            } else if of(&topics::ATTITUDE_SETPOINT) {
                l.setpoints.iter().map(|s| s.header).collect()
            } else if of(&topics::ACTUATOR) {
                l.actuators.iter().map(|s| s.header).collect()
            } else {
                panic!("{topic} is not a logged topic")
            }
        })
        .collect()
}

/// Ticks of `topic` missing after `since` (CLOCK_MONOTONIC ns): its largest gap in `seq`.
fn ticks_lost(logs: &[RunLog], topic: &str, since: u64) -> u64 {
    headers(logs, topic)
        .windows(2)
        .filter(|w| w[1].t_pub_ns >= since)
        .map(|w| w[1].seq.saturating_sub(w[0].seq + 1))
        .max()
        .unwrap_or(0)
}

/// Samples of `topic` published after `since` that carry `flag`.
fn flagged(logs: &[RunLog], topic: &str, flag: u32, since: u64) -> usize {
    headers(logs, topic)
        .iter()
        .filter(|h| h.t_pub_ns >= since && h.flags & flag != 0)
        .count()
}

/// Farthest the vehicle went, after `at`, from where it was at `at`.
fn excursion(logs: &[RunLog], at: u64) -> f64 {
    let states: Vec<&VehicleState> = logs.iter().flat_map(|l| &l.states).collect();
    let p0 = states
        .iter()
        .rev()
        .find(|s| s.header.t_pub_ns <= at)
        .expect("a state logged before the fault")
        .p;
    let dist = |p: [f64; 3]| {
        p.iter()
            .zip(p0)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    states
        .iter()
        .filter(|s| s.header.t_pub_ns >= at)
        .map(|s| dist(s.p))
        .fold(0.0, f64::max)
}

/// Every log of the run folder is read by `skyloop report`; returns the ticks each holds.
fn reported_ticks(dir: &Path) -> Vec<u64> {
    std::iter::once("run.mcap".to_string())
        .chain((1..).map(|n| format!("run-{n}.mcap")))
        .take_while(|f| dir.join(f).exists())
        .map(|f| {
            json(
                &skyloop()
                    .arg("report")
                    .arg(dir.join(&f))
                    .arg("--json")
                    .output()
                    .unwrap(),
                &f,
            )["steps"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

/// The state's `seq` only goes forward: no node restart sets the flight back.
fn assert_time_goes_forward(logs: &[RunLog]) {
    let h = headers(logs, topics::STATE.name());
    let back = h.windows(2).find(|w| w[1].seq <= w[0].seq);
    assert!(
        back.is_none(),
        "the state went from tick {} back to tick {}",
        back.unwrap()[0].seq,
        back.unwrap()[1].seq
    );
}

/// SIGKILL of one node in flight.
struct Kill {
    node: &'static str,
    /// The topic it publishes, whose gap in the log is what its death cost.
    output: &'static str,
    /// What the graph flags while it is down (topic, flag). None: the node is off the control
    /// path, and the attitude controller never goes into its failsafe. (Stale commands may
    /// still show: a restart's CPU burst on a loaded 2-core host can starve the controllers.)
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
    let flight = match case.node {
        "gateway" => hovering_in(&vehicle, &graph_with_gateway(), &["gateway"]),
        _ => hovering(&vehicle),
    };
    let pid = node_pid(&flight.dir, case.node).unwrap();
    let t0 = signal(pid, Signal::SIGKILL);
    let detected = flight.wait_line(
        t0,
        &[&format!(
            "node {} (pid {pid}) was killed by signal 9",
            case.node
        )],
        Duration::from_secs(10),
    );
    let node = format!("node={}", case.node);
    let recovered = flight.wait_line(t0, &["up: first heartbeat", &node], Duration::from_secs(20));
    let dir = flight.dir.clone();
    let landed = flight.land();
    landed.summary();
    let (detect_s, recover_s) = (secs(detected - t0), secs(recovered - t0));
    let logs = logs(&dir);
    let lost = ticks_lost(&logs, case.output, t0);
    let moved = excursion(&logs, t0);
    let (stale, failsafe) = (
        flagged(&logs, topics::STATE.name(), flags::STALE_INPUT, t0),
        flagged(&logs, topics::ACTUATOR.name(), flags::FAILSAFE, t0),
    );
    println!(
        "FAULT sigkill-{} detect_ms={:.0} recover_ms={:.0} lost={lost}_ticks_of_{} excursion_m={moved:.3} stale_states={stale} failsafe_commands={failsafe}",
        case.node,
        detect_s * 1e3,
        recover_s * 1e3,
        case.output
    );

    assert!(detect_s <= MARGIN_S, "detected after {detect_s:.3} s");
    assert!(
        recover_s <= MARGIN_S + BACKOFF_S + STARTUP_S,
        "recovered after {recover_s:.3} s"
    );
    // "restarted node=<kind>", the launcher's line for a restart (a stall report says "not restarted").
    assert_eq!(
        landed.count(0, &["restarted node=", &node]),
        1,
        "{}",
        landed.log()
    );
    assert_eq!(
        landed.count(0, &["dead node resources reclaimed", "cleaned=1"]),
        1,
        "{}",
        landed.log()
    );
    assert!(
        moved <= (case.excursion_m)(recover_s),
        "the vehicle went {moved:.3} m from where it was"
    );
    match case.flag {
        Some((topic, flag)) => assert!(
            flagged(&logs, topic, flag, t0) > 0,
            "no {topic} sample flagged {flag:#x} while {} was down",
            case.node
        ),
        None => assert_eq!(failsafe, 0, "failsafe while {} was down", case.node),
    }
    assert_time_goes_forward(&logs);
    let ticks = reported_ticks(&dir);
    assert!(
        ticks.iter().all(|&t| t > 100),
        "ticks per log file: {ticks:?}"
    );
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
    sigkill_plant: Kill { node: "plant", output: topics::STATE.name(), flag: None, excursion_m: |_| HOVER_M },
    // The plant holds the last wind; the turbulence starts at 15 s, after these flights.
    sigkill_wind: Kill { node: "wind", output: topics::WIND.name(), flag: None, excursion_m: |_| HOVER_M },
    // The position controller holds the last reference (a hover).
    sigkill_mission: Kill { node: "mission", output: topics::REFERENCE.name(), flag: None, excursion_m: |_| HOVER_M },
    // The attitude node's failsafe levels and descends at DESCENT_MPS until setpoints return.
    sigkill_position: Kill { node: "position", output: topics::ATTITUDE_SETPOINT.name(), flag: Some((topics::ACTUATOR.name(), flags::FAILSAFE)), excursion_m: |down| DESCENT_MPS * down + HOVER_M },
    // Nothing below the attitude controller can fly: the plant holds its last command (a
    // hover's thrust and a near-zero torque) and flags STALE_INPUT.
    sigkill_attitude: Kill { node: "attitude", output: topics::ACTUATOR.name(), flag: Some((topics::STATE.name(), flags::STALE_INPUT)), excursion_m: |_| 0.5 },
    // Not on the control path. Its log keeps every complete chunk, its successor starts run-1.mcap,
    // and the samples of the gap are lost to the log.
    sigkill_logger: Kill { node: "logger", output: topics::STATE.name(), flag: None, excursion_m: |_| HOVER_M },
    // Not on the control path either: while it is down the ground stations hear nothing, and
    // a restarted gateway serves them again on the same endpoint.
    sigkill_gateway: Kill { node: "gateway", output: topics::STATE.name(), flag: None, excursion_m: |_| HOVER_M },
}

/// SIGSTOP of the position controller for 1.5 s, then SIGCONT.
/// Expected: the attitude node's failsafe takes over within the setpoint timeout (+ margin) and
/// levels and descends at no more than DESCENT_MPS; the launcher reports the stall within the
/// heartbeat timeout (+ margin) and restarts nothing; after SIGCONT the controller's setpoints
/// clear the failsafe at once (≤ MARGIN_S) and the launcher hears its heartbeats again.
#[test]
fn a_stalled_controller_is_covered_by_the_failsafe_and_resumes_without_a_restart() {
    let _one = one_at_a_time();
    let flight = hovering("stall");
    let pid = node_pid(&flight.dir, "position").unwrap();
    let t0 = signal(pid, Signal::SIGSTOP);
    let failsafe = flight.wait_line(
        t0,
        &["[attitude]", "setpoints stopped: failsafe"],
        Duration::from_secs(5),
    );
    let reported = flight.wait_line(
        t0,
        &["stalled: no heartbeat", "node=position"],
        Duration::from_secs(5),
    );
    std::thread::sleep(
        Duration::from_millis(1500).saturating_sub(Duration::from_nanos(now_ns() - t0)),
    );
    let t1 = signal(pid, Signal::SIGCONT);
    let cleared = flight.wait_line(
        t1,
        &["[attitude]", "setpoints back: failsafe cleared"],
        Duration::from_secs(5),
    );
    let heard = flight.wait_line(
        t1,
        &["heartbeats back", "node=position"],
        Duration::from_secs(5),
    );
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
        ticks_lost(&logs, topics::ATTITUDE_SETPOINT.name(), t0),
        stall_s * 1e3
    );

    assert!(
        secs(failsafe - t0) <= SETPOINT_TIMEOUT_S + MARGIN_S,
        "failsafe after {:.3} s",
        secs(failsafe - t0)
    );
    assert!(
        secs(reported - t0) <= HEARTBEAT_TIMEOUT_S + MARGIN_S,
        "stall reported after {:.3} s",
        secs(reported - t0)
    );
    assert!(
        secs(cleared - t1) <= MARGIN_S && secs(heard - t1) <= MARGIN_S,
        "back after {:.3} s / {:.3} s",
        secs(cleared - t1),
        secs(heard - t1)
    );
    assert!(flagged(&logs, topics::ACTUATOR.name(), flags::FAILSAFE, t0) > 0);
    assert!(
        moved <= DESCENT_MPS * stall_s + HOVER_M,
        "the vehicle went {moved:.3} m in a {stall_s:.2} s stall"
    );
    assert_eq!(
        landed.count(0, &["restarting in"]),
        0,
        "a stall is not a crash:\n{}",
        landed.log()
    );
    assert_time_goes_forward(&logs);
    assert_clean("stall", &dir);
}

/// How often the slow external node reads a state: 50 ticks of the plant.
const SLOW_READ: Duration = Duration::from_millis(50);

/// Not a test: the body of the slow external node of `a_slow_subscriber_slows_nobody_down`,
/// which the launcher starts as this test binary filtered to this function. It reads one state
/// per `SLOW_READ` from a 4-deep queue, and when stopped (SIGTERM) writes the ticks it got next
/// to the run's launch file.
#[test]
#[ignore = "the launcher of a_slow_subscriber_slows_nobody_down runs it as an external node"]
fn slow_subscriber_node() {
    use skyloop_launcher::supervisor::{ENV_LAUNCH, ENV_PREFIX, ENV_VEHICLE};
    use skyloop_runtime::{NodeOptions, Runtime, SubscriberOptions, shutdown_requested};
    let (Ok(prefix), Ok(vehicle), Ok(launch)) = (
        std::env::var(ENV_PREFIX),
        std::env::var(ENV_VEHICLE),
        std::env::var(ENV_LAUNCH),
    ) else {
        return;
    };
    let rt = Runtime::new(NodeOptions::new(vehicle, prefix, "slow-subscriber")).unwrap();
    let state = rt
        .subscriber_with(
            &topics::STATE,
            SubscriberOptions {
                buffer_size: 4,
                history: 1,
                ..Default::default()
            },
        )
        .unwrap();
    let mut seqs = Vec::new();
    while !shutdown_requested() {
        if let Some(s) = state.next().unwrap() {
            seqs.push(s.header.seq);
        }
        std::thread::sleep(SLOW_READ);
    }
    std::fs::write(
        Path::new(&launch).with_file_name("slow-subscriber.json"),
        serde_json::to_string(&seqs).unwrap(),
    )
    .unwrap();
}

/// An external node subscribed to the state that reads it 50 times slower than it comes.
/// Expected: publishers never wait for a subscriber (iceoryx2 safe overflow: its queue drops
/// its oldest sample), so the plant keeps its rate (≥ 90 % of its ticks in the flight's wall
/// time), the logger loses no tick, and no command goes stale; the slow node sees a sparse
/// sample of the states (more than 10 ticks apart on average).
#[test]
fn a_slow_subscriber_slows_nobody_down() {
    let _one = one_at_a_time();
    let exe = std::env::current_exe().unwrap();
    let slow = format!(
        "[[nodes]]\nid = \"slow\"\nexec = {exe:?}\nargs = [\"slow_subscriber_node\", \"--exact\", \"--ignored\", \"--test-threads=1\", \"-q\"]\n"
    );
    let flight = Flight::start("slowsub", Some(&graph(&slow)), &["--duration", DURATION]);
    let up = settled(&flight);
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    let logs = logs(&dir);
    let seqs: Vec<u64> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("slow-subscriber.json")).unwrap())
            .unwrap();
    let (got, span) = (seqs.len() as u64, seqs.last().unwrap() - seqs[0] + 1);
    let steps = summary["steps"].as_u64().unwrap();
    let lost = ticks_lost(&logs, topics::STATE.name(), up);
    let stale = flagged(&logs, topics::STATE.name(), flags::STALE_INPUT, up);
    println!(
        "FAULT slow-subscriber detect_ms=- recover_ms=- lost={lost}_ticks_of_state stale_states={stale} plant_steps={steps} slow_node_got={got}_of_{span}"
    );

    assert_full_rate(&summary);
    assert_eq!(lost, 0, "the logger lost states");
    assert_eq!(stale, 0, "the plant lacked commands");
    assert!(
        got >= 10 && span > 10 * got,
        "the slow node got {got} states over {span} ticks"
    );
    assert_clean("slowsub", &dir);
}

/// A crash of the whole graph (launcher and every node SIGKILLed at once, none cleaning up
/// after another) leaves its shared memory behind, under a prefix no later run uses.
/// Expected: the next launcher for the vehicle removes it before it starts (it holds the
/// vehicle's lock, so that run is dead) and flies normally, every node up within its start-up
/// timeout (+ margin); the crashed run's log reads up to its last complete chunk, which is at
/// most 0.1 s of simulated time (MAX_CHUNK_SPAN) plus margin before the crash.
#[test]
fn a_graph_started_over_the_shared_memory_of_a_crashed_one_removes_it() {
    let _one = one_at_a_time();
    let crashed = Flight::start("stale", Some(&graph("")), &["--duration", "60"]);
    all_up(&crashed);
    std::thread::sleep(Duration::from_millis(1500));
    let dir = crashed.dir.clone();
    let mut pids = processes_with(dir.to_str().unwrap());
    pids.push(crashed.pid());
    let t0 = now_ns();
    for sig in [Signal::SIGSTOP, Signal::SIGKILL] {
        for &p in &pids {
            signal(p, sig);
        }
    }
    assert_eq!(
        crashed.land().status.code(),
        None,
        "the launcher was killed"
    );
    let stale = leftovers("stale");
    assert!(
        !stale.is_empty(),
        "a crash leaves files (otherwise this test tests nothing)"
    );
    let last_logged = logs(&dir)[0].states.last().unwrap().header.t_pub_ns;
    let ticks = reported_ticks(&dir);

    let t1 = now_ns();
    let next = Flight::start("stale", Some(&graph("")), &["--duration", "2"]);
    let removed = next.wait_line(
        0,
        &["removed the shared memory that crashed runs"],
        Duration::from_secs(10),
    );
    let up = all_up(&next);
    let dir = next.dir.clone();
    next.land().summary();
    println!(
        "FAULT crashed-graph-stale-shm detect_ms={:.0} (next launcher removes the files) recover_ms={:.0} (next run up) lost={:.0}_ms_of_log (open chunk) stale_files={} logged_ticks={}",
        ms(removed - t1),
        ms(up - t1),
        ms(t0 - last_logged),
        stale.len(),
        ticks[0]
    );
    assert!(
        secs(t0 - last_logged) <= 0.1 + MARGIN_S,
        "the log lost {:.3} s",
        secs(t0 - last_logged)
    );
    assert!(
        secs(up - t1) <= STARTUP_S + MARGIN_S,
        "the next run was up after {:.3} s",
        secs(up - t1)
    );
    assert_clean("stale", &dir);
}

/// How much the disk-full test lets the logger write past what it has: one chunk (256 KiB).
const HEADROOM: u64 = 256 * 1024;

/// A full disk as the logger of `flight` sees it, without privileges: its file-size limit
/// (RLIMIT_FSIZE) set to `bytes`. Returns when.
fn fill_the_disk(flight: &Flight, bytes: u64) -> u64 {
    let pid = node_pid(&flight.dir, "logger").unwrap();
    let limit = Rlimit {
        current: Some(bytes),
        maximum: Some(bytes),
    };
    let t = now_ns();
    if let Err(e) = prlimit(Pid::from_raw(pid as i32), Resource::Fsize, limit) {
        panic!("prlimit({pid}, RLIMIT_FSIZE): {e}");
    }
    t
}

/// The disk fills up under the logger.
/// Expected: within two chunks (2 × 0.1 s of simulated time, + margin) a write fails (EFBIG)
/// and the logger says so, naming its file; it is neither killed (SIGXFSZ is ignored) nor
/// restarted; the flight goes on to its end with its summary; the log reads up to its last
/// complete chunk and is no larger than the limit.
#[test]
fn a_full_disk_stops_the_log_not_the_flight() {
    let _one = one_at_a_time();
    let flight = hovering("diskfull");
    let log = flight.dir.join("run.mcap");
    let limit = std::fs::metadata(&log).unwrap().len() + HEADROOM;
    let t0 = fill_the_disk(&flight, limit);
    let stopped = flight.wait_line(
        t0,
        &["[logger]", "logging stopped", "run.mcap", "File too large"],
        Duration::from_secs(5),
    );
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    let flown = summary["steps"].as_u64().unwrap();
    let logged = reported_ticks(&dir)[0];
    println!(
        "FAULT disk-full-logger detect_ms={:.0} recover_ms=- (flight unaffected) lost={}_ticks_of_log (of {flown} flown)",
        ms(stopped - t0),
        flown - logged
    );

    assert!(
        secs(stopped - t0) <= 0.2 + MARGIN_S,
        "noticed after {:.3} s",
        secs(stopped - t0)
    );
    assert_full_rate(&summary);
    assert!(
        logged > 100 && logged < flown,
        "{logged} ticks logged of {flown}"
    );
    // The summary counts what the log lacks: every tick flown is in the log or counted lost.
    let lost: skyloop_logger::TopicLoss =
        serde_json::from_value(summary["log_lost"]["state"].clone()).expect("states counted lost");
    assert!(lost.unwritten > 0 && lost.overflowed == 0, "{lost:?}");
    assert!(
        logged + lost.ticks_lost() >= flown,
        "{logged} ticks logged, {} counted lost, of {flown}",
        lost.ticks_lost()
    );
    assert!(std::fs::metadata(&log).unwrap().len() <= limit);
    assert_eq!(
        landed.count(0, &["restarting in"]) + landed.count(0, &["killed by signal"]),
        0,
        "{}",
        landed.log()
    );
    assert_clean("diskfull", &dir);
}

/// The disk is already full when the flight ends, so the logger cannot write the run's summary
/// either (its file-size limit, 256 bytes, is below the summary's size).
/// Expected: the flight flies to its end; then the run ends at once with an error that names the
/// logger and the file, instead of restarting a logger into a finished flight, where it would
/// wait for states forever.
#[test]
fn a_full_disk_at_the_end_of_the_flight_ends_the_run_with_a_clear_error() {
    let _one = one_at_a_time();
    let flight = Flight::start("diskend", Some(&graph("")), &["--duration", "2"]);
    all_up(&flight);
    fill_the_disk(&flight, 256);
    let failed = flight.wait_line(
        0,
        &["summary.json", "File too large"],
        Duration::from_secs(20),
    );
    let (ended, line) = flight.wait_text(
        0,
        &["node logger", "after the end of the flight: not restarted"],
        Duration::from_secs(5),
    );
    let dir = flight.dir.clone();
    let landed = flight.land();
    println!(
        "FAULT disk-full-at-the-end detect_ms={:.0} (the run ends with an error) recover_ms=- lost=the_summary",
        ms(ended.saturating_sub(failed))
    );
    assert_eq!(landed.status.code(), Some(2), "{line}");
    assert_eq!(landed.count(0, &["restarting in"]), 0, "{}", landed.log());
    assert_clean("diskend", &dir);
}

/// SIGHUP after the launch file was edited.
/// Expected: an invalid value is refused within MARGIN_S, naming the field and its limit, and
/// the run goes on unchanged (nothing restarted, the run folder's launch.toml as it was); a
/// valid one is applied by restarting exactly the nodes that read it (`failsafe`: plant,
/// attitude and logger), which beat again within MARGIN_S + STARTUP_S; the plant resumes the
/// flight where it was.
#[test]
fn a_config_reload_refuses_an_invalid_value_and_applies_a_valid_one() {
    let _one = one_at_a_time();
    let flight = hovering("reload");
    let (edited, resolved) = (
        flight.launch.clone().unwrap(),
        flight.dir.join("launch.toml"),
    );
    let descent = || {
        skyloop_launcher::launchfile::Launch::from_resolved(&resolved)
            .unwrap()
            .config
            .failsafe
            .descent_rate_mps
    };

    std::fs::write(
        &edited,
        graph("[config.failsafe]\ndescent_rate_mps = -1.0\n"),
    )
    .unwrap();
    let t0 = signal(flight.pid(), Signal::SIGHUP);
    let refused = flight.wait_line(
        t0,
        &["reload refused", "failsafe.descent_rate_mps", ">= 0"],
        Duration::from_secs(5),
    );
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(
        descent(),
        DESCENT_MPS,
        "the refused launch must not reach the nodes"
    );

    std::fs::write(
        &edited,
        graph("[config.failsafe]\ndescent_rate_mps = 0.3\n"),
    )
    .unwrap();
    let t1 = signal(flight.pid(), Signal::SIGHUP);
    flight.wait_line(
        t1,
        &["reloaded the launch: restarting plant, attitude, logger"],
        Duration::from_secs(5),
    );
    let back = ["plant", "attitude", "logger"].map(|n| {
        flight.wait_line(
            t1,
            &["up: first heartbeat", &format!("node={n}")],
            Duration::from_secs(10),
        )
    });
    let back = *back.iter().max().unwrap();
    let dir = flight.dir.clone();
    let landed = flight.land();
    landed.summary();
    let logs = logs(&dir);
    println!(
        "FAULT reload-invalid detect_ms={:.0} recover_ms=- (refused, nothing restarted) lost=0\nFAULT reload-valid detect_ms=- recover_ms={:.0} (3 nodes restarted) lost={}_ticks_of_actuator",
        ms(refused - t0),
        ms(back - t1),
        ticks_lost(&logs, topics::ACTUATOR.name(), t1)
    );

    assert!(secs(refused - t0) <= MARGIN_S);
    assert!(secs(back - t1) <= MARGIN_S + STARTUP_S);
    assert_eq!(descent(), 0.3);
    assert_eq!(
        landed.count(0, &["stopped for the reload"]),
        3,
        "{}",
        landed.log()
    );
    assert_eq!(landed.count(0, &["restarting in"]), 0, "{}", landed.log());
    assert_eq!(
        logs.len(),
        2,
        "the restarted logger starts a log of its own"
    );
    assert_time_goes_forward(&logs);
    assert_clean("reload", &dir);
}

/// libfaketime, which `.ci/run` installs (Debian package `faketime`).
fn libfaketime() -> std::path::PathBuf {
    let arch = std::env::consts::ARCH;
    [
        format!("/usr/lib/{arch}-linux-gnu/faketime/libfaketime.so.1"),
        "/usr/lib/faketime/libfaketime.so.1".into(),
        "/usr/local/lib/faketime/libfaketime.so.1".into(),
    ]
    .into_iter()
    .map(std::path::PathBuf::from)
    .find(|p| p.exists())
    .expect("libfaketime is not installed: `apt-get install faketime` (.ci/run does)")
}

/// The wall clock jumps a day back, then a day ahead, under every process of the graph
/// (libfaketime preloaded into the launcher, hence into every node; CLOCK_MONOTONIC untouched,
/// as in a real jump). Control timing is CLOCK_MONOTONIC (`Instant`, the samples' stamps, the
/// heartbeats); the wall clock only names run folders and stamps log lines.
/// Expected: nothing happens: no stale command, no failsafe, no stall reported, no restart, no
/// tick lost by the logger, the plant's rate kept; the log lines' own time stamps (the
/// launcher's answer to SIGHUP after each jump) show that the jumps took place.
#[test]
fn a_wall_clock_jump_changes_nothing() {
    let _one = one_at_a_time();
    let offset = std::env::temp_dir().join(format!("skyloop-faketime-{}", std::process::id()));
    std::fs::write(&offset, "+0").unwrap();
    let flight = Flight::start_with(
        "clockjump",
        Some(&graph("")),
        &["--duration", DURATION],
        |cmd| {
            cmd.env("LD_PRELOAD", libfaketime())
                .env("FAKETIME_TIMESTAMP_FILE", &offset)
                .env("FAKETIME_DONT_FAKE_MONOTONIC", "1")
                .env("FAKETIME_NO_CACHE", "1");
        },
    );
    let up = settled(&flight);
    // The launcher's wall clock, as its log line answering a SIGHUP shows it: `[launcher] <RFC 3339> …`.
    let wall_clock = || -> String {
        let t = signal(flight.pid(), Signal::SIGHUP);
        let (_, line) = flight.wait_text(
            t,
            &["[launcher]", "reloaded the launch: nothing"],
            Duration::from_secs(5),
        );
        line.split_whitespace().nth(1).unwrap().to_string()
    };
    let before = wall_clock();
    let stamps: Vec<String> = ["-1d", "+1d"]
        .iter()
        .map(|jump| {
            std::fs::write(&offset, jump).unwrap();
            std::thread::sleep(Duration::from_millis(1000)); // some flight on the new clock
            wall_clock()
        })
        .collect();
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    let logs = logs(&dir);
    let _ = std::fs::remove_file(&offset);
    println!(
        "FAULT wall-clock-jump detect_ms=- recover_ms=- lost={}_ticks_of_state wall_clock={before}->{}->{}",
        ticks_lost(&logs, topics::STATE.name(), up),
        stamps[0],
        stamps[1]
    );

    assert!(
        stamps[0][..10] < before[..10] && stamps[1][..10] > before[..10],
        "the wall clock did not jump: {before} {stamps:?}"
    );
    assert_full_rate(&summary);
    assert_eq!(ticks_lost(&logs, topics::STATE.name(), up), 0);
    assert_eq!(
        flagged(&logs, topics::STATE.name(), flags::STALE_INPUT, up),
        0
    );
    for quiet in ["failsafe", "stalled", "restarting in", "killed by signal"] {
        assert_eq!(landed.count(up, &[quiet]), 0, "{quiet}:\n{}", landed.log());
    }
    assert_clean("clockjump", &dir);
}
