//! Nodes of your own in the graph, in each language the node contract is bound to, flown as
//! users fly them: a launch file naming them by role, `skyloop run`, and the run's summary and
//! log. Each law here is the arithmetic of a built-in one, so that the flight can be held to the
//! built-in's (docs/nodes.md).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use skyloop_tests::*;

/// Where the workspace's binaries and libraries are (the `skyloop` binary's folder).
fn artifacts() -> PathBuf {
    skyloop_bin().parent().unwrap().to_path_buf()
}

/// A Python that has the `skyloop` package (`pip install ./python`), and the PATH that puts it
/// first, as `python3`.
fn python_node() -> Option<String> {
    let python = python_with("skyloop", "./python")?;
    let bin = Path::new(&python).parent().unwrap().to_path_buf();
    let path = std::env::var_os("PATH").unwrap_or_default();
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(&path)));
    Some(path.unwrap().into_string().unwrap())
}

/// `skyloop run` of `launch` (text) from the repository's root, its run folder `dir`.
fn fly(vehicle: &str, launch: &str, dir: &Path, path: Option<&str>, args: &[&str]) -> Output {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join("launch.in.toml");
    std::fs::write(&file, launch).unwrap();
    let mut cmd = skyloop();
    cmd.current_dir(root()).args([
        "run",
        file.to_str().unwrap(),
        "--vehicle",
        vehicle,
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    if let Some(p) = path {
        cmd.env("PATH", p);
    }
    cmd.args(args).output().unwrap()
}

/// The paper's graph with `own` (a `[[nodes]]` body) in place of the built-in `role`.
fn graph_with(role: &str, own: &str, controller: &str, config: &str) -> String {
    let nodes: String = ["plant", "wind", "mission", "position", "attitude", "logger"]
        .iter()
        .map(|k| {
            if *k == role {
                format!("[[nodes]]\n{own}\n")
            } else {
                format!("[[nodes]]\nkind = \"{k}\"\n")
            }
        })
        .collect();
    format!("mode = \"lockstep\"\ncontroller = \"{controller}\"\n{config}\n{nodes}")
}

/// A `[[nodes]]` body: the Python `script` (from the repository's root) in `role`.
fn python_in(role: &str, script: &Path) -> String {
    format!(
        "role = \"{role}\"\nexec = \"python3\"\nargs = [{:?}]\n",
        script.to_str().unwrap()
    )
}

fn rms(summary: &Value) -> f64 {
    summary["rms"]["xyz"].as_f64().unwrap()
}

#[test]
fn the_python_position_law_flies_the_paper_scenario_as_the_built_in_pid() {
    let Some(path) = python_node() else { return };
    let dir = run_dir("pyposition");
    let launch = std::fs::read_to_string(root().join("launch/python-position.toml")).unwrap();
    let out = fly("pyposition", &launch, &dir, Some(&path), &[]);
    let summary = json(&out, "the graph with the Python position law");
    let built_in = sim(&["--controller", "pid"]);
    // The same arithmetic in the same order: the flight is the built-in's.
    assert!(
        (rms(&summary) - rms(&built_in)).abs() < 1e-6,
        "3D RMS {} with the Python law, {} built in",
        rms(&summary),
        rms(&built_in)
    );
    assert_eq!(summary["final_state_hash"], built_in["final_state_hash"]);
    // Every tick's setpoint came from the Python node and was logged.
    let log = skyloop_logger::read_log(dir.join("run/run.mcap")).unwrap();
    let steps = summary["steps"].as_u64().unwrap() as usize;
    assert_eq!(log.setpoints.len(), steps);
    assert!(
        (log.setpoints.iter()).all(|s| s.header.source == skyloop_types::source::POSITION),
        "a setpoint not from the position role"
    );
    assert_clean("pyposition", &dir);
}

#[test]
fn a_rust_law_of_your_own_in_the_built_in_shell_gives_the_built_in_hash() {
    let exe = artifacts().join("my-position-law");
    assert!(exe.is_file(), "{} is not built", exe.display());
    let dir = run_dir("ownlaw");
    let own = format!("role = \"position\"\nexec = {:?}\n", exe.to_str().unwrap());
    let launch = graph_with(
        "position",
        &own,
        "pid",
        "[config.scenario]\nduration_s = 40.0",
    );
    let summary = json(&fly("ownlaw", &launch, &dir, None, &[]), "the Rust law");
    let built_in = sim(&["--controller", "pid", "--duration", "40"]);
    assert_eq!(summary["final_state_hash"], built_in["final_state_hash"]);
    assert_clean("ownlaw", &dir);
}

/// The C attitude node of examples/c, compiled against the C library as a user would.
fn c_attitude_node(dir: &Path) -> PathBuf {
    // `cargo build` puts it beside the binaries, `cargo test` leaves it in deps/: the newer
    // is this build's (the other may be left from an older one).
    let lib = [artifacts(), artifacts().join("deps")]
        .map(|d| d.join("libskyloop_node.a"))
        .into_iter()
        .filter_map(|l| Some((std::fs::metadata(&l).ok()?.modified().ok()?, l)))
        .max()
        .map(|(_, l)| l)
        .expect("libskyloop_node.a is built with the workspace");
    let exe = dir.join("attitude-node");
    std::fs::create_dir_all(dir).unwrap();
    let c = root().join("examples/c");
    let out = Command::new("cc")
        .args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(root().join("c/include"))
        .arg(c.join("attitude_node.c"))
        .arg(c.join("pid_attitude_law.c"))
        .arg(&lib)
        .args(["-lm", "-lpthread", "-ldl", "-lrt", "-lutil", "-o"])
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cc: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

#[test]
fn the_c_attitude_law_flies_the_paper_scenario_as_the_built_in_it_ports() {
    let dir = run_dir("cattitude");
    let exe = c_attitude_node(&dir);
    let own = format!("role = \"attitude\"\nexec = {:?}\n", exe.to_str().unwrap());
    let launch = graph_with("attitude", &own, "pid", "");
    let summary = json(&fly("cattitude", &launch, &dir, None, &[]), "the C law");
    let built_in = sim(&["--controller", "pid"]);
    let (c, rust) = (rms(&summary), rms(&built_in));
    assert!(
        (c - rust).abs() <= 0.1 * rust,
        "3D RMS {c} with the C law, {rust} built in"
    );
    assert_clean("cattitude", &dir);
}

#[test]
fn a_node_that_never_answers_fails_the_run_naming_itself_the_tick_and_the_topic() {
    let Some(path) = python_node() else { return };
    let dir = run_dir("mute");
    let script = root().join("tests/python/mute_position.py");
    let own = python_in("position", &script);
    let config = "[supervision]\ntick_timeout_ms = 1500\n[config.scenario]\nduration_s = 5.0";
    let out = fly(
        "mute",
        &graph_with("position", &own, "pid", config),
        &dir,
        Some(&path),
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a mute node let the run finish");
    assert!(
        err.contains("node position did not answer tick 0 within 1.5s: no \"attitude_setpoint\""),
        "{err}"
    );
    assert_clean("mute", &dir);
}

#[test]
fn a_non_finite_output_of_a_node_of_your_own_is_flagged() {
    let Some(path) = python_node() else { return };
    let dir = run_dir("pynan");
    let script = root().join("tests/python/nan_position.py");
    let own = python_in("position", &script);
    let config = "[config.scenario]\nduration_s = 1.0";
    let out = fly(
        "pynan",
        &graph_with("position", &own, "pid", config),
        &dir,
        Some(&path),
        &[],
    );
    // A run with non-finite outputs fails, with its log.
    assert!(!out.status.success());
    let log = skyloop_logger::read_log(dir.join("run/run.mcap")).unwrap();
    let flagged = (log.setpoints.iter())
        .filter(|s| s.header.flags & skyloop_types::flags::NON_FINITE != 0)
        .count();
    assert_eq!(
        flagged,
        log.setpoints.len(),
        "every NaN setpoint is flagged"
    );
    assert!(flagged > 0);
    assert_clean("pynan", &dir);
}

#[test]
fn a_python_simulator_as_the_plant_is_flown_by_skyloops_nodes_to_the_end() {
    let Some(path) = python_node() else { return };
    let dir = run_dir("pyplant");
    let script = root().join("examples/python/point_mass_plant.py");
    let own = python_in("plant", &script);
    // A hover, then the square's first leg from 5 s on: 4 m along x and 2 m up in 20 s.
    let config = "[config.scenario]\nduration_s = 20.0\n[config.mission]\nstart_s = 5.0";
    let out = fly(
        "pyplant",
        &graph_with("plant", &own, "iibsmc", config),
        &dir,
        Some(&path),
        &[],
    );
    let summary = json(&out, "the graph with the Python plant");
    let log = skyloop_logger::read_log(dir.join("run/run.mcap")).unwrap();
    let steps = summary["steps"].as_u64().unwrap() as usize;
    assert_eq!(steps, 20_000);
    // Every state, tick 0 to END, from the Python plant, and the flight ended there.
    assert_eq!(log.states.len(), steps + 1);
    let last = log.states.last().unwrap().header;
    assert!(last.flags & skyloop_types::flags::END != 0 && last.seq == steps as u64);
    assert!(
        (log.states.iter()).all(|s| s.header.source == skyloop_types::source::PLANT),
        "a state not from the plant role"
    );
    // The built-in plant adds Dryden wind and rotor dynamics to the same rigid body: without
    // them the controllers track it at least as well.
    let built_in = sim(&["--duration", "20", "--set", "mission.start_s=5"]);
    let (python, rust) = (rms(&summary), rms(&built_in));
    assert!(
        python <= rust,
        "3D RMS {python} m on the Python plant, {rust} m on the built-in"
    );
    assert_clean("pyplant", &dir);
}

#[test]
fn a_python_controller_killed_in_real_time_is_covered_by_the_failsafe_and_restarted() {
    let Some(path) = python_node() else { return };
    let vehicle = "pykill";
    // A copy of its own, so that its process is this test's alone.
    let scripts = run_dir("pykill-node");
    std::fs::create_dir_all(&scripts).unwrap();
    let script = scripts.join("pid_position.py");
    std::fs::copy(root().join("examples/python/pid_position.py"), &script).unwrap();
    let own = python_in("position", &script);
    let launch = graph_with(
        "position",
        &own,
        "pid",
        "[config.scenario]\nduration_s = 12.0",
    )
    .replace("mode = \"lockstep\"", "mode = \"realtime\"");
    let flight = Flight::start_with(vehicle, Some(&launch), &[], |cmd| {
        cmd.current_dir(root()).env("PATH", &path);
    });
    let label = format!("position ({})", "python3");
    let up = ["up: first heartbeat", "node=position"];
    flight.wait_line(0, &up, std::time::Duration::from_secs(30));
    std::thread::sleep(std::time::Duration::from_secs(2));
    let pid = processes_with(script.to_str().unwrap())[0];
    let t0 = signal(pid, Signal::SIGKILL);
    flight.wait_line(
        t0,
        &[&format!("node {label} (pid {pid}) was killed by signal 9")],
        std::time::Duration::from_secs(10),
    );
    flight.wait_line(t0, &up, std::time::Duration::from_secs(30));
    let dir = flight.dir.clone();
    let landed = flight.land();
    let summary = landed.summary();
    // Flown to its end: in real time a tick the plant overran is not flown, so not every one
    // of the 12 000 need be there (tests/faults.rs holds real-time runs to 90 % the same way).
    let flown_s = summary["sim_s"].as_f64().unwrap();
    assert!(
        (flown_s - 12.0).abs() < 0.01,
        "flown {flown_s} s: {}",
        landed.log()
    );
    assert!(
        summary["steps"].as_u64().unwrap() >= 10_800,
        "{}",
        landed.log()
    );
    assert_eq!(
        landed.count(0, &["restarted node=position"]),
        1,
        "{}",
        landed.log()
    );
    // While it was down, the attitude node flew its failsafe.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let failsafe = (log.actuators.iter())
        .filter(|a| a.header.flags & skyloop_types::flags::FAILSAFE != 0)
        .count();
    assert!(
        failsafe > 0,
        "no failsafe command while the Python controller was down"
    );
    assert_clean(vehicle, &dir);
}

#[test]
fn a_node_on_iceoryx2_alone_flies_in_lockstep_by_the_documented_contract() {
    let Some(python) = python_with("iceoryx2", "iceoryx2==0.10.0") else {
        return;
    };
    let dir = run_dir("rawwind");
    let script = root().join("tests/python/raw_wind.py");
    let own = format!(
        "role = \"wind\"\nexec = {python:?}\nargs = [{:?}]\n",
        script.to_str().unwrap()
    );
    let config = "[config.scenario]\nduration_s = 20.0\n[config.wind]\nenabled = false";
    let summary = json(
        &fly(
            "rawwind",
            &graph_with("wind", &own, "iibsmc", config),
            &dir,
            None,
            &[],
        ),
        "the graph with the wind node on iceoryx2 alone",
    );
    // Still air from it, as from the built-in wind node with the wind off: the same flight.
    let built_in = sim(&["--duration", "20", "--set", "wind.enabled=false"]);
    assert_eq!(summary["final_state_hash"], built_in["final_state_hash"]);
    let log = skyloop_logger::read_log(dir.join("run/run.mcap")).unwrap();
    assert_eq!(log.winds.len(), 20_000, "one wind sample a tick");
    assert_clean("rawwind", &dir);
}
