//! The training ground as its users reach it: `skyloop.VectorEnv` from Python (the wheel that
//! `.ci/run` builds), held to Gymnasium's conventions, to bit-identical replays whatever the batch
//! and thread count, and to `skyloop sim`'s flight when a built-in law flies the env
//! (docs/training.md). The checks themselves are tests/python/vector_env.py's.

use skyloop_tests::*;

/// One test at a time: the last flies a real-time HIL link, paced on a relay thread, which the
/// others' batches (every CPU) would starve; a starved link tests the machine, not the policy.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The interpreter, and this file's turn.
fn python() -> Option<(String, std::sync::MutexGuard<'static, ()>)> {
    let turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    python_with("skyloop, gymnasium, numpy", "./python gymnasium numpy").map(|p| (p, turn))
}

fn check(python: &str, args: &[&str]) -> serde_json::Value {
    let out = python_script(python, "vector_env.py", args);
    script_json("vector_env.py", &out, &args.join(" "))
}

#[test]
fn the_vector_env_keeps_gymnasiums_conventions() {
    let Some((python, _turn)) = python() else {
        return;
    };
    assert_eq!(check(&python, &["api"])["ok"], true);
}

#[test]
fn the_same_seed_and_actions_give_the_same_bits_whatever_the_batch_and_threads() {
    let Some((python, _turn)) = python() else {
        return;
    };
    let v = check(&python, &["determinism"]);
    assert!(
        v["episodes_ended"]["measured"].as_u64().unwrap() >= 6,
        "{v}"
    );
}

/// A built-in law flying the env (the residual action, zero) ends where `skyloop sim` does:
/// the same plant, wind, mission and law, tick for tick, past the model error at 15 s.
#[test]
fn a_law_in_the_env_ends_in_skyloop_sims_final_state() {
    let Some((python, _turn)) = python() else {
        return;
    };
    for law in ["pid", "iibsmc"] {
        let env = check(&python, &["law", law, "20"]);
        assert_eq!(env["steps"], 2000, "{env}");
        let sim = sim(&["--controller", law, "--duration", "20"]);
        assert_eq!(
            env["final_state_hash"], sim["final_state_hash"],
            "{law}: the env's flight differs from skyloop sim's"
        );
    }
}

/// `launch/<name>` as the test runs it: the trained policy at `policy`, the interpreter
/// `python`, and the task's configuration by its full path (the launch file sits in a run
/// folder, not in launch/).
fn policy_launch(name: &str, python: &str, policy: &std::path::Path) -> String {
    let text = std::fs::read_to_string(root().join("launch").join(name)).unwrap();
    let hover = root().join("examples/python/hover.toml");
    let script = root().join("examples/python/policy_position.py");
    let mut out = text.clone();
    for (from, to) in [
        ("\"../examples/python/hover.toml\"", format!("{:?}", hover)),
        ("exec = \"python3\"", format!("exec = {python:?}")),
        (
            "\"examples/python/policy_position.py\"",
            format!("{:?}", script),
        ),
        ("\"policy.npz\"", format!("{:?}", policy)),
    ] {
        assert!(out.contains(from), "launch/{name} has no {from}");
        out = out.replace(from, &to);
    }
    out
}

fn fly(vehicle: &str, dir: &std::path::Path, launch: &str) -> serde_json::Value {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join("launch.in.toml");
    std::fs::write(&file, launch).unwrap();
    let flight = dir.join("run");
    let summary = json(
        &run(vehicle, &flight, &[file.to_str().unwrap()]),
        &format!("skyloop run {}", file.display()),
    );
    assert_clean(vehicle, &flight);
    summary
}

/// Train and fly: examples/python/train_hover.py's short run (seeded, a few seconds) beats
/// uniformly random actions and the zero action (level, hover thrust: blown off by the wind) by
/// the margins below; the policy it saves then flies examples/python/hover.toml's step (10 s
/// holding the hover point from 0.58 m off, in the training's turbulence) in the env, as the
/// lockstep graph's position node (launch/policy.toml) and over the emulated HIL link
/// (launch/hil-policy.toml).
#[test]
fn a_trained_policy_flies_the_env_the_graph_and_the_hil_link_alike() {
    let Some((python, _turn)) = python() else {
        return;
    };
    let dir = run_dir("policy");
    std::fs::create_dir_all(&dir).unwrap();
    let policy = dir.join("policy.npz");
    let out = std::process::Command::new(&python)
        .arg(root().join("examples/python/train_hover.py"))
        .args(["--generations", "30", "--pairs", "32", "--check", "--out"])
        .arg(&policy)
        .output()
        .unwrap();
    let v = script_json("train_hover.py", &out, "");
    let [random, zero, trained] = ["random", "zero", "trained"].map(|k| v[k].as_f64().unwrap());
    // Returns are integrals of 1 − |e_p| − … over a 3 s episode, less 5 for a crash: random
    // actions crash or stray metres away, the zero action drifts with the wind.
    assert!(trained > random + 3.0, "{v}");
    assert!(trained > zero + 1.0, "{v}");
    let env = &v["flight"];
    let env_rms = env["rms"].as_f64().unwrap();
    // The step starts |(0.5, 0, −0.3)| = 0.58 m off: a policy that does not close it (or the
    // zero action, blown off by the wind: 2.1 m) has an RMS at or above that.
    assert!(env_rms < 0.5, "{v}");

    let graph = fly(
        "policy",
        &dir.join("graph"),
        &policy_launch("policy.toml", &python, &policy),
    );
    // The same plant, wind, law and arithmetic: the env's flight, bit for bit.
    assert_eq!(
        graph["final_state_hash"], env["final_state_hash"],
        "{graph}"
    );
    let graph_rms = graph["rms"]["xyz"].as_f64().unwrap();
    assert!(
        (graph_rms - env_rms).abs() < 1e-9,
        "env {env_rms}, graph {graph_rms}"
    );

    let hil = fly(
        "policyhil",
        &dir.join("hil"),
        &policy_launch("hil-policy.toml", &python, &policy),
    );
    let hil_rms = hil["rms"]["xyz"].as_f64().unwrap();
    let scored = hil["steps"].as_u64().unwrap();
    println!(
        "policy RMS over hover.toml's step: env {env_rms:.3} m, lockstep graph {graph_rms:.3} m, HIL {hil_rms:.3} m ({scored} states scored)"
    );
    // Every state of the 10 s at 250 a second is scored, but for the link's first moments.
    assert!(scored as f64 >= 0.97 * 10.0 * 250.0, "{hil}");
    // Over the link the policy sees a state every 4 ms, a millisecond or two late, and the
    // vehicle's own attitude law flies its setpoints: the flight differs, not its tracking.
    assert!(
        hil_rms <= 1.5 * graph_rms,
        "HIL {hil_rms} m, graph {graph_rms} m"
    );
}
