//! The MAVLink endpoint as a ground station meets it: a real graph in real time with a
//! `mavlink` node, and pymavlink (a MAVLink implementation no one here wrote) as the station on
//! 127.0.0.1, scripted by tests/python/mavlink_gcs.py. What it saw is judged against the run's
//! MCAP log, which holds every state and every command that reached shared memory.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use serde_json::Value;
use skyloop_types::command_kind;

/// A UDP port nobody uses now (the kernel's pick), where the station listens.
fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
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
    let nodes: String = [
        "plant", "wind", "mission", "position", "attitude", "logger", "mavlink",
    ]
    .iter()
    .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
    .collect();
    let text = format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = {duration_s:.1}\n\n\
         [config.mavlink]\nconnect = \"udpout:127.0.0.1:{port}\"\n{mavlink}\n\n{nodes}"
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let dir = flight.dir.clone();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/mavlink_gcs.py");
    let station = std::process::Command::new(python)
        .arg(&script)
        .arg(port.to_string())
        .args(args)
        .output()
        .unwrap();
    let landed = flight.land();
    landed.summary();
    assert!(
        station.status.success(),
        "the station failed: {}\n{}",
        String::from_utf8_lossy(&station.stderr),
        landed.log()
    );
    let seen = serde_json::from_slice(&station.stdout)
        .unwrap_or_else(|e| panic!("station output: {e}: {:?}", station.stdout));
    (seen, dir)
}

#[test]
fn a_pymavlink_ground_station_sees_the_vehicle_and_only_checked_commands_fly() {
    let Some(python) = python_with("pymavlink", "pymavlink==2.4.50") else {
        return;
    };
    let vehicle = "mavgcs";
    let (seen, dir) = fly_with_station(&python, vehicle, 16.0, "", &[]);

    // The handshake: a quadrotor with a generic autopilot, its version, its parameters, an
    // empty mission list.
    assert_eq!(seen["heartbeat"]["type"], 2, "MAV_TYPE_QUADROTOR: {seen}");
    assert_eq!(seen["heartbeat"]["autopilot"], 0, "MAV_AUTOPILOT_GENERIC");
    assert_eq!(seen["heartbeat"]["system"], 1);
    assert_eq!(seen["version_ack"], ACCEPTED, "{seen}");
    assert!(seen["version"].as_u64().unwrap() >= 1, "AUTOPILOT_VERSION");
    let params = seen["params"].as_object().unwrap();
    assert_eq!(params.len(), 3, "{params:?}");
    assert_eq!(params["SYSID_THISMAV"][0], 1.0);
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
    ] {
        assert!(
            said.contains(reason),
            "no STATUSTEXT says {reason:?}: {said}"
        );
    }
    assert_eq!(seen["custom_mode_after"], u64::from(command_kind::LAND));

    // Nothing refused reached shared memory: exactly the accepted commands, in order.
    let kinds: Vec<u32> = log.commands.iter().map(|c| c.kind).collect();
    assert_eq!(kinds, [command_kind::HOLD, command_kind::LAND]);
    let counts: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("mavlink-link.json")).unwrap())
            .unwrap();
    assert_eq!(counts["commands_accepted"], 2);
    assert_eq!(counts["refused"]["OutsideGeofence"], 1, "{counts}");
    assert_eq!(counts["refused"]["DisarmInFlight"], 1, "{counts}");
    assert_eq!(counts["refused"]["Unsupported"], 1, "{counts}");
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
    let counts: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("mavlink-link.json")).unwrap())
            .unwrap();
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
    assert!(
        counts["refused"]["RateLimited"].as_u64().unwrap_or(0) >= 1,
        "{counts}"
    );
    // Refusals of a kind are said at most twice a second (in up to two STATUSTEXT pieces): the
    // flood did not come back as a flood of texts. Kinds said: NotFinite, RateLimited.
    let texts = seen["counts"]["STATUSTEXT"].as_f64().unwrap_or(0.0);
    assert!(
        texts <= 2.0 * 2.0 * (2.0 * (flood_s + 1.0) + 1.0),
        "{texts} STATUSTEXT"
    );
    // The graph kept its rate: every tick of the flight is in the log.
    assert_eq!(log.states.len() as u64, 12_000 + 1, "states logged");
    assert_clean(vehicle, &dir);
}
