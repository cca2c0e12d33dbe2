use proptest::prelude::*;

use super::*;

const NOW: u64 = 1_800_000_000_000_000_000;

fn env<B>(seq: u64, body: B) -> Envelope<B> {
    Envelope {
        station: "gcs".into(),
        seq,
        issued_unix_ns: NOW - 1_000_000,
        ttl_ms: 1000,
        body,
    }
}

fn vehicle() -> (VehicleState, Reference) {
    let mut s = VehicleState {
        p: [1.0, -1.0, 2.0],
        q: [1.0, 0.0, 0.0, 0.0],
        ..Default::default()
    };
    s.header.flags = flags::VALID;
    let r = Reference {
        p: s.p,
        ..Default::default()
    };
    (s, r)
}

fn ctx<'a>(s: &'a VehicleState, r: &'a Reference, t: f64) -> Context<'a> {
    Context {
        state: Some(s),
        reference: Some(r),
        now_unix_ns: NOW,
        now_mono_s: t,
        station_alive: true,
    }
}

fn checker() -> Checker {
    Checker::new(&CommandLimits::default(), &MissionParams::default())
}

fn goto(seq: u64, p: [f64; 3]) -> Command {
    Command::Setpoint(env(seq, Setpoint::Position { p, yaw: 0.0 }))
}

fn reason(r: Result<GuidanceCommand, Rejection>) -> String {
    r.expect_err("must be rejected").to_string()
}

#[test]
fn a_valid_goto_becomes_a_guidance_command() {
    let (s, r) = vehicle();
    let out = checker()
        .check(&goto(1, [2.0, 0.0, 3.0]), &ctx(&s, &r, 0.0))
        .unwrap();
    assert_eq!(
        (out.kind, out.p, out.station_seq, out.header.source),
        (command_kind::GOTO, [2.0, 0.0, 3.0], 1, source::BRIDGE)
    );
}

#[test]
fn every_check_rejects_with_its_reason() {
    let (s, r) = vehicle();
    let c = ctx(&s, &r, 10.0);
    let mut k = checker();
    assert!(
        reason(k.check(&goto(1, [f64::NAN, 0.0, 3.0]), &c))
            .contains("`p[0]` is not a finite number")
    );
    assert!(
        reason(k.check(
            &Command::Setpoint(env(
                1,
                Setpoint::Position {
                    p: [1.0, 0.0, 3.0],
                    yaw: f64::INFINITY
                }
            )),
            &c
        ))
        .contains("`yaw`")
    );
    assert!(
        reason(k.check(&goto(1, [1.0, 0.0, 30.0]), &c))
            .contains("z = 30 m is outside the geofence [0, 8] m")
    );
    assert!(reason(k.check(&goto(1, [-20.0, 0.0, 3.0]), &c)).contains("x = -20 m is outside"));
    assert!(
        reason(k.check(&goto(1, [1.0, 0.0, 0.2]), &c))
            .contains("below the envelope's minimum 0.5 m")
    );
    assert!(reason(k.check(&goto(1, [10.0, 8.0, 7.0]), &c)).contains("exceeds the limit of 6 m"));
    let unknown = Command::Setpoint(env(
        1,
        Setpoint::Trajectory {
            name: "spiral".into(),
        },
    ));
    assert!(reason(k.check(&unknown, &c)).contains("unknown trajectory `spiral`"));
    // A circle of radius 2 m about a centre 1 m from the fence's edge leaves it.
    let mut near = Checker::new(
        &CommandLimits::default(),
        &MissionParams {
            center_m: [10.0, 0.0, 3.0],
            ..Default::default()
        },
    );
    let circle = Command::Setpoint(env(
        1,
        Setpoint::Trajectory {
            name: "circle".into(),
        },
    ));
    assert!(
        reason(near.check(&circle, &c))
            .contains("trajectory `circle` from here leaves the geofence")
    );
    checker().check(&circle, &c).unwrap();
    // Disarming in flight.
    assert!(
        reason(k.check(&Command::Arm(env(1, Arm { armed: false })), &c))
            .contains("not on the ground")
    );
    // Expiry: too old, from the future, ttl too long.
    let mut old = env(1, Mode::Mission);
    old.issued_unix_ns = NOW - 2_000_000_000;
    assert!(
        reason(k.check(&Command::Mode(old), &c))
            .contains("expired: issued 2000 ms ago with a ttl of 1000 ms")
    );
    let mut future = env(1, Mode::Mission);
    future.issued_unix_ns = NOW + 5_000_000_000;
    assert!(reason(k.check(&Command::Mode(future), &c)).contains("in the future"));
    let mut long = env(1, Mode::Mission);
    long.ttl_ms = 60_000;
    assert!(
        reason(k.check(&Command::Mode(long), &c))
            .contains("ttl of 60000 ms exceeds the limit of 10000 ms")
    );
    // Nothing was accepted so far: sequence 1 still works, then it must increase.
    k.check(&goto(1, [2.0, 0.0, 3.0]), &c).unwrap();
    assert!(
        reason(k.check(&goto(1, [2.0, 0.0, 3.0]), &ctx(&s, &r, 11.0)))
            .contains("sequence number 1 is not above 1")
    );
    // Rate: a second command 10 ms later is refused, a hold is not.
    assert!(reason(k.check(&goto(2, [2.0, 0.0, 3.0]), &ctx(&s, &r, 10.01))).contains("too soon"));
    k.check(&Command::Mode(env(3, Mode::Hold)), &ctx(&s, &r, 10.02))
        .unwrap();
    // Another station has a sequence of its own.
    let mut other = env(1, Mode::Resume);
    other.station = "gcs2".into();
    k.check(&Command::Mode(other), &ctx(&s, &r, 12.0)).unwrap();
}

#[test]
fn preconditions_on_the_vehicle_and_the_station() {
    let (mut s, mut r) = vehicle();
    let mut k = Checker::new(
        &CommandLimits {
            require_liveliness: true,
            ..Default::default()
        },
        &MissionParams::default(),
    );
    let mut c = ctx(&s, &r, 0.0);
    c.station_alive = false;
    assert!(reason(k.check(&goto(1, [2.0, 0.0, 3.0]), &c)).contains("no liveliness token"));
    let no_telemetry = Context {
        state: None,
        ..ctx(&s, &r, 0.0)
    };
    assert!(
        reason(k.check(&goto(1, [2.0, 0.0, 3.0]), &no_telemetry))
            .contains("no state and reference")
    );
    s.header.flags |= flags::ON_GROUND;
    let disarm = k
        .check(
            &Command::Arm(env(1, Arm { armed: false })),
            &ctx(&s, &r, 0.0),
        )
        .unwrap();
    assert_eq!((disarm.kind, disarm.armed), (command_kind::ARM, 0));
    r.header.flags |= flags::DISARMED;
    assert!(
        reason(k.check(&goto(2, [1.0, -1.0, 2.0]), &ctx(&s, &r, 1.0)))
            .contains("disarmed: arm it first")
    );
    k.check(
        &Command::Arm(env(3, Arm { armed: true })),
        &ctx(&s, &r, 2.0),
    )
    .unwrap();
}

#[test]
fn decoding_names_the_problem() {
    assert!(
        Command::decode("fly", b"{}")
            .unwrap_err()
            .to_string()
            .contains("unknown command `fly`")
    );
    let e = Command::decode("mode", &[7, 0]).unwrap_err().to_string();
    assert!(e.contains("format version 7 is not supported"), "{e}");
    let json = br#"{"station":"gcs","seq":4,"issued_unix_ns":1,"ttl_ms":100,"body":"land"}"#;
    assert_eq!(
        Command::decode("mode", json).unwrap(),
        Command::Mode(Envelope {
            station: "gcs".into(),
            seq: 4,
            issued_unix_ns: 1,
            ttl_ms: 100,
            body: Mode::Land
        })
    );
    let json = br#"{"station":"gcs","seq":4,"issued_unix_ns":1,"ttl_ms":100,"body":{"position":{"p":[1,2,3],"yaw":0}}}"#;
    assert!(matches!(
        Command::decode("setpoint", json).unwrap(),
        Command::Setpoint(_)
    ));
    let bin = wire::encode(&env(9, Arm { armed: true }));
    assert_eq!(
        Command::decode("arm", &bin).unwrap(),
        Command::Arm(env(9, Arm { armed: true }))
    );
}

/// Arbitrary bytes through decode and check: never a panic, always a reason.
fn assert_rejected(name: &str, bytes: &[u8]) {
    let (s, r) = vehicle();
    let outcome = Command::decode(name, bytes).and_then(|c| checker().check(&c, &ctx(&s, &r, 0.0)));
    match outcome {
        Err(e) => assert!(!e.to_string().is_empty()),
        Ok(cmd) => panic!("{bytes:?} was accepted as {cmd:?}"),
    }
}

proptest! {
    #[test]
    fn arbitrary_bytes_are_rejected_with_a_reason(name in prop::sample::select(COMMANDS.to_vec()), bytes in prop::collection::vec(any::<u8>(), 0..96)) {
        assert_rejected(name, &bytes);
    }

    #[test]
    fn arbitrary_bytes_after_a_valid_version_byte_are_rejected(name in prop::sample::select(COMMANDS.to_vec()), tail in prop::collection::vec(any::<u8>(), 0..96)) {
        let mut bytes = vec![wire::WIRE_VERSION];
        bytes.extend(tail);
        assert_rejected(name, &bytes);
    }

    #[test]
    fn arbitrary_json_text_is_rejected(name in prop::sample::select(COMMANDS.to_vec()), text in "\\{[ -~]{0,80}") {
        assert_rejected(name, text.as_bytes());
    }

    /// Well-formed goto commands with any numbers: accepted exactly when every check holds.
    #[test]
    fn any_goto_is_accepted_only_inside_the_limits(p in prop::array::uniform3(prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -50.0..50.0f64])) {
        let (s, r) = vehicle();
        let limits = CommandLimits::default();
        let ok = checker().check(&goto(1, p), &ctx(&s, &r, 0.0)).is_ok();
        let inside = (0..3).all(|i| p[i] >= limits.geofence_min_m[i] && p[i] <= limits.geofence_max_m[i])
            && p[2] >= limits.min_altitude_m
            && (vec3(p) - vec3(r.p)).norm() <= limits.max_step_m;
        prop_assert_eq!(ok, inside);
    }
}
