//! The bridge's end of a MAVLink vehicle link (`hil.link = "mavlink"`): the ground graph as an
//! offboard companion computer to a PX4 or ArduPilot autopilot.
//!
//! It beats as an onboard controller at 1 Hz, streams every setpoint as SET_ATTITUDE_TARGET,
//! and only once the stream has run `hil.mavlink.stream_before_offboard_s` asks for OFFBOARD
//! (ArduPilot: GUIDED_NOGPS) and
//! then for arming, again every `hil.mavlink.retry_s` until the autopilot says yes (and again
//! after a failsafe took it out of OFFBOARD). The autopilot's ATTITUDE_QUATERNION and
//! LOCAL_POSITION_NED of one tick become one state; TIMESYNC measures the round trip. What the
//! autopilot says (acks, STATUSTEXT, mode changes) goes to the log.

use std::sync::{Mutex, mpsc};
use std::time::{Duration, Instant};

use mavlink::MavHeader;
use mavlink::dialects::common::*;
use skyloop_runtime::monotonic_ns;
use skyloop_types::{Config, HilMavlink, flags};

use super::offboard::{
    Link, StateJoin, ThrustCurve, armed, in_offboard, offboard_request, open_link, send,
    setpoint_message,
};
use skyloop_vehicle_link::{Heard, LinkSample as _, LinkSetpoint, Transport};

/// What the companion knows of the autopilot and its own requests.
#[derive(Debug, Default)]
struct Handshake {
    /// When the first and the latest setpoint went out (s since the link opened).
    first_sent_s: Option<f64>,
    last_sent_s: f64,
    /// From the autopilot's heartbeats and acks.
    armed: bool,
    offboard: bool,
    failsafe: bool,
    next_ask_s: f64,
    next_heartbeat_s: f64,
    next_timesync_s: f64,
}

pub struct Companion {
    link: Link,
    inbox: Mutex<mpsc::Receiver<(MavHeader, MavMessage)>>,
    join: Mutex<StateJoin>,
    handshake: Mutex<Handshake>,
    header: MavHeader,
    autopilot: (u8, u8),
    cfg: HilMavlink,
    curve: ThrustCurve,
    dt_s: f64,
    steps: u64,
    opened: Instant,
}

impl Companion {
    pub fn open(config: &Config) -> anyhow::Result<Self> {
        let hil = &config.hil;
        let m = &hil.mavlink;
        let (link, inbox) = open_link(&hil.listen)?;
        tracing::info!(listen = %hil.listen, system_id = m.system_id, "MAVLink vehicle link open: the ground is the autopilot's offboard companion");
        Ok(Self {
            link,
            inbox: Mutex::new(inbox),
            join: Mutex::new(StateJoin::default()),
            handshake: Mutex::new(Handshake::default()),
            header: MavHeader {
                system_id: m.system_id.into(),
                component_id: m.companion_component,
                sequence: 0,
            },
            autopilot: (m.system_id, m.autopilot_component),
            cfg: m.clone(),
            curve: ThrustCurve::new(&config.vehicle, m),
            dt_s: config.scenario.dt_s,
            steps: config.scenario.steps(),
            opened: Instant::now(),
        })
    }

    fn now(&self) -> f64 {
        self.opened.elapsed().as_secs_f64()
    }

    fn put(&self, msg: &MavMessage) -> anyhow::Result<()> {
        send(&self.link, &self.header, msg)
    }

    fn command(&self, command: MavCmd, params: [f32; 3]) -> anyhow::Result<()> {
        let [param1, param2, param3] = params;
        self.put(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            param1,
            param2,
            param3,
            target_system: self.autopilot.0,
            target_component: self.autopilot.1,
            ..Default::default()
        }))
    }

    /// One message from the autopilot: a state once both halves of a tick came.
    fn hear(&self, header: MavHeader, msg: &MavMessage) -> anyhow::Result<Option<Heard>> {
        if header.system_id != u32::from(self.autopilot.0) {
            return Ok(None);
        }
        let mut h = self.handshake.lock().expect("handshake lock");
        match msg {
            MavMessage::HEARTBEAT(b) if header.component_id == self.autopilot.1 => {
                let armed = armed(b);
                let offboard = in_offboard(self.cfg.autopilot, b.custom_mode);
                let failsafe = matches!(
                    b.system_status,
                    MavState::MAV_STATE_CRITICAL | MavState::MAV_STATE_EMERGENCY
                );
                if (armed, offboard, failsafe) != (h.armed, h.offboard, h.failsafe) {
                    tracing::info!(
                        armed,
                        offboard,
                        failsafe,
                        custom_mode = b.custom_mode,
                        "autopilot heartbeat"
                    );
                }
                (h.armed, h.offboard, h.failsafe) = (armed, offboard, failsafe);
            }
            MavMessage::COMMAND_ACK(a) => {
                let yes = a.result == MavResult::MAV_RESULT_ACCEPTED;
                match a.command {
                    MavCmd::MAV_CMD_DO_SET_MODE if yes => (h.offboard, h.failsafe) = (true, false),
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM if yes => h.armed = true,
                    _ => {}
                }
                if yes {
                    // The next step of the handshake need not wait for the retry period.
                    h.next_ask_s = 0.0;
                    tracing::info!(command = ?a.command, "the autopilot accepted");
                } else {
                    tracing::warn!(command = ?a.command, result = ?a.result, "the autopilot refused");
                }
            }
            MavMessage::STATUSTEXT(t) => {
                tracing::warn!(
                    "autopilot says: {}",
                    t.text.to_str().unwrap_or("(not UTF-8)")
                );
            }
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                // The autopilot's own request (PX4 syncs its clock to a companion's).
                drop(h);
                self.put(&MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: monotonic_ns() as i64,
                    ts1: t.ts1,
                    ..Default::default()
                }))?;
            }
            MavMessage::TIMESYNC(t) => {
                let rtt_ns = (monotonic_ns() as i64).saturating_sub(t.ts1);
                if rtt_ns > 0 {
                    return Ok(Some(Heard::RoundTrip((rtt_ns as u64).div_ceil(1000))));
                }
            }
            MavMessage::ATTITUDE_QUATERNION(_) | MavMessage::LOCAL_POSITION_NED(_) => {
                let failsafe = h.failsafe || (h.armed && !h.offboard);
                drop(h);
                let joined = self.join.lock().expect("join lock").take(msg, self.dt_s);
                return Ok(joined.map(|mut s| {
                    s.flags = flags::VALID;
                    if failsafe {
                        s.flags |= flags::FAILSAFE;
                    }
                    if u64::from(s.seq) >= self.steps {
                        s.flags |= flags::END;
                    }
                    match s.check() {
                        Ok(()) => Heard::State(s),
                        Err(why) => Heard::Corrupt(why),
                    }
                }));
            }
            _ => {}
        }
        Ok(None)
    }
}

impl Transport<LinkSetpoint> for Companion {
    fn receive(&self, timeout: Duration) -> anyhow::Result<Option<Heard>> {
        let deadline = Instant::now() + timeout;
        let inbox = self.inbox.lock().expect("inbox lock");
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let (header, msg) = match inbox.recv_timeout(left) {
                Ok(m) => m,
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    anyhow::bail!("the MAVLink vehicle link closed")
                }
            };
            if let Some(heard) = self.hear(header, &msg)? {
                return Ok(Some(heard));
            }
        }
    }

    fn send(&self, c: &LinkSetpoint) -> anyhow::Result<()> {
        let origin = self.join.lock().expect("join lock").origin_ms();
        self.put(&setpoint_message(
            c,
            &self.curve,
            self.autopilot,
            origin,
            self.dt_s,
        ))?;
        let now = self.now();
        let mut h = self.handshake.lock().expect("handshake lock");
        h.first_sent_s.get_or_insert(now);
        h.last_sent_s = now;
        Ok(())
    }

    fn service(&self) -> anyhow::Result<()> {
        let now = self.now();
        let mut h = self.handshake.lock().expect("handshake lock");
        let mut out = Vec::new();
        if now >= h.next_heartbeat_s {
            h.next_heartbeat_s = now + crate::HEARTBEAT_PERIOD_S;
            out.push(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        if self.cfg.timesync_hz > 0.0 && now >= h.next_timesync_s {
            h.next_timesync_s = now + 1.0 / self.cfg.timesync_hz;
            out.push(MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: 0,
                ts1: monotonic_ns() as i64,
                ..Default::default()
            }));
        }
        // Ask only while the stream runs: without it the autopilot must refuse.
        let streaming = h
            .first_sent_s
            .is_some_and(|first| now - first >= self.cfg.stream_before_offboard_s)
            && now - h.last_sent_s <= 1.0 / self.cfg.min_setpoint_rate_hz;
        let ask = if !streaming || now < h.next_ask_s {
            None
        } else if !h.offboard {
            let (mode, sub) = offboard_request(self.cfg.autopilot);
            Some((
                MavCmd::MAV_CMD_DO_SET_MODE,
                [
                    MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
                    mode,
                    sub,
                ],
            ))
        } else if !h.armed {
            Some((MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]))
        } else {
            None
        };
        if ask.is_some() {
            h.next_ask_s = now + self.cfg.retry_s;
        }
        drop(h);
        for m in &out {
            self.put(m)?;
        }
        if let Some((command, params)) = ask {
            tracing::info!(?command, "asking the autopilot");
            self.command(command, params)?;
        }
        Ok(())
    }

    fn close(self) -> anyhow::Result<()> {
        Ok(())
    }
}
