//! The Zenoh gateway as a ground station meets it: a real graph in real time with a gateway
//! node, and a Zenoh client on 127.0.0.1. What the client receives is compared with the run's
//! MCAP log, which holds every shared-memory sample (and every command that reached shared memory).

use std::path::Path;
use std::time::{Duration, Instant};

use skyloop_bench::gateway::until_connected;
use skyloop_bench::net::{self, Protocol};
use skyloop_bench::pki::Pki;
use skyloop_bridge::command::{Arm, Envelope, Mode, Setpoint};
use skyloop_bridge::wire;
use skyloop_tests::*;
use skyloop_types::{Reference, VehicleState, command_kind, flags};
use skyloop_zenoh_bridge::gateway::health::Health;
use skyloop_zenoh_bridge::gateway::station::{self, Reply, Station};
use skyloop_zenoh_bridge::keys;
use zenoh::Wait;

/// A port nobody holds now for the transport of `scheme` (UDP for QUIC), for one test's gateway.
fn free_port(scheme: &str) -> u16 {
    let protocol = Protocol::of_scheme(scheme).expect("a scheme over TCP or UDP");
    net::free_port(protocol).unwrap()
}

/// Every node of the paper's graph plus the gateway, in real time, with `gateway` as the
/// `[config.gateway]` table and `extra` appended.
fn launch(gateway: &str, extra: &str) -> String {
    let nodes: String = [
        "plant", "wind", "mission", "position", "attitude", "logger", "gateway",
    ]
    .iter()
    .map(|k| format!("[[nodes]]\nkind = \"{k}\"\n\n"))
    .collect();
    format!(
        "mode = \"realtime\"\n\n[config.scenario]\nduration_s = 12.0\n\n[config.gateway]\n{gateway}\n{extra}\n{nodes}"
    )
}

/// Connects once the gateway listens (its session comes up after the graph's start).
fn connect(endpoint: &str, vehicle: &str, name: &str, extra: &toml::Table) -> Station {
    until_connected(endpoint, vehicle, name, extra)
        .unwrap_or_else(|e| panic!("no gateway at {endpoint}: {e:#}"))
}

/// An operator and a viewer of launch/remote.toml's policy, with `pki`'s station certificate.
fn operator_and_viewer(endpoint: &str, vehicle: &str, pki: &Pki) -> (Station, Station) {
    let station = |name: &str, user: &str| {
        connect(
            endpoint,
            vehicle,
            name,
            &pki.station("station", user, &format!("{user}-secret")),
        )
    };
    (
        station("operator-gcs", "operator"),
        station("viewer-gcs", "viewer"),
    )
}

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Samples of several subscriptions until `until`, read side by side: a subscription left
/// unread fills its channel, which then holds up the whole session.
fn collect_all(subs: &[&Sub], until: Instant) -> Vec<Vec<zenoh::sample::Sample>> {
    let mut out = vec![Vec::new(); subs.len()];
    while Instant::now() < until {
        for (i, sub) in subs.iter().enumerate() {
            while let Ok(Some(s)) = sub.try_recv() {
                out[i].push(s);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    out
}

fn decoded<T: serde::de::DeserializeOwned>(samples: &[zenoh::sample::Sample]) -> Vec<T> {
    samples
        .iter()
        .map(|s| station::decode::<T>(s).unwrap_or_else(|e| panic!("undecodable telemetry: {e}")))
        .collect()
}

/// The decoded samples of one subscription until `until`.
fn collect<T: serde::de::DeserializeOwned>(sub: &Sub, until: Instant) -> Vec<T> {
    decoded(&collect_all(&[sub], until)[0])
}

/// Sends `body` until the gateway accepts it (it refuses commands until it has seen the vehicle).
fn until_accepted<B: serde::Serialize + Clone>(st: &mut Station, command: &str, body: B) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while st.send(command, body.clone(), 2000).unwrap() != Reply::Accepted {
        assert!(
            Instant::now() < deadline,
            "the gateway never accepted {command}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn read_log(dir: &Path) -> skyloop_logger::RunLog {
    skyloop_logger::read_log(dir.join("run.mcap")).unwrap()
}

/// Telemetry arrives at the configured rates (the graph runs at 1 kHz), decodes, and is the
/// shared-memory sample bit for bit; the JSON mirror carries the same values.
#[test]
fn telemetry_arrives_at_the_configured_rates_and_matches_shared_memory() {
    let (vehicle, port) = ("gwtelemetry", free_port("tcp"));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let text = launch(
        &format!("listen = [\"{endpoint}\"]\njson = [\"state\"]\n"),
        "[config.gateway.rates_hz]\nstate = 100.0\nreference = 20.0\nhealth = 2.0\n",
    );
    let flight = Flight::start(vehicle, Some(&text), &[]);
    let dir = flight.dir.clone();
    let st = connect(&endpoint, vehicle, "viewer", &toml::Table::new());
    let (states, refs, json, health) = (
        st.subscribe("state").unwrap(),
        st.subscribe("reference").unwrap(),
        st.subscribe("state/json").unwrap(),
        st.subscribe("health").unwrap(),
    );
    let subs = [&states, &refs, &json, &health];
    // Let the subscriptions settle, then count over a fixed window.
    collect_all(&subs, Instant::now() + Duration::from_millis(500));
    let window = Duration::from_secs(4);
    let t0 = now_ns();
    let all = collect_all(&subs, Instant::now() + window);
    let t1 = now_ns();
    let got: Vec<VehicleState> = decoded(&all[0]);
    let got_refs: Vec<Reference> = decoded(&all[1]);
    let mirrored: Vec<VehicleState> = decoded(&all[2]);
    let healths: Vec<Health> = decoded(&all[3]);
    drop(st);
    let landed = flight.land();
    landed.summary();
    let log = read_log(&dir);
    // The limiter passes at most one sample per interval, so never more than rate × window (+1
    // at each edge). How many fewer depends on the source: a real-time plant on a busy machine
    // stalls and catches up in bursts, of which one sample passes. The same limiter run over the
    // plant's own publication times in the window gives the count to expect; the slack is the
    // hop's jitter moving a sample across a slot boundary.
    let secs = window.as_secs_f64();
    let mut limiter = skyloop_bridge::rate::RateLimiter::new(100.0);
    let published = log
        .states
        .iter()
        .filter(|s| (t0..t1).contains(&s.header.t_pub_ns));
    let expected = published
        .filter(|s| limiter.ready(s.header.t_pub_ns as f64 * 1e-9))
        .count() as f64;
    let n = got.len() as f64;
    assert!(
        n <= 100.0 * secs + 2.0,
        "state: {n} samples in {secs} s at 100 Hz"
    );
    assert!(
        (n - expected).abs() <= 0.1 * expected + 3.0,
        "state: {n} samples, the limiter over the plant's publications gives {expected}"
    );
    let r = got_refs.len() as f64;
    assert!(
        r <= 20.0 * secs + 2.0 && r >= 0.5 * 20.0 * secs,
        "reference: {r} samples in {secs} s at 20 Hz"
    );
    assert!(
        !healths.is_empty() && healths.len() <= 2 * 4 + 2,
        "health at 2 Hz: {}",
        healths.len()
    );
    let h = healths.last().unwrap();
    for node in ["plant", "mission", "position", "attitude", "logger"] {
        assert!(
            h.nodes.iter().any(|n| n.name == node && n.state == 1),
            "{node} missing or not running in {h:?}"
        );
    }
    let by_seq: std::collections::HashMap<u64, VehicleState> =
        log.states.iter().map(|s| (s.header.seq, *s)).collect();
    for s in got.iter().chain(&mirrored) {
        assert_eq!(
            by_seq.get(&s.header.seq),
            Some(s),
            "the Zenoh sample differs from the logged one"
        );
    }
    assert!(
        mirrored.len() >= got.len() / 2,
        "JSON mirror: {} of {}",
        mirrored.len(),
        got.len()
    );
    assert_clean(vehicle, &dir);
}

/// Every kind of invalid command is refused with its reason and leaves no trace in shared
/// memory (the log's command channel holds exactly the accepted ones); valid ones are flown.
#[test]
fn commands_are_checked_and_only_valid_ones_reach_the_vehicle() {
    let (vehicle, port) = ("gwcommands", free_port("tcp"));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let flight = Flight::start(
        vehicle,
        Some(&launch(&format!("listen = [\"{endpoint}\"]"), "")),
        &[],
    );
    let dir = flight.dir.clone();
    let mut st = connect(&endpoint, vehicle, "gcs", &toml::Table::new());
    let refs = st.subscribe("reference").unwrap();
    until_accepted(&mut st, "mode", Mode::Mission);
    let pause = || std::thread::sleep(Duration::from_millis(150));
    let rejected = |r: Reply, want: &str| match r {
        Reply::Rejected(why) => assert!(
            why.contains(want),
            "expected a rejection with {want:?}, got {why:?}"
        ),
        other => panic!("expected a rejection with {want:?}, got {other:?}"),
    };
    pause();
    rejected(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: [f64::NAN, 0.0, 2.0],
                yaw: 0.0,
            },
            2000,
        )
        .unwrap(),
        "not a finite number",
    );
    rejected(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: [1.0, -1.0, 50.0],
                yaw: 0.0,
            },
            2000,
        )
        .unwrap(),
        "outside the geofence",
    );
    rejected(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: [1.0, -1.0, 0.1],
                yaw: 0.0,
            },
            2000,
        )
        .unwrap(),
        "below the envelope's minimum",
    );
    rejected(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: [10.0, 8.0, 7.0],
                yaw: 0.0,
            },
            2000,
        )
        .unwrap(),
        "exceeds the limit",
    );
    rejected(
        st.send(
            "setpoint",
            Setpoint::Trajectory {
                name: "spiral".into(),
            },
            2000,
        )
        .unwrap(),
        "unknown trajectory",
    );
    rejected(
        st.send("arm", Arm { armed: false }, 2000).unwrap(),
        "not on the ground",
    );
    rejected(
        st.send_raw("mode", vec![0xff, 1, 2, 3]).unwrap(),
        "format version 255",
    );
    rejected(
        st.send_raw("arm", b"{\"station\":\"gcs\"}".to_vec())
            .unwrap(),
        "malformed JSON",
    );
    let mut old = st.envelope(Mode::Hold, 1000);
    old.issued_unix_ns -= 5_000_000_000;
    rejected(st.send_raw("mode", wire::encode(&old)).unwrap(), "expired");
    let replay = Envelope {
        seq: 1,
        ..st.envelope(Mode::Mission, 1000)
    };
    rejected(
        st.send_raw("mode", wire::encode(&replay)).unwrap(),
        "is not above",
    );
    // Valid, then one too soon after it.
    let target = [2.0, -1.0, 2.5];
    assert_eq!(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: target,
                yaw: 0.3
            },
            2000
        )
        .unwrap(),
        Reply::Accepted
    );
    rejected(
        st.send(
            "setpoint",
            Setpoint::Position {
                p: target,
                yaw: 0.3,
            },
            2000,
        )
        .unwrap(),
        "too soon",
    );
    // The transfer (1.5 m at 1 m/s, quintic: 2.8 s) ends on the target.
    let arrived = collect::<Reference>(&refs, Instant::now() + Duration::from_secs(4))
        .into_iter()
        .any(|r| r.p == target && r.v == [0.0; 3] && r.yaw == 0.3);
    drop(st);
    flight.land().summary();
    let log = read_log(&dir);
    assert!(arrived, "the reference never reached the target");
    let kinds: Vec<u32> = log.commands.iter().map(|c| c.kind).collect();
    assert_eq!(
        kinds,
        vec![command_kind::MISSION, command_kind::GOTO],
        "exactly the accepted commands reached shared memory"
    );
    assert_eq!(log.commands[1].p, target);
    assert_clean(vehicle, &dir);
}

/// The station that commanded goes away mid-transfer: the vehicle holds where the reference
/// was, well short of the target.
#[test]
fn losing_the_commanding_station_holds_position() {
    let (vehicle, port) = ("gwliveliness", free_port("tcp"));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let flight = Flight::start(
        vehicle,
        Some(&launch(&format!("listen = [\"{endpoint}\"]"), "")),
        &[],
    );
    let dir = flight.dir.clone();
    let watcher = connect(&endpoint, vehicle, "watcher", &toml::Table::new());
    let refs = watcher.subscribe("reference").unwrap();
    let mut gcs = connect(&endpoint, vehicle, "gcs", &toml::Table::new());
    gcs.declare_alive().unwrap();
    let target = [5.0, -1.0, 2.0];
    until_accepted(
        &mut gcs,
        "setpoint",
        Setpoint::Position {
            p: target,
            yaw: 0.0,
        },
    );
    // 4 m at 1 m/s takes 7.5 s; the station vanishes after 1 s.
    std::thread::sleep(Duration::from_secs(1));
    drop(gcs);
    let seen: Vec<Reference> = collect(&refs, Instant::now() + Duration::from_secs(5));
    drop(watcher);
    flight.land().summary();
    let log = read_log(&dir);
    let hold = log
        .commands
        .iter()
        .find(|c| c.kind == command_kind::HOLD)
        .expect("a hold in the log");
    assert!(
        hold.header.flags & flags::FAILSAFE != 0,
        "the hold is marked as a failsafe"
    );
    let last = seen.last().expect("reference telemetry");
    assert!(
        last.v.iter().all(|v| v.abs() < 1e-9),
        "the reference stopped: {last:?}"
    );
    assert!(last.p[0] < 4.0, "it held short of the target: {:?}", last.p);
    assert_clean(vehicle, &dir);
}

/// Certificates made for one test (the bench's: a CA, server and station certificates signed by
/// it, a station certificate of another CA, a users file).
fn pki(name: &str) -> Pki {
    Pki::new(&std::env::temp_dir().join(format!("skyloop-pki-{name}-{}", std::process::id())))
        .unwrap()
}

/// launch/remote.toml as it is, but for the test's certificates, endpoint and length.
fn remote_toml(pki: &Pki, endpoint: &str, duration_s: f64) -> String {
    std::fs::read_to_string(skyloop_tests::root().join("launch/remote.toml"))
        .unwrap()
        .replace(&format!("{DEFAULT_SCHEME}/0.0.0.0:7448"), endpoint)
        .replace("certs/ca.pem", &pki.path("ca.pem"))
        .replace("certs/server.pem", &pki.path("server.pem"))
        .replace("certs/server.key", &pki.path("server.key"))
        .replace("certs/users.txt", &pki.path("users.txt"))
        .replace(
            "duration_s = 600.0",
            &format!("duration_s = {duration_s:.1}"),
        )
}

/// The secure transport launch/remote.toml listens on.
const DEFAULT_SCHEME: &str = "quic";

/// launch/remote.toml's security set-up on loopback: QUIC, client certificates of the vehicle's
/// CA, user/password, and the access policy in which a viewer reads telemetry but cannot command.
#[test]
fn remote_access_needs_a_certificate_a_password_and_the_operator_role() {
    remote_access_over(DEFAULT_SCHEME, "gwsecure");
}

/// The same over TLS, which `listen = ["tls/..."]` selects with the same certificates.
#[test]
fn remote_access_over_tls_needs_the_same() {
    remote_access_over("tls", "gwsecuretls");
}

fn remote_access_over(scheme: &str, vehicle: &str) {
    let port = free_port(scheme);
    let pki = pki(vehicle);
    let endpoint = format!("{scheme}/localhost:{port}");
    let flight = Flight::start(vehicle, Some(&remote_toml(&pki, &endpoint, 12.0)), &[]);
    let dir = flight.dir.clone();
    let (mut operator, mut viewer) = operator_and_viewer(&endpoint, vehicle, &pki);
    let states = viewer.subscribe("state").unwrap();
    until_accepted(&mut operator, "mode", Mode::Hold);
    assert!(
        !collect::<VehicleState>(&states, Instant::now() + Duration::from_secs(1)).is_empty(),
        "the viewer reads telemetry"
    );
    assert_eq!(
        viewer.send("mode", Mode::Land, 2000).unwrap(),
        Reply::NoReply,
        "access control drops a viewer's command"
    );
    for (cert, password, what) in [
        ("station", "guess", "a wrong password"),
        ("foreign", "operator-secret", "a certificate of another CA"),
        ("none", "operator-secret", "no client certificate"),
    ] {
        let refused = Station::connect(
            &endpoint,
            vehicle,
            "intruder",
            &pki.station(cert, "operator", password),
        );
        assert!(refused.is_err(), "{what} is refused");
    }
    let plain = Station::connect(
        &format!("tcp/localhost:{port}"),
        vehicle,
        "plain",
        &toml::Table::new(),
    );
    assert!(plain.is_err(), "plain TCP to the secure endpoint fails");
    drop((operator, viewer));
    flight.land().summary();
    let log = read_log(&dir);
    assert_eq!(
        log.commands.iter().map(|c| c.kind).collect::<Vec<_>>(),
        vec![command_kind::HOLD],
        "only the operator's command got through"
    );
    assert_clean(vehicle, &dir);
}

/// The README's certificate recipe, run exactly as written (bash, openssl): its server
/// certificate verifies against its CA under every name a station here or on the LAN dials, and
/// `launch/remote.toml` started beside it serves `skyloop monitor` and `skyloop cmd` with the
/// recipe's own station.toml over `quic/localhost` and `quic/127.0.0.1`, as the README says. A
/// station refused (another CA, a name the certificate lacks, a wrong password, a client
/// certificate of another CA, nothing listening) exits 4 and says which.
#[test]
fn the_readme_certificate_recipe_serves_stations_on_this_host() {
    let readme = std::fs::read_to_string(skyloop_tests::root().join("README.md")).unwrap();
    let after = readme
        .split("<!-- certificate recipe -->")
        .nth(1)
        .expect("the README marks its certificate recipe");
    let recipe = after
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a sh block after the marker");
    let (vehicle, port) = ("gwrecipe", free_port(DEFAULT_SCHEME));
    let here = std::env::temp_dir().join(format!("skyloop-recipe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&here);
    std::fs::create_dir_all(&here).unwrap();
    let made = std::process::Command::new("bash")
        .args(["-euo", "pipefail", "-c", recipe])
        .current_dir(&here)
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "the recipe failed: {}",
        String::from_utf8_lossy(&made.stderr)
    );
    let certs = here.join("certs");
    let openssl = |args: &[&str]| {
        let out = std::process::Command::new("openssl")
            .args(args)
            .current_dir(&certs)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "openssl {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let host = String::from_utf8(
        std::process::Command::new("hostname")
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    let lan = String::from_utf8(
        std::process::Command::new("hostname")
            .arg("-I")
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    let mut names = vec![
        "localhost".to_string(),
        "127.0.0.1".to_string(),
        host.trim().to_string(),
    ];
    names.extend(lan.split_whitespace().next().map(str::to_string));
    for name in &names {
        let flag = if name.parse::<std::net::IpAddr>().is_ok() {
            "-verify_ip"
        } else {
            "-verify_hostname"
        };
        let out = openssl(&["verify", "-CAfile", "ca.pem", flag, name, "server.pem"]);
        assert!(out.contains("server.pem: OK"), "{name}: {out}");
    }
    // remote.toml as it is, but for its port and length; its relative paths resolve in `here`.
    let remote = std::fs::read_to_string(skyloop_tests::root().join("launch/remote.toml"))
        .unwrap()
        .replace(
            &format!("{DEFAULT_SCHEME}/0.0.0.0:7448"),
            &format!("{DEFAULT_SCHEME}/0.0.0.0:{port}"),
        )
        .replace("duration_s = 600.0", "duration_s = 45.0");
    let flight = Flight::start_with(vehicle, Some(&remote), &[], |c| {
        c.current_dir(&here);
    });
    let dir = flight.dir.clone();
    flight.wait_line(0, &["gateway up"], Duration::from_secs(20));
    for at in ["localhost", "127.0.0.1"] {
        let endpoint = format!("{DEFAULT_SCHEME}/{at}:{port}");
        let station = |args: &[&str]| {
            let out = skyloop()
                .args(args)
                .args([
                    "--connect",
                    &endpoint,
                    "--vehicle",
                    vehicle,
                    "--zenoh",
                    "certs/station.toml",
                ])
                .current_dir(&here)
                .output()
                .unwrap();
            (
                out.status.code(),
                String::from_utf8_lossy(&out.stdout).into_owned(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            )
        };
        let (code, out, err) = station(&["monitor", "--snapshot", "2"]);
        assert_eq!(code, Some(0), "monitor over {endpoint}: {out}\n{err}");
        assert!(
            out.contains("position"),
            "monitor over {endpoint} saw no state: {out}"
        );
    }
    let cmd = |endpoint: &str, station: &str| {
        let out = skyloop()
            .args([
                "cmd",
                "--connect",
                endpoint,
                "--vehicle",
                vehicle,
                "--zenoh",
                station,
            ])
            .args(["mode", "hold"])
            .current_dir(&here)
            .output()
            .unwrap();
        (
            out.status.code(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
        )
    };
    let at = |host: &str| format!("{DEFAULT_SCHEME}/{host}:{port}");
    let (code, said) = cmd(&at("localhost"), "certs/station.toml");
    assert_eq!(code, Some(0), "the operator's command: {said}");

    // Refused stations are told why, and exit 4.
    openssl(&[
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "1",
        "-subj",
        "/CN=other CA",
        "-keyout",
        "other.key",
        "-out",
        "other.pem",
    ]);
    let station = std::fs::read_to_string(certs.join("station.toml")).unwrap();
    for (name, text) in [
        (
            "foreign.toml",
            station.replace("certs/ca.pem", "certs/other.pem"),
        ),
        ("wrong.toml", station.replace("change-me-too", "guess")),
        (
            "stranger.toml",
            station
                .replace("certs/station.pem", "certs/other.pem")
                .replace("certs/station.key", "certs/other.key"),
        ),
    ] {
        std::fs::write(certs.join(name), text).unwrap();
    }
    let closed = free_port(DEFAULT_SCHEME);
    for (endpoint, station, cause) in [
        (
            at("localhost"),
            "certs/foreign.toml",
            "untrusted certificate",
        ),
        // 127.0.0.2 is loopback too, but not a name the certificate holds.
        (at("127.0.0.2"), "certs/station.toml", "name mismatch"),
        (
            at("localhost"),
            "certs/wrong.toml",
            "authentication refused",
        ),
        (
            at("localhost"),
            "certs/stranger.toml",
            "certificate refused",
        ),
        (
            format!("{DEFAULT_SCHEME}/127.0.0.1:{closed}"),
            "certs/station.toml",
            "unreachable",
        ),
    ] {
        let (code, said) = cmd(&endpoint, station);
        assert_eq!(code, Some(4), "{endpoint} with {station}: {said}");
        assert!(
            said.contains(cause),
            "{endpoint} with {station} should say {cause:?}: {said}"
        );
    }
    flight.land().summary();
    let _ = std::fs::remove_dir_all(&here);
    assert_clean(vehicle, &dir);
}

/// Arrival times of the state telemetry at `station`.
fn state_arrivals(station: &Station, vehicle: &str) -> (zenoh::pubsub::Subscriber<()>, Arrivals) {
    let seen = Arrivals::default();
    let sink = seen.clone();
    let sub = station
        .session()
        .declare_subscriber(keys::telemetry_key(vehicle, "state"))
        .callback(move |_| sink.lock().unwrap().push(Instant::now()))
        .wait()
        .unwrap();
    (sub, seen)
}

type Arrivals = std::sync::Arc<std::sync::Mutex<Vec<Instant>>>;

/// A flood over launch/remote.toml's security set-up and transport: an operator sends 2,000
/// commands as fast as it can while a viewer reads the state. Every command is answered (accepted, rejected or rate-limited), only as many as the
/// operator's token bucket holds get through, the gateway is never restarted, and the viewer's
/// telemetry keeps its rate before, during and after.
#[test]
fn a_flood_of_commands_is_answered_and_telemetry_holds() {
    const QUERIES: usize = 2000;
    let (vehicle, port) = ("gwflood", free_port(DEFAULT_SCHEME));
    let pki = pki(vehicle);
    let scheme = DEFAULT_SCHEME;
    let endpoint = format!("{scheme}/localhost:{port}");
    let flight = Flight::start(vehicle, Some(&remote_toml(&pki, &endpoint, 14.0)), &[]);
    let dir = flight.dir.clone();
    let (mut operator, viewer) = operator_and_viewer(&endpoint, vehicle, &pki);
    let (_sub, seen) = state_arrivals(&viewer, vehicle);
    until_accepted(&mut operator, "mode", Mode::Hold);
    let health = viewer.subscribe("health").unwrap();
    // The bucket is full again after burst / rate (1 s by default).
    std::thread::sleep(Duration::from_secs(2));
    let start = Instant::now();
    let burst = operator.burst("mode", &Mode::Hold, QUERIES, 5000).unwrap();
    let end = Instant::now();
    let one = Duration::from_secs(1);
    let during_to = end.max(start + one);
    std::thread::sleep(during_to + one * 2 - Instant::now());
    let flood_s = (end - start).as_secs_f64();
    eprintln!("{scheme}: {burst:?} in {flood_s:.2} s");
    assert_eq!(
        burst.answered(),
        QUERIES,
        "every command answered over {scheme}: {burst:?}"
    );
    // The default bucket: 20 at once, 20/s after (one more for the token that refills while counting).
    let limits = skyloop_types::CommandLimits::default();
    let admitted = burst.accepted + burst.rejected;
    let most = limits.rate_limit_burst as f64 + limits.rate_limit_hz * flood_s + 1.0;
    assert!(
        admitted >= limits.rate_limit_burst as usize && admitted as f64 <= most,
        "{admitted} commands past the bucket in {flood_s:.2} s, expected {} to {most:.0}",
        limits.rate_limit_burst
    );
    assert_eq!(burst.rejected, 0, "holds pass every check: {burst:?}");
    // Telemetry at 50 Hz before, during (at least a second around the flood) and after.
    let rate = |from: Instant, to: Instant| {
        let n = seen
            .lock()
            .unwrap()
            .iter()
            .filter(|t| **t >= from && **t < to)
            .count();
        n as f64 / (to - from).as_secs_f64()
    };
    let windows = [
        ("before", start - Duration::from_secs(2), start),
        ("during", start, during_to),
        ("after", during_to + one, during_to + one * 2),
    ];
    let configured = skyloop_types::TelemetryRates::default().state;
    for (what, from, to) in windows {
        let hz = rate(from, to);
        // 10 %, plus one sample of counting in a window.
        let slack = 0.1 * configured + 1.0 / (to - from).as_secs_f64();
        assert!(
            (hz - configured).abs() <= slack,
            "{scheme}: telemetry {what} the flood at {hz:.1} Hz, configured {configured} Hz"
        );
    }
    let last: Health = collect::<Health>(&health, Instant::now() + Duration::from_secs(1))
        .pop()
        .expect("health telemetry");
    assert_eq!(
        last.link.commands_rate_limited, burst.rate_limited as u64,
        "the gateway counts what it refused at its door"
    );
    drop((operator, viewer));
    let landed = flight.land();
    landed.summary();
    assert_eq!(
        landed.count(0, &["restarted node=", "gateway"]),
        0,
        "the gateway was restarted:\n{}",
        landed.log()
    );
    let log = read_log(&dir);
    assert_eq!(
        log.commands.len(),
        burst.accepted + 1,
        "every accepted hold (and the first) reached shared memory"
    );
    assert_clean(vehicle, &dir);
}
