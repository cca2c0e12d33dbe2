//! Foxglove, as its own tools meet skyloop: a headless client of the Foxglove WebSocket protocol
//! (Python's `websockets` and Foxglove's published protobuf schemas, tests/python/foxglove_client.py)
//! on the live node, and Foxglove's MCAP readers (`mcap` with its ROS 2 and protobuf decoders,
//! tests/python/mcap_check.py) and the ROS 2 readers (rosbags and `mcap-ros2-support`,
//! tests/python/ros2_check.py) on the log. What they decode is judged against the run's log.

use std::time::{Duration, Instant};

use serde_json::Value;
use skyloop_bench::net::{self, Protocol};
use skyloop_foxglove_bridge::{SERVER_FILE, Served};
use skyloop_runtime::Message;
use skyloop_tests::*;
use skyloop_types::Config;

fn python_json(python: &str, script: &str, args: &[&str]) -> Value {
    script_json(script, &python_script(python, script, args), "")
}

/// The skyloop topics every Foxglove channel list holds beside the 3D ones, with their types.
const SKYLOOP_CHANNELS: [(&str, &str); 8] = [
    ("state", "VehicleState"),
    ("wind", "Wind"),
    ("reference", "Reference"),
    ("attitude_setpoint", "AttitudeSetpoint"),
    ("controller_status", "ControllerStatus"),
    ("attitude_status", "ControllerStatus"),
    ("actuator", "ActuatorCommand"),
    ("link_status", "LinkStatus"),
];

const WELL_KNOWN: [(&str, &str); 4] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/pose", "foxglove.PoseInFrame"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/paths", "foxglove.SceneUpdate"),
];

/// The nodes of the paper's graph and a Foxglove node, in real time for `duration_s`, with
/// `foxglove` (TOML lines) in `[config.foxglove]`.
fn live_flight(vehicle: &str, duration_s: f64, foxglove: &str) -> (Flight, Served) {
    let text = realtime_launch(
        "foxglove",
        duration_s,
        &format!("[config.foxglove]\nport = 0\n{foxglove}"),
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let served_path = flight.dir.join(SERVER_FILE);
    let deadline = Instant::now() + Duration::from_secs(20);
    let served = loop {
        if let Some(s) = std::fs::read_to_string(&served_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
        {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "no {SERVER_FILE}: {}",
            flight.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    (flight, served)
}

#[test]
fn a_foxglove_client_sees_the_live_flight_as_the_log_records_it() {
    let Some(python) = python_with("websockets", "websockets==17.4") else {
        return;
    };
    python_with(
        "foxglove_schemas_protobuf",
        "foxglove-schemas-protobuf==0.4.0",
    );
    let vehicle = "foxlive";
    let (flight, served) = live_flight(vehicle, 8.0, "");
    let dir = flight.dir.clone();
    assert!(served.url.starts_with("ws://127.0.0.1:"), "{}", served.url);
    let seen = python_json(&python, "foxglove_client.py", &[&served.url, "40"]);
    let landed = flight.land();
    landed.summary();

    assert_eq!(seen["subprotocol"], "foxglove.sdk.v1");
    assert_eq!(seen["server_info"]["name"], format!("skyloop {vehicle}"));
    let caps = seen["server_info"]["capabilities"].as_array().unwrap();
    assert!(caps.iter().any(|c| c == "time"), "{caps:?}");

    // Every channel, once, with its schema: Foxglove's well-known ones in protobuf, skyloop's
    // in CDR with their ros2msg definitions.
    let mut channels: Vec<(String, String, String, String)> = seen["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let s = |k: &str| c[k].as_str().unwrap().to_string();
            (
                s("topic"),
                s("encoding"),
                s("schemaName"),
                s("schemaEncoding"),
            )
        })
        .collect();
    channels.sort();
    let mut want: Vec<(String, String, String, String)> = WELL_KNOWN
        .iter()
        .map(|(t, s)| {
            (
                t.to_string(),
                "protobuf".into(),
                s.to_string(),
                "protobuf".into(),
            )
        })
        .chain(SKYLOOP_CHANNELS.iter().map(|(t, s)| {
            (
                format!("skyloop/{vehicle}/{t}"),
                "cdr".into(),
                format!("skyloop/msg/{s}"),
                "ros2msg".into(),
            )
        }))
        .collect();
    want.sort();
    assert_eq!(channels, want);

    // Each body transform is the logged state of its tick, bit for bit: the same simulated
    // time in the stamp, the message's log time and the state's header.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let transforms = seen["transforms"].as_array().unwrap();
    let bodies: Vec<&Value> = transforms.iter().filter(|t| t["child"] == "body").collect();
    assert!(bodies.len() >= 20, "{} body transforms", bodies.len());
    assert!(transforms.iter().any(|t| t["child"] == "reference"));
    for t in bodies {
        assert_eq!(t["parent"], "world");
        let stamp = t["stamp_ns"].as_u64().unwrap();
        assert_eq!(t["log_time"].as_u64().unwrap(), stamp);
        let state = log
            .states
            .iter()
            .find(|s| s.header.t_sim_ns == stamp)
            .unwrap_or_else(|| panic!("no logged state at {stamp} ns"));
        let f = |k: &str| -> Vec<f64> {
            t[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        assert_eq!(f("translation"), state.p.to_vec());
        assert_eq!(f("rotation"), state.q.to_vec());
    }
    assert_clean(vehicle, &dir);
}

/// The paper's flight in a tenth of its time (11 s, lockstep): every phase in proportion (hover,
/// turbulence and model error from 1.5 s, the square from 3 s, legs of 2 s), so that its log
/// is a tenth of the full flight's in bytes, within what compression varies; returns the run
/// folder.
fn paper_in_a_tenth(vehicle: &str) -> std::path::PathBuf {
    let dir = run_dir(vehicle);
    let mut args = Vec::new();
    for set in [
        "scenario.duration_s=11",
        "mission.start_s=3",
        "mission.leg_s=2",
        "wind.on_at_s=1.5",
        "scenario.model_error.at_s=1.5",
    ] {
        args.extend(["--set", set]);
    }
    json(&run(vehicle, &dir, &args), "run");
    dir
}

#[test]
fn foxglove_s_readers_decode_every_message_of_the_log() {
    let Some(python) = python_with("mcap_ros2", "mcap-ros2-support==0.6.0") else {
        return;
    };
    python_with("mcap_protobuf", "mcap-protobuf-support==0.6.0");
    let vehicle = "foxmcap";
    let dir = paper_in_a_tenth(vehicle);
    let path = dir.join("run.mcap");
    let seen = python_json(&python, "mcap_check.py", &[path.to_str().unwrap()]);
    let log = skyloop_logger::read_log(&path).unwrap();
    assert_eq!(log.recovery.undecodable, 0);

    let topic = |t: &str| &seen[t];
    let state = topic(&format!("skyloop/{vehicle}/state"));
    assert_eq!(state["schema"], "skyloop/msg/VehicleState");
    assert_eq!(state["schema_encoding"], "ros2msg");
    assert_eq!(state["message_encoding"], "cdr");
    assert_eq!(state["count"].as_u64().unwrap(), log.states.len() as u64);
    let last = log.states.last().unwrap();
    assert_eq!(state["last"]["seq"].as_u64().unwrap(), last.header.seq);
    let p: Vec<f64> = state["last"]["p"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(
        p,
        last.p.to_vec(),
        "CDR decoded by ROS 2's rules, bit for bit"
    );
    for (t, _) in SKYLOOP_CHANNELS.iter().filter(|(t, _)| *t != "link_status") {
        assert!(
            topic(&format!("skyloop/{vehicle}/{t}"))["count"].as_u64() > Some(5000),
            "{t}: {}",
            topic(&format!("skyloop/{vehicle}/{t}"))
        );
    }

    // The 3D channels at the log's rates of simulated time (one more at the first tick).
    let rates = Config::default().foxglove.log_hz;
    for (t, schema) in WELL_KNOWN {
        assert_eq!(topic(t)["schema"], schema);
        assert_eq!(topic(t)["message_encoding"], "protobuf");
    }
    for (t, rate) in [
        ("/tf", rates.transforms),
        ("/pose", rates.transforms),
        ("/scene", rates.scene),
        ("/paths", rates.paths),
    ] {
        let n = topic(t)["count"].as_f64().unwrap();
        let want = (11.0 * rate).floor() + 1.0;
        assert!((n - want).abs() <= 1.0, "{t}: {n} messages, want {want}");
    }
    let tf = &topic("/tf")["last"];
    assert_eq!(tf["child"], "body");
    let at = log
        .states
        .iter()
        .find(|s| s.header.t_sim_ns == tf["stamp_ns"].as_u64().unwrap())
        .unwrap();
    assert_eq!(tf["translation"][2].as_f64().unwrap(), at.p[2]);
    let paths = &topic("/paths")["last"];
    assert_eq!(
        paths["entities"],
        serde_json::json!(["reference_path", "trail"])
    );
    assert_eq!(
        topic("/scene")["last"]["entities"],
        serde_json::json!(["reference_point", "vehicle", "wind"])
    );
    assert_clean(vehicle, &dir);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_paper_s_flight_logs_under_sixty_megabytes() {
    let vehicle = "foxsize";
    let dir = paper_in_a_tenth(vehicle);
    let bytes = std::fs::metadata(dir.join("run.mcap")).unwrap().len();
    let scaled = bytes as f64 * 10.0;
    assert!(
        scaled <= 60e6,
        "{bytes} B in a tenth of the flight: {:.1} MB for the whole",
        scaled / 1e6
    );
    // And not because it lost anything: every tick is there.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_eq!(log.states.len(), 11_001);
    assert!(log.recovery.complete && log.recovery.undecodable == 0);
    assert_clean(vehicle, &dir);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_layout_plots_fields_the_channels_have() {
    use skyloop_types::*;
    let text =
        std::fs::read_to_string(skyloop_tests::root().join("docs/foxglove/skyloop-layout.json"))
            .unwrap();
    let layout: Value = serde_json::from_str(&text).unwrap();
    let sample = |topic: &str| -> Value {
        match topic {
            "state" => serde_json::to_value(VehicleState::default()),
            "controller_status" | "attitude_status" => {
                serde_json::to_value(ControllerStatus::default())
            }
            "attitude_setpoint" => serde_json::to_value(AttitudeSetpoint::default()),
            "actuator" => serde_json::to_value(ActuatorCommand::default()),
            "reference" => serde_json::to_value(Reference::default()),
            "wind" => serde_json::to_value(Wind::default()),
            other => panic!("the layout plots {other}, which is no channel"),
        }
        .unwrap()
    };
    let mut plotted = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        assert!(
            layout.to_string().contains(&format!("\"{id}\"")),
            "{id} is placed in the layout"
        );
        for p in panel["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            // `"skyloop/uav1/<topic>".<field>[<i>]`
            let (topic, field) = value
                .strip_prefix("\"skyloop/uav1/")
                .and_then(|v| v.split_once("\"."))
                .unwrap_or_else(|| panic!("{value}"));
            let (name, index) = match field.split_once('[') {
                Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
                None => (field, None),
            };
            let v = &sample(topic)[name];
            match index {
                Some(i) => assert!(i < v.as_array().map_or(0, Vec::len), "{value}"),
                None => assert!(v.is_number(), "{value}"),
            }
            plotted += 1;
        }
    }
    assert!(plotted >= 16, "{plotted} plotted fields");
    let three_d = &layout["configById"]["3D!skyloop"];
    assert_eq!(three_d["followTf"], "body");
    for topic in ["/scene", "/paths"] {
        assert_eq!(three_d["topics"][topic]["visible"], true);
    }
}

#[test]
fn over_tls_the_client_must_trust_the_server_s_certificate() {
    let Some(python) = python_with("websockets", "websockets==17.4") else {
        return;
    };
    let vehicle = "foxtls";
    let certs = run_dir("foxtls-certs");
    std::fs::create_dir_all(&certs).unwrap();
    let (cert, key) = (certs.join("cert.pem"), certs.join("key.pem"));
    // A self-signed certificate for 127.0.0.1, its key in PKCS#8 (what the SDK reads).
    let out = std::process::Command::new("openssl")
        .args([
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
        ])
        .args(["-nodes", "-days", "1", "-subj", "/CN=skyloop-test"])
        .args(["-addext", "subjectAltName=IP:127.0.0.1"])
        .arg("-keyout")
        .arg(&key)
        .arg("-out")
        .arg(&cert)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tls = format!(
        "tls_cert = {:?}\ntls_key = {:?}",
        cert.to_str().unwrap(),
        key.to_str().unwrap()
    );
    let (flight, served) = live_flight(vehicle, 10.0, &tls);
    let dir = flight.dir.clone();
    assert!(served.url.starts_with("wss://127.0.0.1:"), "{}", served.url);
    // Without the certificate in its trust store, the client refuses the server...
    let untrusted = python_script(&python, "foxglove_client.py", &[&served.url, "5"]);
    // ... and with it, it connects.
    let trusted = python_script(
        &python,
        "foxglove_client.py",
        &[&served.url, "5", cert.to_str().unwrap()],
    );
    flight.land().summary();
    let seen = script_json("foxglove_client.py", &trusted, "");
    assert_eq!(seen["subprotocol"], "foxglove.sdk.v1");
    assert!(seen["transforms"].as_array().unwrap().len() >= 5);
    assert!(!untrusted.status.success());
    assert!(
        String::from_utf8_lossy(&untrusted.stderr).contains("CERTIFICATE_VERIFY_FAILED"),
        "{}",
        String::from_utf8_lossy(&untrusted.stderr)
    );
    assert_clean(vehicle, &dir);
    std::fs::remove_dir_all(&certs).ok();
}

/// ROS 2's own readers on a log with every kind of channel: a real-time HIL flight over the
/// emulated serial link (so the log has the link's status), the ground flying both laws in the
/// wind, with a gateway that takes a command
/// from `skyloop cmd` (so it has the command), read by rosbags and by `mcap-ros2-support`
/// (tests/python/ros2_check.py). Both must parse every schema by ROS 2's rules and decode every
/// message of every skyloop channel, as many as skyloop's reader holds.
#[test]
fn ros_2_readers_decode_every_channel_of_a_flight_with_a_command_and_a_link() {
    let Some(python) = python_with("rosbags", "rosbags==0.11.9") else {
        return;
    };
    python_with("mcap_ros2", "mcap-ros2-support==0.6.0");
    let vehicle = "ros2read";
    let port = net::free_port(Protocol::Tcp).unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // launch/hil.toml with the actuator cut (3 Mbaud, every tick), so that the ground flies the
    // attitude law and the log has its channels too, and with the wind and a gateway.
    let mut launch = include_str!("../launch/hil.toml").to_string();
    for (from, to) in [
        (
            "[config.scenario]\n",
            "[config.scenario]\nduration_s = 8.0\n",
        ),
        ("position_rate_hz = 250.0", "position_rate_hz = 1000.0"),
        ("state_rate_hz = 250.0", "state_rate_hz = 1000.0"),
        ("cut = \"attitude-setpoint\"", "cut = \"actuator\""),
        ("baud = 921600", "baud = 3000000"),
    ] {
        assert!(launch.contains(from), "launch/hil.toml has no {from:?}");
        launch = launch.replacen(from, to, 1);
    }
    launch += &format!(
        "\n[config.gateway]\nlisten = [\"{endpoint}\"]\n\n[[nodes]]\nkind = \"attitude\"\n\n\
         [[nodes]]\nkind = \"wind\"\n\n[[nodes]]\nkind = \"gateway\"\n"
    );
    let flight = Flight::start(vehicle, Some(&launch), &[]);
    let dir = flight.dir.clone();
    flight.wait_line(0, &["gateway up"], Duration::from_secs(30));
    // A station that connects at once may query before the gateway's queryables reach it (no
    // answer, exit 3) or before the vehicle's first state (rejected, saying so): it asks again,
    // as an operator would.
    let deadline = Instant::now() + Duration::from_secs(10);
    let out = loop {
        let out = skyloop()
            .args(["cmd", "--connect", &endpoint, "--vehicle", vehicle])
            .args(["mode", "hold"])
            .output()
            .unwrap();
        let early = out.status.code() == Some(3)
            || String::from_utf8_lossy(&out.stdout).contains("no state and reference");
        if !early || Instant::now() > deadline {
            break out;
        }
    };
    assert_eq!(
        out.status.code(),
        Some(0),
        "skyloop cmd: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let landed = flight.land();
    assert!(landed.status.success(), "{}", landed.log());
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    assert_eq!(log.recovery.undecodable, 0);
    // Beside the skyloop channels, only the 3D ones.
    assert!(
        log.other_topics
            .keys()
            .all(|t| WELL_KNOWN.iter().any(|(w, _)| w == t)),
        "{:?}",
        log.other_topics
    );

    let seen = python_json(
        &python,
        "ros2_check.py",
        &[dir.join("run.mcap").to_str().unwrap()],
    );
    // Each channel's messages in skyloop's reader, and the last one's tick.
    fn held<T: Message>(samples: &[T]) -> (usize, Option<u64>) {
        (samples.len(), samples.last().map(|s| s.header().seq))
    }
    let held = [
        ("state", held(&log.states)),
        ("wind", held(&log.winds)),
        ("reference", held(&log.references)),
        ("attitude_setpoint", held(&log.setpoints)),
        ("controller_status", held(&log.position_status)),
        ("attitude_status", held(&log.attitude_status)),
        ("actuator", held(&log.actuators)),
        ("command", held(&log.commands)),
        ("link_status", held(&log.link_status)),
    ];
    let channels: Vec<&String> = seen.as_object().unwrap().keys().collect();
    assert_eq!(
        channels.len(),
        held.len(),
        "the ROS 2 channels of the log: {channels:?}"
    );
    for (topic, (count, last_seq)) in held {
        let t = &seen[format!("skyloop/{vehicle}/{topic}")];
        assert!(count > 0, "{topic}: the flight logged none");
        for reader in ["rosbags", "mcap_ros2"] {
            assert_eq!(
                t[reader].as_u64(),
                Some(count as u64),
                "{topic} by {reader}: {t}"
            );
        }
        assert_eq!(t["last_seq"].as_u64(), last_seq, "{topic}: {t}");
        assert_eq!(t["mcap_ros2_last_seq"].as_u64(), last_seq, "{topic}: {t}");
    }
    let command = &seen[format!("skyloop/{vehicle}/command")];
    assert!(
        command["fields"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| !f.as_str().unwrap().starts_with('_')),
        "{command}"
    );
    assert_eq!(log.commands[0].kind, skyloop_types::command_kind::HOLD);
    assert_clean(vehicle, &dir);
    std::fs::remove_dir_all(&dir).ok();
}
