//! Sweeps as plan / task / collect (docs/sweeps.md). A plan flown as a Slurm array on a real
//! one-node cluster, started here from Debian's packages (munged, slurmctld, slurmd on
//! 127.0.0.1, in a scratch folder of their own), collects to the same summary, byte for byte,
//! as the same plan flown by the local runner. Without Slurm the array script runs under a
//! local array runner instead (saying so), unless `SKYLOOP_REQUIRE_SLURM` is set, as `.ci/run`
//! sets it. Retries are no-ops, a changed plan is caught, bad input is refused by name.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use skyloop_tests::skyloop;

/// 2 laws × 2 mass errors × 2 seeds on a grid, and 3 draws of the turbulence for a third law;
/// 40 s, so that the wind (on at 15 s) and the mass error (from 15 s) both act. Two tasks per
/// array job, so that the last job runs a short chunk.
const SPEC: &str = r#"
name = "ci"
[set]
"scenario.duration_s" = 40.0
[slurm]
throttle = 2
tasks_per_job = 2

[[study]]
name = "grid"
axes.controller = ["iibsmc", "rabc"]
axes.mass_factor = [0.8, 1.2]
axes.seed = { first = 1, count = 2 }

[[study]]
name = "draws"
axes.controller = ["pid"]
draws = 3
draw_seed = 5
ranges.turbulence = [15.0, 45.0]
"#;
const TASKS: usize = 11;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skyloop-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sweep(args: &[&str]) -> Output {
    skyloop().arg("sweep").args(args).output().unwrap()
}

fn ok(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The error of a command that must be refused as bad input (exit code 2).
fn refused(out: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{what} was not refused: {err}");
    err
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn json(p: &Path) -> Value {
    serde_json::from_slice(&read(p)).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A one-node Slurm cluster of 2 CPUs on 127.0.0.1, with its own munge key and socket, state
/// and ports; every daemon is stopped and the folder removed on drop.
struct Cluster {
    dir: PathBuf,
    daemons: Vec<Child>,
}

impl Cluster {
    /// `None` (the caller falls back, saying so) where Slurm is not installed or this is not
    /// root (the daemons run as root here); a cluster that is installed must start.
    fn start() -> Option<Self> {
        let have = |cmd: &str| {
            Command::new("sh")
                .args(["-c", &format!("command -v {cmd}")])
                .output()
                .is_ok_and(|o| o.status.success())
        };
        let missing: Vec<&str> = [
            "munged",
            "mungekey",
            "slurmctld",
            "slurmd",
            "sbatch",
            "sinfo",
        ]
        .into_iter()
        .filter(|c| !have(c))
        .collect();
        let root = rustix::process::geteuid().is_root();
        if !missing.is_empty() || !root {
            let why = if root {
                format!(
                    "{} not installed (Debian: slurmctld slurmd slurm-client munge)",
                    missing.join(", ")
                )
            } else {
                "not root, and the test's daemons run as root".into()
            };
            assert!(
                std::env::var_os("SKYLOOP_REQUIRE_SLURM").is_none(),
                "Slurm is required here: {why}"
            );
            eprintln!(
                "no Slurm cluster ({why}): the array script runs under the local array runner"
            );
            return None;
        }
        let dir = scratch("slurm");
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        let d = |f: &str| dir.join(f).display().to_string();
        let status = Command::new("mungekey")
            .args(["--create", &format!("--keyfile={}", d("munge.key"))])
            .status()
            .unwrap();
        assert!(status.success(), "mungekey failed");
        let mut cluster = Cluster {
            dir: dir.clone(),
            daemons: Vec::new(),
        };
        let log = |name: &str| std::fs::File::create(dir.join(name)).unwrap();
        cluster.daemons.push(
            Command::new("munged")
                .args([
                    "--foreground",
                    "--force",
                    &format!("--socket={}", d("munge.sock")),
                    &format!("--key-file={}", d("munge.key")),
                    &format!("--pid-file={}", d("munged.pid")),
                    &format!("--log-file={}", d("munged.log")),
                    &format!("--seed-file={}", d("munge.seed")),
                ])
                .stdout(log("munged.out"))
                .stderr(log("munged.err"))
                .spawn()
                .unwrap(),
        );
        let port = || {
            TcpListener::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port()
        };
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
        let host = host.trim();
        let conf = format!(
            "ClusterName=skyloop-test\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmUser=root\nSlurmdUser=root\n\
             AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={sock}\n\
             StateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={ctld_pid}\nSlurmdPidFile={d_pid}\n\
             SlurmctldLogFile={ctld_log}\nSlurmdLogFile={d_log}\n\
             SlurmctldPort={p1}\nSlurmdPort={p2}\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n\
             JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
             MpiDefault=none\nReturnToService=2\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs=2 RealMemory=2000 State=UNKNOWN\n\
             PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            sock = d("munge.sock"),
            state = d("state"),
            spool = d("spool"),
            ctld_pid = d("slurmctld.pid"),
            d_pid = d("slurmd.pid"),
            ctld_log = d("slurmctld.log"),
            d_log = d("slurmd.log"),
            p1 = port(),
            p2 = port(),
        );
        std::fs::write(dir.join("slurm.conf"), conf).unwrap();
        wait_for(
            || dir.join("munge.sock").exists(),
            "munged's socket",
            &cluster,
        );
        for (daemon, args) in [("slurmctld", &["-D", "-i"][..]), ("slurmd", &["-D"][..])] {
            let child = Command::new(daemon)
                .args(args)
                .env("SLURM_CONF", dir.join("slurm.conf"))
                .stdout(log(&format!("{daemon}.out")))
                .stderr(log(&format!("{daemon}.err")))
                .spawn()
                .unwrap();
            cluster.daemons.push(child);
        }
        wait_for(
            || {
                cluster
                    .client("sinfo")
                    .args(["-h", "-o", "%T"])
                    .output()
                    .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
            },
            "the node to be idle",
            &cluster,
        );
        Some(cluster)
    }

    fn client(&self, cmd: &str) -> Command {
        let mut c = Command::new(cmd);
        c.env("SLURM_CONF", self.dir.join("slurm.conf"));
        c
    }

    /// The daemons' logs, for a failure message.
    fn logs(&self) -> String {
        [
            "slurmctld.log",
            "slurmd.log",
            "slurmctld.err",
            "slurmd.err",
            "munged.err",
        ]
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(self.dir.join(f)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            format!(
                "--- {f}\n{}",
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
    }
}

fn wait_for(mut done: impl FnMut() -> bool, what: &str, cluster: &Cluster) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}:\n{}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // slurmd first (it would re-register), then the controller, then munge.
        for child in self.daemons.iter_mut().rev() {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(child.id() as i32),
                nix::sys::signal::Signal::SIGTERM,
            );
            let _ = child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// `sh sweep.sbatch` once per array index, as Slurm would run it, one after the other.
fn local_array_runner(script: &Path) {
    let text = std::fs::read_to_string(script).unwrap();
    let array = text
        .lines()
        .find_map(|l| l.strip_prefix("#SBATCH --array=0-"))
        .expect("an array line");
    let last: usize = array.split('%').next().unwrap().parse().unwrap();
    for i in 0..=last {
        let out = Command::new("sh")
            .arg(script)
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .stderr(Stdio::inherit())
            .output()
            .unwrap();
        assert!(out.status.success(), "array job {i} failed");
    }
}

#[test]
fn a_slurm_array_collects_the_same_summary_as_the_local_runner_bit_for_bit() {
    let dir = scratch("same");
    let spec = dir.join("ci.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let (cluster_dir, local_dir) = (dir.join("cluster"), dir.join("local"));

    let plan = ok(sweep(&["plan", s(&spec), "--out", s(&cluster_dir)]), "plan");
    assert!(plan.contains(&format!("{TASKS} tasks")), "{plan}");
    let script = cluster_dir.join("sweep.sbatch");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(
        text.contains("#SBATCH --array=0-5%2\n"),
        "6 jobs of 2 tasks, 2 at once:\n{text}"
    );

    match Cluster::start() {
        Some(cluster) => {
            let out = cluster
                .client("sbatch")
                .arg("--wait")
                .arg(&script)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "sbatch --wait failed: {}{}\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr),
                cluster.logs()
            );
            // Every array job wrote its log where the script said.
            let logs = std::fs::read_dir(cluster_dir.join("logs")).unwrap().count();
            assert_eq!(logs, 6, "one log per array job");
        }
        None => local_array_runner(&script),
    }
    let collected = ok(sweep(&["collect", s(&cluster_dir), "--json"]), "collect");
    let summary: Value = serde_json::from_str(&collected).unwrap();
    assert_eq!(summary["finished"], TASKS, "{summary}");
    assert_eq!(summary["missing"].as_array().unwrap().len(), 0);

    ok(
        sweep(&["run", s(&spec), "--out", s(&local_dir), "--json"]),
        "run",
    );
    for file in ["summary.json", "sweep.csv", "sweep.md"] {
        assert!(
            read(&cluster_dir.join(file)) == read(&local_dir.join(file)),
            "{file} differs between the Slurm array and the local runner"
        );
    }
    for i in 0..TASKS {
        let r = |d: &Path| json(&d.join("results").join(format!("{i}.json")));
        let (a, b) = (r(&cluster_dir), r(&local_dir));
        assert_eq!(
            a["summary"]["final_state_hash"], b["summary"]["final_state_hash"],
            "task {i}"
        );
    }

    // What a task flies is the resolved configuration: the same as `skyloop sim` of it.
    let manifest = json(&cluster_dir.join("manifest.json"));
    let task = manifest["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| {
            t["controller"] == "rabc" && t["point"]["mass_factor"] == 1.2 && t["point"]["seed"] == 2
        })
        .expect("the task rabc, mass 1.2, seed 2");
    let sim = skyloop_tests::sim(&[
        "--controller",
        "rabc",
        "--duration",
        "40",
        "--seed",
        "2",
        "--set",
        "scenario.model_error.mass_factor=1.2",
    ]);
    let index = task["index"].as_u64().unwrap();
    let result = json(&cluster_dir.join("results").join(format!("{index}.json")));
    assert_eq!(
        result["summary"]["final_state_hash"],
        sim["final_state_hash"]
    );
    assert_eq!(result["status"], "ok");

    // The figures and the numbers: every law tracks within physical sense on this short run
    // (the paper's scenario gives 0.04–0.11 m RMS over 110 s; 40 s holds the hover and the
    // first edge), and more turbulence costs the drawn study's law accuracy.
    for f in [
        "grid_box.png",
        "grid_mass_factor.png",
        "draws_box.png",
        "draws_turbulence.png",
    ] {
        assert!(
            read(&cluster_dir.join("figures").join(f)).starts_with(b"\x89PNG"),
            "{f}"
        );
    }
    for g in summary["controllers"].as_array().unwrap() {
        let rms = &g["rms_3d_m"];
        assert_eq!(g["failures"]["diverged"], 0, "{g}");
        let (median, max) = (
            rms["median"].as_f64().unwrap(),
            rms["max"].as_f64().unwrap(),
        );
        assert!(median > 0.0 && max < 0.3 && median <= max, "{g}");
    }
    let draws: Vec<(f64, f64)> = (8..TASKS)
        .map(|i| {
            let t = &manifest["tasks"][i];
            let r = json(&cluster_dir.join("results").join(format!("{i}.json")));
            (
                t["point"]["turbulence"].as_f64().unwrap(),
                r["summary"]["rms"]["xyz"].as_f64().unwrap(),
            )
        })
        .collect();
    let calmest = draws.iter().min_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
    let roughest = draws.iter().max_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
    assert!(
        roughest.1 > calmest.1,
        "more turbulence, more error: {draws:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_finished_task_is_not_flown_again_and_a_changed_plan_is_caught() {
    let dir = scratch("retry");
    let spec = dir.join("ci.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let out = dir.join("sweep");
    ok(sweep(&["plan", s(&spec), "--out", s(&out)]), "plan");
    let old_hash = json(&out.join("manifest.json"))["hash"]
        .as_str()
        .unwrap()
        .to_string();
    let first = ok(sweep(&["task", s(&out), "--index", "3"]), "task 3");
    assert!(
        first.contains("task 3 (grid iibsmc") && first.ends_with(": ok\n"),
        "{first}"
    );
    let result = out.join("results/3.json");
    let (bytes, mtime) = (
        read(&result),
        std::fs::metadata(&result).unwrap().modified().unwrap(),
    );
    let again = ok(sweep(&["task", s(&out), "--index", "3"]), "task 3 again");
    assert!(again.ends_with(": up to date\n"), "{again}");
    assert_eq!(read(&result), bytes);
    assert_eq!(
        std::fs::metadata(&result).unwrap().modified().unwrap(),
        mtime
    );
    // The same plan again is the same plan: its results stand.
    ok(
        sweep(&["plan", s(&spec), "--out", s(&out)]),
        "the same plan",
    );

    // A collect before the rest flew lists what is missing.
    let partial: Value =
        serde_json::from_str(&ok(sweep(&["collect", s(&out), "--json"]), "collect")).unwrap();
    assert_eq!(partial["finished"], 1);
    assert_eq!(partial["missing"].as_array().unwrap().len(), TASKS - 1);

    // Another plan into the folder: refused while its results stand, unless --force.
    let longer = SPEC.replace(
        "\"scenario.duration_s\" = 40.0",
        "\"scenario.duration_s\" = 41.0",
    );
    std::fs::write(&spec, longer).unwrap();
    let err = refused(sweep(&["plan", s(&spec), "--out", s(&out)]), "another plan");
    assert!(
        err.contains("holds 1 finished results of another plan") && err.contains("--force"),
        "{err}"
    );
    ok(
        sweep(&["plan", s(&spec), "--out", s(&out), "--force"]),
        "--force",
    );
    // An array job of the old plan refuses to run against the new one.
    let err = refused(
        sweep(&[
            "task",
            s(&out),
            "--index",
            "0",
            "--manifest-hash",
            &old_hash,
        ]),
        "an old job",
    );
    assert!(err.contains("changed since this job was made"), "{err}");
    // The stale result is refused by collect, naming the task, and flown again by task.
    let err = refused(sweep(&["collect", s(&out)]), "collect of a stale result");
    assert!(
        err.contains("flown for another plan") && err.contains("tasks 3;"),
        "{err}"
    );
    let flown = ok(
        sweep(&["task", s(&out), "--index", "3"]),
        "task 3, new plan",
    );
    assert!(flown.ends_with(": ok\n"), "{flown}");
    assert_ne!(read(&result), bytes, "a changed task flies again");
    let after: Value = json(&out.join("results/3.json"));
    assert_eq!(after["summary"]["sim_s"], 41.0);
    ok(sweep(&["collect", s(&out)]), "collect");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_specs_and_indices_are_refused_naming_the_field() {
    let dir = scratch("bad");
    let out = dir.join("sweep");
    // A sweep with one study `x` of `body`; tables after the body belong to the sweep.
    let study = |body: &str| format!("name = \"ci\"\n[[study]]\nname = \"x\"\n{body}");
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "unknown key of a study",
            study("axis.mass_factor = [1.0]\n"),
            &["unknown field `axis`"],
        ),
        (
            "unknown key of the sweep",
            "title = \"ci\"\n".into(),
            &["unknown field `title`"],
        ),
        (
            "unknown configuration key",
            study("axes.\"vehicle.mas_kg\" = [1.0]\n"),
            &["axis `vehicle.mas_kg`", "unknown field `vehicle.mas_kg`"],
        ),
        (
            "empty axis",
            study("axes.mass_factor = []\n"),
            &["axis `mass_factor` is empty"],
        ),
        (
            "out of range",
            study("axes.mass_factor = [0.7, 20.0]\n"),
            &["scenario.model_error.mass_factor", "20.0", "[0.1, 10]"],
        ),
        (
            "unknown controller",
            study("axes.controller = [\"lqr\"]\n"),
            &["axis `controller`", "lqr", "iibsmc, pid"],
        ),
        (
            "unknown turbulence",
            study("axes.turbulence = [\"gale\"]\n"),
            &["axis `turbulence`", "gale"],
        ),
        (
            "ranges without draws",
            study("ranges.mass_factor = [0.7, 1.3]\n"),
            &["needs `draws`"],
        ),
        (
            "a range out of range",
            study("draws = 2\nranges.turbulence = [15.0, 150.0]\n"),
            &["range `turbulence`", "wind.w20_kt", "[0, 100]"],
        ),
        (
            "reversed range",
            study("draws = 2\nranges.mass_factor = [1.3, 0.7]\n"),
            &["range `mass_factor`", "low <= high"],
        ),
        ("no study", "name = \"ci\"\n".into(), &["no study"]),
        (
            "a name that is no file name",
            "name = \"a b\"\n[[study]]\nname = \"x\"\n".into(),
            &["name = \"a b\" is not a name"],
        ),
        (
            "two studies of one name",
            format!("{}[[study]]\nname = \"x\"\n", study("")),
            &["study `x` is named twice"],
        ),
        (
            "an array beyond MaxArraySize",
            study(
                "axes.seed = { first = 0, count = 5000 }\naxes.controller = [\"pid\"]\n[slurm]\ntasks_per_job = 2\n",
            ),
            &[
                "slurm.tasks_per_job = 2",
                "slurm.max_array_size = 1001",
                ">= 5",
            ],
        ),
        (
            "a bad failure threshold",
            study("[failure]\ndiverged_max_error_m = -1.0\n"),
            &["failure.diverged_max_error_m"],
        ),
    ];
    for (what, text, needles) in &cases {
        let spec = dir.join("bad.toml");
        std::fs::write(&spec, text).unwrap();
        let err = refused(sweep(&["plan", s(&spec), "--out", s(&out)]), what);
        for n in needles.iter() {
            assert!(err.contains(n), "{what}: `{n}` not in: {err}");
        }
        assert!(
            !out.join("manifest.json").exists(),
            "{what}: nothing is planned"
        );
    }
    let err = refused(sweep(&["collect", s(&out)]), "collect of no sweep");
    assert!(
        err.contains("manifest.json") && err.contains("sweep plan"),
        "{err}"
    );

    let spec = dir.join("ci.toml");
    std::fs::write(&spec, SPEC).unwrap();
    ok(sweep(&["plan", s(&spec), "--out", s(&out)]), "plan");
    let err = refused(sweep(&["task", s(&out), "--index", "11"]), "index 11");
    assert!(
        err.contains("task index 11 is out of range") && err.contains("11 tasks (0..=10)"),
        "{err}"
    );
    let err = refused(
        sweep(&["task", s(&out), "--index", "0", "--count", "0"]),
        "count 0",
    );
    assert!(err.contains("--count 0"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `skyloop suite` with one seed: every scenario of the suite with the sensors off and with
/// gnss-imu, every law, the peak reference accelerations it states (the 1 g trajectories: 2 m
/// and 4.2 s a lap of the figure-eight, whose peak is 2.125 R ω² for the lemniscate of Gerono,
/// ≈ 9.5 m/s² after the mission's ramp; 2 m and 3 s of the circle, R ω² = 8.77 m/s² plus the
/// ramp's), and the table.
#[test]
fn the_suite_flies_every_law_over_every_scenario() {
    let dir = scratch("suite");
    let out = skyloop()
        .args(["suite", "--seeds", "1", "--json", "--out", s(&dir)])
        .output()
        .unwrap();
    let suite: Value = serde_json::from_str(&ok(out, "suite")).unwrap();
    let scenarios = suite["scenarios"].as_array().unwrap();
    let cases: Vec<(&str, &str)> = scenarios
        .iter()
        .map(|s| (s["name"].as_str().unwrap(), s["sensors"].as_str().unwrap()))
        .collect();
    let names = [
        "paper",
        "moderate",
        "severe",
        "mass_minus_30",
        "mass_plus_30",
        "inertia_minus_30",
        "figure-eight",
        "circle",
        "rotors",
    ];
    let want: Vec<(&str, &str)> = ["off", "gnss-imu"]
        .into_iter()
        .flat_map(|sensors| names.map(|n| (n, sensors)))
        .collect();
    assert_eq!(cases, want);
    let peak = |n: &str| {
        scenarios[cases.iter().position(|x| x.0 == n).unwrap()]["peak_accel_mps2"]
            .as_f64()
            .unwrap()
    };
    assert!(
        (9.0..10.0).contains(&peak("figure-eight")),
        "{}",
        peak("figure-eight")
    );
    assert!((8.77..9.5).contains(&peak("circle")), "{}", peak("circle"));
    assert!(peak("paper") < 0.1);
    let rows = suite["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2 * 9 * 8);
    for r in rows {
        // The rotor profile with sensors is the one case where laws that do not model their
        // rotors may lose the vehicle (docs/results.md, "Scenario suite"); INDI models them.
        if r["scenario"] == "rotors" && r["sensors"] == "gnss-imu" && r["controller"] != "indi" {
            continue;
        }
        assert_eq!(r["failures"], 0, "{r}");
        assert!(r["rms_3d_m"].as_f64().unwrap() < 1.0, "{r}");
    }
    let md = std::fs::read_to_string(dir.join("suite.md")).unwrap();
    assert!(md.contains("| figure-eight | off | 9.5"), "{md}");
    assert!(md.contains("| figure-eight | gnss-imu | 9.5"), "{md}");
    assert!(read(&dir.join("figures/suite.png")).starts_with(b"\x89PNG"));
    assert!(read(&dir.join("figures/suite-gnss-imu.png")).starts_with(b"\x89PNG"));
    std::fs::remove_dir_all(&dir).unwrap();
}
