//! The workspace's integration tests (this package's `[[test]]`s, one file each) start the real
//! `skyloop` binary, as users run it; this library is what they share: finding the binary and
//! the repository, starting runs, finding their processes, and checking that a run leaves
//! nothing behind. Each test uses its own vehicle name, hence its own iceoryx2 prefix
//! (`sl-<vehicle>-…`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use nix::sys::signal::Signal;
use nix::sys::signal::kill;
use nix::unistd::Pid;
use serde_json::Value;

/// The repository's root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `skyloop` binary of this build (the profile the tests were built with), brought up to date
/// once per test binary: `cargo build` of the skyloop package, which is a no-op after the
/// README's `cargo test --workspace --release` and builds it when one test file runs alone
/// (`cargo test --release -p skyloop-tests --test hil`).
pub fn skyloop_bin() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let exe = std::env::current_exe().expect("the test binary's path");
            let dir = exe
                .parent()
                .and_then(Path::parent)
                .expect("target/<profile>/deps");
            let profile = match dir.file_name().and_then(|n| n.to_str()) {
                Some("debug") => "dev",
                Some(p) => p,
                None => "release",
            };
            let mut cargo = Command::new(env!("CARGO"));
            // Cargo hands a test the package's variables (CARGO_PKG_NAME, CARGO_MANIFEST_DIR,
            // ...). Passed on, build scripts that watch them (ring's does) would run again and
            // rebuild ring, rustls and zenoh for this build, and again for the user's next
            // `cargo run`: the nested build must see the environment the outer one saw.
            for (key, _) in std::env::vars_os() {
                let key = key.to_string_lossy();
                let set_for_tests = [
                    "CARGO_PKG_",
                    "CARGO_MANIFEST_",
                    "CARGO_CRATE_",
                    "CARGO_BIN_",
                ]
                .iter()
                .any(|p| key.starts_with(p))
                    || ["CARGO_PRIMARY_PACKAGE", "CARGO_TARGET_TMPDIR", "OUT_DIR"].contains(&&*key);
                if set_for_tests {
                    cargo.env_remove(&*key);
                }
            }
            let out = cargo
                .args([
                    "build",
                    "--quiet",
                    "--profile",
                    profile,
                    "-p",
                    "skyloop",
                    "--bin",
                    "skyloop",
                ])
                .current_dir(root())
                .output()
                .expect("cargo runs");
            assert!(
                out.status.success(),
                "building skyloop: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            dir.join("skyloop")
        })
        .clone()
}

pub fn skyloop() -> Command {
    Command::new(skyloop_bin())
}

pub fn run_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skyloop-graph-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

pub fn json(out: &Output, what: &str) -> Value {
    assert!(
        out.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{what}: {e}: {}", String::from_utf8_lossy(&out.stdout)))
}

pub fn sim(args: &[&str]) -> Value {
    json(
        &skyloop()
            .arg("sim")
            .args(args)
            .arg("--json")
            .output()
            .unwrap(),
        "sim",
    )
}

pub fn run(vehicle: &str, dir: &Path, args: &[&str]) -> Output {
    skyloop()
        .args([
            "run",
            "--vehicle",
            vehicle,
            "--out",
            dir.to_str().unwrap(),
            "--json",
        ])
        .args(args)
        .output()
        .unwrap()
}

/// Processes whose command line mentions `needle` (the run folder), other than this test.
pub fn processes_with(needle: &str) -> Vec<u32> {
    let me = std::process::id();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| pid != me)
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains(needle))
        })
        .collect()
}

pub fn node_pid(dir: &Path, kind: &str) -> Option<u32> {
    processes_with(dir.to_str().unwrap())
        .into_iter()
        .find(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| c.split(|b| *b == 0).any(|a| a == kind.as_bytes()))
        })
}

/// Shared-memory and iceoryx2 files of `vehicle`'s runs.
pub fn leftovers(vehicle: &str) -> Vec<PathBuf> {
    let tag = format!("sl-{vehicle}-");
    let mut found = Vec::new();
    let mut dirs = vec![PathBuf::from("/dev/shm"), PathBuf::from("/tmp/iceoryx2")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.file_name()
                .is_some_and(|n| n.to_string_lossy().contains(&tag))
            {
                found.push(p.clone());
            }
            if p.is_dir() {
                dirs.push(p);
            }
        }
    }
    found
}

pub fn assert_clean(vehicle: &str, dir: &Path) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while !processes_with(dir.to_str().unwrap()).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        processes_with(dir.to_str().unwrap()).is_empty(),
        "orphans: {:?}",
        processes_with(dir.to_str().unwrap())
    );
    assert!(
        leftovers(vehicle).is_empty(),
        "left behind: {:?}",
        leftovers(vehicle)
    );
    // The run folder holds a log of a few MB per simulated second: do not leave it in /tmp.
    let _ = std::fs::remove_dir_all(dir);
}

pub fn wait_for_node(dir: &Path, kind: &str) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if let Some(pid) = node_pid(dir, kind) {
            return pid;
        }
        assert!(Instant::now() < deadline, "node {kind} never started");
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn spawn_run(vehicle: &str, dir: &Path, args: &[&str]) -> Child {
    skyloop()
        .args([
            "run",
            "--vehicle",
            vehicle,
            "--out",
            dir.to_str().unwrap(),
            "--json",
        ])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Sends `signal` to `pid` at once (kill(2), no helper process), and returns when: the start
/// of a fault, for timing what follows.
pub fn signal(pid: u32, signal: Signal) -> u64 {
    let t = now_ns();
    if let Err(e) = kill(Pid::from_raw(pid as i32), signal) {
        panic!("kill({pid}, {signal}): {}", std::io::Error::from(e));
    }
    t
}

/// CLOCK_MONOTONIC, ns: the clock of the samples' `t_pub_ns`, so that what a test does and what
/// the log holds are on one time line.
pub fn now_ns() -> u64 {
    skyloop_runtime::monotonic_ns()
}

pub fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

/// A run in progress whose stderr (the launcher's log and every node's) is read as it comes,
/// each line stamped with [`now_ns`] on arrival, so that a test can time the graph's reactions
/// against the faults it injects.
pub struct Flight {
    pub vehicle: String,
    pub dir: PathBuf,
    /// The launch file the run was started with, in its run folder (a test may rewrite it).
    pub launch: Option<PathBuf>,
    child: Child,
    lines: Arc<Mutex<Vec<(u64, String)>>>,
    reader: std::thread::JoinHandle<()>,
}

/// How a [`Flight`] ended.
pub struct Landed {
    pub status: ExitStatus,
    pub stdout: Vec<u8>,
    /// Every stderr line with its arrival time.
    pub lines: Vec<(u64, String)>,
}

impl Landed {
    pub fn log(&self) -> String {
        self.lines
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The run's summary (stdout, `--json`); panics with the log if the run failed.
    pub fn summary(&self) -> Value {
        assert!(
            self.status.success(),
            "the run failed ({}):\n{}",
            self.status,
            self.log()
        );
        serde_json::from_slice(&self.stdout)
            .unwrap_or_else(|e| panic!("summary: {e}\n{}", self.log()))
    }

    /// Lines that came after `since` and contain every needle.
    pub fn count(&self, since: u64, needles: &[&str]) -> usize {
        self.lines
            .iter()
            .filter(|(t, l)| *t >= since && needles.iter().all(|n| l.contains(n)))
            .count()
    }
}

impl Flight {
    /// `skyloop run [launch] --vehicle <vehicle> --out <dir> --json <args>`, the launch file (if
    /// any) written from `launch` into the run folder, with `setup` applied to the command first
    /// (environment, resource limits).
    pub fn start_with(
        vehicle: &str,
        launch: Option<&str>,
        args: &[&str],
        setup: impl FnOnce(&mut Command),
    ) -> Self {
        let dir = run_dir(vehicle);
        std::fs::create_dir_all(&dir).unwrap();
        let launch = launch.map(|text| {
            let path = dir.join("launch-in.toml");
            std::fs::write(&path, text).unwrap();
            path
        });
        let mut cmd = skyloop();
        cmd.arg("run");
        if let Some(l) = &launch {
            cmd.arg(l);
        }
        cmd.args([
            "--vehicle",
            vehicle,
            "--out",
            dir.to_str().unwrap(),
            "--json",
        ])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        setup(&mut cmd);
        let mut child = cmd.spawn().unwrap();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let stderr = BufReader::new(child.stderr.take().unwrap());
        let sink = lines.clone();
        let reader = std::thread::spawn(move || {
            for line in stderr.lines().map_while(Result::ok) {
                sink.lock().unwrap().push((now_ns(), line));
            }
        });
        Self {
            vehicle: vehicle.to_string(),
            dir,
            launch,
            child,
            lines,
            reader,
        }
    }

    pub fn start(vehicle: &str, launch: Option<&str>, args: &[&str]) -> Self {
        Self::start_with(vehicle, launch, args, |_| {})
    }

    /// The launcher's pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Arrival time of the first line after `since` that contains every needle; panics with the
    /// log if none comes within `timeout`.
    pub fn wait_line(&self, since: u64, needles: &[&str], timeout: Duration) -> u64 {
        self.wait_text(since, needles, timeout).0
    }

    /// [`wait_line`](Self::wait_line), with the line.
    pub fn wait_text(&self, since: u64, needles: &[&str], timeout: Duration) -> (u64, String) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(found) = self
                .lines
                .lock()
                .unwrap()
                .iter()
                .find(|(t, l)| *t >= since && needles.iter().all(|n| l.contains(n)))
            {
                return found.clone();
            }
            if Instant::now() > deadline {
                panic!(
                    "no line with {needles:?} within {timeout:?}; log so far:\n{}",
                    self.log()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    pub fn log(&self) -> String {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .map(|(_, l)| l.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Waits for the run to end.
    pub fn land(self) -> Landed {
        let out = self.child.wait_with_output().unwrap();
        self.reader.join().unwrap();
        let lines = Arc::try_unwrap(self.lines).unwrap().into_inner().unwrap();
        Landed {
            status: out.status,
            stdout: out.stdout,
            lines,
        }
    }
}

/// A Python interpreter that imports `module`: `SKYLOOP_PYTHON`, else `python3`. `None` (the
/// test is skipped, saying so) when it cannot, unless `SKYLOOP_REQUIRE_PYTHON` is set, as
/// `.ci/run` sets it after making its venv; `pip` names the pinned package to install.
pub fn python_with(module: &str, pip: &str) -> Option<String> {
    let python = std::env::var("SKYLOOP_PYTHON").unwrap_or_else(|_| "python3".into());
    let works = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !works {
        assert!(
            std::env::var_os("SKYLOOP_REQUIRE_PYTHON").is_none(),
            "{python} cannot import {module} (pip install {pip})"
        );
        eprintln!("skipped: {python} cannot import {module} (pip install {pip})");
    }
    works.then_some(python)
}

/// Runs `tests/python/<script>` with `args` under `python`.
pub fn python_script(python: &str, script: &str, args: &[&str]) -> Output {
    let path = root().join("tests/python").join(script);
    Command::new(python).arg(&path).args(args).output().unwrap()
}

/// What `script` printed (one JSON object), once it ended cleanly; `context` (the run's log)
/// goes into the failure message.
pub fn script_json(script: &str, out: &Output, context: &str) -> Value {
    assert!(
        out.status.success(),
        "{script} failed: {}\n{context}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{script}'s output: {e}: {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// A real-time launch file of the paper's graph plus a node of `extra` kind, flying
/// `duration_s`, with `config` (TOML: tables under `config.`) appended.
pub fn realtime_launch(extra: &str, duration_s: f64, config: &str) -> String {
    let nodes: String = [
        "plant", "wind", "mission", "position", "attitude", "logger", extra,
    ]
    .iter()
    .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
    .collect();
    format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = {duration_s:.1}\n\n{config}\n\n{nodes}"
    )
}
