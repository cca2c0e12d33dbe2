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
        )
    }
}
