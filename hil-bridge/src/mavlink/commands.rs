//! What a ground station asks of the endpoint, decoded. Pure: a MAVLink message in, and out
//! either a skyloop command (the very [`Command`] a Zenoh station sends, for the same
//! [`Checker`](crate::gateway::command::Checker)) or a request the endpoint answers itself.

use mavlink::dialects::common::*;
use skyloop_types::{Home, Reference, command_kind};

use super::{frames, telemetry};
use crate::gateway::command::{Arm, Command, Envelope, Mode, Setpoint};

/// What one inbound message asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// A command for the checker; `ack` names the MAVLink command to acknowledge (none for
    /// SET_POSITION_TARGET_LOCAL_NED, which MAVLink does not acknowledge).
    Fly { command: Body, ack: Option<MavCmd> },
    /// A command that cannot be flown, with why (answered COMMAND_ACK with `result`).
    Refuse {
        ack: Option<MavCmd>,
        result: MavResult,
        why: String,
    },
    /// Answer with these messages, then (if set) acknowledge the command as accepted.
    Answer {
        ack: Option<MavCmd>,
        send: Vec<MavMessage>,
    },
    /// Stream a message group at a new rate (SET_MESSAGE_INTERVAL): `rate_hz` 0 stops it,
    /// `None` restores the configured rate.
    Interval { group: Group, rate_hz: Option<f64> },
    /// A ground station's heartbeat (it is alive).
    StationHeartbeat,
    /// A request addressed to another system or component: not obeyed, counted.
    NotForUs,
    /// Nothing to do (telemetry of another system, messages this endpoint does not serve).
    Ignore,
}

/// A command's content before its envelope: the endpoint numbers and dates it.
#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    Setpoint(Setpoint),
    Mode(Mode),
    Arm(Arm),
}

impl Body {
    /// In the envelope a Zenoh station would send: from `station`, numbered `seq`.
    pub fn into_command(
        self,
        station: &str,
        seq: u64,
        issued_unix_ns: u64,
        ttl_ms: u32,
    ) -> Command {
        fn env<B>(body: B, station: &str, seq: u64, issued: u64, ttl_ms: u32) -> Envelope<B> {
            Envelope {
                station: station.to_string(),
                seq,
                issued_unix_ns: issued,
                ttl_ms,
                body,
            }
        }
        match self {
            Body::Setpoint(b) => Command::Setpoint(env(b, station, seq, issued_unix_ns, ttl_ms)),
            Body::Mode(b) => Command::Mode(env(b, station, seq, issued_unix_ns, ttl_ms)),
            Body::Arm(b) => Command::Arm(env(b, station, seq, issued_unix_ns, ttl_ms)),
        }
    }
}

/// The telemetry groups whose rate a station may set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    Status,
    Attitude,
    Position,
    Home,
}

impl Group {
    /// The group a message id streams in.
    fn of(message_id: u32) -> Option<Self> {
        Some(match message_id {
            1 | 245 => Self::Status,   // SYS_STATUS, EXTENDED_SYS_STATE
            30 | 31 => Self::Attitude, // ATTITUDE, ATTITUDE_QUATERNION
            32 | 33 => Self::Position, // LOCAL_POSITION_NED, GLOBAL_POSITION_INT
            242 => Self::Home,         // HOME_POSITION
            _ => return None,
        })
    }
}

/// What decoding needs to know: who the endpoint is, where home is, the vehicle's reference
/// (a go-to keeps its heading unless one is given; a takeoff climbs where it stands).
#[derive(Debug, Clone, Copy)]
pub struct Decoder<'a> {
    pub system_id: u8,
    pub component_id: u8,
    pub home: &'a Home,
    pub reference: Option<&'a Reference>,
    pub version: &'a str,
    /// The read-only parameters the endpoint lists.
    pub params: &'a [(&'a str, f32)],
}

/// The system and component a message that asks something is addressed to.
fn target(msg: &MavMessage) -> Option<(u8, u8)> {
    Some(match msg {
        MavMessage::COMMAND_LONG(m) => (m.target_system, m.target_component),
        MavMessage::COMMAND_INT(m) => (m.target_system, m.target_component),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_REQUEST_READ(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_SET(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_COUNT(m) => (m.target_system, m.target_component),
        _ => return None,
    })
}

/// Mode numbers of MAV_CMD_DO_SET_MODE's custom mode: skyloop's command kinds, the values the
/// heartbeat reports.
fn mode_of(custom: u32) -> Option<Mode> {
    Some(match custom {
        command_kind::HOLD => Mode::Hold,
        command_kind::LAND => Mode::Land,
        command_kind::MISSION => Mode::Mission,
        command_kind::RESUME => Mode::Resume,
        _ => return None,
    })
}

impl Decoder<'_> {
    fn for_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.system_id)
            && (component == 0 || component == self.component_id)
    }

    pub fn decode(&self, msg: &MavMessage) -> Request {
        if let Some((system, component)) = target(msg)
            && !self.for_us(system, component)
        {
            return Request::NotForUs;
        }
        match msg {
            MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_GCS => {
                Request::StationHeartbeat
            }
            MavMessage::COMMAND_LONG(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(c.command, p.map(f64::from), None)
            }
            MavMessage::COMMAND_INT(c) => {
                let p = [
                    c.param1,
                    c.param2,
                    c.param3,
                    c.param4,
                    f32::NAN,
                    f32::NAN,
                    c.z,
                ];
                let latlon = (f64::from(c.x) * 1e-7, f64::from(c.y) * 1e-7);
                self.command(c.command, p.map(f64::from), Some(latlon))
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => self.position_target(t),
            MavMessage::PARAM_REQUEST_LIST(_) => Request::Answer {
                ack: None,
                send: (0..self.params.len()).map(|i| self.param(i)).collect(),
            },
            MavMessage::PARAM_REQUEST_READ(r) => {
                let by_name = r
                    .param_id
                    .to_str()
                    .ok()
                    .and_then(|name| self.params.iter().position(|(n, _)| *n == name));
                let index = usize::try_from(r.param_index).ok().or(by_name);
                match index.filter(|&i| i < self.params.len()) {
                    Some(i) => Request::Answer {
                        ack: None,
                        send: vec![self.param(i)],
                    },
                    None => Request::Ignore,
                }
            }
            MavMessage::PARAM_SET(s) => {
                let name = s.param_id.to_str().unwrap_or("?").to_string();
                let mut send: Vec<MavMessage> = self
                    .params
                    .iter()
                    .position(|(n, _)| *n == name)
                    .map(|i| self.param(i))
                    .into_iter()
                    .collect();
                send.extend(telemetry::status_texts(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("{name} is read-only: set it in the launch file"),
                ));
                Request::Answer { ack: None, send }
            }
            MavMessage::MISSION_REQUEST_LIST(_) => {
                // The mission is the launch file's trajectory, not a list of items.
                Request::Answer {
                    ack: None,
                    send: vec![MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                        count: 0,
                        target_system: 0,
                        target_component: 0,
                    })],
                }
            }
            MavMessage::MISSION_COUNT(_) => {
                let mut send = vec![MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                    target_system: 0,
                    target_component: 0,
                    mavtype: MavMissionResult::MAV_MISSION_UNSUPPORTED,
                })];
                send.extend(telemetry::status_texts(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "mission upload refused: fly a trajectory (MISSION_START) or go-to",
                ));
                Request::Answer { ack: None, send }
            }
            _ => Request::Ignore,
        }
    }

    fn param(&self, i: usize) -> MavMessage {
        let (name, value) = self.params[i];
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value,
            param_count: self.params.len() as u16,
            param_index: i as u16,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    /// A COMMAND_LONG or COMMAND_INT; `latlon` is COMMAND_INT's x and y as degrees.
    fn command(&self, cmd: MavCmd, p: [f64; 7], latlon: Option<(f64, f64)>) -> Request {
        let ack = Some(cmd);
        let fly = |body| Request::Fly { command: body, ack };
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => match p[0] {
                1.0 => fly(Body::Arm(Arm { armed: true })),
                0.0 => fly(Body::Arm(Arm { armed: false })),
                x => self.refuse(cmd, format!("param1 = {x}: 1 arms, 0 disarms")),
            },
            MavCmd::MAV_CMD_NAV_LAND => fly(Body::Mode(Mode::Land)),
            MavCmd::MAV_CMD_NAV_LOITER_UNLIM => fly(Body::Mode(Mode::Hold)),
            MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => match p[0] {
                0.0 => fly(Body::Mode(Mode::Hold)),
                1.0 => fly(Body::Mode(Mode::Resume)),
                x => self.refuse(cmd, format!("param1 = {x}: 0 pauses, 1 continues")),
            },
            MavCmd::MAV_CMD_MISSION_START => fly(Body::Mode(Mode::Mission)),
            MavCmd::MAV_CMD_DO_SET_MODE => match mode_of(p[1] as u32) {
                Some(mode) if p[1].fract() == 0.0 => fly(Body::Mode(mode)),
                _ => self.refuse(
                    cmd,
                    format!(
                        "custom mode {}: hold {}, land {}, mission {}, resume {}",
                        p[1],
                        command_kind::HOLD,
                        command_kind::LAND,
                        command_kind::MISSION,
                        command_kind::RESUME
                    ),
                ),
            },
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                let Some(r) = self.reference else {
                    return self.refuse(cmd, "no reference from the vehicle yet".into());
                };
                // param7: the altitude above mean sea level; NaN climbs to where the reference is.
                let z = if p[6].is_nan() {
                    r.p[2]
                } else {
                    p[6] - self.home.alt_m
                };
                fly(Body::Setpoint(Setpoint::Position {
                    p: [r.p[0], r.p[1], z],
                    yaw: r.yaw,
                }))
            }
            MavCmd::MAV_CMD_DO_REPOSITION => {
                let Some(r) = self.reference else {
                    return self.refuse(cmd, "no reference from the vehicle yet".into());
                };
                let (lat, lon) = latlon.unwrap_or((p[4], p[5]));
                // NaN keeps the reference's (MAVLink's "unchanged").
                let here = telemetry::geodetic(self.home, r.p);
                let (lat, lon) = (
                    if lat.is_nan() { here.0 } else { lat },
                    if lon.is_nan() { here.1 } else { lon },
                );
                let alt = if p[6].is_nan() { here.2 } else { p[6] };
                let yaw = if p[3].is_nan() {
                    r.yaw
                } else {
                    frames::yaw(p[3])
                };
                fly(Body::Setpoint(Setpoint::Position {
                    p: telemetry::local(self.home, lat, lon, alt),
                    yaw,
                }))
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match p[0] as u32 {
                148 => self.answer(
                    cmd,
                    telemetry::autopilot_version(self.system_id, self.version),
                ),
                242 => self.answer(cmd, telemetry::home_position(self.home)),
                id => Request::Refuse {
                    ack,
                    result: MavResult::MAV_RESULT_UNSUPPORTED,
                    why: format!("message {id} is not served on request"),
                },
            },
            // Superseded by REQUEST_MESSAGE, but still what many stations send first.
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => self.answer(
                cmd,
                telemetry::autopilot_version(self.system_id, self.version),
            ),
            #[allow(deprecated)]
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                self.answer(cmd, telemetry::home_position(self.home))
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let Some(group) = Group::of(p[0] as u32) else {
                    return Request::Refuse {
                        ack,
                        result: MavResult::MAV_RESULT_UNSUPPORTED,
                        why: format!("message {} is not streamed", p[0]),
                    };
                };
                let rate_hz = match p[1] {
                    -1.0 => Some(0.0),
                    0.0 => None,
                    x if x > 0.0 => Some(1e6 / x),
                    x => return self.refuse(cmd, format!("interval {x} us")),
                };
                Request::Interval { group, rate_hz }
            }
            other => Request::Refuse {
                ack,
                result: MavResult::MAV_RESULT_UNSUPPORTED,
                why: format!("{other:?} is not supported"),
            },
        }
    }

    fn answer(&self, cmd: MavCmd, msg: MavMessage) -> Request {
        Request::Answer {
            ack: Some(cmd),
            send: vec![msg],
        }
    }

    fn refuse(&self, cmd: MavCmd, why: String) -> Request {
        Request::Refuse {
            ack: Some(cmd),
            result: MavResult::MAV_RESULT_DENIED,
            why,
        }
    }

    /// SET_POSITION_TARGET_LOCAL_NED: a go-to in the local NED frame (position, optionally
    /// heading; velocity and acceleration targets are not flown).
    fn position_target(&self, t: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> Request {
        let refuse = |why: String| Request::Refuse {
            ack: None,
            result: MavResult::MAV_RESULT_DENIED,
            why,
        };
        if t.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
            return refuse(format!(
                "position target in {:?}: only MAV_FRAME_LOCAL_NED",
                t.coordinate_frame
            ));
        }
        let position = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        if t.type_mask.intersects(position) {
            return refuse("position target without a position: only positions are flown".into());
        }
        let yaw = if t
            .type_mask
            .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE)
        {
            match self.reference {
                Some(r) => r.yaw,
                None => return refuse("no reference from the vehicle yet".into()),
            }
        } else {
            frames::yaw(f64::from(t.yaw))
        };
        let ned = [f64::from(t.x), f64::from(t.y), f64::from(t.z)];
        Request::Fly {
            command: Body::Setpoint(Setpoint::Position {
                p: frames::world(ned),
                yaw,
            }),
            ack: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARAMS: [(&str, f32); 1] = [("SYSID_THISMAV", 1.0)];

    fn decoder<'a>(home: &'a Home, reference: Option<&'a Reference>) -> Decoder<'a> {
        Decoder {
            system_id: 1,
            component_id: 1,
            home,
            reference,
            version: "0.1.0",
            params: &PARAMS,
        }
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

    #[test]
    fn arm_land_and_modes_become_the_zenoh_commands() {
        let home = Home::default();
        let d = decoder(&home, None);
        let nan = f32::NAN;
        let cases = [
            (
                long(
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    [1.0, 0.0, nan, nan, nan, nan, nan],
                ),
                Body::Arm(Arm { armed: true }),
            ),
            (
                long(MavCmd::MAV_CMD_NAV_LAND, [nan; 7]),
                Body::Mode(Mode::Land),
            ),
            (
                long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]),
                Body::Mode(Mode::Mission),
            ),
            (
                long(
                    MavCmd::MAV_CMD_DO_SET_MODE,
                    [1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                ),
                Body::Mode(Mode::Hold),
            ),
        ];
        for (msg, body) in cases {
            match d.decode(&msg) {
                Request::Fly { command, ack } => {
                    assert_eq!(command, body);
                    assert!(ack.is_some());
                }
                other => panic!("{msg:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_go_to_in_ned_is_flown_in_enu() {
        let home = Home::default();
        let r = Reference {
            yaw: 0.3,
            ..Default::default()
        };
        let d = decoder(&home, Some(&r));
        let target =
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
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
            d.decode(&target),
            Request::Fly {
                command: Body::Setpoint(Setpoint::Position {
                    p: [3.0, 4.0, 2.0],
                    yaw: 0.3
                }),
                ack: None
            }
        );
    }

    #[test]
    fn a_reposition_on_the_map_is_a_go_to_in_the_world_frame() {
        let home = Home::default();
        let r = Reference::default();
        let d = decoder(&home, Some(&r));
        let (lat, lon, alt) = telemetry::geodetic(&home, [10.0, -5.0, 3.0]);
        let msg = long(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 0.0, 0.0, f32::NAN, lat as f32, lon as f32, alt as f32],
        );
        let Request::Fly {
            command: Body::Setpoint(Setpoint::Position { p, .. }),
            ..
        } = d.decode(&msg)
        else {
            panic!("a go-to")
        };
        // COMMAND_LONG carries lat/lon as f32: about a metre of resolution at this latitude.
        assert!(
            (p[0] - 10.0).abs() < 1.0 && (p[1] + 5.0).abs() < 1.0,
            "{p:?}"
        );
        assert!((p[2] - 3.0).abs() < 0.05, "{p:?}");
    }

    #[test]
    fn other_systems_and_unknown_commands_are_not_obeyed() {
        let home = Home::default();
        let d = decoder(&home, None);
        let MavMessage::COMMAND_LONG(mut c) = long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]) else {
            unreachable!()
        };
        c.target_system = 2;
        assert_eq!(d.decode(&MavMessage::COMMAND_LONG(c)), Request::NotForUs);
        assert!(matches!(
            d.decode(&long(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [1.0; 7])),
            Request::Refuse {
                result: MavResult::MAV_RESULT_UNSUPPORTED,
                ..
            }
        ));
        assert!(matches!(
            d.decode(&long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.5; 7])),
            Request::Refuse {
                result: MavResult::MAV_RESULT_DENIED,
                ..
            }
        ));
    }
}
