//! The MAVLink endpoint as a ground station meets it: a real graph in real time with a
//! `mavlink` node, and pymavlink (a MAVLink implementation no one here wrote) as the station on
//! 127.0.0.1, scripted by tests/python/mavlink_gcs.py. What it saw is judged against the run's
//! MCAP log, which holds every state and every command that reached shared memory.

use std::path::{Path, PathBuf};

use serde_json::Value;
use skyloop_mavlink_bridge::profile;
use skyloop_tests::*;
use skyloop_types::{Autopilot, command_kind};

/// A UDP port nobody uses now (the kernel's pick), where the station listens.
fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Runs `tests/python/<script>` with `args` beside `flight`, lands the flight, and returns what the
/// script printed (one JSON object), once it ended cleanly, and the landed run.
fn script_beside(python: &str, flight: Flight, script: &str, args: &[String]) -> (Value, Landed) {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = python_script(python, script, &args);
    let landed = flight.land();
    (script_json(script, &out, &landed.log()), landed)
}

/// The endpoint's counters at the end of a run (`mavlink-link.json`).
fn link_counts(dir: &Path) -> Value {
    let path = dir.join(skyloop_mavlink_bridge::endpoint::LINK_FILE);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// MAV_RESULT values.
const ACCEPTED: i64 = 0;
const DENIED: i64 = 2;
const UNSUPPORTED: i64 = 3;

/// Flies the graph in real time for `duration_s` with a `mavlink` node configured by `mavlink`
/// (TOML lines; `connect` is set here), runs the pymavlink station with `args` against it, and
/// returns what the station saw and the run folder, once the run has ended cleanly.
fn fly_with_station(
    python: &str,
    vehicle: &str,
    duration_s: f64,
    mavlink: &str,
    args: &[&str],
) -> (Value, PathBuf) {
    let port = free_udp_port();
    let text = realtime_launch(
        "mavlink",
        duration_s,
        &format!("[config.mavlink]\nconnect = \"udpout:127.0.0.1:{port}\"\n{mavlink}"),
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let dir = flight.dir.clone();
    let args: Vec<String> = std::iter::once(port.to_string())
        .chain(args.iter().map(|a| a.to_string()))
        .collect();
    let (seen, landed) = script_beside(python, flight, "mavlink_gcs.py", &args);
    landed.summary();
    (seen, dir)
}

#[test]
fn a_pymavlink_ground_station_sees_the_vehicle_and_only_checked_commands_fly() {
    let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") else {
        return;
    };
    let vehicle = "mavgcs";
    let (seen, dir) = fly_with_station(&python, vehicle, 16.0, "", &[]);

    // The handshake: a quadrotor with a PX4 autopilot, its version, its parameters (every one
    // listed, integers bytewise as PX4 sends them), an empty mission list.
    assert_eq!(seen["heartbeat"]["type"], 2, "MAV_TYPE_QUADROTOR: {seen}");
    assert_eq!(seen["heartbeat"]["autopilot"], 12, "MAV_AUTOPILOT_PX4");
    assert_eq!(seen["heartbeat"]["system"], 1);
    assert_eq!(seen["version_ack"], ACCEPTED, "{seen}");
    assert!(seen["version"].as_u64().unwrap() >= 1, "AUTOPILOT_VERSION");
    let params = seen["params"].as_object().unwrap();
    let listed = skyloop_mavlink_bridge::params::Params::new(&skyloop_types::Config::default());
    assert_eq!(params.len(), listed.len(), "{params:?}");
    assert_eq!(params["MAV_SYS_ID"][0], 1);
    assert_eq!(params["MIS_TAKEOFF_ALT"][0], 2.5);
    assert_eq!(seen["mission_count"], 0);

    // Telemetry at the configured rates: never more than the limiter lets through (rate ×
    // window, plus one at each edge), and at least half of it (the plant runs at 1 kHz).
    let window = seen["window_s"].as_f64().unwrap();
    for (message, rate) in [
        ("ATTITUDE", 50.0),
        ("ATTITUDE_QUATERNION", 50.0),
        ("LOCAL_POSITION_NED", 30.0),
        ("GLOBAL_POSITION_INT", 30.0),
        ("SYS_STATUS", 2.0),
    ] {
        let n = seen["window"][message].as_f64().unwrap_or(0.0);
        let most = rate * window + 2.0;
        assert!(
            n <= most && n >= 0.5 * rate * window - 1.0,
            "{message}: {n} in {window:.2} s at {rate} Hz"
        );
    }

    // Every position the station saw is a logged state, north-east-down, to f32 rounding.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let positions = seen["positions"].as_array().unwrap();
    assert!(!positions.is_empty());
    for p in positions {
        let ned: Vec<f64> = p
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect();
        let nearest = log
            .states
            .iter()
            .map(|s| {
                let d = [s.p[1] - ned[0], s.p[0] - ned[1], -s.p[2] - ned[2]];
                d.iter().map(|c| c * c).sum::<f64>().sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        // f32 carries about 7 digits: under 1 µm at the few metres flown.
        assert!(
            nearest < 1e-5,
            "{ned:?} is {nearest} m from every logged state"
        );
    }

    // Refusals are acked with the reason said; the two good commands are accepted.
    assert_eq!(seen["terminate_ack"], UNSUPPORTED);
    assert_eq!(seen["disarm_ack"], DENIED);
    assert_eq!(seen["guided_ack"], UNSUPPORTED);
    assert_eq!(seen["hold_ack"], ACCEPTED);
    assert_eq!(seen["land_ack"], ACCEPTED);
    // A reason longer than one STATUSTEXT comes in pieces, in order.
    let said = seen["statustext"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect::<Vec<_>>()
        .join(" ");
    for reason in [
        "target y = 1000 m is outside the geofence",
        "disarm refused: the vehicle is not on the ground",
        "MAV_CMD_DO_FLIGHTTERMINATION is not supported",
        "custom mode 4.0 is not a PX4 multicopter mode",
    ] {
        assert!(
            said.contains(reason),
            "no STATUSTEXT says {reason:?}: {said}"
        );
    }
    assert_eq!(
        seen["custom_mode_after"],
        u64::from(profile::Flight::Land.custom_mode()),
        "PX4's AUTO.LAND"
    );

    // Nothing refused reached shared memory: exactly the accepted commands, in order (and, if
    // the landing ended within the run, the disarm on the ground that follows it).
    let kinds: Vec<u32> = log.commands.iter().map(|c| c.kind).collect();
    assert_eq!(
        kinds[..2],
        [command_kind::HOLD, command_kind::LAND],
        "{kinds:?}"
    );
    assert!(
        log.commands[2..]
            .iter()
            .all(|c| c.kind == command_kind::ARM && c.armed == 0),
        "{kinds:?}"
    );
    let counts = link_counts(&dir);
    assert_eq!(counts["commands_accepted"], log.commands.len());
    assert_eq!(
        counts["dropped"],
        serde_json::json!({}),
        "a clean link drops nothing: {counts}"
    );
    assert_eq!(counts["refused"]["OutsideGeofence"], 1, "{counts}");
    assert_eq!(counts["refused"]["DisarmInFlight"], 1, "{counts}");
    assert_eq!(counts["refused"]["Unsupported"], 2, "{counts}");
    assert_clean(vehicle, &dir);
}

/// With a signing key, the endpoint signs what it sends and obeys only signed frames: pymavlink's
/// command goes unanswered (and never reaches shared memory) until pymavlink signs it too.
#[test]
fn with_a_signing_key_only_signed_commands_are_obeyed() {
    let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") else {
        return;
    };
    let (vehicle, key) = ("mavsigned", "42".repeat(32));
    let (seen, dir) = fly_with_station(
        &python,
        vehicle,
        12.0,
        &format!("signing_key = \"{key}\""),
        &["--signed", &key],
    );
    assert_eq!(
        seen["unsigned_ack"],
        Value::Null,
        "an unsigned command was answered: {seen}"
    );
    assert_eq!(seen["heartbeat_signed"], true, "{seen}");
    assert_eq!(seen["signed_ack"], ACCEPTED, "{seen}");
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let kinds: Vec<u32> = log.commands.iter().map(|c| c.kind).collect();
    assert_eq!(kinds, [command_kind::HOLD], "only the signed command flew");
    let counts = link_counts(&dir);
    // The unsigned command and the station's heartbeats before it signed: counted, not obeyed.
    assert!(
        counts["dropped"]["Unsigned"].as_u64().unwrap_or(0) >= 2,
        "{counts}"
    );
    assert_clean(vehicle, &dir);
}

/// Bad frames (bad CRC, truncated, an unknown message id, garbage), a command for another
/// system, a NaN go-to and a one-second flood of go-tos: none of the bad ones reaches shared
/// memory, the flood passes at the checker's rate, and the refusals are counted by reason.
#[test]
fn bad_frames_and_a_flood_never_reach_shared_memory() {
    let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") else {
        return;
    };
    let vehicle = "mavfuzz";
    let (seen, dir) = fly_with_station(&python, vehicle, 12.0, "", &["--fuzz"]);
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let counts = link_counts(&dir);
    // Every bad frame carried a land command: none landed the vehicle.
    assert!(
        log.commands.iter().all(|c| c.kind == command_kind::GOTO),
        "{:?}",
        log.commands.iter().map(|c| c.kind).collect::<Vec<_>>()
    );
    // The flood passes at most once per `commands.min_interval_s` (0.1 s), plus one at the edge.
    let flood_s = seen["flood_s"].as_f64().unwrap();
    let accepted = log.commands.len() as f64;
    assert!(
        accepted >= 1.0 && accepted <= flood_s / 0.1 + 1.0,
        "{accepted} go-tos of {} in {flood_s:.2} s",
        seen["flood"]
    );
    assert_eq!(counts["commands_accepted"], log.commands.len());
    assert_eq!(counts["refused"]["NotFinite"], 1, "{counts}");
    assert_eq!(counts["refused"]["NotForUs"], 1, "{counts}");
    // The frames that never became messages, one of each kind sent: the bad CRC, the half
    // frame, the unknown id, and the garbage (its bytes before 0xFD, then a "frame" with flags
    // 0xFF, which MAVLink says to drop).
    assert_eq!(
        counts["dropped"],
        serde_json::json!({"BadCrc": 1, "Truncated": 1, "UnknownId": 1, "Garbage": 1, "UnknownFlags": 1}),
        "{counts}"
    );
    assert!(
        counts["refused"]["TooSoon"].as_u64().unwrap_or(0) >= 1,
        "{counts}"
    );
    // Refusals of a kind are said at most twice a second (in up to two STATUSTEXT pieces): the
    // flood did not come back as a flood of texts. Kinds said: NotFinite, TooSoon.
    let texts = seen["counts"]["STATUSTEXT"].as_f64().unwrap_or(0.0);
    assert!(
        texts <= 2.0 * 2.0 * (2.0 * (flood_s + 1.0) + 1.0),
        "{texts} STATUSTEXT"
    );
    // The graph kept its rate: every tick of the flight is in the log.
    assert_eq!(log.states.len() as u64, 12_000 + 1, "states logged");
    assert_clean(vehicle, &dir);
}

/// The HIL bridge's MAVLink vehicle link (`hil.link = "mavlink"`) against pymavlink playing a
/// PX4 board (tests/python/mavlink_autopilot.py): the ground behaves as PX4 wants an offboard
/// companion to (an onboard controller's heartbeat, setpoints streaming before OFFBOARD is
/// asked, arming only after), every state the autopilot sent is the state the graph logged,
/// and every SET_ATTITUDE_TARGET is the logged setpoint of its tick in NED/FRD with thrust
/// normalised by the configured curve.
#[test]
fn the_vehicle_link_is_an_offboard_companion_to_a_pymavlink_px4() {
    if let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") {
        companion_against(&python, "mavpx4", Autopilot::Px4);
    }
}

/// The same against pymavlink playing an ArduCopter board: the ground asks for GUIDED_NOGPS.
#[test]
fn the_vehicle_link_is_a_guided_nogps_companion_to_a_pymavlink_ardupilot() {
    if let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") {
        companion_against(&python, "mavardu", Autopilot::Ardupilot);
    }
}

fn companion_against(python: &str, vehicle: &str, autopilot: Autopilot) {
    let (duration_s, rate_hz) = (6.0, 50.0);
    let kind = match autopilot {
        Autopilot::Px4 => "px4",
        Autopilot::Ardupilot => "ardupilot",
    };
    let port = free_udp_port();
    let text = format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = {duration_s:.1}\nposition_rate_hz = {rate_hz:.1}\n\n\
         [config.hil]\nlink = \"mavlink\"\nlisten = \"udpin:127.0.0.1:{port}\"\nconnect = \"udpout:127.0.0.1:{port}\"\nstate_rate_hz = {rate_hz:.1}\n\n\
         [config.hil.mavlink]\nautopilot = \"{kind}\"\n\n\
         [[nodes]]\nkind = \"hil-bridge\"\n\n[[nodes]]\nkind = \"mission\"\n\n[[nodes]]\nkind = \"position\"\n\n[[nodes]]\nkind = \"logger\"\n"
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let dir = flight.dir.clone();
    flight.wait_line(
        0,
        &["MAVLink vehicle link open"],
        std::time::Duration::from_secs(20),
    );
    let mut args = vec![
        port.to_string(),
        duration_s.to_string(),
        rate_hz.to_string(),
    ];
    if autopilot == Autopilot::Ardupilot {
        args.push("--ardupilot".into());
    }
    let (seen, landed) = script_beside(python, flight, "mavlink_autopilot.py", &args);
    landed.summary();
    let cfg = skyloop_types::Config::load(&dir.join("config.toml")).unwrap();
    let m = &cfg.hil.mavlink;

    // An onboard controller of the autopilot's system.
    let companion = &seen["companion"];
    assert_eq!(companion["type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER: {seen}");
    assert_eq!(companion["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
    assert_eq!(companion["system"], u64::from(m.system_id));
    assert_eq!(companion["component"], u64::from(m.companion_component));

    // Setpoints first, for the configured time; then OFFBOARD; arming only once in OFFBOARD;
    // both accepted at the first asking, and nothing asked after.
    let commands = seen["commands"].as_array().unwrap();
    let setpoints = seen["setpoints"].as_array().unwrap();
    let at = |v: &Value| v["at"].as_f64().unwrap();
    assert_eq!(commands.len(), 2, "{commands:?}");
    assert_eq!(commands[0]["command"], 176, "MAV_CMD_DO_SET_MODE first");
    let mode = skyloop_mavlink_bridge::vehicle::offboard::offboard_request(autopilot).0;
    assert_eq!(
        commands[0]["param2"],
        f64::from(mode),
        "PX4's OFFBOARD or ArduCopter's GUIDED_NOGPS"
    );
    assert_eq!(
        commands[1]["command"], 400,
        "MAV_CMD_COMPONENT_ARM_DISARM second"
    );
    assert_eq!(commands[1]["param1"], 1.0);
    assert!(commands.iter().all(|c| c["result"] == ACCEPTED));
    let first_setpoint = at(&setpoints[0]);
    assert!(
        at(&commands[0]) - first_setpoint >= m.stream_before_offboard_s,
        "OFFBOARD asked {} s after the first setpoint",
        at(&commands[0]) - first_setpoint
    );
    assert!(at(&commands[1]) >= at(&commands[0]));
    assert_eq!(seen["armed"], true);
    assert!(seen["timesync_answered"].as_u64().unwrap() as f64 >= 0.8 * duration_s * m.timesync_hz);

    // Every state the autopilot sent is a logged state of its tick, ENU/FLU, to f32 rounding.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let dt = cfg.scenario.dt_s;
    let by_tick: std::collections::BTreeMap<u64, &skyloop_types::VehicleState> =
        log.states.iter().map(|s| (s.header.seq, s)).collect();
    let sent = seen["sent"].as_array().unwrap();
    let f = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect()
    };
    let mut matched = 0;
    for s in sent {
        let tick = (s["time_boot_ms"].as_f64().unwrap() * 1e-3 / dt).round() as u64;
        let Some(logged) = by_tick.get(&tick) else {
            continue;
        };
        matched += 1;
        let (p, v, w) = (f(&s["p"]), f(&s["v"]), f(&s["w"]));
        let want_p = [p[1], p[0], -p[2]];
        let want_v = [v[1], v[0], -v[2]];
        let want_w = [w[0], -w[1], -w[2]];
        for (got, want) in logged
            .p
            .iter()
            .chain(&logged.v)
            .chain(&logged.omega)
            .zip(want_p.iter().chain(&want_v).chain(&want_w))
        {
            assert!(
                (got - want).abs() < 1e-6,
                "tick {tick}: {logged:?} against {s}"
            );
        }
        // Level but for the 5° roll about the body's forward axis, nose north (ENU yaw 90°).
        let [roll, pitch, yaw] =
            skyloop_types::convert::euler_zyx(&skyloop_types::convert::quat(logged.q));
        assert!(
            (roll - 5f64.to_radians()).abs() < 1e-5 && pitch.abs() < 1e-5,
            "tick {tick}: {logged:?}"
        );
        assert!(
            (yaw - 90f64.to_radians()).abs() < 1e-5,
            "tick {tick}: yaw {yaw}"
        );
    }
    assert!(
        matched as f64 >= 0.9 * sent.len() as f64,
        "{matched} of {} states logged",
        sent.len()
    );

    // Every setpoint is the logged setpoint of its tick, in NED/FRD, thrust on the curve.
    let full = 4.0 * cfg.vehicle.rotors.thrust_max_n;
    let logged: std::collections::BTreeMap<u64, &skyloop_types::AttitudeSetpoint> =
        log.setpoints.iter().map(|s| (s.header.seq, s)).collect();
    let mut compared = 0;
    for sp in setpoints {
        assert_eq!(
            sp["target"],
            serde_json::json!([m.system_id, m.autopilot_component])
        );
        let tick = (sp["time_boot_ms"].as_f64().unwrap() * 1e-3 / dt).round() as u64;
        let Some(want) = logged.get(&tick) else {
            continue;
        };
        compared += 1;
        let thrust = sp["thrust"].as_f64().unwrap();
        assert!(
            (thrust - want.thrust / full).abs() < 1e-6,
            "tick {tick}: thrust {thrust} for {} N",
            want.thrust
        );
        let q = f(&sp["q"]);
        let want_q = skyloop_mavlink_bridge::frames::attitude(want.q_d);
        let angle = skyloop_types::convert::quat([q[0], q[1], q[2], q[3]])
            .angle_to(&skyloop_types::convert::quat(want_q));
        assert!(angle < 1e-5, "tick {tick}: attitude off by {angle} rad");
    }
    assert!(
        compared as f64 >= 0.9 * setpoints.len() as f64,
        "{compared} of {} setpoints logged",
        setpoints.len()
    );
    // The scripted flight keeps its height: the thrust's vertical part carries the weight (the
    // position law is per axis, and nothing moves along z), whatever it tilts for the circle.
    let weight = cfg.vehicle.mass_kg * 9.81;
    let sp = setpoints.last().unwrap();
    let q = f(&sp["q"]);
    let vertical =
        sp["thrust"].as_f64().unwrap() * full * (1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
    assert!(
        (vertical - weight).abs() < 0.05 * weight,
        "vertical thrust {vertical} N against a weight of {weight} N"
    );
    println!(
        "pymavlink {kind}: {matched} of {} states logged as sent, {compared} of {} setpoints equal to the logged ones; OFFBOARD asked {:.0} ms after the first setpoint, arming {:.0} ms later; vertical thrust {vertical:.3} N for {weight:.3} N",
        sent.len(),
        setpoints.len(),
        (at(&commands[0]) - first_setpoint) * 1e3,
        (at(&commands[1]) - at(&commands[0])) * 1e3
    );
    assert_clean(vehicle, &dir);
}

/// MAVSDK (its native binding, mavsdk 4.1.0 from PyPI) flies the vehicle emulator as its PX4
/// autopilot (tests/python/mavsdk_offboard.py): it discovers the autopilot, is refused an early
/// arm, starts offboard after streaming an attitude, arms, and hovers; its telemetry positions
/// are the states the emulator recorded, and the hover holds its height.
#[test]
fn mavsdk_flies_the_emulated_px4_in_offboard() {
    let Some(python) = python_with("mavsdk", "mavsdk==4.1.0") else {
        return;
    };
    let vehicle = "mavsdk";
    let port = free_udp_port();
    let text = format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = 12.0\nposition_rate_hz = 250.0\n\n\
         [config.hil]\nlink = \"mavlink\"\nlisten = \"udpin:127.0.0.1:{port}\"\nconnect = \"udpout:127.0.0.1:{port}\"\n\n\
         [[nodes]]\nkind = \"vehicle-emulator\"\nargs = [\"--record\"]\n"
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let dir = flight.dir.clone();
    // The launch sets no vehicle or scenario key: the defaults fly.
    let cfg = skyloop_types::Config::default();
    // Level at the vehicle's first heading (ENU yaw to NED yaw), thrust = weight on the curve.
    let yaw_ned =
        skyloop_mavlink_bridge::frames::yaw(cfg.scenario.initial_euler_deg[2].to_radians());
    let hover = cfg.vehicle.mass_kg * 9.81 / (4.0 * cfg.vehicle.rotors.thrust_max_n);
    // The emulator alone, as on a vehicle's own host: no logger, no summary, a clean exit.
    let (seen, landed) = script_beside(
        &python,
        flight,
        "mavsdk_offboard.py",
        &[
            port.to_string(),
            yaw_ned.to_degrees().to_string(),
            hover.to_string(),
            "4".into(),
        ],
    );
    assert!(landed.status.success(), "{}", landed.log());
    assert_ne!(
        seen["early_arm"], "accepted",
        "arming outside offboard: {seen}"
    );
    assert_eq!(seen["offboard_active"], true);
    let armed = seen["armed"].as_array().unwrap();
    assert!(
        armed.iter().all(|a| a == true),
        "armed throughout the hover: {armed:?}"
    );
    let modes = seen["modes"].as_array().unwrap();
    assert!(
        modes
            .iter()
            .all(|m| m.as_str().unwrap().to_uppercase().contains("OFFBOARD")),
        "{modes:?}"
    );

    // Every position MAVSDK reported is a state the emulator sent, NED, to f32 rounding.
    let reports: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("vehicle-sent-"))
        .collect();
    assert_eq!(reports.len(), 1, "one boot");
    let sent: Vec<skyloop_vehicle_link::LinkState> =
        postcard::from_bytes(&std::fs::read(reports[0].path()).unwrap()).unwrap();
    let positions = seen["positions"].as_array().unwrap();
    assert!(positions.len() >= 20, "{} positions", positions.len());
    for p in positions {
        let ned: Vec<f64> = p
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect();
        let nearest = sent
            .iter()
            .map(|s| {
                let d = [
                    f64::from(s.p[1]) - ned[0],
                    f64::from(s.p[0]) - ned[1],
                    -f64::from(s.p[2]) - ned[2],
                ];
                d.iter().map(|c| c * c).sum::<f64>().sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 1e-5,
            "{ned:?} is {nearest} m from every state sent"
        );
    }
    // Armed in offboard, thrust = weight, level: the height holds (the first tilt of 2-3° costs
    // under a millimetre while the on-board controller levels the vehicle; measured 1 mm).
    let events: Vec<skyloop_testbed::autopilot::AutopilotEvent> = serde_json::from_str(
        &std::fs::read_to_string(dir.join(skyloop_testbed::autopilot::EVENTS_FILE)).unwrap(),
    )
    .unwrap();
    // When MAVSDK is gone its setpoints stop: the autopilot's offboard-loss failsafe lands it.
    let boot = reports[0]
        .file_name()
        .to_string_lossy()
        .trim_start_matches("vehicle-sent-")
        .trim_end_matches(".postcard")
        .parse::<u32>()
        .unwrap();
    let report: skyloop_testbed::VehicleReport = serde_json::from_str(
        &std::fs::read_to_string(dir.join(skyloop_testbed::report_file(boot))).unwrap(),
    )
    .unwrap();
    let landing = report
        .failsafe
        .first()
        .expect("the offboard-loss failsafe")
        .tick;
    assert_eq!(
        events.last().map(|e| e.what.as_str()),
        Some("failsafe"),
        "{events:?}"
    );
    let z0 = cfg.scenario.initial_position_m[2];
    let drift = sent
        .iter()
        .filter(|s| u64::from(s.seq) < landing)
        .map(|s| (f64::from(s.p[2]) - z0).abs())
        .fold(0.0, f64::max);
    let landed_at = sent.last().map_or(z0, |s| f64::from(s.p[2]));
    println!(
        "MAVSDK: {} positions, early arm {}, autopilot events {:?} (and MAVSDK's message requests, unsupported); height held within {drift:.4} m, landed at {landed_at:.3} m",
        positions.len(),
        seen["early_arm"],
        events
            .iter()
            .filter(|e| e.result != "MAV_RESULT_UNSUPPORTED")
            .map(|e| format!("{} {}", e.what, e.result))
            .collect::<Vec<_>>()
    );
    assert!(drift < 0.01, "the hover lost {drift} m of height");
    // ... and the failsafe brought it down: 2 m at the failsafe's descent rate fit in the 6 s left.
    assert!(landed_at < 0.1, "still at {landed_at} m after the failsafe");
    assert!(
        events
            .iter()
            .any(|e| e.what == "MAV_CMD_COMPONENT_ARM_DISARM" && e.result == "MAV_RESULT_DENIED"),
        "{events:?}"
    );
    assert_clean(vehicle, &dir);
}

/// A real-time graph that starts on the ground, disarmed, at home (the world origin), as a
/// ground station meets an autopilot, with a `mavlink` node sending to `port`. No wind: what is
/// judged is what each command flies, not how well the controllers reject gusts.
fn landed_launch(port: u16, duration_s: f64) -> String {
    let nodes: String = [
        "plant", "mission", "position", "attitude", "logger", "mavlink",
    ]
    .iter()
    .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
    .collect();
    // The collision box's half height: resting on the ground.
    let z = skyloop_types::Config::default()
        .vehicle
        .collision_half_extents_m[2];
    format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = {duration_s:.1}\n\
         initial_position_m = [0.0, 0.0, {z}]\ninitial_euler_deg = [0.0, 0.0, 0.0]\n\n\
         [config.mission]\nstart_landed = true\nhover_position_m = [0.0, 0.0, {z}]\nyaw_rad = 0.0\n\n\
         [config.wind]\nenabled = false\n\n\
         [config.mavlink]\nconnect = \"udpout:127.0.0.1:{port}\"\n\n{nodes}"
    )
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_f64().unwrap())
        .collect()
}

/// MAVSDK-Python (mavsdk 4.1.0) as a ground station, flying the endpoint as the PX4 multicopter
/// it announces (tests/python/mavsdk_gcs.py): it reads every mode by PX4's numbers, reads and
/// sets parameters, is refused an unsupported mode and a go-to outside the geofence (each with
/// its reason), arms, takes off to 2.5 m above home, holds, goes to a point, uploads a mission
/// that downloads back equal and flies in order, returns to launch and lands, disarmed each
/// time.
#[test]
fn mavsdk_as_a_ground_station_flies_the_endpoint_as_a_px4_multicopter() {
    let Some(python) = python_with("mavsdk", "mavsdk==4.1.0") else {
        return;
    };
    let vehicle = "mavsdkgcs";
    let port = free_udp_port();
    let flight = Flight::start(vehicle, Some(&landed_launch(port, 150.0)), &[]);
    let dir = flight.dir.clone();
    let (seen, landed) = script_beside(&python, flight, "mavsdk_gcs.py", &[port.to_string()]);
    landed.summary();
    let steps = &seen["steps"];
    for (step, came) in steps.as_object().unwrap() {
        assert_eq!(came, true, "{step} did not happen: {seen}");
    }
    let said = seen["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect::<Vec<_>>()
        .join(" | ");

    // Connected: waiting on the ground in PX4's hold; parameters read, set, bounds kept.
    assert_eq!(seen["mode_connected"], "HOLD", "{seen}");
    assert_eq!(seen["in_air_connected"], false);
    assert_eq!(seen["takeoff_alt"], 2.5);
    assert!((seen["acceptance_radius"].as_f64().unwrap() - 0.25).abs() < 1e-6);
    assert_ne!(seen["param_out_of_bounds"], "accepted");
    assert!(said.contains("MIS_TAKEOFF_ALT = 500 is outside"), "{said}");
    assert_eq!(seen["takeoff_alt_after"], 2.5);
    assert_eq!(seen["sys_id"], 1);
    // An unsupported mode is refused with its reason.
    assert_ne!(seen["follow_me"], "accepted");
    assert!(
        said.contains("AUTO.FOLLOW_TARGET: no target to follow"),
        "{said}"
    );

    // Takeoff: AUTO.TAKEOFF to 2.5 m above home, then AUTO.LOITER; the hold holds.
    let alt = seen["takeoff_altitude"].as_f64().unwrap();
    assert!((alt - 2.5).abs() < 0.2, "took off to {alt} m");
    assert_eq!(seen["in_air"], true);
    assert_eq!(seen["mode_hold"], "HOLD");
    assert_eq!(seen["mode_after_hold"], "HOLD");
    let drift = seen["hold_drift"].as_f64().unwrap();
    assert!(drift < 0.2, "the hold drifted {drift} m in 5 s");
    // The go-to: reached, holding there as PX4's reposition does; the far one refused.
    assert_eq!(seen["mode_goto"], "HOLD");
    assert_ne!(seen["far_goto"], "accepted");
    assert!(said.contains("outside the geofence"), "{said}");

    // The mission: downloaded back as uploaded, flown in order, item after item.
    assert_eq!(seen["upload"], "SUCCESS", "{seen}");
    assert_eq!(
        seen["mission_downloaded"], seen["mission_uploaded"],
        "the mission downloaded is not the one uploaded"
    );
    let counts = link_counts(&dir);
    assert_eq!(
        counts["mission_reached"],
        serde_json::json!([0, 1, 2]),
        "{counts}"
    );
    let progress: Vec<Vec<f64>> = seen["progress"]
        .as_array()
        .unwrap()
        .iter()
        .map(f64s)
        .collect();
    assert!(
        progress
            .windows(2)
            .all(|w| w[0][0] <= w[1][0] || w[1][0] == 0.0)
            && progress.iter().any(|p| p[0] >= 2.0 && p[1] == 3.0),
        "mission progress {progress:?}"
    );
    assert_eq!(seen["mode_after_mission"], "HOLD");

    // Every mode was read as PX4's: the sequence MAVSDK saw.
    let modes: Vec<&str> = seen["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    for mode in ["HOLD", "TAKEOFF", "MISSION", "RETURN_TO_LAUNCH", "LAND"] {
        assert!(modes.contains(&mode), "{mode} never seen: {modes:?}");
    }
    assert!(!modes.contains(&"UNKNOWN"), "{modes:?}");
    // Returned home: landed there.
    let home = f64s(&seen["rtl_end"]);
    assert!(home[0].hypot(home[1]) < 0.3, "landed at {home:?}, not home");

    // What flew is what the checker passed, in order: every command in the log, and each
    // disarm on the ground after a landing.
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let kinds: Vec<u32> = log.commands.iter().map(|c| c.kind).collect();
    let disarms = log
        .commands
        .iter()
        .filter(|c| c.kind == command_kind::ARM && c.armed == 0)
        .count();
    assert_eq!(disarms, 2, "{kinds:?}");
    for kind in [
        command_kind::TAKEOFF,
        command_kind::HOLD,
        command_kind::GOTO,
        command_kind::RTL,
        command_kind::LAND,
    ] {
        assert!(kinds.contains(&kind), "{kind} not flown: {kinds:?}");
    }
    assert_eq!(counts["commands_accepted"], log.commands.len());
    assert_eq!(counts["dropped"], serde_json::json!({}), "{counts}");
    assert_clean(vehicle, &dir);
}

/// MAVProxy 1.8.75 (from PyPI) as the ground station, driven through its standard input
/// (tests/python/mavproxy_gcs.py): it fetches the parameters without waiting out MAVLink-FTP
/// (NAKed at once), shows PX4's mode names, sets a parameter, uploads and lists a mission, arms
/// with `arm throttle`, takes off with `takeoff`, is refused POSCTL with the reason, and
/// returns to launch, landing disarmed.
#[test]
fn mavproxy_as_a_ground_station_flies_the_endpoint() {
    let Some(python) = python_with("MAVProxy", "mavproxy==1.8.75") else {
        return;
    };
    let vehicle = "mavproxygcs";
    let port = free_udp_port();
    let flight = Flight::start(vehicle, Some(&landed_launch(port, 90.0)), &[]);
    let dir = flight.dir.clone();
    let work = dir.join("mavproxy");
    std::fs::create_dir_all(&work).unwrap();
    let home = skyloop_types::Home::default();
    let (seen, landed) = script_beside(
        &python,
        flight,
        "mavproxy_gcs.py",
        &[
            port.to_string(),
            home.lat_deg.to_string(),
            home.lon_deg.to_string(),
            work.to_string_lossy().into_owned(),
        ],
    );
    landed.summary();
    let output = seen["output"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect::<Vec<_>>()
        .join("\n");
    for (step, came) in seen["steps"].as_object().unwrap() {
        assert_eq!(
            came, true,
            "{step} did not happen; MAVProxy said:\n{output}"
        );
    }
    // The parameters came at once: no FTP timeout, no fence breach, no ArduPilot mode names.
    let lower = output.to_lowercase();
    for wrong in [
        "timeout",
        "timed out",
        "fence breach",
        "guided",
        "mode auto",
    ] {
        assert!(!lower.contains(wrong), "MAVProxy said {wrong:?}:\n{output}");
    }
    // Its `takeoff 3` is read as PX4 reads it (an altitude above mean sea level, below home):
    // raised to MIS_TAKEOFF_ALT, set to 3 m just before, and said so.
    assert!(
        output.contains("Using minimum takeoff altitude: 3.00 m"),
        "{output}"
    );
    assert!(
        output.contains("POSCTL: needs a pilot's sticks"),
        "{output}"
    );
    let log = skyloop_logger::read_log(dir.join("run.mcap")).unwrap();
    let takeoff = log
        .commands
        .iter()
        .find(|c| c.kind == command_kind::TAKEOFF)
        .expect("a takeoff flown");
    assert!((takeoff.p[2] - 3.0).abs() < 1e-6, "{takeoff:?}");
    let top = log.states.iter().map(|s| s.p[2]).fold(f64::MIN, f64::max);
    assert!((top - 3.0).abs() < 0.2, "climbed to {top} m");
    let counts = link_counts(&dir);
    assert_eq!(counts["dropped"], serde_json::json!({}), "{counts}");
    assert!(
        counts["refused"]["Unsupported"].as_u64().unwrap_or(0) >= 1,
        "{counts}"
    );
    assert_clean(vehicle, &dir);
}
