//! Commands from ground stations, and the checks every one must pass before it reaches shared
//! memory. Pure: the gateway feeds in the payload, the vehicle's latest state and reference,
//! and the clocks; out comes a [`GuidanceCommand`] or a reasoned [`Rejection`].
//!
//! The checks, in order: decodes cleanly; every number finite; inside the geofence and flight
//! envelope; step size and spacing limited; sequence number above the station's last accepted
//! one; not expired. The first that fails is the answer.

use serde::{Deserialize, Serialize};
use skyloop_mission::guidance::switched_params;
use skyloop_mission::{Mission, ReferencePoint};
use skyloop_types::convert::vec3;
use skyloop_types::{
    CommandLimits, GuidanceCommand, Header, MissionParams, Reference, Trajectory, VehicleState,
    command_kind, flags, source,
};

use crate::wire::{self, WireError};

/// The three command queryables, `skyloop/<vehicle>/cmd/<name>`.
pub const COMMANDS: [&str; 3] = ["setpoint", "mode", "arm"];

/// Every command travels in an envelope that says who sent it, in which order, and until when
/// it is worth obeying.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope<B> {
    /// The sending station's name (its liveliness token is `skyloop/<vehicle>/station/<name>`).
    pub station: String,
    /// Strictly increasing per station. A station that cannot keep a counter may send its
    /// clock in microseconds.
    pub seq: u64,
    /// When the station issued it, ns since the Unix epoch (its wall clock).
    pub issued_unix_ns: u64,
    /// The command expires this long after `issued_unix_ns`, ms.
    pub ttl_ms: u32,
    pub body: B,
}

/// `cmd/setpoint`: where to fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Setpoint {
    /// Fly to `p` (world frame, m) facing `yaw` (rad), then hold.
    Position { p: [f64; 3], yaw: f64 },
    /// Fly the named trajectory (`hover`, `square`, `circle`, `figure-eight`) from where the reference is.
    Trajectory { name: String },
    /// Climb straight up to height `z` (world frame, m) above where the reference is, keeping
    /// its heading, then hold.
    Takeoff { z: f64 },
}

/// `cmd/mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Stop and hold the current reference position.
    Hold,
    /// Land below the current reference position.
    Land,
    /// Track the configured mission, from where it was left.
    Mission,
    /// Return to what was flown before the last hold or landing.
    Resume,
    /// Return to launch: to above home (the world origin) at the current height, then land.
    Rtl,
}

/// `cmd/arm`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Arm {
    pub armed: bool,
}

/// A decoded command of any kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Setpoint(Envelope<Setpoint>),
    Mode(Envelope<Mode>),
    Arm(Envelope<Arm>),
}

impl Command {
    /// Decodes the payload of a query on `cmd/<name>`.
    pub fn decode(name: &str, payload: &[u8]) -> Result<Self, Rejection> {
        let r = match name {
            "setpoint" => wire::decode(payload).map(Command::Setpoint),
            "mode" => wire::decode(payload).map(Command::Mode),
            "arm" => wire::decode(payload).map(Command::Arm),
            other => return Err(Rejection::UnknownCommand(other.to_string())),
        };
        r.map_err(Rejection::Decode)
    }

    fn meta(&self) -> (&str, u64, u64, u32) {
        match self {
            Command::Setpoint(e) => (&e.station, e.seq, e.issued_unix_ns, e.ttl_ms),
            Command::Mode(e) => (&e.station, e.seq, e.issued_unix_ns, e.ttl_ms),
            Command::Arm(e) => (&e.station, e.seq, e.issued_unix_ns, e.ttl_ms),
        }
    }

    /// The sending station's name.
    pub fn station(&self) -> &str {
        self.meta().0
    }

    /// Whether the command waits out `min_interval_s`. Safety commands never wait behind a rate
    /// limit, and arming or disarming moves nothing (a station may switch mode and arm at once,
    /// as MAVSDK's `arm()` does after a landing); what the spacing keeps gentle is a stream of
    /// new targets and modes.
    fn is_paced(&self) -> bool {
        !matches!(
            self,
            Command::Mode(Envelope {
                body: Mode::Hold | Mode::Land | Mode::Rtl,
                ..
            }) | Command::Arm(_)
        )
    }
}

/// Why a command was refused. Its `Display` is the reason sent back to the station.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("unknown command `{0}` (expected setpoint, mode or arm)")]
    UnknownCommand(String),
    #[error("no payload")]
    NoPayload,
    #[error("{0}")]
    Decode(WireError),
    #[error("`{0}` is not a finite number")]
    NotFinite(&'static str),
    #[error("unknown trajectory `{0}`")]
    UnknownTrajectory(String),
    #[error("target {axis} = {value} m is outside the geofence [{min}, {max}] m")]
    OutsideGeofence {
        axis: char,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error(
        "target altitude {value} m is below the envelope's minimum {min} m (use mode land to land)"
    )]
    BelowMinAltitude { value: f64, min: f64 },
    #[error(
        "trajectory `{name}` from here leaves the geofence or envelope at t = {t:.1} s ({reason})"
    )]
    TrajectoryOutside {
        name: String,
        t: f64,
        reason: String,
    },
    #[error("step of {distance:.2} m from the current reference exceeds the limit of {max} m")]
    StepTooLarge { distance: f64, max: f64 },
    #[error(
        "too soon: {since_ms:.0} ms since the last accepted command, at least {min_ms:.0} ms required"
    )]
    TooSoon { since_ms: f64, min_ms: f64 },
    #[error(
        "rate limit: station `{station}` may send {rate_hz} commands/s, {burst} at once; the next in {retry_ms:.0} ms"
    )]
    RateLimit {
        station: String,
        rate_hz: f64,
        burst: u32,
        retry_ms: f64,
    },
    #[error("rate limit: {0} commands in flight, the gateway's cap (commands.max_in_flight)")]
    InFlight(u32),
    #[error(
        "sequence number {seq} is not above {last}, the last accepted from station `{station}`"
    )]
    StaleSequence {
        station: String,
        seq: u64,
        last: u64,
    },
    #[error("ttl of {ttl_ms} ms exceeds the limit of {max_ms} ms")]
    TtlTooLong { ttl_ms: u32, max_ms: u64 },
    #[error("expired: issued {age_ms:.0} ms ago with a ttl of {ttl_ms} ms")]
    Expired { age_ms: f64, ttl_ms: u32 },
    #[error("issued {ahead_ms:.0} ms in the future (clock skew limit {max_ms:.0} ms)")]
    FromTheFuture { ahead_ms: f64, max_ms: f64 },
    #[error("station `{0}` has no liveliness token (declare skyloop/<vehicle>/station/<name>)")]
    NotAlive(String),
    #[error("no state and reference from the vehicle yet")]
    NoTelemetry,
    #[error("disarm refused: the vehicle is not on the ground")]
    DisarmInFlight,
    #[error("the vehicle is disarmed: arm it first")]
    Disarmed,
    #[error("internal error: {0}")]
    Internal(String),
}

/// What the checks need to know about the vehicle and the clocks.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub state: Option<&'a VehicleState>,
    pub reference: Option<&'a Reference>,
    /// The gateway's wall clock, ns since the Unix epoch (for expiry).
    pub now_unix_ns: u64,
    /// The gateway's monotonic clock, s (for the rate limit).
    pub now_mono_s: f64,
    /// Whether the sending station's liveliness token is present.
    pub station_alive: bool,
}

/// The checker: the limits plus what it remembers between commands.
#[derive(Debug, Clone)]
pub struct Checker {
    limits: CommandLimits,
    mission: MissionParams,
    last_seq: std::collections::HashMap<String, u64>,
    last_accepted_s: Option<f64>,
    issued: u64,
}

impl Checker {
    pub fn new(limits: &CommandLimits, mission: &MissionParams) -> Self {
        Self {
            limits: limits.clone(),
            mission: mission.clone(),
            last_seq: Default::default(),
            last_accepted_s: None,
            issued: 0,
        }
    }

    /// Checks `cmd`; if it passes, records it and returns the sample for shared memory.
    pub fn check(&mut self, cmd: &Command, ctx: &Context) -> Result<GuidanceCommand, Rejection> {
        let (station, seq, issued, ttl_ms) = cmd.meta();
        if self.limits.require_liveliness && !ctx.station_alive {
            return Err(Rejection::NotAlive(station.to_string()));
        }
        let (Some(state), Some(reference)) = (ctx.state, ctx.reference) else {
            return Err(Rejection::NoTelemetry);
        };
        let out = self.envelope_checks(cmd, state, reference)?;
        if cmd.is_paced()
            && let Some(last) = self.last_accepted_s
        {
            let since = ctx.now_mono_s - last;
            if since < self.limits.min_interval_s {
                return Err(Rejection::TooSoon {
                    since_ms: since * 1e3,
                    min_ms: self.limits.min_interval_s * 1e3,
                });
            }
        }
        if let Some(&last) = self.last_seq.get(station)
            && seq <= last
        {
            return Err(Rejection::StaleSequence {
                station: station.to_string(),
                seq,
                last,
            });
        }
        self.check_expiry(issued, ttl_ms, ctx.now_unix_ns)?;
        self.last_seq.insert(station.to_string(), seq);
        self.last_accepted_s = Some(ctx.now_mono_s);
        self.issued += 1;
        Ok(GuidanceCommand {
            header: Header {
                seq: self.issued,
                t_sim_ns: state.header.t_sim_ns,
                t_pub_ns: 0,
                source: source::BRIDGE,
                flags: flags::VALID,
            },
            station_seq: seq,
            ..out
        })
    }

    /// Finite numbers, geofence, envelope and step: the command's content against the vehicle.
    fn envelope_checks(
        &self,
        cmd: &Command,
        state: &VehicleState,
        reference: &Reference,
    ) -> Result<GuidanceCommand, Rejection> {
        let disarmed = reference.header.flags & flags::DISARMED != 0;
        let kind = |kind| GuidanceCommand {
            kind,
            ..Default::default()
        };
        match cmd {
            Command::Setpoint(Envelope {
                body: Setpoint::Position { p, yaw },
                ..
            }) => {
                for (name, v) in [
                    ("p[0]", p[0]),
                    ("p[1]", p[1]),
                    ("p[2]", p[2]),
                    ("yaw", *yaw),
                ] {
                    if !v.is_finite() {
                        return Err(Rejection::NotFinite(name));
                    }
                }
                self.position(p, disarmed, reference)?;
                Ok(GuidanceCommand {
                    kind: command_kind::GOTO,
                    p: *p,
                    yaw: *yaw,
                    ..Default::default()
                })
            }
            Command::Setpoint(Envelope {
                body: Setpoint::Trajectory { name },
                ..
            }) => {
                let trajectory: Trajectory = name
                    .parse()
                    .map_err(|_| Rejection::UnknownTrajectory(name.clone()))?;
                if disarmed {
                    return Err(Rejection::Disarmed);
                }
                self.trajectory_inside(trajectory, reference)?;
                Ok(GuidanceCommand {
                    kind: command_kind::TRAJECTORY,
                    trajectory: trajectory.code(),
                    ..Default::default()
                })
            }
            Command::Setpoint(Envelope {
                body: Setpoint::Takeoff { z },
                ..
            }) => {
                if !z.is_finite() {
                    return Err(Rejection::NotFinite("z"));
                }
                let p = [reference.p[0], reference.p[1], *z];
                self.position(&p, disarmed, reference)?;
                Ok(GuidanceCommand {
                    kind: command_kind::TAKEOFF,
                    p,
                    yaw: reference.yaw,
                    ..Default::default()
                })
            }
            Command::Mode(e) => Ok(kind(match e.body {
                Mode::Hold => command_kind::HOLD,
                Mode::Land => command_kind::LAND,
                Mode::Mission | Mode::Resume | Mode::Rtl if disarmed => {
                    return Err(Rejection::Disarmed);
                }
                Mode::Mission => command_kind::MISSION,
                Mode::Resume => command_kind::RESUME,
                Mode::Rtl => {
                    // Home at the current height must be inside the fence; the distance is
                    // not limited: returning is what a station asks when things go wrong.
                    self.inside(&[0.0, 0.0, reference.p[2]])?;
                    command_kind::RTL
                }
            })),
            Command::Arm(e) => {
                if !e.body.armed && state.header.flags & flags::ON_GROUND == 0 {
                    return Err(Rejection::DisarmInFlight);
                }
                Ok(GuidanceCommand {
                    kind: command_kind::ARM,
                    armed: e.body.armed as u32,
                    ..Default::default()
                })
            }
        }
    }

    /// A target to fly to: armed, inside the geofence and envelope, one step away.
    fn position(
        &self,
        p: &[f64; 3],
        disarmed: bool,
        reference: &Reference,
    ) -> Result<(), Rejection> {
        if disarmed {
            return Err(Rejection::Disarmed);
        }
        self.inside(p)?;
        let distance = (vec3(*p) - vec3(reference.p)).norm();
        if distance > self.limits.max_step_m {
            return Err(Rejection::StepTooLarge {
                distance,
                max: self.limits.max_step_m,
            });
        }
        Ok(())
    }

    /// Whether `p` (world frame, m) is inside the geofence and above the envelope's minimum
    /// altitude: what an uploaded mission's waypoints are checked against before they fly.
    pub fn fence(&self, p: &[f64; 3]) -> Result<(), Rejection> {
        self.inside(p)
    }

    /// Inside the geofence box and above the envelope's minimum altitude.
    fn inside(&self, p: &[f64; 3]) -> Result<(), Rejection> {
        let (lo, hi) = (self.limits.geofence_min_m, self.limits.geofence_max_m);
        for (i, axis) in ['x', 'y', 'z'].into_iter().enumerate() {
            if !(lo[i]..=hi[i]).contains(&p[i]) {
                return Err(Rejection::OutsideGeofence {
                    axis,
                    value: p[i],
                    min: lo[i],
                    max: hi[i],
                });
            }
        }
        if p[2] < self.limits.min_altitude_m {
            return Err(Rejection::BelowMinAltitude {
                value: p[2],
                min: self.limits.min_altitude_m,
            });
        }
        Ok(())
    }

    /// The trajectory flown from the current reference, sampled over more than a lap of any shape.
    fn trajectory_inside(
        &self,
        trajectory: Trajectory,
        reference: &Reference,
    ) -> Result<(), Rejection> {
        let here = ReferencePoint {
            p: vec3(reference.p),
            v: vec3(reference.v),
            a: vec3(reference.a),
            yaw: reference.yaw,
        };
        let params = switched_params(&self.mission, trajectory, &here);
        let mission = Mission::new(&params);
        let horizon = 4.0 * params.leg_s + 2.0 * params.period_s;
        let samples = (horizon / TRAJECTORY_CHECK_STEP_S).ceil() as usize;
        for i in 0..=samples {
            let t = i as f64 * TRAJECTORY_CHECK_STEP_S;
            let p: [f64; 3] = mission.reference(t).p.into();
            if let Err(e) = self.inside(&p) {
                return Err(Rejection::TrajectoryOutside {
                    name: trajectory.name().into(),
                    t,
                    reason: e.to_string(),
                });
            }
        }
        Ok(())
    }

    fn check_expiry(&self, issued: u64, ttl_ms: u32, now: u64) -> Result<(), Rejection> {
        let max_ms = (self.limits.max_ttl_s * 1e3) as u64;
        if u64::from(ttl_ms) > max_ms {
            return Err(Rejection::TtlTooLong { ttl_ms, max_ms });
        }
        let age_ms = (now as f64 - issued as f64) / 1e6;
        if -age_ms > self.limits.max_clock_skew_s * 1e3 {
            return Err(Rejection::FromTheFuture {
                ahead_ms: -age_ms,
                max_ms: self.limits.max_clock_skew_s * 1e3,
            });
        }
        if age_ms > f64::from(ttl_ms) {
            return Err(Rejection::Expired { age_ms, ttl_ms });
        }
        Ok(())
    }
}

/// Spacing of the samples at which a trajectory is checked against the geofence, s: at the
/// reference's top speeds (< 2 m/s) the path moves less than 0.1 m in between.
const TRAJECTORY_CHECK_STEP_S: f64 = 0.05;

#[cfg(test)]
mod tests;
