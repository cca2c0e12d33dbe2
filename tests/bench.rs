//! `skyloop bench` on a small budget, as a user runs it: every sample sent is accounted for
//! (received + dropped = sent), the report has all its parts and figures, and no process or
//! shared-memory file is left behind. No wall-clock figure is asserted.

use std::path::Path;
use std::process::{Command, Stdio};

use serde_json::Value;

/// Files and directories under `dir` (recursively) whose name contains `needle`.
fn files_containing(dir: &Path, needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.contains(needle) {
            found.push(entry.path().display().to_string());
        }
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            found.extend(files_containing(&entry.path(), needle));
        }
    }
    found
}

/// Processes whose command line mentions `needle`.
fn processes_mentioning(needle: &str) -> Vec<String> {
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
        .filter(|c| c.contains(needle))
        .collect()
}

/// One bench at a time: a bench flies its graphs as vehicle `bench`, which one launcher at a
/// time may fly (a second is refused), and two would measure each other anyway.
static ONE_BENCH: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_bench() -> std::sync::MutexGuard<'static, ()> {
    // A failed test poisons the lock; the next bench still runs alone.
    ONE_BENCH.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn bench_accounts_for_every_sample_and_leaves_nothing_behind() {
    let _alone = one_bench();
    let dir = std::env::temp_dir().join(format!("skyloop-bench-test-{}", std::process::id()));
    let args = [
        "bench",
        "--quick",
        "--only",
        "floor,loop,transports",
        "--samples",
        "100",
        "--ticks",
        "200",
        "--seconds",
        "1",
        "--no-load",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ];
    let child = Command::new(skyloop_tests::skyloop_bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("skyloop runs");
    let pid = child.id();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "skyloop {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");

    // Sent: 100 probes per floor case, 200 ticks per chain, 1 s at 1 kHz less 100 start-up ticks.
    let mut groups = std::collections::BTreeMap::new();
    for row in v["cases"].as_array().unwrap() {
        let group = row["group"].as_str().unwrap();
        let sent = match group {
            g if g.starts_with("floor") => 100,
            g if g.starts_with("chain") => 200,
            g if g.starts_with("control loop") => 900,
            // The gateway and HIL hops count what they saw (and what they know was lost).
            g if g.starts_with("other hops") => {
                assert!(row["count"].as_u64().unwrap() > 0, "{row}");
                *groups.entry(g.to_string()).or_insert(0) += 1;
                continue;
            }
            g => panic!("unexpected group {g}"),
        };
        let (count, dropped) = (
            row["count"].as_u64().unwrap(),
            row["dropped"].as_u64().unwrap(),
        );
        assert_eq!(count + dropped, sent, "{row}");
        *groups.entry(group.to_string()).or_insert(0) += 1;
    }
    let counts: Vec<usize> = groups.values().copied().collect();
    // Three sizes per floor mode, five series per chain and for the control loop, the gateway
    // over tcp, quic and tls, one HIL and one MAVLink serial hop, one MAVLink endpoint hop.
    assert_eq!(counts, [5, 5, 5, 5, 3, 3, 1, 1, 1, 3], "{groups:?}");
    assert_eq!(
        v["ratios"].as_array().unwrap().len(),
        10,
        "two transports × five series"
    );
    let aims = v["aims"].as_array().unwrap();
    assert_eq!(aims.len(), 10);
    assert_eq!(
        aims[5]["measured"], "not run",
        "the soak runs only with --soak"
    );
    for stem in [
        "floor-busy-poll",
        "floor-waitset",
        "control-loop",
        "chain-iceoryx2",
        "chain-zenoh-tcp",
        "chain-udp",
        "gateway-hop",
        "hil-serial-hop",
        "mavlink-serial-hop",
        "mavlink-endpoint-hop",
    ] {
        for ext in ["svg", "png"] {
            assert!(dir.join(format!("{stem}.{ext}")).exists(), "{stem}.{ext}");
        }
    }
    let md = std::fs::read_to_string(dir.join("latency.md")).unwrap();
    assert!(
        md.contains("| aim | measured | verdict |")
            && md.contains("Zenoh gateway")
            && md.contains("HIL link"),
        "{md}"
    );
    assert!(dir.join("latency.json").exists());

    // Every prefix of the run starts with sl-bench and carries the bench's pid.
    let mark = format!("-{pid:x}-");
    let left: Vec<String> = [Path::new("/dev/shm"), Path::new("/tmp/iceoryx2")]
        .iter()
        .flat_map(|d| files_containing(d, "sl-bench"))
        .filter(|f| f.contains(&mark))
        .collect();
    assert!(left.is_empty(), "left behind: {left:#?}");
    let peers: Vec<String> = processes_mentioning("bench-peer")
        .into_iter()
        .filter(|c| c.contains(&mark))
        .collect();
    assert!(peers.is_empty(), "peers still running: {peers:#?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_bench_options_name_the_option_and_its_limit() {
    let out = Command::new(skyloop_tests::skyloop_bin())
        .args(["bench", "--runs", "0", "--out", "/nonexistent/never"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--runs") && err.contains("1..=") && !err.contains("panicked"),
        "{err}"
    );
}

/// The lockstep throughput case reports what its nodes counted: each tick, the plant wakes the
/// position node, the position node the attitude node and the attitude node the plant, so at
/// least one notification each, three per tick on the critical path.
#[test]
fn the_lockstep_tick_reports_its_notifications_and_wake_ups() {
    let _alone = one_bench();
    let dir = std::env::temp_dir().join(format!("skyloop-bench-ipc-{}", std::process::id()));
    let args = [
        "bench",
        "--quick",
        "--only",
        "floor,throughput",
        "--samples",
        "100",
        "--runs",
        "2",
        "--duration",
        "2",
        "--no-load",
        "--json",
        "--out",
    ];
    let out = Command::new(skyloop_tests::skyloop_bin())
        .args(args)
        .arg(&dir)
        .output()
        .expect("skyloop runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let l = &v["lockstep"];
    let per_node = |name: &str| {
        l["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == name)
            .unwrap_or_else(|| panic!("no counts of {name}: {l}"))
            .clone()
    };
    // Structure, not speed: on the critical path each node's every sample notifies only the
    // next node (one listener per tick, a few more at start-up); off it, each node is woken
    // once per batch at most (and a few times at start-up).
    let ticks = 2000.0;
    let start_up = 16.0 / ticks;
    for node in ["plant", "position", "attitude"] {
        let n = per_node(node)["notified_per_tick"].as_f64().unwrap();
        assert!((1.0..=1.0 + start_up).contains(&n), "{node}: {l}");
    }
    let batch = 1.0 / skyloop_runtime::BATCH_TICKS as f64;
    for node in ["wind", "mission", "logger"] {
        let w = per_node(node)["wakeups_per_tick"].as_f64().unwrap();
        assert!(w > 0.0 && w <= batch + start_up, "{node}: {l}");
    }
    assert!(
        v["tick_over_three_floor_hops"].as_f64().unwrap() > 0.0,
        "{v}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
