use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Where the world frame's origin is on the Earth, for the ground station's map: the position
/// it is shown at (GLOBAL_POSITION_INT) and its home (HOME_POSITION). Default: PX4's SITL home
/// (Zurich), so that a station that has flown PX4's simulator shows the vehicle where it expects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Home {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Above mean sea level, m.
    pub alt_m: f64,
}

impl Default for Home {
    fn default() -> Self {
        Self {
            lat_deg: 47.397742,
            lon_deg: 8.545594,
            alt_m: 488.0,
        }
    }
}

/// What the MAVLink endpoint sends, Hz (0 turns a message off).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MavlinkRates {
    /// HEARTBEAT: a ground station takes the vehicle as lost after about 3 s without one.
    pub heartbeat: f64,
    /// SYS_STATUS and EXTENDED_SYS_STATE.
    pub status: f64,
    /// ATTITUDE and ATTITUDE_QUATERNION.
    pub attitude: f64,
    /// LOCAL_POSITION_NED and GLOBAL_POSITION_INT.
    pub position: f64,
    /// HOME_POSITION (also sent when asked).
    pub home: f64,
}

impl Default for MavlinkRates {
    fn default() -> Self {
        // PX4's default stream rates on a UDP link to a ground station.
        Self {
            heartbeat: 1.0,
            status: 2.0,
            attitude: 50.0,
            position: 30.0,
            home: 0.5,
        }
    }
}

impl MavlinkRates {
    pub fn all(&self) -> [(&'static str, f64); 5] {
        [
            ("heartbeat", self.heartbeat),
            ("status", self.status),
            ("attitude", self.attitude),
            ("position", self.position),
            ("home", self.home),
        ]
    }
}

/// The MAVLink endpoint (`kind = "mavlink"`): the graph as a quadrotor to a ground station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MavlinkParams {
    /// The link, as rust-mavlink names it: `udpout:HOST:PORT` (send to a ground station that
    /// listens, the default: QGroundControl's 14550), `udpin:HOST:PORT` (listen), `tcpout:`,
    /// `tcpin:`, or `serial:DEVICE:BAUD`.
    pub connect: String,
    /// The vehicle's MAVLink system id.
    pub system_id: u8,
    /// The endpoint's component id (1: the autopilot).
    pub component_id: u8,
    pub home: Home,
    pub rates_hz: MavlinkRates,
    /// How long a decoded MAVLink command stays worth obeying, ms (the Zenoh commands carry
    /// their own; MAVLink's do not).
    pub command_ttl_ms: u32,
    /// MAVLink 2 message signing: the 32-byte secret key as 64 hex digits, empty for none. With
    /// a key, every frame sent is signed and only frames signed with it are read; unsigned and
    /// wrongly signed ones are dropped. A passphrase's key, as MAVProxy's `signing setup`
    /// makes it: `printf %s PASSPHRASE | sha256sum`.
    pub signing_key: String,
    /// The PX4 parameters the endpoint flies by, as they start (a station may set them).
    pub px4: Px4Params,
    /// The mission protocol's limits.
    pub mission: MissionProtocol,
}

/// PX4's parameters that the endpoint keeps and flies by, under PX4's names in the parameter
/// protocol, at their start values. Defaults: PX4's own, but for the acceptance radius, which is
/// sized to the few metres of the default geofence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Px4Params {
    /// `MIS_TAKEOFF_ALT`: a takeoff without an altitude (NAV_TAKEOFF's param7 NaN, AUTO.TAKEOFF)
    /// climbs this high above home, and one below it is raised to it, m (PX4: 2.5).
    pub takeoff_alt_m: f64,
    /// `NAV_ACC_RAD`: a mission item (or a takeoff) is reached once the vehicle is this close to
    /// it, m, unless the item's param2 gives its own (PX4: 2 m; here 0.3 m, for a fence a few
    /// metres wide).
    pub acceptance_radius_m: f64,
    /// `COM_DISARM_LAND`: after a landing (AUTO.LAND, AUTO.RTL, a mission's land item) the
    /// vehicle disarms once it has been on the ground this long, s; 0 or less never (PX4: 2).
    pub disarm_land_s: f64,
}

impl Px4Params {
    /// PX4's bounds of `MIS_TAKEOFF_ALT`, m: the launch file and a station's PARAM_SET alike.
    pub const TAKEOFF_ALT_RANGE_M: (f64, f64) = (0.0, 80.0);
    /// PX4's bounds of `NAV_ACC_RAD`, m.
    pub const ACCEPTANCE_RADIUS_RANGE_M: (f64, f64) = (0.05, 200.0);
    /// PX4's bounds of `COM_DISARM_LAND`, s.
    pub const DISARM_LAND_RANGE_S: (f64, f64) = (-1.0, 20.0);
}

impl Default for Px4Params {
    fn default() -> Self {
        Self {
            takeoff_alt_m: 2.5,
            acceptance_radius_m: 0.3,
            disarm_land_s: 2.0,
        }
    }
}

/// The mission protocol (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionProtocol {
    /// Most items a mission may have; a longer upload is refused with MAV_MISSION_NO_SPACE.
    pub max_items: u16,
    /// An upload asks again for an item that has not come within this time, s (MAVLink's
    /// mission protocol: the receiver times out and re-requests).
    pub item_timeout_s: f64,
    /// ... this many times, then cancels the upload (MAV_MISSION_OPERATION_CANCELLED).
    pub retries: u32,
}

impl Default for MissionProtocol {
    fn default() -> Self {
        // PX4's mission protocol: 250 ms between retries, 5 retries (MAVSDK's sender waits
        // longer, so a lost request is asked again before the station gives up).
        Self {
            max_items: 500,
            item_timeout_s: 0.25,
            retries: 5,
        }
    }
}

impl MavlinkParams {
    /// The signing key's bytes, if one is set (valid once [`Validate`] passed).
    pub fn signing_key_bytes(&self) -> Option<[u8; 32]> {
        let hex = self.signing_key.trim();
        if hex.len() != 64 {
            return None;
        }
        let mut key = [0u8; 32];
        for (i, byte) in key.iter_mut().enumerate() {
            *byte = u8::from_str_radix(hex.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(key)
    }
}

impl Default for MavlinkParams {
    fn default() -> Self {
        Self {
            connect: "udpout:127.0.0.1:14550".into(),
            system_id: 1,
            component_id: 1,
            home: Home::default(),
            rates_hz: MavlinkRates::default(),
            command_ttl_ms: 1000,
            signing_key: String::new(),
            px4: Px4Params::default(),
            mission: MissionProtocol::default(),
        }
    }
}

/// The transports rust-mavlink connects to.
const SCHEMES: [&str; 5] = ["udpout", "udpin", "tcpout", "tcpin", "serial"];

impl Validate for MavlinkParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let scheme = self.connect.split_once(':').map(|(s, _)| s);
        if !scheme.is_some_and(|s| SCHEMES.contains(&s)) {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.connect"),
                value: format!("{:?}", self.connect),
                limit: format!("SCHEME:ADDRESS with SCHEME one of {}", SCHEMES.join(", ")),
            });
        }
        if self.system_id == 0 {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.system_id"),
                value: "0".into(),
                limit: "1..=255 (0 is MAVLink's broadcast id)".into(),
            });
        }
        if self.component_id == 0 {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.component_id"),
                value: "0".into(),
                limit: "1..=255 (0 is MAVLink's broadcast id)".into(),
            });
        }
        let home = format!("{path}.home");
        check::in_range(&home, "lat_deg", self.home.lat_deg, -90.0, 90.0)?;
        check::in_range(&home, "lon_deg", self.home.lon_deg, -180.0, 180.0)?;
        check::in_range(&home, "alt_m", self.home.alt_m, -500.0, 9000.0)?;
        for (name, rate) in self.rates_hz.all() {
            check::in_range(&format!("{path}.rates_hz"), name, rate, 0.0, 1000.0)?;
        }
        if !self.signing_key.trim().is_empty() && self.signing_key_bytes().is_none() {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.signing_key"),
                value: format!("{} characters", self.signing_key.trim().len()),
                limit: "64 hex digits (a 32-byte key), or empty for no signing".into(),
            });
        }
        check::in_range(
            path,
            "command_ttl_ms",
            f64::from(self.command_ttl_ms),
            1.0,
            60_000.0,
        )?;
        let px4 = format!("{path}.px4");
        for (name, v, (lo, hi)) in [
            (
                "takeoff_alt_m",
                self.px4.takeoff_alt_m,
                Px4Params::TAKEOFF_ALT_RANGE_M,
            ),
            (
                "acceptance_radius_m",
                self.px4.acceptance_radius_m,
                Px4Params::ACCEPTANCE_RADIUS_RANGE_M,
            ),
            (
                "disarm_land_s",
                self.px4.disarm_land_s,
                Px4Params::DISARM_LAND_RANGE_S,
            ),
        ] {
            check::in_range(&px4, name, v, lo, hi)?;
        }
        let mission = format!("{path}.mission");
        check::in_range(
            &mission,
            "max_items",
            f64::from(self.mission.max_items),
            1.0,
            f64::from(u16::MAX - 1),
        )?;
        check::positive(&mission, "item_timeout_s", self.mission.item_timeout_s)
    }
}
