//! Behaviour of the runtime over real iceoryx2 shared memory. Every test runs under its own
//! prefix and ends by checking that nothing of that prefix is left in /dev/shm or
//! /tmp/iceoryx2. Timeouts here are upper bounds that turn a hang into a failure; no test
//! asserts how long anything took.
//!
//! Some tests start this test binary again as a child process (`child_process_entry`, which
//! does nothing unless the role variable is set), to have a second process, one to kill, or
//! one to signal.

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use skyloop_runtime::*;
use skyloop_types::topics::Topic;
use skyloop_types::{ActuatorCommand, Header, Probe, VehicleState, Wind, flags, source, topics};

const VEHICLE: &str = "uav1";
/// Upper bound for anything that should happen "soon"; only a broken runtime reaches it.
const LONG: Duration = Duration::from_secs(20);
/// A wait that is expected to time out.
const SHORT: Duration = Duration::from_millis(20);

/// A test's own iceoryx2 prefix. Dropping it removes the prefix's files even when the test
/// panicked; [`Isolated::finish`] checks that a clean run left nothing but the global segment.
struct Isolated {
    prefix: String,
}

impl Isolated {
    fn new(test: &str) -> Self {
        Self {
            prefix: unique_prefix(test),
        }
    }

    fn runtime(&self, name: &str) -> Runtime {
        Runtime::new(NodeOptions::new(VEHICLE, &self.prefix, name)).expect("runtime")
    }

    /// Call after every port and runtime of the test is dropped.
    fn finish(self) {
        let left = list_prefix_files(&self.prefix).unwrap();
        assert!(
            left.iter()
                .all(|p| p.to_string_lossy().ends_with(".global_mgmt")),
            "resources leaked past a clean drop: {left:#?}"
        );
        remove_prefix_files(&self.prefix).unwrap();
        let left = list_prefix_files(&self.prefix).unwrap();
        assert!(
            left.is_empty(),
            "files of {} remain: {left:#?}",
            self.prefix
        );
    }
}

impl Drop for Isolated {
    fn drop(&mut self) {
        let _ = remove_prefix_files(&self.prefix);
    }
}

fn state(seq: u64) -> VehicleState {
    let k = seq as f64;
    let half = std::f64::consts::FRAC_1_SQRT_2;
    VehicleState {
        header: Header {
            seq,
            t_sim_ns: seq * 1_000_000,
            t_pub_ns: 0,
            source: source::PLANT,
            flags: flags::VALID | flags::ON_GROUND,
        },
        p: [k, -2.0 * k, 0.5 + k],
        v: [0.1 * k, f64::MIN_POSITIVE, -1e300],
        q: [half, 0.0, 0.0, half],
        omega: [1.0, -k, std::f64::consts::PI],
    }
}

fn actuator(seq: u64) -> ActuatorCommand {
    ActuatorCommand {
        header: Header {
            seq,
            source: source::ATTITUDE,
            ..Header::default()
        },
        thrust: 9.81 + seq as f64,
        ..ActuatorCommand::default()
    }
}

/// `got` equals `sent` except for the publish stamp, which must be a real monotonic time.
fn assert_same_sample(got: &VehicleState, sent: &VehicleState) {
    assert!(got.header.t_pub_ns > 0 && got.header.t_pub_ns <= monotonic_ns());
    let mut expected = *sent;
    expected.header.t_pub_ns = got.header.t_pub_ns;
    assert_eq!(*got, expected);
}

/// Waits shorter than a millisecond (the WaitSet's own granularity) end on their precise
/// timer: never early, and a fired timer leaves no wake-up behind for the next wait.
#[test]
fn sub_millisecond_waits_time_out_and_leave_nothing_pending() {
    let iso = Isolated::new("sub-ms-wait");
    {
        let rt = iso.runtime("waiter");
        let sub = rt.subscriber(&topics::WIND).unwrap();
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&sub]).unwrap();
        for micros in [1, 300, 999] {
            let t = std::time::Instant::now();
            assert_eq!(
                list.wait(Duration::from_micros(micros)).unwrap(),
                WaitOutcome::TimedOut
            );
            assert!(t.elapsed() >= Duration::from_micros(micros));
        }
        // A long wait after the timer fired still sleeps to its end (no stale expiry).
        let t = std::time::Instant::now();
        assert_eq!(list.wait(SHORT).unwrap(), WaitOutcome::TimedOut);
        assert!(t.elapsed() >= SHORT);
    }
    iso.finish();
}

/// A large sample is read in place, and the publisher learns the stamp it sent.
#[test]
fn large_probe_read_in_place_with_its_stamp() {
    let iso = Isolated::new("probe-in-place");
    {
        // One subscriber with a short queue: a data segment of a few samples, not 16 × 66.
        let limits = ServiceLimits {
            subscriber_max_buffer_size: 2,
            max_subscribers: 1,
            max_publishers: 1,
            ..ServiceLimits::default()
        };
        let rt = Runtime::new(NodeOptions {
            limits,
            ..NodeOptions::new(VEHICLE, &iso.prefix, "both")
        })
        .unwrap();
        let sub = rt
            .subscriber_with(
                &Topic::<Probe<65504>>::named("probe"),
                SubscriberOptions {
                    buffer_size: 2,
                    history: 0,
                    ..Default::default()
                },
            )
            .unwrap();
        let publisher = rt
            .publisher(&Topic::<Probe<65504>>::named("probe"))
            .unwrap();
        let stamp = publisher.publish_stamped(Probe::new(300)).unwrap();
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&sub]).unwrap();
        assert!(matches!(list.wait(LONG).unwrap(), WaitOutcome::Ready(_)));
        let got = sub
            .next_with(|p| (p.header.seq, p.header.t_pub_ns, p.payload[65503]))
            .unwrap();
        assert_eq!(got, Some((300, stamp, 300u64 as u8)));
        assert_eq!(sub.next_with(|p| p.header.seq).unwrap(), None);
    }
    iso.finish();
}

#[test]
fn round_trip_between_threads_preserves_values() {
    let iso = Isolated::new("round-trip-threads");
    {
        let rt = iso.runtime("consumer");
        let sub = rt.subscriber(&topics::STATE).unwrap();
        let (done_tx, done_rx) = mpsc::channel();
        let prefix = iso.prefix.clone();
        let producer = std::thread::spawn(move || {
            let rt = Runtime::new(NodeOptions::new(VEHICLE, prefix, "producer")).unwrap();
            let publisher = rt.publisher(&topics::STATE).unwrap();
            for seq in 0..5 {
                assert_eq!(publisher.publish(state(seq)).unwrap(), 1, "one subscriber");
            }
            // A publisher takes its samples along when it goes, unless the subscriber has
            // connected to it by then: stay until they are read.
            done_rx.recv().unwrap();
        });
        for seq in 0..5 {
            let got = wait_for_seq(&sub, seq, LONG).unwrap();
            assert_same_sample(&got, &state(seq));
        }
        done_tx.send(()).unwrap();
        producer.join().unwrap();
    }
    iso.finish();
}

#[test]
fn waiter_wakes_on_publish_and_times_out_without() {
    let iso = Isolated::new("waiter");
    {
        let rt = iso.runtime("waiter");
        let states = rt.subscriber(&topics::STATE).unwrap();
        let winds = rt.subscriber(&topics::WIND).unwrap();
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&states, &winds]).unwrap();

        assert_eq!(list.wait(SHORT).unwrap(), WaitOutcome::TimedOut);

        // Another thread publishes wind while this one is (most likely) blocked.
        let prefix = iso.prefix.clone();
        let (done_tx, done_rx) = mpsc::channel();
        let producer = std::thread::spawn(move || {
            let rt = Runtime::new(NodeOptions::new(VEHICLE, prefix, "wind")).unwrap();
            let publisher = rt.publisher(&topics::WIND).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            publisher.publish(Wind::default()).unwrap();
            done_rx.recv().unwrap();
        });
        match list.wait(LONG).unwrap() {
            WaitOutcome::Ready(ready) => {
                assert!(ready.contains(1) && !ready.contains(0), "{ready:?}");
                assert_eq!(ready.iter().collect::<Vec<_>>(), vec![1]);
            }
            other => panic!("expected wind, got {other:?}"),
        }
        // Level-triggered: unread wind keeps the list ready; once read, waits time out again.
        assert!(matches!(list.wait(SHORT).unwrap(), WaitOutcome::Ready(_)));
        assert!(winds.latest().unwrap().is_some());
        assert_eq!(list.wait(SHORT).unwrap(), WaitOutcome::TimedOut);
        assert!(states.next().unwrap().is_none());
        done_tx.send(()).unwrap();
        producer.join().unwrap();
    }
    iso.finish();
}

#[test]
fn wait_for_seq_returns_the_right_tick() {
    let iso = Isolated::new("wait-for-seq");
    {
        let rt = iso.runtime("lockstep");
        let publisher = rt.publisher(&topics::STATE).unwrap();
        let sub = rt.subscriber(&topics::STATE).unwrap();
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&sub]).unwrap();

        for seq in 1..=3 {
            publisher.publish(state(seq)).unwrap();
        }
        // Tick 1 is older than wanted and dropped; tick 3 stays queued.
        assert_same_sample(&list.wait_for_seq(&sub, 2, LONG).unwrap(), &state(2));
        assert_eq!(sub.next().unwrap().unwrap().header.seq, 3);

        // A later tick overtaking the wanted one is an error, and the later sample is kept.
        publisher.publish(state(5)).unwrap();
        match list.wait_for_seq(&sub, 4, LONG) {
            Err(RuntimeError::SeqSkipped {
                service,
                wanted: 4,
                got: 5,
            }) => {
                assert_eq!(service, "skyloop/uav1/state");
            }
            other => panic!("expected SeqSkipped, got {other:?}"),
        }
        assert!(sub.has_samples().unwrap());
        assert_eq!(sub.latest().unwrap().unwrap().header.seq, 5);

        // Nothing stamped 6 comes: a timeout that names the topic and the last tick received.
        let err = list.wait_for_seq(&sub, 6, SHORT).unwrap_err();
        assert!(
            matches!(
                err,
                RuntimeError::Timeout {
                    seq: 6,
                    last: Some(5),
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("skyloop/uav1/state"), "{err}");
        assert!(err.to_string().contains("last received: seq 5"), "{err}");

        // A subscriber that is not attached is refused rather than waited on forever.
        let other = rt.subscriber(&topics::STATE).unwrap();
        assert!(matches!(
            list.wait_for_seq(&other, 0, SHORT),
            Err(RuntimeError::NotAttached { .. })
        ));
    }
    iso.finish();
}

/// The design's lockstep: the plant publishes state(k) and steps only once it holds the
/// actuator command for k. Two threads, many ticks: a lost wake-up would hang it.
#[test]
fn lockstep_ping_pong_between_threads() {
    const TICKS: u64 = 300;
    let iso = Isolated::new("lockstep");
    {
        let rt = iso.runtime("controller");
        let states = rt.subscriber(&topics::STATE).unwrap();
        let commands = rt.publisher(&topics::ACTUATOR).unwrap();
        let (ready_tx, ready_rx) = mpsc::channel();
        let prefix = iso.prefix.clone();
        let plant = std::thread::spawn(move || {
            let rt = Runtime::new(NodeOptions::new(VEHICLE, prefix, "plant")).unwrap();
            let publisher = rt.publisher(&topics::STATE).unwrap();
            let commands = rt.subscriber(&topics::ACTUATOR).unwrap();
            let mut waiter = Waiter::new().unwrap();
            let inputs = waiter.attach(&[&commands]).unwrap();
            ready_rx.recv().unwrap();
            let mut thrust_sum = 0.0;
            for k in 0..TICKS {
                publisher.publish(state(k)).unwrap();
                thrust_sum += inputs.wait_for_seq(&commands, k, LONG).unwrap().thrust;
            }
            thrust_sum
        });
        let mut waiter = Waiter::new().unwrap();
        let inputs = waiter.attach(&[&states]).unwrap();
        ready_tx.send(()).unwrap();
        for k in 0..TICKS {
            let s = inputs.wait_for_seq(&states, k, LONG).unwrap();
            assert_eq!(s.p[0], k as f64);
            commands.publish(actuator(k)).unwrap();
        }
        let expected: f64 = (0..TICKS).map(|k| actuator(k).thrust).sum();
        assert_eq!(plant.join().unwrap(), expected);
    }
    iso.finish();
}

/// A sample that comes with no wake-up (a batch reader's notification is up to a batch away,
/// or iceoryx2 lost it) is still found by a wait already asleep, long before its timeout.
#[test]
fn a_blocked_wait_finds_a_sample_that_came_without_a_wake_up() {
    let iso = Isolated::new("no-wakeup");
    {
        let rt = iso.runtime("reader");
        let batched = SubscriberOptions {
            wake: Wake::Batch,
            ..Default::default()
        };
        let states = rt.subscriber_with(&topics::STATE, batched).unwrap();
        let (asleep_tx, asleep_rx) = mpsc::channel();
        let (done_tx, done_rx) = mpsc::channel();
        let prefix = iso.prefix.clone();
        let plant = std::thread::spawn(move || {
            let rt = Runtime::new(NodeOptions::new(VEHICLE, prefix, "plant")).unwrap();
            let publisher = rt.publisher(&topics::STATE).unwrap();
            asleep_rx.recv().unwrap();
            // Give the reader time to block; the test passes however long it took.
            std::thread::sleep(Duration::from_millis(50));
            // Tick 3 is no batch tick: its sample goes out with no batch notification.
            publisher.publish(state(3)).unwrap();
            // Well before the reader's own timeout, whose last check would find the sample too.
            done_rx.recv_timeout(LONG / 4).is_ok()
        });
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&states]).unwrap();
        asleep_tx.send(()).unwrap();
        let got = list.wait_for_seq(&states, 3, LONG);
        let _ = done_tx.send(());
        assert!(
            plant.join().unwrap(),
            "the wait slept past a sample that came with no wake-up"
        );
        assert_same_sample(&got.unwrap(), &state(3));
    }
    iso.finish();
}

#[test]
fn two_prefixes_do_not_see_each_other() {
    let run_a = Isolated::new("isolation-a");
    let run_b = Isolated::new("isolation-b");
    {
        let a = run_a.runtime("a");
        let b = run_b.runtime("b");
        let publisher = a.publisher(&topics::STATE).unwrap();
        let same_run = a.subscriber(&topics::STATE).unwrap();
        let other_run = b.subscriber(&topics::STATE).unwrap();
        assert_eq!(publisher.service_name(), other_run.service_name());

        assert_eq!(publisher.publish(state(0)).unwrap(), 1);
        assert_eq!(wait_for_seq(&same_run, 0, LONG).unwrap().header.seq, 0);
        let mut waiter = Waiter::new().unwrap();
        let list = waiter.attach(&[&other_run]).unwrap();
        assert_eq!(list.wait(SHORT).unwrap(), WaitOutcome::TimedOut);
        assert!(other_run.next().unwrap().is_none());
        assert_eq!(other_run.publisher_count(), 0);
        assert_eq!(publisher.subscriber_count(), 1);
    }
    run_a.finish();
    run_b.finish();
}

/// The start-up barrier's evidence: who subscribed, not only how many, so that an outside
/// subscriber cannot stand in for a built-in reader that is not there yet.
#[test]
fn a_publisher_names_the_nodes_that_read_it() {
    let iso = Isolated::new("reader-names");
    {
        let plant = iso.runtime("plant");
        let publisher = plant.publisher(&topics::STATE).unwrap();
        assert!(publisher.reader_names().is_empty());
        let stranger = iso.runtime("stranger");
        let _early = stranger.subscriber(&topics::STATE).unwrap();
        assert_eq!(publisher.reader_names(), ["stranger"]);
        let attitude = iso.runtime("attitude");
        let late = attitude.subscriber(&topics::STATE).unwrap();
        let mut names = publisher.reader_names();
        names.sort();
        assert_eq!(names, ["attitude", "stranger"]);
        drop(late);
        assert_eq!(publisher.reader_names(), ["stranger"]);
    }
    iso.finish();
}

#[test]
fn late_subscriber_gets_history_on_update_connections() {
    let iso = Isolated::new("history");
    {
        let rt = iso.runtime("history");
        let publisher = rt.publisher(&topics::STATE).unwrap();
        publisher.publish(state(0)).unwrap();
        let late = rt.subscriber(&topics::STATE).unwrap();
        publisher.update_connections().unwrap();
        assert_eq!(wait_for_seq(&late, 0, LONG).unwrap().header.seq, 0);
    }
    iso.finish();
}

#[test]
fn heartbeat_publishes_when_due() {
    let iso = Isolated::new("heartbeat");
    {
        let rt = iso.runtime("beating");
        let beats = rt.subscriber(&topics::HEARTBEAT).unwrap();
        let mut heartbeat =
            HeartbeatPublisher::new(&rt, source::MISSION, Duration::from_secs(3600)).unwrap();
        assert!(
            heartbeat.tick(NodeStatus::Running, 7).unwrap(),
            "the first is due at once"
        );
        assert!(
            !heartbeat.tick(NodeStatus::Running, 8).unwrap(),
            "the next one an hour later"
        );
        assert!(heartbeat.time_until_due() > Duration::ZERO);
        heartbeat.publish_now(NodeStatus::Stopping, 9).unwrap();

        let first = wait_for_seq(&beats, 1, LONG).unwrap();
        assert_eq!(
            (first.pid, first.state, first.ticks),
            (std::process::id(), NodeStatus::Running as u32, 7)
        );
        assert_eq!(first.header.source, source::MISSION);
        let last = beats.next().unwrap().unwrap();
        assert_eq!(
            (last.header.seq, last.state, last.ticks),
            (2, NodeStatus::Stopping as u32, 9)
        );
        assert!(beats.next().unwrap().is_none());
    }
    iso.finish();
}

#[test]
fn options_outside_the_limits_are_refused() {
    let iso = Isolated::new("limits");
    {
        let rt = iso.runtime("limits");
        let too_big = SubscriberOptions {
            buffer_size: ServiceLimits::default().subscriber_max_buffer_size + 1,
            history: 0,
            ..Default::default()
        };
        assert!(matches!(
            rt.subscriber_with(&topics::STATE, too_big),
            Err(RuntimeError::InvalidOption { .. })
        ));
        assert!(
            rt.publisher(&Topic::<VehicleState>::named("bad//topic"))
                .is_err()
        );
        assert!(Runtime::new(NodeOptions::new(VEHICLE, "no-underscore", "x")).is_err());
        assert!(Runtime::new(NodeOptions::new("a/b", &iso.prefix, "x")).is_err());
    }
    iso.finish();
}

// ---- tests with a second process ----------------------------------------------------------

const CHILD_ROLE: &str = "SKYLOOP_RUNTIME_TEST_CHILD";
const CHILD_PREFIX: &str = "SKYLOOP_RUNTIME_TEST_PREFIX";

/// Entry point of the child processes; an ordinary test run passes through it doing nothing.
#[test]
fn child_process_entry() {
    let Ok(role) = std::env::var(CHILD_ROLE) else {
        return;
    };
    let prefix = std::env::var(CHILD_PREFIX).unwrap();
    let rt = Runtime::new(NodeOptions::new(VEHICLE, prefix, format!("child-{role}"))).unwrap();
    match role.as_str() {
        // The plant side of a cross-process lockstep.
        "plant" => {
            let publisher = rt.publisher(&topics::STATE).unwrap();
            let commands = rt.subscriber(&topics::ACTUATOR).unwrap();
            let mut waiter = Waiter::new().unwrap();
            let inputs = waiter.attach(&[&commands]).unwrap();
            for k in 0..3 {
                publisher.publish(state(k)).unwrap();
                let mut command = inputs.wait_for_seq(&commands, k, LONG).unwrap();
                assert!(command.header.t_pub_ns > 0);
                command.header.t_pub_ns = 0;
                assert_eq!(command, actuator(k));
            }
            println!("CHILD done");
        }
        // Holds ports open until it is killed (or gives up after a while).
        "crash" => {
            let publisher = rt.publisher(&topics::STATE).unwrap();
            let commands = rt.subscriber(&topics::ACTUATOR).unwrap();
            publisher.publish(state(0)).unwrap();
            let mut waiter = Waiter::new().unwrap();
            let inputs = waiter.attach(&[&commands]).unwrap();
            println!("CHILD ready");
            let _ = inputs.wait(Duration::from_secs(60));
        }
        // Blocks in a wait until SIGTERM, then exits cleanly.
        "signal" => {
            let commands = rt.subscriber(&topics::ACTUATOR).unwrap();
            let mut waiter = Waiter::new().unwrap();
            let inputs = waiter.attach(&[&commands]).unwrap();
            println!("CHILD ready");
            let outcome = inputs.wait(Duration::from_secs(60)).unwrap();
            println!("CHILD outcome {outcome:?} {}", shutdown_requested());
        }
        // Busy outside any wait: the first SIGTERM only raises the flag, which it then ignores.
        "stuck" => {
            println!("CHILD ready");
            while !shutdown_requested() {
                std::thread::sleep(Duration::from_millis(1));
            }
            println!("CHILD flagged");
            std::thread::sleep(LONG);
            println!("CHILD still alive");
        }
        other => panic!("unknown child role {other}"),
    }
}

fn spawn_child(role: &str, prefix: &str) -> (Child, BufReader<ChildStdout>) {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "child_process_entry",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ROLE, role)
        .env(CHILD_PREFIX, prefix)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    (child, stdout)
}

/// The next line the child wrote that starts with `CHILD `, without it.
fn child_says(stdout: &mut BufReader<ChildStdout>) -> String {
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            stdout.read_line(&mut line).unwrap() > 0,
            "child ended without a word"
        );
        // libtest writes "test child_process_entry ... " before the test's own output.
        if let Some(at) = line.find("CHILD ") {
            return line[at + "CHILD ".len()..].trim_end().to_owned();
        }
    }
}

#[test]
fn round_trip_between_processes_in_lockstep() {
    let iso = Isolated::new("round-trip-processes");
    {
        let rt = iso.runtime("controller");
        let states = rt.subscriber(&topics::STATE).unwrap();
        let commands = rt.publisher(&topics::ACTUATOR).unwrap();
        let mut waiter = Waiter::new().unwrap();
        let inputs = waiter.attach(&[&states]).unwrap();
        let (mut child, mut stdout) = spawn_child("plant", &iso.prefix);
        for k in 0..3 {
            assert_same_sample(&inputs.wait_for_seq(&states, k, LONG).unwrap(), &state(k));
            commands.publish(actuator(k)).unwrap();
        }
        assert_eq!(child_says(&mut stdout), "done");
        assert!(child.wait().unwrap().success());
    }
    iso.finish();
}

#[test]
fn dead_node_is_reclaimed() {
    let iso = Isolated::new("dead-node");
    let (mut child, mut stdout) = spawn_child("crash", &iso.prefix);
    assert_eq!(child_says(&mut stdout), "ready");
    child.kill().unwrap(); // SIGKILL: no destructor runs
    child.wait().unwrap();

    let left = list_prefix_files(&iso.prefix).unwrap();
    assert!(
        left.iter().any(|p| p.to_string_lossy().ends_with(".data")),
        "{left:#?}"
    );

    let report = cleanup_dead_nodes(&iso.prefix).unwrap();
    assert_eq!(
        report,
        CleanupReport {
            cleaned: 1,
            failed: 0,
            alive: 0
        }
    );
    assert_eq!(
        cleanup_dead_nodes(&iso.prefix).unwrap(),
        CleanupReport::default()
    );
    // The dead node's files went with it: finish() finds only the global segment.
    iso.finish();
}

#[test]
fn sigterm_wakes_a_blocked_wait_and_the_process_cleans_up() {
    let iso = Isolated::new("sigterm");
    let (mut child, mut stdout) = spawn_child("signal", &iso.prefix);
    assert_eq!(child_says(&mut stdout), "ready");
    let pid = Pid::from_raw(child.id() as i32);
    assert_eq!(kill(pid, Signal::SIGTERM), Ok(()));
    assert_eq!(child_says(&mut stdout), "outcome Shutdown true");
    assert!(
        child.wait().unwrap().success(),
        "the child exits normally after SIGTERM"
    );
    iso.finish();
}

#[test]
fn a_second_sigterm_stops_a_process_that_ignored_the_first() {
    let iso = Isolated::new("sigterm-twice");
    let (mut child, mut stdout) = spawn_child("stuck", &iso.prefix);
    assert_eq!(child_says(&mut stdout), "ready");
    let pid = Pid::from_raw(child.id() as i32);
    assert_eq!(kill(pid, Signal::SIGTERM), Ok(()));
    assert_eq!(child_says(&mut stdout), "flagged");
    assert_eq!(kill(pid, Signal::SIGTERM), Ok(()));
    let status = child.wait().unwrap();
    assert_eq!(
        status.signal(),
        Some(Signal::SIGTERM as i32),
        "the default action ends the child: {status}"
    );
    // Killed, it could not remove its node; the cleanup of dead nodes does.
    assert_eq!(cleanup_dead_nodes(&iso.prefix).unwrap().cleaned, 1);
    iso.finish();
}
