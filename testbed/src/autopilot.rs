//! The vehicle emulator as a PX4 autopilot in offboard (`hil.link = "mavlink"`): PX4's rules for a
//! companion computer ([`Rules`], pure), and the firmware that speaks them on the link ([`Px4`]).
//!
//! The rules, as PX4 applies them (docs/mavlink.md):
//! - OFFBOARD is accepted only while a setpoint stream runs: the last two setpoints at most
//!   1 / `hil.mavlink.min_setpoint_rate_hz` apart and the newest no older (PX4: 2 Hz);
//! - arming is refused when not ready: within `hil.mavlink.preflight_s` of boot, or outside
//!   OFFBOARD (the emulator has no pilot to fly the other modes);
//! - disarming is refused in the air;
//! - when setpoints stop for `hil.onboard_timeout_s` in OFFBOARD (PX4's COM_OF_LOSS_T), it
//!   leaves OFFBOARD for AUTO.LAND and flies the failsafe (level, descend), and stays there
//!   until the companion asks for OFFBOARD again, with a stream running;
//! - every refusal is a COMMAND_ACK with its result and a STATUSTEXT with the reason.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use mavlink::MavHeader;
use mavlink::dialects::common::*;
use serde::{Deserialize, Serialize};
use skyloop_runtime::launch::Launch;
use skyloop_runtime::monotonic_ns;
use skyloop_types::{HilMavlink, VehicleState, flags};

use super::{Firmware, Flight, VehicleReport};
use skyloop_mavlink_bridge::telemetry::status_texts;
use skyloop_mavlink_bridge::vehicle::offboard::{
    Link, PX4_AUTO, PX4_AUTO_LAND, PX4_MANUAL, PX4_OFFBOARD, ThrustCurve, open_link, px4_mode,
    send, setpoint_of, state_messages,
};
use skyloop_vehicle_link::LinkState;
use skyloop_vehicle_link::sequence::SequenceTracker;

/// The autopilot's flight mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Where it boots; disarmed, on the stand.
    Manual,
    Offboard,
    /// AUTO.LAND: the failsafe descent, or asked for.
    Land,
}

impl Mode {
    fn custom_mode(self) -> u32 {
        match self {
            Self::Manual => px4_mode(PX4_MANUAL, 0),
            Self::Offboard => px4_mode(PX4_OFFBOARD, 0),
            Self::Land => px4_mode(PX4_AUTO, PX4_AUTO_LAND),
        }
    }
}

/// What the autopilot did, for its report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutopilotEvent {
    /// Seconds since boot.
    pub at_s: f64,
    /// The command (`MAV_CMD_...`) or `failsafe`.
    pub what: String,
    /// `MAV_RESULT_...`, or the failsafe's mode.
    pub result: String,
    /// The reason said with a refusal or a failsafe.
    pub reason: Option<String>,
}

/// PX4's rules for an offboard companion, pure: times are seconds since boot.
#[derive(Debug, Clone)]
pub struct Rules {
    cfg: HilMavlink,
    /// PX4's COM_OF_LOSS_T, s.
    loss_s: f64,
    pub mode: Mode,
    pub armed: bool,
    /// Arrival times of the last two setpoints.
    last_two: [Option<f64>; 2],
}

/// The answer to a command: its result and, when refused, why.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub result: MavResult,
    pub reason: Option<String>,
}

impl Verdict {
    fn accepted() -> Self {
        Self {
            result: MavResult::MAV_RESULT_ACCEPTED,
            reason: None,
        }
    }

    fn refused(result: MavResult, reason: impl Into<String>) -> Self {
        Self {
            result,
            reason: Some(reason.into()),
        }
    }
}

/// MAV_CMD_COMPONENT_ARM_DISARM's param2 that forces a disarm in the air (MAVLink's value).
const FORCE_DISARM: f32 = 21196.0;

impl Rules {
    pub fn new(cfg: &HilMavlink, offboard_loss_s: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            loss_s: offboard_loss_s,
            mode: Mode::Manual,
            armed: false,
            last_two: [None, None],
        }
    }

    /// A setpoint arrived at `now`.
    pub fn setpoint(&mut self, now: f64) {
        self.last_two = [self.last_two[1], Some(now)];
    }

    /// Whether a setpoint stream of at least the configured rate runs at `now`.
    pub fn streaming(&self, now: f64) -> bool {
        let period = 1.0 / self.cfg.min_setpoint_rate_hz;
        match self.last_two {
            [Some(a), Some(b)] => b - a <= period && now - b <= period,
            _ => false,
        }
    }

    fn setpoint_age(&self, now: f64) -> Option<f64> {
        self.last_two[1].map(|t| now - t)
    }

    /// Answers a COMMAND_LONG at `now`; `landed`: the vehicle is on the ground.
    pub fn command(&mut self, c: &COMMAND_LONG_DATA, now: f64, landed: bool) -> Verdict {
        use MavResult::*;
        match c.command {
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
                if c.param1 as u32 & custom as u32 == 0 {
                    return Verdict::refused(
                        MAV_RESULT_UNSUPPORTED,
                        "only custom (PX4) modes are supported",
                    );
                }
                match (c.param2 as u8, c.param3 as u8) {
                    (PX4_OFFBOARD, _) if self.streaming(now) => {
                        self.mode = Mode::Offboard;
                        Verdict::accepted()
                    }
                    (PX4_OFFBOARD, _) => Verdict::refused(
                        MAV_RESULT_DENIED,
                        format!(
                            "Offboard rejected: no setpoint stream of {} Hz or more",
                            self.cfg.min_setpoint_rate_hz
                        ),
                    ),
                    (PX4_AUTO, PX4_AUTO_LAND) => {
                        self.mode = Mode::Land;
                        Verdict::accepted()
                    }
                    (main, sub) => Verdict::refused(
                        MAV_RESULT_UNSUPPORTED,
                        format!(
                            "mode {main}.{sub} is not flown by this emulator (offboard and land only)"
                        ),
                    ),
                }
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.mode = Mode::Land;
                Verdict::accepted()
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM if c.param1 >= 0.5 => {
                if self.armed {
                    Verdict::accepted()
                } else if now < self.cfg.preflight_s {
                    Verdict::refused(
                        MAV_RESULT_TEMPORARILY_REJECTED,
                        "Arming denied: system not ready (preflight checks running)",
                    )
                } else if self.mode != Mode::Offboard {
                    Verdict::refused(
                        MAV_RESULT_DENIED,
                        "Arming denied: no pilot, switch to offboard first",
                    )
                } else {
                    self.armed = true;
                    Verdict::accepted()
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if landed || c.param2 == FORCE_DISARM {
                    self.armed = false;
                    Verdict::accepted()
                } else {
                    Verdict::refused(MAV_RESULT_DENIED, "Disarming denied: not landed")
                }
            }
            other => Verdict::refused(
                MAV_RESULT_UNSUPPORTED,
                format!("{other:?} is not supported by this emulator"),
            ),
        }
    }

    /// What to fly at `now`, and the failsafe it just engaged, if any (OFFBOARD lost).
    pub fn fly(&mut self, now: f64) -> (Fly, Option<String>) {
        if !self.armed {
            return (Fly::Stand, None);
        }
        match self.mode {
            Mode::Offboard if self.setpoint_age(now).is_some_and(|a| a <= self.loss_s) => {
                (Fly::Setpoint, None)
            }
            Mode::Offboard => {
                self.mode = Mode::Land;
                let age = self.setpoint_age(now).unwrap_or(f64::INFINITY);
                (
                    Fly::Failsafe,
                    Some(format!(
                        "Failsafe: offboard lost ({:.0} ms without a setpoint), landing",
                        age * 1e3
                    )),
                )
            }
            Mode::Land | Mode::Manual => (Fly::Failsafe, None),
        }
    }

    pub fn heartbeat(&self) -> MavMessage {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let status = match (self.armed, self.mode) {
            (false, _) => MavState::MAV_STATE_STANDBY,
            (true, Mode::Offboard) => MavState::MAV_STATE_ACTIVE,
            (true, _) => MavState::MAV_STATE_CRITICAL,
        };
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.mode.custom_mode(),
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: base,
            system_status: status,
            mavlink_version: 3,
        })
    }
}

/// What the rules say to fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fly {
    Stand,
    /// The newest setpoint.
    Setpoint,
    Failsafe,
}

/// The emulator's firmware over MAVLink: [`Rules`] on the link.
pub struct Px4 {
    link: Link,
    inbox: mpsc::Receiver<(MavHeader, MavMessage)>,
    rules: Rules,
    header: MavHeader,
    curve: ThrustCurve,
    dt_s: f64,
    boot: Instant,
    setpoint: Option<(skyloop_vehicle_link::LinkSetpoint, Instant)>,
    tracker: SequenceTracker,
    next_heartbeat_s: f64,
    events: Vec<AutopilotEvent>,
}

impl Px4 {
    pub fn open(launch: &Launch) -> anyhow::Result<Self> {
        let cfg = &launch.config;
        let m = &cfg.hil.mavlink;
        let (link, inbox) = open_link(&cfg.hil.connect)?;
        tracing::info!(connect = %cfg.hil.connect, system_id = m.system_id, "autopilot (PX4 rules) up, in MANUAL, disarmed");
        Ok(Self {
            link,
            inbox,
            rules: Rules::new(m, cfg.hil.onboard_timeout_s),
            header: MavHeader {
                system_id: m.system_id.into(),
                component_id: m.autopilot_component,
                sequence: 0,
            },
            curve: ThrustCurve::new(&cfg.vehicle, m),
            dt_s: cfg.scenario.dt_s,
            boot: Instant::now(),
            setpoint: None,
            tracker: SequenceTracker::new(skyloop_vehicle_link::state_stride(
                &cfg.hil,
                &cfg.scenario,
            )),
            next_heartbeat_s: 0.0,
            events: Vec::new(),
        })
    }

    fn now(&self) -> f64 {
        self.boot.elapsed().as_secs_f64()
    }

    fn put(&self, msg: &MavMessage) -> anyhow::Result<()> {
        send(&self.link, &self.header, msg)
    }

    fn say(&self, severity: MavSeverity, text: &str) -> anyhow::Result<()> {
        for m in status_texts(severity, text) {
            self.put(&m)?;
        }
        Ok(())
    }

    fn event(&mut self, what: String, result: String, reason: Option<String>) {
        let at_s = self.now();
        match &reason {
            Some(r) => tracing::warn!("autopilot: {what} {result}: {r}"),
            None => tracing::info!("autopilot: {what} {result}"),
        }
        self.events.push(AutopilotEvent {
            at_s,
            what,
            result,
            reason,
        });
    }

    fn handle(
        &mut self,
        msg: MavMessage,
        s: &VehicleState,
        report: &mut VehicleReport,
    ) -> anyhow::Result<()> {
        let ours = |system: u8| system == 0 || u32::from(system) == self.header.system_id;
        match msg {
            MavMessage::SET_ATTITUDE_TARGET(m) if ours(m.target_system) => {
                let mut c = setpoint_of(&m, &self.curve, self.dt_s);
                // Counted by its stamp, flown whatever the stamp: as PX4, the newest setpoint
                // is the one, taken at this tick (a companion's stamps are its own clock's:
                // MAVSDK's are its uptime).
                self.tracker.observe(c.seq.into());
                c.seq = s.header.seq as u32;
                report
                    .first_command_s
                    .get_or_insert(monotonic_ns() as f64 * 1e-9);
                let now = self.now();
                self.rules.setpoint(now);
                self.setpoint = Some((c, Instant::now()));
            }
            MavMessage::COMMAND_LONG(c) if ours(c.target_system) => {
                let landed = s.header.flags & flags::ON_GROUND != 0;
                let now = self.now();
                let v = self.rules.command(&c, now, landed);
                self.put(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result: v.result,
                    ..Default::default()
                }))?;
                if let Some(why) = &v.reason {
                    self.say(MavSeverity::MAV_SEVERITY_WARNING, why)?;
                }
                self.event(
                    format!("{:?}", c.command),
                    format!("{:?}", v.result),
                    v.reason,
                );
            }
            // A TIMESYNC request: answered at once with this clock, the request's stamp echoed.
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                self.put(&MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: monotonic_ns() as i64,
                    ts1: t.ts1,
                    ..Default::default()
                }))?;
            }
            _ => {}
        }
        Ok(())
    }
}

impl Firmware for Px4 {
    fn receive(
        &mut self,
        _: u64,
        s: &VehicleState,
        report: &mut VehicleReport,
    ) -> anyhow::Result<Flight> {
        while let Ok((_, msg)) = self.inbox.try_recv() {
            self.handle(msg, s, report)?;
        }
        report.commands = self.tracker.counts;
        let now = self.now();
        if now >= self.next_heartbeat_s {
            self.next_heartbeat_s = now + skyloop_mavlink_bridge::HEARTBEAT_PERIOD_S;
            self.put(&self.rules.heartbeat())?;
        }
        let (fly, failsafe) = self.rules.fly(now);
        if let Some(why) = failsafe {
            self.say(MavSeverity::MAV_SEVERITY_CRITICAL, &why)?;
            self.event("failsafe".into(), "AUTO.LAND".into(), Some(why));
            // The change of mode is news: the companion hears it now, not at the next beat.
            self.put(&self.rules.heartbeat())?;
        }
        Ok(match (fly, self.setpoint) {
            (Fly::Setpoint, Some((c, _))) => Flight::Setpoint(c.to_setpoint(self.dt_s)),
            (Fly::Failsafe, _) => Flight::Failsafe,
            _ => Flight::Stand,
        })
    }

    fn command_age(&self) -> Option<Duration> {
        self.setpoint.map(|(_, at)| at.elapsed())
    }

    fn send(&mut self, s: &VehicleState, _end: bool) -> anyhow::Result<()> {
        for m in state_messages(&LinkState::from_state(s, 0, 0, 0), self.dt_s) {
            self.put(&m)?;
        }
        Ok(())
    }

    fn close(self, run_dir: &Path) -> anyhow::Result<()> {
        let path = run_dir.join(EVENTS_FILE);
        std::fs::write(&path, serde_json::to_vec_pretty(&self.events)?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

/// The autopilot's commands and failsafes, in the run folder.
pub const EVENTS_FILE: &str = "autopilot.json";

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_mavlink_bridge::vehicle::offboard::{armed, px4_main_mode};

    fn rules() -> Rules {
        Rules::new(&HilMavlink::default(), 0.1)
    }

    fn cmd(command: MavCmd, param1: f32, param2: f32) -> COMMAND_LONG_DATA {
        COMMAND_LONG_DATA {
            command,
            param1,
            param2,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }
    }

    fn offboard() -> COMMAND_LONG_DATA {
        cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, f32::from(PX4_OFFBOARD))
    }

    fn arm() -> COMMAND_LONG_DATA {
        cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
    }

    #[test]
    fn offboard_needs_a_stream_of_two_hertz() {
        let mut r = rules();
        assert_eq!(
            r.command(&offboard(), 1.0, true).result,
            MavResult::MAV_RESULT_DENIED
        );
        // One setpoint is no stream; two 0.6 s apart are under 2 Hz.
        r.setpoint(1.0);
        assert_eq!(
            r.command(&offboard(), 1.0, true).result,
            MavResult::MAV_RESULT_DENIED
        );
        r.setpoint(1.6);
        assert_eq!(
            r.command(&offboard(), 1.6, true).result,
            MavResult::MAV_RESULT_DENIED
        );
        r.setpoint(2.0);
        assert_eq!(
            r.command(&offboard(), 2.0, true).result,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(r.mode, Mode::Offboard);
        // A stream that stopped 0.6 s ago is no stream.
        let mut late = rules();
        late.setpoint(1.0);
        late.setpoint(1.1);
        assert_eq!(
            late.command(&offboard(), 1.7, true).result,
            MavResult::MAV_RESULT_DENIED
        );
    }

    #[test]
    fn arming_is_refused_until_ready_and_in_offboard() {
        let mut r = rules();
        let preflight = HilMavlink::default().preflight_s;
        assert_eq!(
            r.command(&arm(), preflight / 2.0, true).result,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        );
        let v = r.command(&arm(), preflight + 1.0, true);
        assert_eq!(v.result, MavResult::MAV_RESULT_DENIED);
        assert!(v.reason.unwrap().contains("offboard"));
        assert!(!r.armed);
        let t = preflight + 1.0;
        r.setpoint(t);
        r.setpoint(t + 0.01);
        assert_eq!(
            r.command(&offboard(), t + 0.01, true).result,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            r.command(&arm(), t + 0.02, true).result,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert!(r.armed);
        assert_eq!(r.fly(t + 0.02).0, Fly::Setpoint);
        // In the air, a disarm is refused unless forced.
        let disarm = cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0);
        assert_eq!(
            r.command(&disarm, t + 0.03, false).result,
            MavResult::MAV_RESULT_DENIED
        );
        let force = cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM);
        assert_eq!(
            r.command(&force, t + 0.03, false).result,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(r.fly(t + 0.03).0, Fly::Stand);
    }

    #[test]
    fn losing_the_stream_lands_until_offboard_is_asked_again() {
        let mut r = rules();
        for i in 0..10 {
            r.setpoint(1.0 + 0.004 * f64::from(i));
        }
        r.command(&offboard(), 1.04, true);
        r.command(&arm(), 1.04, true);
        assert_eq!(
            r.fly(1.1).0,
            Fly::Setpoint,
            "60 ms without a setpoint: still within 100 ms"
        );
        let (fly, why) = r.fly(1.2);
        assert_eq!(fly, Fly::Failsafe);
        assert!(why.unwrap().contains("offboard lost"));
        assert_eq!(r.mode, Mode::Land);
        let MavMessage::HEARTBEAT(h) = r.heartbeat() else {
            unreachable!()
        };
        assert_eq!(h.system_status, MavState::MAV_STATE_CRITICAL);
        assert!(armed(&h));
        assert_eq!(px4_main_mode(h.custom_mode), PX4_AUTO);
        // Setpoints again: still landing, until the companion asks.
        r.setpoint(2.0);
        r.setpoint(2.004);
        assert_eq!(r.fly(2.004), (Fly::Failsafe, None));
        assert_eq!(
            r.command(&offboard(), 2.004, false).result,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(r.fly(2.005).0, Fly::Setpoint);
    }

    #[test]
    fn other_commands_and_modes_are_unsupported_with_a_reason() {
        let mut r = rules();
        let takeoff = cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0);
        let v = r.command(&takeoff, 1.0, true);
        assert_eq!(v.result, MavResult::MAV_RESULT_UNSUPPORTED);
        assert!(v.reason.is_some());
        let posctl = cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 3.0);
        assert_eq!(
            r.command(&posctl, 1.0, true).result,
            MavResult::MAV_RESULT_UNSUPPORTED
        );
    }
}
