//! What a ground station asks of the endpoint, decoded. Pure: a MAVLink message in, and out
//! either a skyloop command (the very [`Command`] a Zenoh station sends, for the same
//! [`Checker`](skyloop_bridge::command::Checker)) or a request the endpoint answers itself.

mod targets;

use mavlink::dialects::common::*;
use skyloop_types::{Home, Reference};

use crate::profile::{self, Flight};
use crate::{frames, telemetry};
use skyloop_bridge::command::{Arm, Command, Envelope, Mode, Setpoint};

/// What one inbound message asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// A command for the checker; `ack` names the MAVLink command to acknowledge (none for
    /// SET_POSITION_TARGET_*, which MAVLink does not acknowledge). Once accepted the vehicle
    /// flies `flight` (what the heartbeat reports; `None`: as before, for an arm or disarm),
    /// and `say` (if any) is told the station, as PX4 tells it (a takeoff altitude raised to
    /// the minimum).
    Fly {
        command: Body,
        ack: Option<MavCmd>,
        flight: Option<Flight>,
        say: Option<String>,
    },
    /// Fly AUTO.MISSION: the uploaded mission from item `first` (`None`: the current one) or,
    /// with none uploaded, the launch file's trajectory.
    StartMission { ack: MavCmd, first: Option<u16> },
    /// Make item `seq` the current one (and fly it, in AUTO.MISSION).
    SetCurrent { ack: Option<MavCmd>, seq: u16 },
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
    /// The parameter protocol (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET), for
    /// [`crate::params`].
    Param(Box<MavMessage>),
    /// The mission protocol, for [`crate::mission`].
    Mission(Box<MavMessage>),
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
            1 | 245 | 42 => Self::Status, // SYS_STATUS, EXTENDED_SYS_STATE, MISSION_CURRENT
            30 | 31 => Self::Attitude,    // ATTITUDE, ATTITUDE_QUATERNION
            32 | 33 => Self::Position,    // LOCAL_POSITION_NED, GLOBAL_POSITION_INT
            242 => Self::Home,            // HOME_POSITION
            _ => return None,
        })
    }
}

/// What decoding needs to know: who the endpoint is, where home is, the vehicle's reference
/// (a go-to keeps its heading unless one is given; a takeoff climbs where it stands), and the
/// parameters commands are read with.
#[derive(Debug, Clone, Copy)]
pub struct Decoder<'a> {
    pub system_id: u8,
    pub component_id: u8,
    pub home: &'a Home,
    pub reference: Option<&'a Reference>,
    /// AUTOPILOT_VERSION, as asked for.
    pub version: &'a MavMessage,
    /// `MIS_TAKEOFF_ALT`, m above home.
    pub takeoff_alt_m: f64,
    /// `NAV_ACC_RAD`, m: a position given to a takeoff or a landing counts as "here" within it.
    pub acceptance_radius_m: f64,
}

/// The system and component a message that asks something is addressed to.
#[allow(deprecated)]
fn target(msg: &MavMessage) -> Option<(u8, u8)> {
    Some(match msg {
        MavMessage::COMMAND_LONG(m) => (m.target_system, m.target_component),
        MavMessage::COMMAND_INT(m) => (m.target_system, m.target_component),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => (m.target_system, m.target_component),
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) => (m.target_system, m.target_component),
        // SET_MODE names a system only.
        MavMessage::SET_MODE(m) => (m.target_system, 0),
        MavMessage::PARAM_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_REQUEST_READ(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_SET(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_COUNT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ITEM_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ITEM(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_CLEAR_ALL(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_SET_CURRENT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ACK(m) => (m.target_system, m.target_component),
        MavMessage::FILE_TRANSFER_PROTOCOL(m) => (m.target_system, m.target_component),
        _ => return None,
    })
}

/// Where a command points, in the global frame: latitude and longitude (deg) and altitude
/// above mean sea level (m), each `None` when the command leaves it unset.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Where {
    pub lat: Option<f64>,
    pub lon: Option<f64>,
    pub amsl: Option<f64>,
}

/// MAVLink-FTP's opcode of a NAK, and its error "unknown command": this endpoint has no file
/// system, so every request gets it, and a station falls back at once (MAVProxy and
/// QGroundControl to the parameter protocol).
const FTP_NAK: u8 = 129;
const FTP_ERR_UNKNOWN_COMMAND: u8 = 7;
/// Offsets in FILE_TRANSFER_PROTOCOL's payload (MAVLink-FTP's header).
const FTP_SEQ: usize = 0;
const FTP_SESSION: usize = 2;
const FTP_OPCODE: usize = 3;
const FTP_SIZE: usize = 4;
const FTP_REQ_OPCODE: usize = 5;
const FTP_DATA: usize = 12;

/// The NAK for a MAVLink-FTP request from `from`: the request's sequence number plus one,
/// its session and opcode, and "unknown command".
pub fn ftp_nak(request: &FILE_TRANSFER_PROTOCOL_DATA, from: (u8, u8)) -> MavMessage {
    let q = &request.payload;
    let seq = u16::from_le_bytes([q[FTP_SEQ], q[FTP_SEQ + 1]]).wrapping_add(1);
    let mut payload = [0u8; 251];
    payload[FTP_SEQ..FTP_SEQ + 2].copy_from_slice(&seq.to_le_bytes());
    payload[FTP_SESSION] = q[FTP_SESSION];
    payload[FTP_OPCODE] = FTP_NAK;
    payload[FTP_SIZE] = 1;
    payload[FTP_REQ_OPCODE] = q[FTP_OPCODE];
    payload[FTP_DATA] = FTP_ERR_UNKNOWN_COMMAND;
    MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: from.0,
        target_component: from.1,
        payload,
    })
}

/// An integer-valued parameter in a u8's range, or `None`.
fn small_int(v: f64) -> Option<u8> {
    (v.fract() == 0.0 && (0.0..=255.0).contains(&v)).then_some(v as u8)
}

impl Decoder<'_> {
    fn for_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.system_id)
            && (component == 0 || component == self.component_id)
    }

    /// `msg`, from the station `from` (its system and component).
    #[allow(deprecated)]
    pub fn decode(&self, msg: &MavMessage, from: (u8, u8)) -> Request {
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
                ]
                .map(f64::from);
                // COMMAND_LONG's positions are MAV_FRAME_GLOBAL: degrees and AMSL; NaN, or 0, 0
                // (MAVProxy's `takeoff`), is no position, as in COMMAND_INT.
                let placed = p[4].is_finite() && p[5].is_finite() && (p[4], p[5]) != (0.0, 0.0);
                let at = Ok(Where {
                    lat: placed.then_some(p[4]),
                    lon: placed.then_some(p[5]),
                    amsl: p[6].is_finite().then_some(p[6]),
                });
                self.command(c.command, p, at)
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
                ]
                .map(f64::from);
                let at = self.global(c.frame, c.x, c.y, c.z);
                self.command(c.command, p, at)
            }
            MavMessage::SET_MODE(m) => {
                let ack = Some(MavCmd::MAV_CMD_DO_SET_MODE);
                if !m
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    return self.unsupported(
                        ack,
                        "a base mode without a custom mode: send one of PX4's custom modes".into(),
                    );
                }
                let (main, sub) = profile::split(m.custom_mode);
                self.switch(MavCmd::MAV_CMD_DO_SET_MODE, main, sub)
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => self.position_target(t),
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => self.global_target(t),
            MavMessage::PARAM_REQUEST_LIST(_)
            | MavMessage::PARAM_REQUEST_READ(_)
            | MavMessage::PARAM_SET(_) => Request::Param(Box::new(msg.clone())),
            MavMessage::MISSION_SET_CURRENT(m) => Request::SetCurrent {
                ack: None,
                seq: m.seq,
            },
            MavMessage::MISSION_REQUEST_LIST(_)
            | MavMessage::MISSION_COUNT(_)
            | MavMessage::MISSION_ITEM_INT(_)
            | MavMessage::MISSION_ITEM(_)
            | MavMessage::MISSION_REQUEST_INT(_)
            | MavMessage::MISSION_REQUEST(_)
            | MavMessage::MISSION_CLEAR_ALL(_) => Request::Mission(Box::new(msg.clone())),
            MavMessage::FILE_TRANSFER_PROTOCOL(f) => Request::Answer {
                ack: None,
                send: vec![ftp_nak(f, from)],
            },
            _ => Request::Ignore,
        }
    }

    /// COMMAND_INT's position in `frame`.
    #[allow(deprecated)]
    fn global(&self, frame: MavFrame, x: i32, y: i32, z: f32) -> Result<Where, String> {
        // INT32_MAX is COMMAND_INT's "unset"; 0, 0 is no position either (what stations send
        // when they mean none).
        let unset = x == i32::MAX || y == i32::MAX || (x == 0 && y == 0);
        let (lat, lon) = if unset {
            (None, None)
        } else {
            (Some(f64::from(x) * 1e-7), Some(f64::from(y) * 1e-7))
        };
        let z = f64::from(z);
        let amsl = match frame {
            MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => z,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => z + self.home.alt_m,
            other => {
                return Err(format!(
                    "frame {other:?}: only global frames (AMSL or above home)"
                ));
            }
        };
        Ok(Where {
            lat,
            lon,
            amsl: amsl.is_finite().then_some(amsl),
        })
    }

    /// A COMMAND_LONG or COMMAND_INT; `at` is where it points (or why that cannot be read).
    fn command(&self, cmd: MavCmd, p: [f64; 7], at: Result<Where, String>) -> Request {
        let ack = Some(cmd);
        let fly = |body, flight| Request::Fly {
            command: body,
            ack,
            flight,
            say: None,
        };
        // Only the commands that point somewhere read `at`.
        let at = || at.clone().map_err(|why| self.refuse(cmd, why));
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => match p[0] {
                1.0 => fly(Body::Arm(Arm { armed: true }), None),
                0.0 => fly(Body::Arm(Arm { armed: false }), None),
                x => self.refuse(cmd, format!("param1 = {x}: 1 arms, 0 disarms")),
            },
            MavCmd::MAV_CMD_NAV_TAKEOFF => match at() {
                Ok(w) => self.takeoff(cmd, w),
                Err(r) => r,
            },
            MavCmd::MAV_CMD_NAV_LAND => match at().and_then(|w| self.here(cmd, w, "lands")) {
                Ok(()) => fly(Body::Mode(Mode::Land), Some(Flight::Land)),
                Err(r) => r,
            },
            MavCmd::MAV_CMD_NAV_LOITER_UNLIM => {
                match at().and_then(|w| self.here(cmd, w, "loiters")) {
                    Ok(()) => fly(Body::Mode(Mode::Hold), Some(Flight::Hold)),
                    Err(r) => r,
                }
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => fly(Body::Mode(Mode::Rtl), Some(Flight::Rtl)),
            MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => match p[0] {
                0.0 => fly(Body::Mode(Mode::Hold), Some(Flight::Hold)),
                // PX4: continue the mission from its current item.
                1.0 => Request::StartMission {
                    ack: cmd,
                    first: None,
                },
                x => self.refuse(cmd, format!("param1 = {x}: 0 pauses, 1 continues")),
            },
            MavCmd::MAV_CMD_MISSION_START => Request::StartMission {
                ack: cmd,
                first: (p[0].is_finite() && p[0] >= 0.0).then_some(p[0] as u16),
            },
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                if p[0].fract() == 0.0 && (0.0..=f64::from(u16::MAX)).contains(&p[0]) {
                    Request::SetCurrent {
                        ack,
                        seq: p[0] as u16,
                    }
                } else {
                    self.refuse(cmd, format!("param1 = {}: an item's number", p[0]))
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                // param1: MAV_MODE_FLAG, which must say that param2 and param3 are PX4's custom
                // main and sub-mode.
                let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
                match (small_int(p[0]), small_int(p[1]), small_int(p[2])) {
                    (Some(base), Some(main), Some(sub)) if base & custom != 0 => {
                        self.switch(cmd, main, sub)
                    }
                    (Some(_), Some(_), Some(_)) => self.unsupported(
                        ack,
                        "a base mode without a custom mode: send one of PX4's custom modes".into(),
                    ),
                    _ => self.refuse(
                        cmd,
                        format!(
                            "base mode {}, custom mode {}.{}: not a PX4 mode",
                            p[0], p[1], p[2]
                        ),
                    ),
                }
            }
            MavCmd::MAV_CMD_DO_REPOSITION => match at() {
                Ok(w) => self.reposition(cmd, p, w),
                Err(r) => r,
            },
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match p[0] as u32 {
                148 => self.answer(cmd, self.version.clone()),
                242 => self.answer(cmd, telemetry::home_position(self.home)),
                id => self.unsupported(ack, format!("message {id} is not served on request")),
            },
            // Superseded by REQUEST_MESSAGE, but still what many stations send first.
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.answer(cmd, self.version.clone())
            }
            #[allow(deprecated)]
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                self.answer(cmd, telemetry::home_position(self.home))
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let Some(group) = Group::of(p[0] as u32) else {
                    return self.unsupported(ack, format!("message {} is not streamed", p[0]));
                };
                let rate_hz = match p[1] {
                    -1.0 => Some(0.0),
                    0.0 => None,
                    x if x > 0.0 => Some(1e6 / x),
                    x => return self.refuse(cmd, format!("interval {x} us")),
                };
                Request::Interval { group, rate_hz }
            }
            other => self.unsupported(ack, format!("{other:?} is not supported")),
        }
    }

    /// A switch to PX4's (`main`, `sub`) as the profile reads it.
    fn switch(&self, cmd: MavCmd, main: u8, sub: u8) -> Request {
        let ack = Some(cmd);
        match profile::switch(main, sub) {
            Ok(Flight::Takeoff) => self.takeoff(cmd, Where::default()),
            Ok(Flight::Mission) => Request::StartMission {
                ack: cmd,
                first: None,
            },
            Ok(flight @ (Flight::Hold | Flight::Land | Flight::Rtl)) => Request::Fly {
                command: Body::Mode(match flight {
                    Flight::Hold => Mode::Hold,
                    Flight::Land => Mode::Land,
                    _ => Mode::Rtl,
                }),
                ack,
                flight: Some(flight),
                say: None,
            },
            // The table switches to nothing else (tested); were it to, it is refused, not
            // flown as something else.
            Ok(other) => self.unsupported(ack, format!("{other:?} is not switched to")),
            Err((result, why)) => Request::Refuse { ack, result, why },
        }
    }

    /// Whether a position given to a command that acts where the vehicle is (land, loiter) is
    /// where it is; `Err` is the refusal.
    fn here(&self, cmd: MavCmd, w: Where, what: &str) -> Result<(), Request> {
        let (Some(lat), Some(lon)) = (w.lat, w.lon) else {
            return Ok(());
        };
        let Some(r) = self.reference else {
            return Err(self.refuse(cmd, "no reference from the vehicle yet".into()));
        };
        let p = telemetry::local(self.home, lat, lon, self.home.alt_m);
        let d = (p[0] - r.p[0]).hypot(p[1] - r.p[1]);
        if d > self.acceptance_radius_m {
            return Err(self.refuse(
                cmd,
                format!(
                    "{d:.1} m away: the vehicle {what} where it is; send a reposition there first"
                ),
            ));
        }
        Ok(())
    }

    /// NAV_TAKEOFF (or AUTO.TAKEOFF) as PX4 reads it: climb where the vehicle is to the
    /// altitude `w.amsl`; none climbs `MIS_TAKEOFF_ALT` above home, one below that is raised to
    /// it, and one below the vehicle keeps its height.
    fn takeoff(&self, cmd: MavCmd, w: Where) -> Request {
        let Some(r) = self.reference else {
            return self.refuse(cmd, "no reference from the vehicle yet".into());
        };
        if let Err(refusal) = self.here(cmd, Where { amsl: None, ..w }, "takes off") {
            return refusal;
        }
        let least = self.home.alt_m + self.takeoff_alt_m;
        let here = self.home.alt_m + r.p[2];
        let (amsl, say) = match w.amsl {
            None => (least, None),
            Some(a) if a < least => (
                least,
                Some(format!(
                    "Using minimum takeoff altitude: {:.2} m",
                    self.takeoff_alt_m
                )),
            ),
            Some(a) => (a, None),
        };
        let (amsl, say) = if amsl < here {
            (
                here,
                Some("Already higher than takeoff altitude".to_string()),
            )
        } else {
            (amsl, say)
        };
        Request::Fly {
            command: Body::Setpoint(Setpoint::Takeoff {
                z: amsl - self.home.alt_m,
            }),
            ack: Some(cmd),
            flight: Some(Flight::Takeoff),
            say,
        }
    }

    /// DO_REPOSITION: a go-to on the map, then hold there (PX4 reports it as AUTO.LOITER).
    fn reposition(&self, cmd: MavCmd, p: [f64; 7], w: Where) -> Request {
        let Some(r) = self.reference else {
            return self.refuse(cmd, "no reference from the vehicle yet".into());
        };
        // param1: the ground speed; -1 (or NaN, or 0) is the default, the only one flown.
        if p[0].is_finite() && p[0] > 0.0 {
            return self.refuse(
                cmd,
                format!(
                    "ground speed {} m/s: repositions fly at commands.transfer_speed_mps (send -1)",
                    p[0]
                ),
            );
        }
        // Unset parts keep the reference's (MAVLink's "unchanged").
        let here = telemetry::geodetic(self.home, r.p);
        let target = telemetry::local(
            self.home,
            w.lat.unwrap_or(here.0),
            w.lon.unwrap_or(here.1),
            w.amsl.unwrap_or(here.2),
        );
        let yaw = if p[3].is_finite() {
            frames::yaw(p[3])
        } else {
            r.yaw
        };
        Request::Fly {
            command: Body::Setpoint(Setpoint::Position { p: target, yaw }),
            ack: Some(cmd),
            flight: Some(Flight::Hold),
            say: None,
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

    fn unsupported(&self, ack: Option<MavCmd>, why: String) -> Request {
        Request::Refuse {
            ack,
            result: MavResult::MAV_RESULT_UNSUPPORTED,
            why,
        }
    }
}

#[cfg(test)]
mod tests;
