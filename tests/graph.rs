//! The process graph as a user runs it: every node its own process over iceoryx2.
//! Each test uses its own vehicle name, hence its own iceoryx2 prefix (`sl-<vehicle>-…`),
//! and checks that no process and no shared-memory file of it is left behind.

use std::path::Path;
use std::time::Duration;

use skyloop_tests::*;

/// The wind is on from 15 s, so 20 s covers the model error and the turbulence.
#[test]
fn lockstep_graph_is_bit_identical_to_the_in_process_run() {
    for controller in [
        "iibsmc",
        "pid",
        "qism",
        "rabc",
        "geometric",
        "iibsmc-pid",
        "indi",
        "iibsmc-fixed",
    ] {
        let vehicle = format!("hash{}", controller.replace('-', ""));
        let dir = run_dir(&vehicle);
        let graph = json(
            &run(
                &vehicle,
                &dir,
                &["--controller", controller, "--duration", "20"],
            ),
            "run",
        );
        let inproc = sim(&["--controller", controller, "--duration", "20"]);
        assert_eq!(
            graph["final_state_hash"], inproc["final_state_hash"],
            "{controller}"
        );
        assert_eq!(graph["rms"], inproc["rms"], "{controller}");
        assert_eq!(graph["steps"], inproc["steps"]);
        assert_clean(&vehicle, &dir);
    }
}

/// With the sensor stage on, the plant's measurement goes through shared memory to both
/// controllers and the logger: the graph still equals the in-process run bit for bit, and the
/// log holds the measurement of every tick beside its truth, which it differs from by the
/// sensors' noise and delay and no more.
#[test]
fn sensors_reach_the_controllers_and_the_log_in_the_graph_as_in_process() {
    let vehicle = "sensors";
    let dir = run_dir(vehicle);
    let args = [
        "--controller",
        "indi",
        "--duration",
        "4",
        "--set",
        "sensors.preset=gnss-imu",
    ];
    let graph = json(&run(vehicle, &dir, &args), "run");
    let inproc = sim(&args);
    assert_eq!(graph["final_state_hash"], inproc["final_state_hash"]);
    assert_eq!(graph["rms"], inproc["rms"]);
    let exact = sim(&["--controller", "indi", "--duration", "4"]);
    assert_ne!(graph["final_state_hash"], exact["final_state_hash"]);
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    // The measurements of ticks 0 to 3999, read as the tick's other samples are; the states
    // up to the END state of tick 4000.
    assert_eq!(log.measurements.len(), 4000);
    assert_eq!(log.states.len(), 4001);
    for (m, s) in log.measurements.iter().zip(&log.states).skip(500) {
        assert_eq!(m.header.seq, s.header.seq);
        // GNSS: 110 ms late at 7 Hz, so the fix is 110 to 253 ticks old.
        let age = m.header.seq - m.fix_tick;
        assert!(
            (110..=253).contains(&age),
            "tick {}: fix age {age}",
            m.header.seq
        );
        // 110–253 ms at the square's speed (< 1 m/s) plus 6σ of the fix's noise (1.5 cm
        // vertical σ): well inside 0.35 m, and never the truth itself.
        let off = (0..3)
            .map(|i| (m.p[i] - s.p[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            off < 0.35 && off > 0.0,
            "tick {}: fix off by {off} m",
            m.header.seq
        );
        // The gyroscope, 1 ms (one tick) late: 0.5 °/s turn-on bias and 0.09 °/s of noise
        // (1σ each, so 5σ of both).
        let then = &log.states[s.header.seq as usize - 1];
        let gyro = (0..3)
            .map(|i| (m.omega[i] - then.omega[i]).abs())
            .fold(0.0, f64::max);
        let sigma = [
            0.5f64.to_radians(),
            0.0028f64.to_radians() / 0.001f64.sqrt(),
        ];
        assert!(
            gyro < 5.0 * (sigma[0] + sigma[1]) && gyro > 0.0,
            "gyro off by {gyro}"
        );
    }
    assert_clean(vehicle, &dir);
}

/// Two graphs on one host, one per vehicle, each equal to its own in-process run.
#[test]
fn two_vehicles_side_by_side() {
    let (da, db) = (run_dir("pairA"), run_dir("pairB"));
    let a = spawn_run("pairA", &da, &["--duration", "18", "--seed", "11"]);
    let b = spawn_run(
        "pairB",
        &db,
        &["--duration", "18", "--seed", "12", "--controller", "pid"],
    );
    let (oa, ob) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let (ja, jb) = (json(&oa, "vehicle A"), json(&ob, "vehicle B"));
    assert_eq!(
        ja["final_state_hash"],
        sim(&["--duration", "18", "--seed", "11"])["final_state_hash"]
    );
    assert_eq!(
        jb["final_state_hash"],
        sim(&["--duration", "18", "--seed", "12", "--controller", "pid"])["final_state_hash"]
    );
    assert_ne!(ja["final_state_hash"], jb["final_state_hash"]);
    assert_clean("pairA", &da);
    assert_clean("pairB", &db);
}

/// In real time the plant steps on the wall clock. A 4 m square leg in 5 s: the tracking error
/// may exceed lockstep's by what a late tick costs, but stays of the same order.
#[test]
fn realtime_run_tracks_the_reference() {
    let dir = run_dir("rt");
    let args = [
        "--duration",
        "8",
        "--set",
        "mission.start_s=1",
        "--set",
        "mission.leg_s=5",
    ];
    let rt = json(
        &run("rt", &dir, &[&["--realtime"], &args[..]].concat()),
        "realtime run",
    );
    let ls = sim(&args);
    let (e_rt, e_ls) = (
        rt["rms"]["xyz"].as_f64().unwrap(),
        ls["rms"]["xyz"].as_f64().unwrap(),
    );
    // One 1 ms tick of delay at the leg's peak speed (≈ 1.5 m/s) costs ~1.5 mm; allow 20 ms.
    assert!(
        e_rt < 2.0 * e_ls + 0.03,
        "realtime 3D RMS {e_rt} m vs lockstep {e_ls} m"
    );
    assert!(rt["steps"].as_u64().unwrap() > 7000, "{rt}");
    assert_clean("rt", &dir);
}

#[test]
fn killing_a_node_in_lockstep_stops_the_run_with_a_clear_error() {
    let dir = run_dir("killls");
    let child = spawn_run("killls", &dir, &["--duration", "100"]);
    let pid = wait_for_node(&dir, "position");
    std::thread::sleep(Duration::from_millis(500));
    signal(pid, Signal::SIGKILL);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("node position")
            && err.contains("killed by signal 9")
            && err.contains("lockstep"),
        "{err}"
    );
    assert_clean("killls", &dir);
}

/// A stop asked for by SIGINT (Ctrl-C) or SIGTERM is the normal end of a long run, not a
/// failure: every node stops as at the end of a flight, the summary and the log keep what flew,
/// and the exit code is the shell's for the signal (128 + its number), never 2.
#[test]
fn a_signal_stops_every_node_keeps_log_and_summary_and_exits_128_plus_it() {
    for (sig, code) in [(Signal::SIGINT, 130), (Signal::SIGTERM, 143)] {
        let vehicle = format!("sig{}", sig as i32);
        let dir = run_dir(&vehicle);
        let child = spawn_run(&vehicle, &dir, &["--realtime", "--duration", "100"]);
        wait_for_node(&dir, "logger");
        std::thread::sleep(Duration::from_millis(1500));
        signal(child.id(), sig);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{sig}: {err}");
        assert!(err.contains(&format!("stopped by {sig}")), "{err}");
        let summary: serde_json::Value =
            serde_json::from_slice(&out.stdout).expect("the summary on stdout");
        let steps = summary["steps"].as_u64().unwrap();
        assert!(
            steps > 0 && steps < 100_000,
            "{sig}: a part of the flight was scored: {steps}"
        );
        let written: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(written["final_state_hash"], summary["final_state_hash"]);
        let report = skyloop()
            .args(["report", dir.join("run.mcap").to_str().unwrap(), "--json"])
            .output()
            .unwrap();
        let report = json(&report, "skyloop report of the stopped run");
        assert_eq!(report["steps"], summary["steps"], "{sig}");
        assert_eq!(report["final_state_hash"], summary["final_state_hash"]);
        assert_clean(&vehicle, &dir);
    }
}

#[test]
fn bad_launch_files_name_file_line_and_field() {
    let dir = run_dir("badlaunch");
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "kind.toml",
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"rocket\"\n",
            vec!["kind.toml:3", "nodes[1].kind", "rocket"],
        ),
        (
            "graph.toml",
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"position\"\n",
            vec![
                "graph.toml",
                "node plant reads \"actuator\", which no node publishes",
            ],
        ),
        (
            "plants.toml",
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"plant\"\n",
            vec![
                "plants.toml:3",
                "nodes[1].id",
                "a second node named \"plant\"",
            ],
        ),
        (
            "exec.toml",
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nid = \"mine\"\nexec = \"./nope\"\n",
            vec!["exec.toml:3", "nodes[1].exec", "not found"],
        ),
        (
            "rate.toml",
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"attitude\"\nrate_hz = 0\n",
            vec!["rate.toml:3", "nodes[1].rate_hz", "> 0"],
        ),
    ];
    for (name, text, needles) in cases {
        let f = dir.join(name);
        std::fs::write(&f, text).unwrap();
        let out = skyloop()
            .args(["run", f.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: expected {n:?} in {err}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A real-time run with a CPU-bound hog (the bench's) on each of two cores: the log holds every
/// state of every tick, and every setpoint and actuator command the controllers published, or
/// the summary's `log_lost` names exactly what is missing; `skyloop report` on the log agrees
/// with the summary.
#[test]
fn a_loaded_real_time_run_logs_every_tick_it_counts() {
    let vehicle = "loaded";
    let dir = run_dir(vehicle);
    let hogs = [0, 1].map(|cpu| skyloop_bench::rt::Hog::start(cpu).unwrap());
    let summary = json(
        &run(vehicle, &dir, &["--realtime", "--duration", "8"]),
        "the loaded real-time run",
    );
    drop(hogs);
    let lost: std::collections::BTreeMap<String, skyloop_logger::TopicLoss> =
        serde_json::from_value(summary["log_lost"].clone()).unwrap_or_default();
    let loss = |topic: &str| lost.get(topic).cloned().unwrap_or_default();
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_eq!(log.lost(), lost, "the log's own record of its losses");

    // Every tick of the plant: in the log, or counted lost.
    let ticks: Vec<u64> = (log.states.iter())
        .filter(|s| s.header.flags & skyloop_types::flags::END == 0)
        .map(|s| s.header.seq)
        .collect();
    let last = *ticks.last().expect("states in the log");
    assert!(last >= 7000, "the run flew {last} ticks of 8000");
    assert_eq!(
        ticks.len() as u64 + loss("state").ticks_lost(),
        last + 1,
        "states logged and states counted lost: {:?}",
        loss("state")
    );
    assert!(summary["steps"].as_u64().unwrap() <= ticks.len() as u64);

    // Every setpoint and actuator command the controllers published, less what is counted.
    let published = |node: &str, topic: &str| -> u64 {
        let counts: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("ipc-{node}.json"))).unwrap(),
        )
        .unwrap();
        counts["published"][format!("skyloop/{vehicle}/{topic}")]
            .as_u64()
            .unwrap_or_else(|| panic!("ipc-{node}.json: no count of {topic}: {counts}"))
    };
    for (node, topic, logged) in [
        ("position", "attitude_setpoint", log.setpoints.len() as u64),
        ("attitude", "actuator", log.actuators.len() as u64),
    ] {
        let (sent, l) = (published(node, topic), loss(topic));
        assert!(logged <= sent, "{topic}: {logged} logged of {sent}");
        assert!(
            sent - logged <= l.overflowed + l.unwritten,
            "{topic}: {logged} logged of {sent} published, lost {l:?}"
        );
        if l == Default::default() {
            assert_eq!(logged, sent, "{topic}");
        }
    }

    let report = json(
        &skyloop()
            .args(["report", dir.join("run.mcap").to_str().unwrap(), "--json"])
            .output()
            .unwrap(),
        "report of the loaded run",
    );
    for key in [
        "rms",
        "rms_window_start_s",
        "max_error_m",
        "effort",
        "steps",
        "sim_s",
        "final_state_hash",
    ] {
        assert_eq!(report[key], summary[key], "{key}");
    }
    assert_eq!(report["log_lost"], summary["log_lost"]);
    assert_clean(vehicle, &dir);
}

/// `skyloop report` recomputes the summary from the MCAP log alone and agrees with the run.
#[test]
fn report_from_the_log_agrees_with_the_run_summary() {
    let dir = run_dir("report");
    let summary = json(
        &run(
            "report",
            &dir,
            &["--duration", "16", "--controller", "geometric"],
        ),
        "run",
    );
    let figs = dir.join("figures");
    let report = json(
        &skyloop()
            .args([
                "report",
                dir.join("run.mcap").to_str().unwrap(),
                "--json",
                "--out",
                figs.to_str().unwrap(),
            ])
            .output()
            .unwrap(),
        "report",
    );
    for key in [
        "controller",
        "rms",
        "rms_after_15s",
        "max_error_m",
        "effort",
        "steps",
        "seed",
        "final_state_hash",
        "reading",
    ] {
        assert_eq!(report[key], summary[key], "{key}");
    }
    assert!(figs.join("fig4_position.png").exists());
    assert_clean("report", &dir);
}

/// A user's own executable joins the graph as a node; it is told the run's prefix and stopped
/// with the run.
#[test]
fn external_node_is_started_and_stopped_with_the_run() {
    let dir = run_dir("external");
    std::fs::create_dir_all(&dir).unwrap();
    let marker = format!("{}.{}", 600, std::process::id());
    let node = format!("id = \"sleeper\"\nexec = \"sleep\"\nargs = [\"{marker}\"]\n");
    let out_dir = dir.join("run");
    let out = run_with_node(&dir, &node, "external", "1", &out_dir);
    json(&out, "run with an external node");
    assert!(
        processes_with(&marker).is_empty(),
        "the external node outlived the run"
    );
    assert_clean("external", &dir);
}

/// `skyloop run` of the default launch with one more `[[nodes]]` entry, written into `dir`.
fn run_with_node(
    dir: &Path,
    node: &str,
    vehicle: &str,
    duration: &str,
    out: &Path,
) -> std::process::Output {
    let launch = dir.join("launch-with-node.toml");
    std::fs::write(
        &launch,
        format!("{}\n[[nodes]]\n{node}", skyloop_default_launch()),
    )
    .unwrap();
    skyloop()
        .args([
            "run",
            launch.to_str().unwrap(),
            "--vehicle",
            vehicle,
            "--duration",
            duration,
        ])
        .args(["--json", "--out", out.to_str().unwrap()])
        .output()
        .unwrap()
}

fn skyloop_default_launch() -> String {
    std::fs::read_to_string(skyloop_tests::root().join("launch/sim.toml")).unwrap()
}

/// A crash of the logger loses at most its open chunk: the log stays readable and
/// `skyloop report` reports what its complete chunks hold.
#[test]
fn a_killed_logger_leaves_a_readable_log() {
    let dir = run_dir("killlog");
    let child = spawn_run("killlog", &dir, &["--duration", "100"]);
    let pid = wait_for_node(&dir, "logger");
    std::thread::sleep(Duration::from_millis(1500));
    signal(pid, Signal::SIGKILL);
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = skyloop()
        .args(["report", dir.join("run.mcap").to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&report.stderr);
    assert!(err.contains("incomplete"), "{err}");
    let summary = json(&report, "report of a torn log");
    let steps = summary["steps"].as_u64().unwrap();
    assert!(steps > 100, "only {steps} ticks recovered");
    assert!(summary["rms"]["xyz"].as_f64().unwrap().is_finite());
    assert_clean("killlog", &dir);
}

/// One launcher per vehicle: a second one is refused clearly and the first run is unharmed.
#[test]
fn a_second_launcher_for_the_same_vehicle_is_refused() {
    let dir = run_dir("dup");
    let first = spawn_run("dup", &dir, &["--duration", "100"]);
    wait_for_node(&dir, "logger");
    let second_dir = run_dir("dup2");
    let t0 = now_ns();
    let out = run("dup", &second_dir, &["--duration", "1"]);
    // One line of the fault campaign's table (tests/faults.rs).
    println!(
        "FAULT second-launcher detect_ms={:.0} (refused at start) recover_ms=- lost=0",
        ms(now_ns() - t0)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already flown by another launcher") && err.contains(&first.id().to_string()),
        "{err}"
    );
    assert!(
        node_pid(&dir, "plant").is_some(),
        "the first run must go on"
    );
    signal(first.id(), Signal::SIGINT);
    let _ = first.wait_with_output().unwrap();
    assert_clean("dup", &dir);
    assert!(
        !std::env::temp_dir()
            .join("skyloop-vehicle-dup.lock")
            .exists(),
        "the vehicle lock is removed with the run"
    );
}

#[test]
fn a_run_folder_in_use_or_holding_a_run_is_refused() {
    let dir = run_dir("folder");
    let first = spawn_run("folder", &dir, &["--duration", "100"]);
    wait_for_node(&dir, "logger");
    // Another vehicle, the same folder: the two would read each other's launch.toml.
    let out = run("folder2", &dir, &["--duration", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("is in use by another run") && err.contains(&first.id().to_string()),
        "{err}"
    );
    signal(first.id(), Signal::SIGINT);
    let _ = first.wait_with_output().unwrap();
    assert!(leftovers("folder").is_empty(), "{:?}", leftovers("folder"));
    let out = run("folder2", &dir, &["--duration", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("already holds") && err.contains("--force"),
        "{err}"
    );
    let out = run("folder2", &dir, &["--duration", "1", "--force"]);
    let summary = json(&out, "the run with --force");
    assert_eq!(summary["steps"], 1000);
    assert!(
        !dir.join("run.lock").exists(),
        "the folder's lock goes with its run"
    );
    assert_clean("folder2", &dir);
}

#[test]
fn a_non_finite_controller_output_is_flagged_logged_and_fails_the_run() {
    let dir = run_dir("nan");
    // A gain of 1e200 overflows the law's first nonzero error into infinity.
    let out = run(
        "nan",
        &dir,
        &[
            "--duration",
            "0.5",
            "--set",
            "controllers.iibsmc.position.lambda=[1e200, 1e200, 1e200]",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    // Logged once by the node that produced it, with its tick; then the run fails.
    assert_eq!(err.matches("output is not finite").count(), 2, "{err}");
    assert!(err.contains("position") && err.contains("tick="), "{err}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let ticks = summary["non_finite_output"]["ticks"].as_u64().unwrap();
    assert!(ticks > 0, "{summary}");
    // Every such actuator sample is flagged, and the summary counts exactly those.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let flagged = log
        .actuators
        .iter()
        .filter(|a| a.header.flags & skyloop_types::flags::NON_FINITE != 0)
        .count();
    assert_eq!(flagged as u64, ticks);
    assert_clean("nan", &dir);
}

#[test]
fn a_python_node_declared_as_a_reader_receives_every_state_bit_for_bit() {
    let Some(python) = python_with("iceoryx2", "iceoryx2==0.10.0") else {
        return;
    };
    let dir = run_dir("python");
    std::fs::create_dir_all(&dir).unwrap();
    let script = skyloop_tests::root().join("examples/python/read_state.py");
    let node = format!(
        "id = \"read-state\"\nexec = {python:?}\nargs = [{:?}]\ninputs = [\"state\"]\n",
        script.to_str().unwrap()
    );
    let out_dir = dir.join("run");
    let out = run_with_node(&dir, &node, "python", "2", &out_dir);
    json(&out, "run with a Python node");
    let log = skyloop_logger::read_log(out_dir.join("run.mcap")).unwrap();
    let received = std::fs::read(out_dir.join("python-states.bin")).unwrap();
    let size = std::mem::size_of::<skyloop_types::VehicleState>();
    assert_eq!(received.len() % size, 0);
    // From tick 0 (the plant waited for it) to the END state, every one, bit for bit.
    assert_eq!(received.len() / size, log.states.len());
    // 2 s at 1 kHz: the states of ticks 0 to 2000, the last one flagged END.
    assert_eq!(log.states.len(), 2001);
    assert_eq!(log.states[0].header.seq, 0);
    for (bytes, logged) in received.chunks(size).zip(&log.states) {
        assert_eq!(bytes, state_bytes(logged), "tick {}", logged.header.seq);
    }
    assert_clean("python", &dir);
}

/// The sample's bytes as they lie in shared memory (`#[repr(C)]`, little-endian, no padding).
fn state_bytes(s: &skyloop_types::VehicleState) -> Vec<u8> {
    let h = &s.header;
    let mut b = Vec::with_capacity(136);
    for x in [h.seq, h.t_sim_ns, h.t_pub_ns] {
        b.extend(x.to_le_bytes());
    }
    b.extend(h.source.to_le_bytes());
    b.extend(h.flags.to_le_bytes());
    for x in s.p.iter().chain(&s.v).chain(&s.q).chain(&s.omega) {
        b.extend(x.to_le_bytes());
    }
    b
}
