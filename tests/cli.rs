//! The `skyloop` command as a user runs it: summaries, reproducibility, Table II, bad input.

use std::process::{Command, Output};

use serde_json::Value;

fn skyloop(args: &[&str]) -> Output {
    Command::new(skyloop_tests::skyloop_bin())
        .args(args)
        .output()
        .expect("skyloop runs")
}

fn json_of(args: &[&str]) -> Value {
    let out = skyloop(args);
    assert!(
        out.status.success(),
        "skyloop {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// Runs with bad input: must exit 2 (not a panic) with a message that contains every `needle`.
fn refused(args: &[&str], needles: &[&str]) {
    let out = skyloop(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "skyloop {args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(
            err.contains(n),
            "skyloop {args:?}: expected {n:?} in {err:?}"
        );
    }
}

#[test]
fn sim_json_has_the_documented_keys() {
    let v = json_of(&["sim", "--duration", "2", "--json"]);
    assert_eq!(v["controller"], "iibsmc");
    for key in ["x", "y", "z", "xyz"] {
        assert!(
            v["rms"][key].as_f64().is_some_and(f64::is_finite),
            "rms.{key}"
        );
        assert!(
            v["rms_after_15s"][key].as_f64().is_some(),
            "rms_after_15s.{key}"
        );
    }
    assert_eq!(v["steps"], 2000);
    assert_eq!(v["sim_s"], 2.0);
    assert!(v["wall_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["final_state_hash"].as_str().unwrap().len(), 16);
}

/// The wind switches on at 15 s, so a 20 s run depends on the seed.
#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    let hash = |seed: &str| {
        json_of(&["sim", "--duration", "20", "--seed", seed, "--json"])["final_state_hash"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let (a, b, c) = (hash("7"), hash("7"), hash("8"));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn bad_input_names_the_field_and_the_limit() {
    refused(
        &["sim", "--set", "vehicle.mass_kg=-0.5"],
        &["vehicle.mass_kg", "> 0"],
    );
    refused(
        &["sim", "--set", "vehicle.mass_kg=0"],
        &["vehicle.mass_kg", "> 0"],
    );
    refused(
        &[
            "sim",
            "--set",
            "controllers.iibsmc.position.lambda=[1.2, nan, 1.2]",
        ],
        &["controllers.iibsmc.position.lambda", "finite"],
    );
    refused(
        &["sim", "--set", "scenario.dt_s=0"],
        &["scenario.dt_s", "> 0"],
    );
    refused(
        &["sim", "--set", "scenario.dt_s=-0.001"],
        &["scenario.dt_s", "> 0"],
    );
    refused(
        &["sim", "--duration", "-1"],
        &["scenario.duration_s", "> 0"],
    );
    refused(
        &["sim", "--controller", "lqr"],
        &["controller", "iibsmc, pid, qism, rabc, geometric"],
    );
    refused(
        &["sim", "--set", "vehicle.mass=1"],
        &["unknown field", "vehicle.mass"],
    );
    let dir = std::env::temp_dir().join(format!("skyloop-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[vehicle]\nmass_kg = 0.65\n[scenario\nduration_s = 3\n",
    )
    .unwrap();
    refused(
        &["sim", "--config", bad.to_str().unwrap()],
        &["bad.toml", "line 3"],
    );
    refused(
        &[
            "sim",
            "--config",
            dir.join("missing.toml").to_str().unwrap(),
        ],
        &["missing.toml"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn config_file_overrides_defaults() {
    let dir = std::env::temp_dir().join(format!("skyloop-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("short.toml");
    std::fs::write(&f, "seed = 3\n[scenario]\nduration_s = 1.5\n").unwrap();
    let v = json_of(&["sim", "--config", f.to_str().unwrap(), "--json"]);
    assert_eq!(v["steps"], 1500);
    assert_eq!(v["seed"], 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Table II under the default scenario: the paper's I&I-BSMC reaches 0.203 m 3D RMS; ours must
/// do at least as well, every controller must finish with finite errors, and the table must name
/// them with the documented keys.
#[test]
fn table2_iibsmc_meets_the_paper() {
    let v = json_of(&["table2", "--json"]);
    let rows = v["controllers"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    for want in ["iibsmc", "pid", "qism", "rabc", "geometric"] {
        assert!(names.contains(&want), "{names:?}");
    }
    for r in rows {
        assert!(r["rms"]["xyz"].as_f64().unwrap().is_finite(), "{r}");
        assert_eq!(r["steps"], 110_000);
    }
    let ii = rows.iter().find(|r| r["name"] == "iibsmc").unwrap();
    let rms = ii["rms"]["xyz"].as_f64().unwrap();
    assert!(
        rms <= 0.203,
        "I&I-BSMC 3D RMS {rms} m exceeds the paper's 0.203 m"
    );
}

#[test]
fn sim_out_writes_series_summary_and_figures() {
    let dir = std::env::temp_dir().join(format!("skyloop-out-{}", std::process::id()));
    let out = skyloop(&["sim", "--duration", "3", "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("iibsmc.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 300,
        "100 Hz rows for 3 s plus the header"
    );
    for f in ["iibsmc.summary.json", "config.toml"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let figures = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .count();
    assert!(figures >= 6, "{figures} PNG figures");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_infeasible_mission_is_refused_before_it_flies() {
    // A leg shorter than a tick: every sample is a vertex at rest, and the reference jumps √20 m
    // from one tick to the next.
    refused(
        &["sim", "--set", "mission.leg_s=0.001"],
        &[
            "not feasible",
            "mission.leg_s = 0.001",
            "mission.limits.max_speed_mps = 20",
        ],
    );
    refused(
        &[
            "run",
            "--set",
            "mission.trajectory=\"figure-eight\"",
            "--set",
            "mission.period_s=3",
        ],
        &[
            "mission.period_s = 3",
            "tilt",
            "mission.limits.max_tilt_deg = 60",
        ],
    );
    // The limits are the user's to move; the default scenario is far inside them.
    let v = json_of(&[
        "sim",
        "--duration",
        "1",
        "--set",
        "mission.limits.max_speed_mps=0.5",
        "--json",
    ]);
    assert_eq!(v["non_finite_output"]["ticks"], 0);
}

#[test]
fn a_controller_output_that_is_not_finite_fails_the_run_and_keeps_its_summary() {
    // A gain of 1e200 overflows the law's first nonzero error into infinity.
    let out = skyloop(&[
        "sim",
        "--duration",
        "0.5",
        "--set",
        "controllers.iibsmc.position.lambda=[1e200, 1e200, 1e200]",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not finite") && !err.contains("panicked"),
        "{err}"
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("the summary is still printed");
    let ticks = v["non_finite_output"]["ticks"].as_u64().unwrap();
    assert!(ticks > 0 && ticks <= v["steps"].as_u64().unwrap(), "{v}");
    assert!(
        v["non_finite_output"]["first_s"].as_f64().unwrap() < 0.5,
        "{v}"
    );
    // Infinite thrust is not hidden behind a finite RMS.
    assert!(v["effort"]["thrust_rms_n"].is_null(), "{v}");
}
