use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// Where the control loop is cut between the ground graph and the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cut {
    /// Thrust and torques go to the vehicle; the attitude controller runs on the ground. Needs
    /// the state at the attitude rate: a link of about 2 Mbaud or more (see the README).
    Actuator,
    /// Attitude setpoints go to the vehicle, whose own attitude controller closes the inner
    /// loop; the position controller runs on the ground at the link's state rate.
    AttitudeSetpoint,
}

/// The endpoint that asks the launcher for its emulated serial line (a paced pty pair).
pub const PTY_ENDPOINT: &str = "pty";

/// What the vehicle link speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkProtocol {
    /// skyloop's own samples over Zenoh (docs/hil.md): for firmware written against skyloop.
    #[default]
    Zenoh,
    /// MAVLink 2 to a PX4 or ArduPilot autopilot, the ground acting as its offboard companion
    /// computer (docs/mavlink.md). Endpoints are rust-mavlink addresses (`serial:DEVICE:BAUD`,
    /// `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpin:`, `tcpout:`) or `"pty"`.
    Mavlink,
}

/// The vehicle link: the HIL bridge on the ground, the vehicle (or its emulator) on the other
/// end. `[hil]` of a configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HilParams {
    pub cut: Cut,
    /// What the link speaks: `zenoh` (skyloop's samples) or `mavlink` (an autopilot's protocol).
    pub link: LinkProtocol,
    /// The Zenoh endpoint the bridge listens on for the vehicle: a UART
    /// (`serial//dev/ttyUSB0#baudrate=921600`), `tcp/127.0.0.1:7450`, `udp/...`, or `"pty"`
    /// for the launcher's emulated serial line (then the launcher fills in both ends).
    pub listen: String,
    /// The endpoint the vehicle emulator connects to (`"pty"`: the other end of that line).
    pub connect: String,
    /// Line rate of a serial link, baud: the rate the emulated line is paced to and the link
    /// budget is checked against. Not used over TCP/UDP.
    pub baud: u32,
    /// Rate at which the vehicle sends its state, Hz; the ground answers each state with one
    /// command, so it is the command rate too. Must divide the physics rate.
    pub state_rate_hz: f64,
    /// Share of the line's capacity the link may use, in (0, 1]: the margin left for
    /// retransmitted link setup, keep-alives and bursts.
    pub max_line_load: f64,
    /// The bridge keeps sending the last command this long after the last state, s; then it
    /// stops and flags FAILSAFE (the vehicle's on-board failsafe takes over).
    pub hold_s: f64,
    /// The vehicle flies its on-board failsafe (level, descend) when no command came for this long, s.
    pub onboard_timeout_s: f64,
    /// Zenoh lease of the link, ms: how long a silent link lives (Zenoh's default is 10 s).
    /// Keep-alives go out four times a lease. A corrupted frame drops Zenoh's serial link; the
    /// bridge's side notices when the vehicle opens a new one or the lease runs out, so with
    /// the open timeout this bounds the outage (measured 0.35–0.5 s; 1.1 s at 1 s each).
    pub lease_ms: u64,
    /// How long opening or accepting the link may take, ms (Zenoh's default is 10 s; the
    /// handshake takes a few ms even at 115200 baud).
    pub open_timeout_ms: u64,
    /// The vehicle side retries connecting this often, ms.
    pub retry_ms: u64,
    /// Faults the emulated serial line injects (none by default).
    pub faults: LineFaults,
    /// The MAVLink link's own settings (`link = "mavlink"`).
    pub mavlink: HilMavlink,
    /// More Zenoh configuration for both ends, merged over skyloop's (same keys as Zenoh's JSON5).
    pub zenoh: toml::Table,
}

impl Default for HilParams {
    fn default() -> Self {
        Self {
            cut: Cut::AttitudeSetpoint,
            link: LinkProtocol::Zenoh,
            listen: PTY_ENDPOINT.into(),
            connect: PTY_ENDPOINT.into(),
            baud: 921_600,
            state_rate_hz: 250.0,
            max_line_load: 0.5,
            hold_s: 0.1,
            onboard_timeout_s: 0.1,
            lease_ms: 500,
            open_timeout_ms: 250,
            retry_ms: 100,
            faults: LineFaults::default(),
            mavlink: HilMavlink::default(),
            zenoh: toml::Table::new(),
        }
    }
}

/// Whose offboard rules the autopilot on a MAVLink vehicle link follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Autopilot {
    /// PX4: the ground asks for OFFBOARD.
    #[default]
    Px4,
    /// ArduPilot (ArduCopter): the ground asks for GUIDED_NOGPS, its attitude-setpoint mode.
    Ardupilot,
}

/// The vehicle link over MAVLink (`[hil.mavlink]`): the ground is the autopilot's offboard
/// companion computer; the emulator, when it stands in for the autopilot, follows PX4's rules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HilMavlink {
    /// Whose modes the ground asks for: `px4` (OFFBOARD) or `ardupilot` (GUIDED_NOGPS). The
    /// emulator plays PX4 either way.
    pub autopilot: Autopilot,
    /// The autopilot's system id (the ground's frames carry it too, as a companion's do).
    pub system_id: u8,
    /// The autopilot's component id (MAV_COMP_ID_AUTOPILOT1).
    pub autopilot_component: u8,
    /// The ground's component id (MAV_COMP_ID_ONBOARD_COMPUTER).
    pub companion_component: u8,
    /// The thrust curve of SET_ATTITUDE_TARGET's normalised thrust u ∈ [0, 1]: thrust /
    /// full thrust = f·u² + (1 − f)·u, with full thrust four times `vehicle.rotors.thrust_max_n`
    /// (PX4's THR_MDL_FAC; 0 is linear, ArduPilot's MOT_THST_EXPO plays the same part).
    pub thrust_model_factor: f64,
    /// The ground streams setpoints this long before it asks for the offboard mode, s (PX4
    /// refuses OFFBOARD without a stream already running).
    pub stream_before_offboard_s: f64,
    /// A refused or unanswered mode change or arming is asked again this often, s.
    pub retry_s: f64,
    /// The ground sends TIMESYNC this often, Hz (the round trip it measures).
    pub timesync_hz: f64,
    /// Emulator as autopilot: the least setpoint rate it takes as a stream, Hz (PX4: 2 Hz).
    pub min_setpoint_rate_hz: f64,
    /// Emulator as autopilot: arming is refused this long after boot, s (its estimator is
    /// still converging: "not ready").
    pub preflight_s: f64,
}

impl Default for HilMavlink {
    fn default() -> Self {
        Self {
            autopilot: Autopilot::Px4,
            system_id: 1,
            autopilot_component: 1,
            companion_component: 191,
            thrust_model_factor: 0.0,
            stream_before_offboard_s: 0.2,
            retry_s: 0.5,
            timesync_hz: 10.0,
            min_setpoint_rate_hz: 2.0,
            preflight_s: 0.1,
        }
    }
}

impl Validate for HilMavlink {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::in_range(
            path,
            "thrust_model_factor",
            self.thrust_model_factor,
            0.0,
            1.0,
        )?;
        check::in_range(
            path,
            "stream_before_offboard_s",
            self.stream_before_offboard_s,
            0.0,
            60.0,
        )?;
        check::in_range(path, "retry_s", self.retry_s, 0.01, 60.0)?;
        check::in_range(path, "timesync_hz", self.timesync_hz, 0.0, 100.0)?;
        check::in_range(
            path,
            "min_setpoint_rate_hz",
            self.min_setpoint_rate_hz,
            0.1,
            1000.0,
        )?;
        check::in_range(path, "preflight_s", self.preflight_s, 0.0, 600.0)?;
        if self.system_id == 0 {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.system_id"),
                value: "0".into(),
                limit: "1..=255 (0 is MAVLink's broadcast)".into(),
            });
        }
        Ok(())
    }
}

/// Faults of the emulated serial line, per direction, drawn from the configuration's seed.
/// Probabilities are per byte unless said otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct LineFaults {
    /// A byte is lost.
    pub drop: f64,
    /// One bit of a byte is flipped.
    pub flip: f64,
    /// A byte arrives twice.
    pub duplicate: f64,
    /// Per chunk read from the line: the rest of the chunk is lost (a frame cut short).
    pub truncate: f64,
    /// Extra latency of every byte, ms.
    pub delay_ms: f64,
    /// Extra random latency, uniform in [0, jitter_ms], ms (bytes keep their order).
    pub jitter_ms: f64,
    /// Windows `[start_s, duration_s]` after the line opens during which nothing gets through.
    pub blackouts: Vec<[f64; 2]>,
}

impl Validate for LineFaults {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (field, p) in [
            ("drop", self.drop),
            ("flip", self.flip),
            ("duplicate", self.duplicate),
            ("truncate", self.truncate),
        ] {
            check::in_range(path, field, p, 0.0, 1.0)?;
        }
        check::in_range(path, "delay_ms", self.delay_ms, 0.0, 10_000.0)?;
        check::in_range(path, "jitter_ms", self.jitter_ms, 0.0, 10_000.0)?;
        for (i, [start, duration]) in self.blackouts.iter().enumerate() {
            check::non_negative(path, &format!("blackouts[{i}][0]"), *start)?;
            check::positive(path, &format!("blackouts[{i}][1]"), *duration)?;
        }
        Ok(())
    }
}

impl HilParams {
    /// True if the link runs over a serial line (a UART or the emulated one), whose rate is `baud`.
    pub fn is_serial(&self) -> bool {
        self.listen == PTY_ENDPOINT
            || self.listen.starts_with("serial/")
            || self.listen.starts_with("serial:")
    }

    /// The line's capacity, bytes/s (8N1: ten bits a byte).
    pub fn line_bytes_per_s(&self) -> f64 {
        self.baud as f64 / 10.0
    }
}

/// Bytes one sample costs on a serial line beyond its payload: Zenoh's frame and message
/// headers, the serial framing (COBS, length, CRC32, sentinel) and the keep-alives spread over
/// the samples. Measured on the emulated line (its byte counts over 10 s of `launch/hil.toml`):
/// 16 B a state, 22 B a setpoint; 24 leaves a margin.
pub const LINK_OVERHEAD_BYTES: f64 = 24.0;

impl Validate for HilParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        if self.listen.is_empty() || self.connect.is_empty() {
            let field = if self.listen.is_empty() {
                "listen"
            } else {
                "connect"
            };
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.{field}"),
                value: "\"\"".into(),
                limit: "a Zenoh endpoint or \"pty\"".into(),
            });
        }
        if (self.listen == PTY_ENDPOINT) != (self.connect == PTY_ENDPOINT) {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.connect"),
                value: format!("{:?}", self.connect),
                limit: format!(
                    "\"pty\" exactly when {path}.listen is \"pty\" (both ends of the emulated line)"
                ),
            });
        }
        check::in_range(path, "baud", self.baud as f64, 1200.0, 12_000_000.0)?;
        check::in_range(path, "state_rate_hz", self.state_rate_hz, 1.0, 10_000.0)?;
        check::in_range(path, "max_line_load", self.max_line_load, 0.01, 1.0)?;
        check::in_range(path, "hold_s", self.hold_s, 0.0, 60.0)?;
        check::in_range(
            path,
            "onboard_timeout_s",
            self.onboard_timeout_s,
            0.001,
            60.0,
        )?;
        check::in_range(path, "lease_ms", self.lease_ms as f64, 100.0, 600_000.0)?;
        check::in_range(
            path,
            "open_timeout_ms",
            self.open_timeout_ms as f64,
            10.0,
            600_000.0,
        )?;
        check::in_range(path, "retry_ms", self.retry_ms as f64, 1.0, 60_000.0)?;
        if self.link == LinkProtocol::Mavlink && self.cut == Cut::Actuator {
            return Err(ConfigError::OutOfRange {
                field: format!("{path}.cut"),
                value: "\"actuator\"".into(),
                limit: format!(
                    "\"attitude-setpoint\" with {path}.link = \"mavlink\": PX4 dropped SET_ACTUATOR_CONTROL_TARGET (v1.14) and ArduPilot never took it, so an autopilot flies attitude setpoints only"
                ),
            });
        }
        self.mavlink.validate(&format!("{path}.mavlink"))?;
        self.faults.validate(&format!("{path}.faults"))
    }
}
