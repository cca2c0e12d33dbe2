//! The training ground as its users reach it: `skyloop.VectorEnv` from Python (the wheel that
//! `.ci/run` builds), held to Gymnasium's conventions, to bit-identical replays whatever the batch
//! and thread count, and to `skyloop sim`'s flight when a built-in law flies the env
//! (docs/training.md). The checks themselves are tests/python/vector_env.py's.

use skyloop_tests::*;

fn python() -> Option<String> {
    python_with("skyloop, gymnasium, numpy", "./python gymnasium numpy")
}

fn check(python: &str, args: &[&str]) -> serde_json::Value {
    let out = python_script(python, "vector_env.py", args);
    script_json("vector_env.py", &out, &args.join(" "))
}

#[test]
fn the_vector_env_keeps_gymnasiums_conventions() {
    let Some(python) = python() else { return };
    assert_eq!(check(&python, &["api"])["ok"], true);
}

#[test]
fn the_same_seed_and_actions_give_the_same_bits_whatever_the_batch_and_threads() {
    let Some(python) = python() else { return };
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
    let Some(python) = python() else { return };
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

/// Train and fly: examples/python/train_hover.py's short run (seeded, a few seconds) beats
/// uniformly random actions and the zero action (level, hover thrust: blown off by the wind) by
/// the margins below, and the policy it saves flies the lockstep graph as its position node
/// (examples/python/policy_position.py), skyloop's attitude law and plant doing the rest, in the
/// turbulence it was trained in.
#[test]
fn a_trained_policy_beats_random_and_hovers_in_the_graph_as_its_position_node() {
    let Some(python) = python() else { return };
    let dir = run_dir("policy");
    std::fs::create_dir_all(&dir).unwrap();
    let policy = dir.join("policy.npz");
    let out = std::process::Command::new(&python)
        .arg(root().join("examples/python/train_hover.py"))
        .args(["--generations", "15", "--pairs", "32", "--check", "--out"])
        .arg(&policy)
        .output()
        .unwrap();
    let v = script_json("train_hover.py", &out, "");
    let [random, zero, trained] = ["random", "zero", "trained"].map(|k| v[k].as_f64().unwrap());
    // Returns are integrals of 1 − |e_p| − … over a 3 s episode, less 5 for a crash: random
    // actions crash or stray metres away, the zero action drifts with the wind.
    assert!(trained > random + 3.0, "{v}");
    assert!(trained > zero + 1.0, "{v}");

    let launch = format!(
        "mode = \"lockstep\"\ncontroller = \"iibsmc\"\n\
         [config.scenario]\nduration_s = 10.0\n\
         [config.wind]\non_at_s = 0.0\nmean_mps = [0.5, 0.0, 0.0]\n\
         [[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"wind\"\n[[nodes]]\nkind = \"mission\"\n\
         [[nodes]]\nrole = \"position\"\nexec = {python:?}\nargs = [{:?}, {:?}]\n\
         [[nodes]]\nkind = \"attitude\"\n[[nodes]]\nkind = \"logger\"\n",
        root()
            .join("examples/python/policy_position.py")
            .to_str()
            .unwrap(),
        policy.to_str().unwrap(),
    );
    let file = dir.join("launch.in.toml");
    std::fs::write(&file, launch).unwrap();
    let vehicle = "policy";
    let flight = dir.join("run");
    let summary = json(
        &run(vehicle, &flight, &[file.to_str().unwrap()]),
        "skyloop run with the policy",
    );
    let rms = summary["rms"]["xyz"].as_f64().unwrap();
    println!("policy in the graph: RMS {rms:.3} m over 10 s of hover");
    // Started at the hover point, the policy holds it within its training's target spread.
    assert!(rms < 0.5, "{summary}");
    assert_clean(vehicle, &flight);
}
