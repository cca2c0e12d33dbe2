//! What the endpoint tells a ground station, built from the graph's samples. Pure: every
//! message is a function of the vehicle's latest samples, the home and the boot time.

use mavlink::dialects::common::*;
use skyloop_types::{CommandLimits, Home, Reference, VehicleState, flags};

use crate::frames;
use crate::profile::{self, Flight};

/// Mean Earth radius, m: the map position is the world frame's ENU offset from home on a
/// sphere, exact to well under a centimetre over the few hundred metres a flight spans.
const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// The vehicle as the endpoint last heard of it.
#[derive(Debug, Clone, Copy)]
pub struct Vehicle {
    pub state: Option<VehicleState>,
    pub reference: Option<Reference>,
    /// What it flies, as the heartbeat reports it (one of the profile's modes).
    pub flight: Flight,
    /// The failsafe flag of the last sample that carried one.
    pub failsafe: bool,
}

impl Vehicle {
    /// Before any command: waiting on the ground in AUTO.LOITER (`landed`), or flying the
    /// launch file's trajectory as AUTO.MISSION.
    pub fn new(landed: bool) -> Self {
        Self {
            state: None,
            reference: None,
            flight: if landed {
                Flight::Hold
            } else {
                Flight::Mission
            },
            failsafe: false,
        }
    }

    pub fn armed(&self) -> bool {
        self.reference
            .is_some_and(|r| r.header.flags & flags::DISARMED == 0)
    }

    pub fn on_ground(&self) -> bool {
        self.state
            .is_none_or(|s| s.header.flags & flags::ON_GROUND != 0)
    }

    /// Where the vehicle is landing: AUTO.LAND, off the ground.
    fn landing(&self) -> bool {
        self.flight == Flight::Land
    }
}

pub fn heartbeat(v: &Vehicle) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    if v.armed() {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let status = if v.failsafe {
        MavState::MAV_STATE_CRITICAL
    } else if v.armed() && !v.on_ground() {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: v.flight.custom_mode(),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        // PX4's: the custom mode is one of PX4's (profile.rs), as every station reads it.
        autopilot: profile::AUTOPILOT,
        base_mode: base,
        system_status: status,
        mavlink_version: 3,
    })
}

/// ATTITUDE and ATTITUDE_QUATERNION: FRD in NED, rates in FRD.
pub fn attitude(s: &VehicleState, boot_ms: u32) -> [MavMessage; 2] {
    let [roll, pitch, yaw] = frames::euler_ned(s.q).map(|a| a as f32);
    let [p, q, r] = frames::body(s.omega).map(|w| w as f32);
    let [qw, qx, qy, qz] = frames::attitude(s.q).map(|c| c as f32);
    [
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: boot_ms,
            roll,
            pitch,
            yaw,
            rollspeed: p,
            pitchspeed: q,
            yawspeed: r,
        }),
        MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
            time_boot_ms: boot_ms,
            q1: qw,
            q2: qx,
            q3: qy,
            q4: qz,
            rollspeed: p,
            pitchspeed: q,
            yawspeed: r,
            ..Default::default()
        }),
    ]
}

/// A world position (ENU, m from home) on the map: latitude and longitude (deg), altitude above
/// mean sea level (m).
pub fn geodetic(home: &Home, p: [f64; 3]) -> (f64, f64, f64) {
    let lat = home.lat_deg + (p[1] / EARTH_RADIUS_M).to_degrees();
    let lon =
        home.lon_deg + (p[0] / (EARTH_RADIUS_M * home.lat_deg.to_radians().cos())).to_degrees();
    (lat, lon, home.alt_m + p[2])
}

/// The inverse of [`geodetic`]: a map position as a world position (ENU, m from home).
pub fn local(home: &Home, lat_deg: f64, lon_deg: f64, alt_m: f64) -> [f64; 3] {
    let north = (lat_deg - home.lat_deg).to_radians() * EARTH_RADIUS_M;
    let east =
        (lon_deg - home.lon_deg).to_radians() * EARTH_RADIUS_M * home.lat_deg.to_radians().cos();
    [east, north, alt_m - home.alt_m]
}

/// Degrees as MAVLink's integers, 1e-7 deg.
fn e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// LOCAL_POSITION_NED and GLOBAL_POSITION_INT.
pub fn position(s: &VehicleState, home: &Home, boot_ms: u32) -> [MavMessage; 2] {
    let [x, y, z] = frames::world(s.p).map(|c| c as f32);
    let v = frames::world(s.v);
    let (lat, lon, alt) = geodetic(home, s.p);
    let heading = frames::euler_ned(s.q)[2].to_degrees().rem_euclid(360.0);
    [
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: boot_ms,
            x,
            y,
            z,
            vx: v[0] as f32,
            vy: v[1] as f32,
            vz: v[2] as f32,
        }),
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: boot_ms,
            lat: e7(lat),
            lon: e7(lon),
            alt: (alt * 1e3).round() as i32,
            relative_alt: (s.p[2] * 1e3).round() as i32,
            vx: (v[0] * 100.0).round() as i16,
            vy: (v[1] * 100.0).round() as i16,
            vz: (v[2] * 100.0).round() as i16,
            hdg: (heading * 100.0).round() as u16 % 36000,
        }),
    ]
}

pub fn home_position(home: &Home) -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: e7(home.lat_deg),
        longitude: e7(home.lon_deg),
        altitude: (home.alt_m * 1e3).round() as i32,
        q: [1.0, 0.0, 0.0, 0.0],
        ..Default::default()
    })
}

/// SYS_STATUS and EXTENDED_SYS_STATE. The simulated vehicle has no battery: its voltage and
/// current are "unknown" (u16::MAX, -1) as MAVLink spells it. The geofence is the checker's
/// box (`limits`): present and enabled, and healthy while the vehicle is inside it (a station
/// shows a breach only when there is one).
pub fn status(v: &Vehicle, limits: &CommandLimits) -> [MavMessage; 2] {
    let fence = MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE;
    let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | fence;
    let inside = v.state.is_none_or(|s| {
        (0..3).all(|i| (limits.geofence_min_m[i]..=limits.geofence_max_m[i]).contains(&s.p[i]))
    });
    let mut healthy = if v.failsafe {
        MavSysStatusSensor::empty()
    } else {
        sensors - fence
    };
    if inside {
        healthy |= fence;
    }
    let landed = if v.on_ground() {
        MavLandedState::MAV_LANDED_STATE_ON_GROUND
    } else if v.landing() {
        MavLandedState::MAV_LANDED_STATE_LANDING
    } else if v.flight == Flight::Takeoff {
        MavLandedState::MAV_LANDED_STATE_TAKEOFF
    } else {
        MavLandedState::MAV_LANDED_STATE_IN_AIR
    };
    [
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: sensors,
            onboard_control_sensors_enabled: sensors,
            onboard_control_sensors_health: healthy,
            voltage_battery: u16::MAX,
            current_battery: -1,
            battery_remaining: -1,
            ..Default::default()
        }),
        MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: landed,
        }),
    ]
}

/// What the endpoint supports, exactly: MAVLink 2, the mission protocol with MISSION_INT (and
/// its float twin, which MAVProxy still uses), COMMAND_INT, the parameter protocol encoded
/// bytewise as PX4's, and position targets, local and global. Not: MAVLink-FTP (answered with
/// a NAK), geofence and rally uploads, attitude targets, terrain, flight termination.
#[allow(deprecated)]
pub fn capabilities() -> MavProtocolCapability {
    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
}

/// FIRMWARE_VERSION_TYPE_OFFICIAL in AUTOPILOT_VERSION's version words.
const RELEASE_OFFICIAL: u32 = 0xFF;

/// The stable unique id of a vehicle: FNV-1a (64 bits) of its name and system id, the same
/// every run, so that a station that remembers vehicles by uid recognises this one.
pub fn uid(vehicle: &str, system_id: u8) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0100_0000_01b3;
    vehicle
        .bytes()
        .chain([0, system_id])
        .fold(OFFSET, |h, b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// AUTOPILOT_VERSION: what a ground station asks first. `version` is skyloop's (the crate's,
/// `major.minor.patch`), `uid` the vehicle's ([`uid`]).
pub fn autopilot_version(version: &str, uid: u64) -> MavMessage {
    let mut parts = version.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
    let (major, minor, patch) = (
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    );
    // MAVLink's layout: major, minor, patch, release type.
    let flight_sw_version = (major << 24) | (minor << 16) | (patch << 8) | RELEASE_OFFICIAL;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: capabilities(),
        uid,
        flight_sw_version,
        ..Default::default()
    })
}

/// Bytes of text one STATUSTEXT holds.
const STATUS_TEXT_BYTES: usize = 50;

fn status_text(severity: MavSeverity, text: &str) -> MavMessage {
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text.into(),
        ..Default::default()
    })
}

/// `text` in as many STATUSTEXTs as it takes, each cut at a space (or, in a word longer than a
/// message, at a character boundary), so that no reason is lost to the 50-byte field.
pub fn status_texts(severity: MavSeverity, text: &str) -> Vec<MavMessage> {
    let mut out = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        let mut end = rest.len().min(STATUS_TEXT_BYTES);
        while !rest.is_char_boundary(end) {
            end -= 1;
        }
        if end < rest.len()
            && let Some(space) = rest[..end].rfind(' ')
        {
            end = space;
        }
        out.push(status_text(severity, &rest[..end]));
        rest = rest[end..].trim_start();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hovering() -> VehicleState {
        let mut s = VehicleState {
            q: [1.0, 0.0, 0.0, 0.0],
            p: [3.0, 4.0, 2.0],
            v: [1.0, 0.0, -0.5],
            ..Default::default()
        };
        s.header.flags = flags::VALID;
        s
    }

    #[test]
    fn the_map_position_is_the_world_offset_from_home() {
        let home = Home::default();
        let (lat, lon, alt) = geodetic(&home, [0.0, 0.0, 0.0]);
        assert_eq!((lat, lon, alt), (home.lat_deg, home.lon_deg, home.alt_m));
        // 111.2 km per degree of latitude on the mean sphere.
        let (lat, _, _) = geodetic(&home, [0.0, 111_194.9, 0.0]);
        assert!((lat - home.lat_deg - 1.0).abs() < 1e-6, "{lat}");
        let p = [120.0, -45.0, 7.5];
        let (lat, lon, alt) = geodetic(&home, p);
        let back = local(&home, lat, lon, alt);
        for i in 0..3 {
            assert!((back[i] - p[i]).abs() < 1e-6, "{back:?}");
        }
    }

    #[test]
    fn positions_go_out_north_east_down() {
        let [
            MavMessage::LOCAL_POSITION_NED(l),
            MavMessage::GLOBAL_POSITION_INT(g),
        ] = position(&hovering(), &Home::default(), 7)
        else {
            panic!("LOCAL_POSITION_NED and GLOBAL_POSITION_INT");
        };
        // ENU (3, 4, 2) is 4 m north, 3 m east, 2 m up.
        assert_eq!((l.x, l.y, l.z), (4.0, 3.0, -2.0));
        assert_eq!((l.vx, l.vy, l.vz), (0.0, 1.0, 0.5));
        assert_eq!(g.relative_alt, 2000);
        assert_eq!((g.vx, g.vy, g.vz), (0, 100, 50));
        // Level with the body x axis east: heading 90 degrees.
        assert_eq!(g.hdg, 9000);
        assert_eq!(g.time_boot_ms, 7);
    }

    #[test]
    fn facing_east_reads_as_a_heading_of_ninety_degrees() {
        let [MavMessage::ATTITUDE(a), MavMessage::ATTITUDE_QUATERNION(q)] =
            attitude(&hovering(), 0)
        else {
            panic!("ATTITUDE and ATTITUDE_QUATERNION");
        };
        assert!(a.roll.abs() < 1e-6 && a.pitch.abs() < 1e-6);
        assert!(
            (a.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6,
            "{}",
            a.yaw
        );
        // The same attitude as a quaternion: a quarter-turn about NED's down axis.
        let half = std::f32::consts::FRAC_1_SQRT_2;
        assert!(
            (q.q1 - half).abs() < 1e-6 && (q.q4 - half).abs() < 1e-6,
            "{q:?}"
        );
    }

    #[test]
    fn the_heartbeat_says_armed_flying_or_in_failsafe() {
        let mut v = Vehicle {
            state: Some(hovering()),
            reference: Some(Reference::default()),
            ..Vehicle::new(false)
        };
        let MavMessage::HEARTBEAT(h) = heartbeat(&v) else {
            panic!()
        };
        assert!(
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
        assert_eq!(h.custom_mode, Flight::Mission.custom_mode());
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
        v.reference.as_mut().unwrap().header.flags = flags::DISARMED;
        v.state.as_mut().unwrap().header.flags |= flags::ON_GROUND;
        let MavMessage::HEARTBEAT(h) = heartbeat(&v) else {
            panic!()
        };
        assert!(
            !h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
        v.failsafe = true;
        let MavMessage::HEARTBEAT(h) = heartbeat(&v) else {
            panic!()
        };
        assert_eq!(h.system_status, MavState::MAV_STATE_CRITICAL);
    }

    fn texts(text: &str) -> Vec<String> {
        status_texts(MavSeverity::MAV_SEVERITY_WARNING, text)
            .into_iter()
            .map(|m| match m {
                MavMessage::STATUSTEXT(t) => t.text.to_str().unwrap().to_string(),
                other => panic!("{other:?}"),
            })
            .collect()
    }

    #[test]
    fn a_long_reason_goes_out_whole_in_fifty_byte_pieces() {
        let reason = "refused: disarm refused: the vehicle is not on the ground (land first)";
        let pieces = texts(reason);
        assert!(
            pieces.iter().all(|p| p.len() <= STATUS_TEXT_BYTES),
            "{pieces:?}"
        );
        assert_eq!(pieces.join(" "), reason);
        // A word longer than a message is cut at a character boundary, nothing dropped.
        let long = "é".repeat(40);
        assert_eq!(texts(&long), ["é".repeat(25), "é".repeat(15)]);
    }
}
