//! What the endpoint sends: each message framed and counted, the telemetry at its groups'
//! rates, acknowledgements, and refusals said (STATUSTEXT) at a bounded rate.

use mavlink::MavHeader;
use mavlink::dialects::common::{COMMAND_ACK_DATA, MavCmd, MavMessage, MavResult, MavSeverity};
use skyloop_bridge::command::Rejection;
use skyloop_bridge::rate::RateLimiter;

use super::{Endpoint, REFUSAL_TEXT_HZ};
use crate::telemetry;

impl Endpoint<'_> {
    pub(super) fn send(&mut self, msg: &MavMessage) {
        let cfg = &self.setup.config.mavlink;
        let header = MavHeader {
            system_id: u32::from(cfg.system_id),
            component_id: cfg.component_id,
            sequence: 0,
        };
        // A station that is not there (nothing listens on the UDP port) must not stop the graph.
        match self.link.send(&header, msg) {
            Ok(()) => self.counts.sent += 1,
            Err(e) => tracing::debug!("MAVLink send: {e}"),
        }
    }

    /// Telemetry, each group as its rate allows.
    pub(super) fn stream(&mut self) {
        let now = Self::now();
        let home = &self.setup.config.mavlink.home;
        if self.limits.heartbeat.ready(now) {
            self.send(&telemetry::heartbeat(&self.vehicle));
        }
        if self.limits.status.ready(now) {
            for m in telemetry::status(&self.vehicle, &self.setup.config.commands) {
                self.send(&m);
            }
            self.send_mission_current();
        }
        if self.limits.home.ready(now) {
            self.send(&telemetry::home_position(home));
        }
        let Some(s) = self.vehicle.state else {
            return;
        };
        // The vehicle's time since its flight began, as an autopilot stamps its estimates (it is
        // the vehicle's boot, as far as a station can tell): a station plots the flight's own time,
        // and one stamp names one state.
        let boot = (s.header.t_sim_ns / 1_000_000) as u32;
        if self.limits.attitude.ready(now) {
            for m in telemetry::attitude(&s, boot) {
                self.send(&m);
            }
        }
        if self.limits.position.ready(now) {
            for m in telemetry::position(&s, home, boot) {
                self.send(&m);
            }
        }
    }

    /// The checker refused: acknowledged DENIED, counted by the rejection's name
    /// (`OutsideGeofence`, `TooSoon`, ...), and said.
    pub(super) fn rejected(&mut self, ack: Option<MavCmd>, why: &Rejection) {
        let name = format!("{why:?}");
        let kind = name.split(['(', ' ', '{']).next().unwrap_or("Rejected");
        self.refuse(ack, MavResult::MAV_RESULT_DENIED, kind, &why.to_string())
    }

    pub(super) fn ack(&mut self, command: MavCmd, result: MavResult) {
        self.send(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            ..Default::default()
        }));
    }

    /// A refusal: acknowledged (when the message is a command), counted, and said in a
    /// STATUSTEXT (and the log) unless one of its kind was said within 1 / [`REFUSAL_TEXT_HZ`].
    pub(super) fn refuse(&mut self, ack: Option<MavCmd>, result: MavResult, kind: &str, why: &str) {
        *self.counts.refused.entry(kind.to_string()).or_default() += 1;
        if let Some(cmd) = ack {
            self.ack(cmd, result);
        }
        tracing::warn!("MAVLink command refused: {why}");
        self.tell(
            kind,
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("refused: {why}"),
        );
    }

    /// A STATUSTEXT of `kind`, unless one of its kind was said within 1 / [`REFUSAL_TEXT_HZ`]:
    /// a flood of bad requests must not become a flood of texts.
    pub(super) fn tell(&mut self, kind: &str, severity: MavSeverity, text: &str) {
        let now = Self::now();
        let due = self
            .said
            .entry(kind.to_string())
            .or_insert_with(|| RateLimiter::new(REFUSAL_TEXT_HZ))
            .ready(now);
        if !due {
            return;
        }
        for m in telemetry::status_texts(severity, text) {
            self.send(&m);
        }
    }

    pub(super) fn say(&mut self, severity: MavSeverity, text: &str) {
        tracing::info!("{text}");
        for m in telemetry::status_texts(severity, text) {
            self.send(&m);
        }
    }
}
