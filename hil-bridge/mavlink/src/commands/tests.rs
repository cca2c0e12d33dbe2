use super::*;
use crate::profile::{MODES, Switch};

const STATION: (u8, u8) = (255, 190);

fn decoder<'a>(
    home: &'a Home,
    reference: Option<&'a Reference>,
    version: &'a MavMessage,
) -> Decoder<'a> {
    Decoder {
        system_id: 1,
        component_id: 1,
        home,
        reference,
        version,
        takeoff_alt_m: 2.5,
        acceptance_radius_m: 0.3,
    }
}

fn version() -> MavMessage {
    telemetry::autopilot_version("0.1.0", 7)
}

fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// DO_SET_MODE as MAVSDK, QGroundControl and pymavlink send it: custom mode enabled.
fn set_mode(main: u8, sub: u8) -> MavMessage {
    long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, f32::from(main), f32::from(sub), 0.0, 0.0, 0.0, 0.0],
    )
}

/// SET_MODE: deprecated since 2015, but older stations and scripts still send it.
#[allow(deprecated)]
fn set_mode_message(main: u8, sub: u8) -> MavMessage {
    MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: profile::custom_mode(main, sub),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    })
}

fn on_the_ground() -> Reference {
    Reference {
        p: [0.0, 0.0, 0.05],
        ..Default::default()
    }
}

/// Every mode PX4 names, asked for by DO_SET_MODE and by SET_MODE, is flown as that mode
/// or refused with its reason; and every mode flown is reported under the very numbers it
/// was asked by: no number means one thing coming in and another going out.
#[test]
fn every_mode_of_the_profile_is_read_as_the_profile_announces_it() {
    let (home, r, v) = (Home::default(), on_the_ground(), version());
    let d = decoder(&home, Some(&r), &v);
    for m in &MODES {
        for msg in [set_mode(m.main, m.sub), set_mode_message(m.main, m.sub)] {
            let got = d.decode(&msg, STATION);
            match m.switch {
                Switch::To(Flight::Mission) => assert_eq!(
                    got,
                    Request::StartMission {
                        ack: MavCmd::MAV_CMD_DO_SET_MODE,
                        first: None
                    },
                    "{}",
                    m.name
                ),
                Switch::To(f) => {
                    let Request::Fly { flight, ack, .. } = &got else {
                        panic!("{}: {got:?}", m.name)
                    };
                    assert_eq!(*flight, Some(f), "{}", m.name);
                    assert_eq!(*ack, Some(MavCmd::MAV_CMD_DO_SET_MODE));
                }
                Switch::Unsupported(why) | Switch::Denied(why) => {
                    let want = if matches!(m.switch, Switch::Unsupported(_)) {
                        MavResult::MAV_RESULT_UNSUPPORTED
                    } else {
                        MavResult::MAV_RESULT_DENIED
                    };
                    let Request::Refuse {
                        result, why: said, ..
                    } = &got
                    else {
                        panic!("{}: {got:?}", m.name)
                    };
                    assert_eq!(*result, want, "{}", m.name);
                    assert!(said.contains(m.name) && said.contains(why), "{said}");
                }
            }
        }
        // What the heartbeat says in this mode: PX4, and these numbers.
        if let Some(f) = m.reports {
            let vehicle = telemetry::Vehicle {
                flight: f,
                ..telemetry::Vehicle::new(true)
            };
            let MavMessage::HEARTBEAT(h) = telemetry::heartbeat(&vehicle) else {
                unreachable!()
            };
            assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
            assert_eq!(profile::split(h.custom_mode), (m.main, m.sub), "{}", m.name);
        }
    }
    // The modes that were once misread: PX4's AUTO.LOITER (MAVSDK's hold) holds, and
    // ArduCopter's GUIDED (4 with sub-mode 0) is no PX4 mode.
    assert!(matches!(
        d.decode(&set_mode(4, 3), STATION),
        Request::Fly {
            command: Body::Mode(Mode::Hold),
            ..
        }
    ));
    assert!(matches!(
        d.decode(&set_mode(4, 0), STATION),
        Request::Refuse {
            result: MavResult::MAV_RESULT_UNSUPPORTED,
            ..
        }
    ));
    // A base mode alone (MAV_MODE_AUTO_ARMED, no custom mode) is not guessed at.
    assert!(matches!(
        d.decode(
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [220.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            STATION
        ),
        Request::Refuse {
            result: MavResult::MAV_RESULT_UNSUPPORTED,
            ..
        }
    ));
}

fn takeoff_z(req: &Request) -> (f64, Option<String>) {
    match req {
        Request::Fly {
            command: Body::Setpoint(Setpoint::Takeoff { z }),
            flight: Some(Flight::Takeoff),
            say,
            ..
        } => (*z, say.clone()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn takeoff_reads_its_altitude_as_px4_does() {
    let (home, r, v) = (Home::default(), on_the_ground(), version());
    let d = decoder(&home, Some(&r), &v);
    let nan = f32::NAN;
    let takeoff = |alt: f32, lat: f32, lon: f32| {
        long(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, nan, lat, lon, alt],
        )
    };
    // MAVSDK's takeoff(): no altitude, MIS_TAKEOFF_ALT above home.
    assert_eq!(
        takeoff_z(&d.decode(&takeoff(nan, nan, nan), STATION)),
        (2.5, None)
    );
    // An altitude above mean sea level, as PX4 reads param7.
    let amsl = (home.alt_m + 4.0) as f32;
    let (z, say) = takeoff_z(&d.decode(&takeoff(amsl, nan, nan), STATION));
    assert!((z - 4.0).abs() < 1e-4 && say.is_none(), "{z}");
    // MAVProxy's `takeoff 3` (param7 = 3, lat/lon 0): below home, raised to the minimum,
    // and said so.
    let (z, say) = takeoff_z(&d.decode(&takeoff(3.0, 0.0, 0.0), STATION));
    assert_eq!(z, 2.5);
    assert!(say.unwrap().contains("minimum takeoff altitude"));
    // AUTO.TAKEOFF is the same takeoff.
    assert_eq!(takeoff_z(&d.decode(&set_mode(4, 2), STATION)).0, 2.5);
    // Somewhere else: refused, never flown as a climb here.
    let (lat, lon, _) = telemetry::geodetic(&home, [5.0, 0.0, 0.0]);
    assert!(matches!(
        d.decode(&takeoff(nan, lat as f32, lon as f32), STATION),
        Request::Refuse {
            result: MavResult::MAV_RESULT_DENIED,
            ..
        }
    ));
    // In the air already higher: it keeps its height.
    let high = Reference {
        p: [0.0, 0.0, 5.0],
        ..Default::default()
    };
    let d = decoder(&home, Some(&high), &v);
    let (z, say) = takeoff_z(&d.decode(&takeoff(nan, nan, nan), STATION));
    assert_eq!(z, 5.0);
    assert!(say.unwrap().contains("Already higher"));
}

#[test]
fn px4_commands_become_the_zenoh_commands() {
    let (home, r, v) = (Home::default(), on_the_ground(), version());
    let d = decoder(&home, Some(&r), &v);
    let nan = f32::NAN;
    let cases = [
        (
            long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, nan, nan, nan, nan, nan],
            ),
            Body::Arm(Arm { armed: true }),
            None,
        ),
        (
            long(MavCmd::MAV_CMD_NAV_LAND, [nan; 7]),
            Body::Mode(Mode::Land),
            Some(Flight::Land),
        ),
        (
            long(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]),
            Body::Mode(Mode::Rtl),
            Some(Flight::Rtl),
        ),
        (
            long(MavCmd::MAV_CMD_DO_PAUSE_CONTINUE, [0.0; 7]),
            Body::Mode(Mode::Hold),
            Some(Flight::Hold),
        ),
    ];
    for (msg, body, want) in cases {
        match d.decode(&msg, STATION) {
            Request::Fly {
                command,
                ack,
                flight,
                ..
            } => {
                assert_eq!(command, body);
                assert_eq!(flight, want);
                assert!(ack.is_some());
            }
            other => panic!("{msg:?}: {other:?}"),
        }
    }
    assert_eq!(
        d.decode(
            &long(
                MavCmd::MAV_CMD_MISSION_START,
                [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            STATION
        ),
        Request::StartMission {
            ack: MavCmd::MAV_CMD_MISSION_START,
            first: Some(2)
        }
    );
    // Landing somewhere else is refused, not flown as a landing here.
    let (lat, lon, _) = telemetry::geodetic(&home, [5.0, 0.0, 0.0]);
    assert!(matches!(
        d.decode(
            &long(
                MavCmd::MAV_CMD_NAV_LAND,
                [nan, nan, nan, nan, lat as f32, lon as f32, nan]
            ),
            STATION
        ),
        Request::Refuse { .. }
    ));
}

#[test]
fn a_go_to_in_ned_is_flown_in_enu() {
    let home = Home::default();
    let r = Reference {
        yaw: 0.3,
        ..Default::default()
    };
    let v = version();
    let d = decoder(&home, Some(&r), &v);
    let target = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: 4.0,
        y: 3.0,
        z: -2.0,
        type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    });
    assert_eq!(
        d.decode(&target, STATION),
        Request::Fly {
            command: Body::Setpoint(Setpoint::Position {
                p: [3.0, 4.0, 2.0],
                yaw: 0.3
            }),
            ack: None,
            flight: Some(Flight::Offboard),
            say: None,
        }
    );
}

#[allow(deprecated)]
#[test]
fn a_reposition_or_a_global_target_on_the_map_is_a_go_to_in_the_world_frame() {
    let home = Home::default();
    let r = Reference::default();
    let v = version();
    let d = decoder(&home, Some(&r), &v);
    let (lat, lon, alt) = telemetry::geodetic(&home, [10.0, -5.0, 3.0]);
    let near = |p: [f64; 3], tol: f64| {
        assert!(
            (p[0] - 10.0).abs() < tol && (p[1] + 5.0).abs() < tol && (p[2] - 3.0).abs() < 0.05,
            "{p:?}"
        )
    };
    let msg = long(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 1.0, 0.0, f32::NAN, lat as f32, lon as f32, alt as f32],
    );
    let Request::Fly {
        command: Body::Setpoint(Setpoint::Position { p, .. }),
        flight: Some(Flight::Hold),
        ..
    } = d.decode(&msg, STATION)
    else {
        panic!("a go-to")
    };
    // COMMAND_LONG carries lat/lon as f32: about a metre of resolution at this latitude.
    near(p, 1.0);
    // MAVSDK's goto_location: COMMAND_INT, degrees × 1e7, AMSL.
    let msg = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: -1.0,
        param4: f32::NAN,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: alt as f32,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_INT,
        ..Default::default()
    });
    let Request::Fly {
        command: Body::Setpoint(Setpoint::Position { p, .. }),
        ..
    } = d.decode(&msg, STATION)
    else {
        panic!("a go-to")
    };
    near(p, 0.02);
    // SET_POSITION_TARGET_GLOBAL_INT above home: OFFBOARD.
    let msg = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        lat_int: (lat * 1e7).round() as i32,
        lon_int: (lon * 1e7).round() as i32,
        alt: 3.0,
        type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    });
    let Request::Fly {
        command: Body::Setpoint(Setpoint::Position { p, .. }),
        flight: Some(Flight::Offboard),
        ..
    } = d.decode(&msg, STATION)
    else {
        panic!("a go-to")
    };
    near(p, 0.02);
}

#[test]
fn other_systems_unknown_commands_and_ftp_are_refused() {
    let home = Home::default();
    let v = version();
    let d = decoder(&home, None, &v);
    let MavMessage::COMMAND_LONG(mut c) = long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]) else {
        unreachable!()
    };
    c.target_system = 2;
    assert_eq!(
        d.decode(&MavMessage::COMMAND_LONG(c), STATION),
        Request::NotForUs
    );
    assert!(matches!(
        d.decode(
            &long(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [1.0; 7]),
            STATION
        ),
        Request::Refuse {
            result: MavResult::MAV_RESULT_UNSUPPORTED,
            ..
        }
    ));
    assert!(matches!(
        d.decode(
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.5; 7]),
            STATION
        ),
        Request::Refuse {
            result: MavResult::MAV_RESULT_DENIED,
            ..
        }
    ));
    // MAVLink-FTP: a NAK to the request's sender, one past its sequence number.
    let mut payload = [0u8; 251];
    payload[..2].copy_from_slice(&41u16.to_le_bytes());
    payload[FTP_OPCODE] = 4; // OpenFileRO
    let ftp = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: 1,
        target_component: 1,
        payload,
    });
    let Request::Answer { ack: None, send } = d.decode(&ftp, STATION) else {
        panic!()
    };
    let [MavMessage::FILE_TRANSFER_PROTOCOL(nak)] = &send[..] else {
        panic!()
    };
    assert_eq!((nak.target_system, nak.target_component), STATION);
    assert_eq!(u16::from_le_bytes([nak.payload[0], nak.payload[1]]), 42);
    assert_eq!(nak.payload[FTP_OPCODE], FTP_NAK);
    assert_eq!(nak.payload[FTP_REQ_OPCODE], 4);
    assert_eq!(nak.payload[FTP_DATA], FTP_ERR_UNKNOWN_COMMAND);
}
