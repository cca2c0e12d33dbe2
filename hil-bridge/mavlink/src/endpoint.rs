//! The MAVLink endpoint node (`kind = "mavlink"`): the running graph as a PX4 multicopter to a
//! ground station (QGroundControl, MAVProxy, MAVSDK, pymavlink), in PX4's modes
//! ([`profile`](crate::profile)).
//!
//! Out, at the configured rates: HEARTBEAT, SYS_STATUS and EXTENDED_SYS_STATE (and
//! MISSION_CURRENT with them), ATTITUDE and ATTITUDE_QUATERNION, LOCAL_POSITION_NED and
//! GLOBAL_POSITION_INT, HOME_POSITION. In: the commands of [`commands`](crate::commands), each
//! checked by the Zenoh gateway's [`Checker`] and answered with COMMAND_ACK (and a STATUSTEXT
//! saying why, when refused); the parameter ([`params`](crate::params)) and mission
//! ([`mission`](crate::mission)) protocols; MAVLink-FTP, answered with a NAK. What an autopilot
//! decides by itself is decided here too, and checked the same way: a takeoff that reached its
//! height holds, an uploaded mission flies item by item, a landed vehicle disarms. Only what
//! the checker accepts reaches shared memory, as the same `command` sample a Zenoh station's
//! command becomes. The shared-memory side never waits for the link.

mod auto;
mod link;
mod out;

use std::collections::{BTreeMap, VecDeque};

use mavlink::MavHeader;
use mavlink::dialects::common::*;
use serde::Serialize;
use skyloop_bridge::command::{Checker, Context, Rejection};
use skyloop_bridge::rate::RateLimiter;
use skyloop_bridge::unix_ns;
use skyloop_runtime::{
    HeartbeatPublisher, NodeOptions, NodeStatus, Publisher, Runtime, Subscriber, SubscriberOptions,
    monotonic_ns, shell,
};
use skyloop_types::topics::{COMMAND, REFERENCE, STATE};
use skyloop_types::{GuidanceCommand, command_kind, flags, source};

use crate::commands::{Body, Decoder, Group, Request};
use crate::mission::{Mission, Reply};
use crate::params::{self, Params, SetOutcome};
use crate::profile::Flight;
use crate::telemetry::{self, Vehicle};
use auto::Run;
use link::{Link, Read};

/// A station is alive while its heartbeats come at least this often (MAVLink's convention: a
/// link is lost after about three missed 1 Hz heartbeats).
const STATION_TIMEOUT_S: f64 = 3.0;
/// Most inbound messages served per loop: a flood cannot starve the telemetry.
const INBOUND_PER_LOOP: usize = 64;
/// Refusals of one kind are said (STATUSTEXT) at most this often: a flood of bad commands must
/// not become a flood of texts. Each command is still acknowledged, and every refusal counted.
const REFUSAL_TEXT_HZ: f64 = 2.0;
/// What the endpoint reports at the end, in the run folder.
pub const LINK_FILE: &str = "mavlink-link.json";

/// What the endpoint needs to join a graph; [`LINK_FILE`] goes to its run folder.
use skyloop_bridge::Setup;

/// The link's counters, written to [`LINK_FILE`] when the endpoint stops.
#[derive(Debug, Default, Serialize)]
pub struct LinkCounts {
    pub sent: u64,
    pub received: u64,
    pub commands_accepted: u64,
    /// Refused requests by reason: the checker's rejection (`OutsideGeofence`, `TooSoon`,
    /// ...), or `Unsupported`, `Invalid`, `NotForUs`.
    pub refused: BTreeMap<String, u64>,
    /// Frames that did not become a message, by reason ([`crate::udp::Dropped`]: `BadCrc`, `Truncated`,
    /// `UnknownId`, `Unsigned`, `BadSignature`, `Garbage`, ...). Counted on UDP links, which the
    /// endpoint frames itself; over TCP and serial rust-mavlink's reader skips them unseen.
    pub dropped: BTreeMap<String, u64>,
    /// Read errors of a TCP or serial link.
    pub unreadable: u64,
    /// The uploaded mission's items reached, in the order MISSION_ITEM_REACHED said them.
    pub mission_reached: Vec<u16>,
}

pub fn run(setup: &Setup) -> anyhow::Result<()> {
    let cfg = &setup.config.mavlink;
    let rt = Runtime::new(NodeOptions::new(
        &setup.vehicle,
        &setup.prefix,
        skyloop_runtime::launch::node_name("mavlink"),
    ))?;
    let mut heartbeat = HeartbeatPublisher::new(&rt, source::BRIDGE, shell::HEARTBEAT_PERIOD)?;
    let signing = cfg.signing_key_bytes();
    let link = Link::open(&cfg.connect, signing)?;
    tracing::info!(connect = %cfg.connect, system_id = cfg.system_id, signed = signing.is_some(), "MAVLink endpoint up (PX4 multicopter profile)");
    let sub = |depth| SubscriberOptions {
        buffer_size: depth,
        history: 1,
        ..Default::default()
    };
    let state = rt.subscriber_with(&STATE, sub(16))?;
    let mission = Mission::new(&cfg.mission);
    let mut ep = Endpoint {
        reference: rt.subscriber_with(&REFERENCE, sub(4))?,
        commanded: rt.subscriber_with(&COMMAND, sub(16))?,
        commands: rt.publisher(&COMMAND)?,
        checker: Checker::new(&setup.config.commands, &setup.config.mission),
        vehicle: Vehicle::new(setup.config.mission.start_landed),
        limits: Limits::new(&cfg.rates_hz),
        stations: BTreeMap::new(),
        said: BTreeMap::new(),
        seq: 0,
        counts: LinkCounts::default(),
        params: Params::new(&setup.config),
        mission_state: MissionState::MISSION_STATE_NO_MISSION,
        mission,
        run: None,
        own: VecDeque::new(),
        takeoff_z: None,
        landing: false,
        ground_since: None,
        before_hold: None,
        version: telemetry::autopilot_version(
            env!("CARGO_PKG_VERSION"),
            telemetry::uid(&setup.vehicle, cfg.system_id),
        ),
        link: &link,
        setup,
    };
    skyloop_bridge::beside_the_graph(&state, |states| {
        if let Some(&s) = states.last() {
            ep.vehicle.state = Some(s);
        }
        ep.poll()?;
        ep.autopilot()?;
        ep.stream();
        ep.serve()?;
        let tick = ep.vehicle.state.map_or(0, |s| s.header.seq);
        heartbeat.tick(NodeStatus::Running, tick)?;
        Ok(())
    })?;
    setup.write_report(LINK_FILE, &ep.counts)
}

/// One rate limiter per telemetry group.
struct Limits {
    heartbeat: RateLimiter,
    status: RateLimiter,
    attitude: RateLimiter,
    position: RateLimiter,
    home: RateLimiter,
}

impl Limits {
    fn new(r: &skyloop_types::MavlinkRates) -> Self {
        Self {
            heartbeat: RateLimiter::new(r.heartbeat),
            status: RateLimiter::new(r.status),
            attitude: RateLimiter::new(r.attitude),
            position: RateLimiter::new(r.position),
            home: RateLimiter::new(r.home),
        }
    }

    /// The group's limiter and its configured rate in `c`.
    fn group(&mut self, g: Group, c: &skyloop_types::MavlinkRates) -> (&mut RateLimiter, f64) {
        match g {
            Group::Status => (&mut self.status, c.status),
            Group::Attitude => (&mut self.attitude, c.attitude),
            Group::Position => (&mut self.position, c.position),
            Group::Home => (&mut self.home, c.home),
        }
    }
}

/// Most own commands remembered while they come back on the command topic.
const OWN_MEMORY: usize = 64;

struct Endpoint<'a> {
    reference: Subscriber<skyloop_types::Reference>,
    /// Every command that reached the mission, from any station: a Zenoh station's changes
    /// what the heartbeat reports, and pauses an uploaded mission.
    commanded: Subscriber<GuidanceCommand>,
    commands: Publisher<GuidanceCommand>,
    checker: Checker,
    vehicle: Vehicle,
    limits: Limits,
    /// Ground stations by system id, with when their last heartbeat came (monotonic s).
    stations: BTreeMap<u32, f64>,
    /// Per kind of refusal, when it may next be said.
    said: BTreeMap<String, RateLimiter>,
    seq: u64,
    counts: LinkCounts,
    params: Params,
    mission: Mission,
    mission_state: MissionState,
    /// The uploaded mission in flight (AUTO.MISSION); `None` when not flying it.
    run: Option<Run>,
    /// The commands this endpoint published, until they come back on the command topic.
    own: VecDeque<GuidanceCommand>,
    /// The height a takeoff climbs to; reached, the vehicle holds (AUTO.LOITER), as PX4's.
    takeoff_z: Option<f64>,
    /// The last command flown was a landing (AUTO.LAND, AUTO.RTL, a mission's land item): on
    /// the ground, the vehicle disarms after `COM_DISARM_LAND`.
    landing: bool,
    /// Since when the landed vehicle has been on the ground (monotonic s).
    ground_since: Option<f64>,
    /// What was flown before a Zenoh station's hold or landing, for its resume.
    before_hold: Option<Flight>,
    version: MavMessage,
    link: &'a Link,
    setup: &'a Setup,
}

/// Who sent a command the endpoint flies.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sender {
    /// A station on the link, by system id.
    Station(u32),
    /// The endpoint itself, as an autopilot: a mission item, the disarm after a landing.
    Autopilot,
}

impl Endpoint<'_> {
    fn now() -> f64 {
        monotonic_ns() as f64 * 1e-9
    }

    fn poll(&mut self) -> anyhow::Result<()> {
        if let Some(r) = self.reference.latest()? {
            self.vehicle.reference = Some(r);
        }
        while let Some(c) = self.commanded.next()? {
            if let Some(i) = self.own.iter().position(|o| *o == c) {
                self.own.drain(..=i);
                continue;
            }
            self.foreign(&c);
        }
        let flagged = |f: u32| f & flags::FAILSAFE != 0;
        self.vehicle.failsafe = self.vehicle.state.is_some_and(|s| flagged(s.header.flags))
            || self
                .vehicle
                .reference
                .is_some_and(|r| flagged(r.header.flags));
        Ok(())
    }

    /// A command another station (the Zenoh gateway) got flown: what the heartbeat reports
    /// follows it, and an uploaded mission pauses.
    fn foreign(&mut self, c: &GuidanceCommand) {
        let flight = match c.kind {
            command_kind::GOTO | command_kind::HOLD => Some(Flight::Hold),
            command_kind::TAKEOFF => Some(Flight::Takeoff),
            command_kind::LAND => Some(Flight::Land),
            command_kind::RTL => Some(Flight::Rtl),
            command_kind::MISSION | command_kind::TRAJECTORY => Some(Flight::Mission),
            command_kind::RESUME => self.before_hold.take().or(Some(Flight::Hold)),
            _ => None,
        };
        if matches!(
            c.kind,
            command_kind::HOLD | command_kind::LAND | command_kind::RTL
        ) {
            self.before_hold = Some(self.vehicle.flight);
        }
        self.flown(c, flight, false);
    }

    /// Bookkeeping of a command flown, this endpoint's or another station's.
    fn flown(&mut self, c: &GuidanceCommand, flight: Option<Flight>, mission_item: bool) {
        if !mission_item && c.kind != command_kind::ARM && self.run.take().is_some() {
            self.mission_state = MissionState::MISSION_STATE_PAUSED;
        }
        match c.kind {
            command_kind::TAKEOFF => {
                self.takeoff_z = Some(c.p[2]);
                self.landing = false;
            }
            command_kind::LAND | command_kind::RTL => {
                self.takeoff_z = None;
                self.landing = true;
            }
            command_kind::ARM => {}
            _ => {
                self.takeoff_z = None;
                self.landing = false;
            }
        }
        if let Some(f) = flight
            && f != self.vehicle.flight
        {
            self.vehicle.flight = f;
            // A change of mode is news: the stations hear it now, not at the next beat.
            self.send(&telemetry::heartbeat(&self.vehicle));
        }
    }

    /// Through the checker, then to shared memory; the vehicle then flies `flight`.
    fn fly(
        &mut self,
        body: Body,
        sender: Sender,
        flight: Option<Flight>,
    ) -> Result<GuidanceCommand, Rejection> {
        let cfg = &self.setup.config.mavlink;
        self.seq += 1;
        let now = Self::now();
        let (station, alive) = match sender {
            Sender::Station(id) => (
                format!("mavlink-{id}"),
                self.stations
                    .get(&id)
                    .is_some_and(|&t| now - t < STATION_TIMEOUT_S),
            ),
            // The endpoint's own decisions are the autopilot's, alive as long as it runs.
            Sender::Autopilot => ("mavlink-autopilot".to_string(), true),
        };
        let now_unix_ns = unix_ns();
        let command = body.into_command(&station, self.seq, now_unix_ns, cfg.command_ttl_ms);
        let ctx = Context {
            state: self.vehicle.state.as_ref(),
            reference: self.vehicle.reference.as_ref(),
            now_unix_ns,
            now_mono_s: now,
            station_alive: alive,
        };
        let out = self.checker.check(&command, &ctx)?;
        let t_pub_ns = self
            .commands
            .publish_stamped(out)
            .map_err(|e| Rejection::Internal(e.to_string()))?;
        let mut sent = out;
        sent.header.t_pub_ns = t_pub_ns;
        self.own.push_back(sent);
        if self.own.len() > OWN_MEMORY {
            self.own.pop_front();
        }
        self.counts.commands_accepted += 1;
        tracing::info!(%station, kind = out.kind, "MAVLink command accepted");
        self.flown(&out, flight, sender == Sender::Autopilot);
        Ok(out)
    }

    /// What an autopilot decides by itself: a takeoff that reached its height holds, the
    /// uploaded mission flies item by item, and a landed vehicle disarms.
    fn autopilot(&mut self) -> anyhow::Result<()> {
        let now = Self::now();
        let r = self.mission.tick(now);
        self.reply(r);
        let Some(s) = self.vehicle.state else {
            return Ok(());
        };
        let radius = self.params.get(params::ACCEPTANCE_RADIUS);
        if self.vehicle.flight == Flight::Takeoff
            && let Some(z) = self.takeoff_z
            && (s.p[2] - z).abs() <= radius
        {
            self.takeoff_z = None;
            self.flown_flight(Flight::Hold);
        }
        if self.run.is_some() && self.vehicle.flight == Flight::Mission {
            self.fly_mission(now, &s);
        }
        self.disarm_when_landed(now, &s);
        Ok(())
    }

    /// The flight reported changes without a command (a takeoff became a hold).
    fn flown_flight(&mut self, f: Flight) {
        if f != self.vehicle.flight {
            self.vehicle.flight = f;
            self.send(&telemetry::heartbeat(&self.vehicle));
        }
    }

    /// What the mission protocol answered.
    fn reply(&mut self, r: Reply) {
        for m in &r.send {
            self.send(m);
        }
        if let Some(why) = r.say {
            *self.counts.refused.entry("Mission".into()).or_default() += 1;
            self.tell("Mission", MavSeverity::MAV_SEVERITY_WARNING, &why);
        }
        if r.changed {
            self.run = None;
            self.mission_state = if self.mission.items().is_empty() {
                MissionState::MISSION_STATE_NO_MISSION
            } else {
                MissionState::MISSION_STATE_NOT_STARTED
            };
            self.send_mission_current();
        }
    }

    /// Why the stored mission may not change now.
    fn busy(&self) -> Option<&'static str> {
        (self.run.is_some() && self.vehicle.flight == Flight::Mission)
            .then_some("the mission is being flown: switch to AUTO.LOITER first")
    }

    /// What the stations sent, at most [`INBOUND_PER_LOOP`] reads.
    fn serve(&mut self) -> anyhow::Result<()> {
        for _ in 0..INBOUND_PER_LOOP {
            match self.link.read() {
                Read::Nothing => break,
                Read::Frames(frames) => {
                    for frame in frames {
                        match frame {
                            Ok((header, msg)) => {
                                self.counts.received += 1;
                                self.handle(header, &msg)?;
                            }
                            Err(why) => {
                                *self.counts.dropped.entry(why.name().into()).or_default() += 1;
                            }
                        }
                    }
                }
                Read::Unreadable(e) => {
                    self.counts.unreadable += 1;
                    tracing::debug!("unreadable MAVLink frame: {e}");
                }
            }
        }
        Ok(())
    }

    fn handle(&mut self, header: MavHeader, msg: &MavMessage) -> anyhow::Result<()> {
        let cfg = &self.setup.config.mavlink;
        let from = (header.system_id as u8, header.component_id);
        let decoder = Decoder {
            system_id: cfg.system_id,
            component_id: cfg.component_id,
            home: &cfg.home,
            reference: self.vehicle.reference.as_ref(),
            version: &self.version,
            takeoff_alt_m: self.params.get(params::TAKEOFF_ALT),
            acceptance_radius_m: self.params.get(params::ACCEPTANCE_RADIUS),
        };
        let now = Self::now();
        match decoder.decode(msg, from) {
            Request::StationHeartbeat => {
                if self.stations.insert(header.system_id, now).is_none() {
                    tracing::info!(system_id = header.system_id, "ground station connected");
                }
            }
            Request::Answer { ack, send } => {
                for m in &send {
                    self.send(m);
                }
                if let Some(cmd) = ack {
                    self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED);
                }
            }
            Request::Interval { group, rate_hz } => {
                let rates = &self.setup.config.mavlink.rates_hz;
                let (limiter, configured) = self.limits.group(group, rates);
                *limiter = RateLimiter::new(rate_hz.unwrap_or(configured));
                self.ack(
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    MavResult::MAV_RESULT_ACCEPTED,
                );
            }
            Request::Refuse { ack, result, why } => {
                let kind = if result == MavResult::MAV_RESULT_UNSUPPORTED {
                    "Unsupported"
                } else {
                    "Invalid"
                };
                self.refuse(ack, result, kind, &why)
            }
            Request::Fly {
                command,
                ack,
                flight,
                say,
            } => match self.fly(command, Sender::Station(header.system_id), flight) {
                Ok(_) => {
                    if let Some(cmd) = ack {
                        self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED);
                    }
                    if let Some(text) = say {
                        self.tell("Info", MavSeverity::MAV_SEVERITY_INFO, &text);
                    }
                }
                Err(why) => self.rejected(ack, &why),
            },
            Request::StartMission { ack, first } => {
                self.start_mission(header.system_id, ack, first)
            }
            Request::SetCurrent { ack, seq } => match self.mission.set_current(seq) {
                Ok(()) => {
                    if self.run.is_some() {
                        // Flown at once, from where the vehicle is.
                        self.run = Some(Run::default());
                    }
                    if self.mission_state == MissionState::MISSION_STATE_COMPLETE {
                        self.mission_state = MissionState::MISSION_STATE_PAUSED;
                    }
                    self.send_mission_current();
                    if let Some(cmd) = ack {
                        self.ack(cmd, MavResult::MAV_RESULT_ACCEPTED);
                    }
                }
                Err(why) => self.refuse(ack, MavResult::MAV_RESULT_DENIED, "Mission", &why),
            },
            Request::Param(m) => self.param(&m),
            Request::Mission(m) => {
                let checker = &self.checker;
                let busy = self.busy();
                let home = self.setup.config.mavlink.home.clone();
                let r = self.mission.handle(&m, from, now, busy, &home, |step| {
                    step.targets()
                        .iter()
                        .try_for_each(|p| checker.fence(p))
                        .map_err(|why| why.to_string())
                });
                self.reply(r);
            }
            Request::NotForUs => {
                *self.counts.refused.entry("NotForUs".into()).or_default() += 1;
            }
            Request::Ignore => {}
        }
        Ok(())
    }

    /// The parameter protocol.
    fn param(&mut self, m: &MavMessage) {
        match m {
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for v in self.params.all() {
                    self.send(&v);
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                let name = r.param_id.to_str().unwrap_or("").to_string();
                match self.params.read(&name, r.param_index) {
                    Ok(v) => self.send(&v),
                    Err(why) => self.refuse(None, MavResult::MAV_RESULT_DENIED, "Param", &why),
                }
            }
            MavMessage::PARAM_SET(p) => {
                let name = p.param_id.to_str().unwrap_or("").to_string();
                match self.params.set(&name, p.param_value, p.param_type) {
                    SetOutcome::Set(v) => {
                        tracing::info!(%name, value = p.param_value, "parameter set");
                        self.send(&v);
                    }
                    SetOutcome::Refused { why, value } => {
                        self.send(&value);
                        self.refuse(None, MavResult::MAV_RESULT_DENIED, "Param", &why);
                    }
                    SetOutcome::Unknown(why) => {
                        self.refuse(None, MavResult::MAV_RESULT_DENIED, "Param", &why)
                    }
                }
            }
            _ => {}
        }
    }
}
