//! The gateway node: shared memory to Zenoh and back.
//!
//! Out: the latest sample of each telemetry topic, rate-limited per topic, postcard with a
//! version byte (and JSON on `<key>/json` where configured). Puts are express (unbatched) and
//! dropped under congestion, and the shared-memory side is read with overwrite-oldest
//! queues, so a slow or stuck remote subscriber can never hold back the graph.
//!
//! In: queries on `cmd/setpoint`, `cmd/mode`, `cmd/arm`, admitted by [`admission`] (a rate
//! limit per station, a cap on commands in flight), checked by [`Checker`] and answered
//! `accepted` or `rejected: <reason>`. Only accepted commands are published into
//! shared memory (the `command` topic, read by the mission node). When the station that last
//! commanded loses its liveliness token, the configured `commands.on_station_loss` applies.

pub mod admission;
pub mod diagnose;
pub mod health;
pub mod station;

use std::collections::{BTreeMap, BTreeSet};

use anyhow::Context as _;
use serde::Serialize;
use skyloop_runtime::graph::{Kind, Output, Ports};
use skyloop_runtime::{
    HeartbeatPublisher, Message, NodeOptions, NodeStatus, Publisher, Runtime, Subscriber,
    SubscriberOptions, monotonic_ns, shell, type_name,
};
use skyloop_types::topics::*;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, GuidanceCommand, Header,
    Heartbeat, Reference, StationLoss, VehicleState, Wind, command_kind, flags, source,
};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Publisher as ZPublisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};

use crate::gateway::admission::{Door, Pending};
use crate::gateway::health::{Health, LinkHealth, NodeHealth};
use crate::{keys, zenoh_config};
use skyloop_bridge::command::{Checker, Command, Context, Rejection};
use skyloop_bridge::rate::RateLimiter;
use skyloop_bridge::unix_ns;
use skyloop_bridge::{Setup, wire};

/// The reply to an accepted command.
pub const ACCEPTED: &str = "accepted";

/// How the reason of a command refused by the rate limit or the cap on commands in flight begins.
pub const RATE_LIMIT: &str = "rate limit";

/// The Zenoh gateway: telemetry out, checked commands in.
pub const NODE: Kind = Kind {
    name: "gateway",
    ports: |_: &Config| Ports {
        inputs: skyloop_bridge::telemetry_inputs(),
        outputs: vec![Output::new(&COMMAND).shared()],
    },
    reads: &["config.gateway", "config.commands", "config.mission"],
    source: source::BRIDGE,
    realtime_only: false,
    beats: true,
    role: false,
};

/// Answers a command query `accepted` or `rejected: <why>`.
fn answer(query: &zenoh::query::Query, command: &str, outcome: &Result<(), Rejection>) {
    let text = match outcome {
        Ok(()) => ACCEPTED.to_string(),
        Err(why) => format!("rejected: {why}"),
    };
    if let Err(e) = query.reply(query.key_expr().clone(), text).wait() {
        tracing::warn!(command, "could not reply: {e}");
    }
}

/// A sample's publication time, s: the rate limits run on the source's clock, so that samples
/// taken from shared memory together (after a stall of the gateway) still pass when their rate allows.
fn pub_time<T: Message>(sample: &T) -> f64 {
    sample.header().t_pub_ns as f64 * 1e-9
}

/// One telemetry topic's Zenoh side.
struct Outlet {
    limiter: RateLimiter,
    binary: ZPublisher<'static>,
    json: Option<ZPublisher<'static>>,
}

impl Outlet {
    fn new(
        session: &zenoh::Session,
        setup: &Setup,
        topic: &str,
        rate_hz: f64,
        type_name: &str,
    ) -> anyhow::Result<Self> {
        let declare = |key: String, encoding| {
            session
                .declare_publisher(key.clone())
                .encoding(encoding)
                .congestion_control(CongestionControl::Drop)
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring the Zenoh publisher {key}: {e}"))
        };
        let binary = declare(
            keys::telemetry_key(&setup.vehicle, topic),
            keys::postcard_encoding(type_name),
        )?;
        let json = match setup.config.gateway.json.iter().any(|t| t == topic) {
            true => Some(declare(
                keys::json_key(&setup.vehicle, topic),
                keys::json_encoding(type_name),
            )?),
            false => None,
        };
        Ok(Self {
            limiter: RateLimiter::new(rate_hz),
            binary,
            json,
        })
    }

    /// Puts `value` (and its JSON mirror); the caller has taken a slot of the limiter.
    fn publish<T: Serialize>(&self, value: &T) -> anyhow::Result<()> {
        self.binary
            .put(wire::encode(value))
            .wait()
            .map_err(|e| anyhow::anyhow!("{}: {e}", self.binary.key_expr()))?;
        if let Some(j) = &self.json {
            j.put(wire::encode_json(value))
                .wait()
                .map_err(|e| anyhow::anyhow!("{}: {e}", j.key_expr()))?;
        }
        Ok(())
    }
}

/// The latest sample of a shared-memory topic and whether it is new since it was last offered.
struct Latest<T: Message> {
    sub: Subscriber<T>,
    value: Option<T>,
    fresh: bool,
}

impl<T: Message> Latest<T> {
    fn new(rt: &Runtime, topic: Topic<T>) -> anyhow::Result<Self> {
        let sub = rt.subscriber_with(
            &topic,
            SubscriberOptions {
                buffer_size: 4,
                history: 1,
                ..Default::default()
            },
        )?;
        Ok(Self {
            sub,
            value: None,
            fresh: false,
        })
    }

    fn poll(&mut self) -> anyhow::Result<()> {
        if let Some(v) = self.sub.latest()? {
            self.value = Some(v);
            self.fresh = true;
        }
        Ok(())
    }

    /// The newest sample if it is new since the last call.
    fn fresh(&mut self) -> anyhow::Result<Option<T>> {
        self.poll()?;
        Ok(std::mem::take(&mut self.fresh)
            .then_some(self.value)
            .flatten())
    }
}

/// Runs the gateway until shutdown or the end of the run.
pub fn run(setup: &Setup) -> anyhow::Result<()> {
    let rt = Runtime::new(NodeOptions::new(
        &setup.vehicle,
        &setup.prefix,
        skyloop_runtime::launch::node_name("gateway"),
    ))?;
    let mut heartbeat = HeartbeatPublisher::new(&rt, source::BRIDGE, shell::HEARTBEAT_PERIOD)?;
    let zcfg = zenoh_config::gateway(&setup.config.gateway)?;
    let session = zenoh::open(zcfg).wait().map_err(|e| {
        anyhow::anyhow!(
            "opening the Zenoh session on {:?}: {e}",
            setup.config.gateway.listen
        )
    })?;
    tracing::info!(listen = ?setup.config.gateway.listen, zid = %session.zid(), "gateway up");
    let mut gw = Gateway::new(&rt, &session, setup)?;
    // The state wakes the loop; the gateway owns the rest. Its queue holds a few ticks of a
    // stalled gateway; beyond that the oldest go (the graph never waits for the gateway).
    let state = rt.subscriber_with(
        &STATE,
        SubscriberOptions {
            buffer_size: 16,
            history: 1,
            ..Default::default()
        },
    )?;
    skyloop_bridge::beside_the_graph(&state, |states| {
        // Every state in order, so that at a rate limit above the graph's nothing is lost.
        for &s in states {
            gw.forward_state(s)?;
        }
        gw.forward_rest()?;
        gw.serve()?;
        heartbeat.tick(NodeStatus::Running, gw.state.map_or(0, |s| s.header.seq))?;
        Ok(())
    })?;
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}

struct Gateway {
    on_loss: StationLoss,
    state: Option<VehicleState>,
    reference: Latest<Reference>,
    setpoint: Latest<AttitudeSetpoint>,
    actuator: Latest<ActuatorCommand>,
    wind: Latest<Wind>,
    status: Latest<ControllerStatus>,
    attitude_status: Latest<ControllerStatus>,
    heartbeats: Subscriber<Heartbeat>,
    nodes: BTreeMap<u32, Heartbeat>,
    outlets: BTreeMap<&'static str, Outlet>,
    commands: Publisher<GuidanceCommand>,
    door: Door,
    liveliness: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    checker: Checker,
    stations: BTreeSet<String>,
    commanding: Option<String>,
    link: LinkHealth,
    states_seen: u64,
    started_ns: u64,
}

impl Gateway {
    fn new(rt: &Runtime, session: &zenoh::Session, setup: &Setup) -> anyhow::Result<Self> {
        let v = &setup.vehicle;
        let rates = &setup.config.gateway.rates_hz;
        let mut outlets = BTreeMap::new();
        let names = [
            (STATE.name(), rates.state, type_name::<VehicleState>()),
            (REFERENCE.name(), rates.reference, type_name::<Reference>()),
            (
                ATTITUDE_SETPOINT.name(),
                rates.attitude_setpoint,
                type_name::<AttitudeSetpoint>(),
            ),
            (
                ACTUATOR.name(),
                rates.actuator,
                type_name::<ActuatorCommand>(),
            ),
            (WIND.name(), rates.wind, type_name::<Wind>()),
            (
                CONTROLLER_STATUS.name(),
                rates.controller_status,
                type_name::<ControllerStatus>(),
            ),
        ];
        for (topic, rate, type_name) in names {
            outlets.insert(topic, Outlet::new(session, setup, topic, rate, type_name)?);
        }
        outlets.insert(
            HEALTH,
            Outlet::new(session, setup, HEALTH, rates.health, "skyloop::Health@v1")?,
        );
        let stations_key = keys::station_key(v, "*");
        let liveliness = session
            .liveliness()
            .declare_subscriber(stations_key.clone())
            .history(true)
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the liveliness of {stations_key}: {e}"))?;
        Ok(Self {
            on_loss: setup.config.commands.on_station_loss,
            state: None,
            reference: Latest::new(rt, REFERENCE)?,
            setpoint: Latest::new(rt, ATTITUDE_SETPOINT)?,
            actuator: Latest::new(rt, ACTUATOR)?,
            wind: Latest::new(rt, WIND)?,
            status: Latest::new(rt, CONTROLLER_STATUS)?,
            attitude_status: Latest::new(rt, ATTITUDE_STATUS)?,
            heartbeats: rt.subscriber_with(
                &HEARTBEAT,
                SubscriberOptions {
                    buffer_size: 32,
                    history: 1,
                    ..Default::default()
                },
            )?,
            nodes: BTreeMap::new(),
            outlets,
            commands: rt.publisher(&COMMAND)?,
            door: Door::open(session, v, &setup.config.commands)?,
            liveliness,
            checker: Checker::new(&setup.config.commands, &setup.config.mission),
            stations: BTreeSet::new(),
            commanding: None,
            link: LinkHealth::default(),
            states_seen: 0,
            started_ns: monotonic_ns(),
        })
    }

    /// Offers a shared-memory sample at its publication time.
    fn offer<T: Message + Serialize>(
        &mut self,
        topic: &str,
        value: Option<T>,
    ) -> anyhow::Result<()> {
        match value {
            Some(v) => self.put(topic, pub_time(&v), |_| v),
            None => Ok(()),
        }
    }

    /// Puts what `make` builds on `topic` if the topic's rate allows at `at_s`; `make` runs
    /// only then, so a value that is costly to build (the health) is built at its own rate.
    fn put<T: Serialize>(
        &mut self,
        topic: &str,
        at_s: f64,
        make: impl FnOnce(&mut Self) -> T,
    ) -> anyhow::Result<()> {
        let limiter = &mut self
            .outlets
            .get_mut(topic)
            .expect("an outlet per telemetry topic")
            .limiter;
        if !limiter.ready(at_s) {
            if limiter.enabled() {
                self.link.rate_limited += 1;
            }
            return Ok(());
        }
        let value = make(self);
        self.outlets[topic]
            .publish(&value)
            .with_context(|| format!("publishing {topic}"))?;
        self.link.published += 1;
        Ok(())
    }

    /// One state to Zenoh, first thing after it arrives: the hop whose latency matters.
    fn forward_state(&mut self, state: VehicleState) -> anyhow::Result<()> {
        self.states_seen += 1;
        self.state = Some(state);
        self.offer(STATE.name(), Some(state))
    }

    /// The newest sample of every other topic to Zenoh, as their rates allow.
    fn forward_rest(&mut self) -> anyhow::Result<()> {
        self.attitude_status.poll()?;
        // The controller status travels in two halves (position, attitude); the remote side gets both in one.
        let status = self.status.fresh()?.map(|mut st| {
            if let Some(att) = self.attitude_status.value {
                st.delta_r_hat = att.delta_r_hat;
                st.attitude_error = att.attitude_error;
            }
            st
        });
        self.offer(CONTROLLER_STATUS.name(), status)?;
        let r = self.reference.fresh()?;
        self.offer(REFERENCE.name(), r)?;
        let sp = self.setpoint.fresh()?;
        self.offer(ATTITUDE_SETPOINT.name(), sp)?;
        let a = self.actuator.fresh()?;
        self.offer(ACTUATOR.name(), a)?;
        let w = self.wind.fresh()?;
        self.offer(WIND.name(), w)?;
        while let Some(hb) = self.heartbeats.next()? {
            self.nodes.insert(hb.header.source, hb);
        }
        let now_ns = monotonic_ns();
        self.put(HEALTH, now_ns as f64 * 1e-9, |gw| gw.health(now_ns))
    }

    fn health(&mut self, now_ns: u64) -> Health {
        let elapsed = (now_ns - self.started_ns) as f64 * 1e-9;
        self.link.stations = self.stations.iter().cloned().collect();
        self.link.commanding = self.commanding.clone();
        self.link.commands_rate_limited =
            self.door.refused.load(std::sync::atomic::Ordering::Relaxed);
        self.link.state_rate_hz = if elapsed > 0.0 {
            self.states_seen as f64 / elapsed
        } else {
            0.0
        };
        Health {
            t_mono_ns: now_ns,
            t_sim_s: self.state.map_or(0.0, |s| s.header.t_sim_ns as f64 * 1e-9),
            nodes: self
                .nodes
                .values()
                .map(|hb| NodeHealth::from_heartbeat(hb, now_ns))
                .collect(),
            link: self.link.clone(),
        }
    }

    /// Liveliness first, then queries: a station's token that arrived before its command is
    /// then always known when the command is checked.
    fn serve(&mut self) -> anyhow::Result<()> {
        while let Ok(Some(sample)) = self.liveliness.try_recv() {
            let name = sample
                .key_expr()
                .as_str()
                .rsplit('/')
                .next()
                .unwrap_or_default()
                .to_string();
            match sample.kind() {
                SampleKind::Put => {
                    tracing::info!(station = %name, "station alive");
                    self.stations.insert(name);
                }
                SampleKind::Delete => {
                    tracing::warn!(station = %name, "station gone");
                    self.stations.remove(&name);
                    if self.commanding.as_deref() == Some(name.as_str()) {
                        self.commanding = None;
                        self.station_lost(&name)?;
                    }
                }
            }
        }
        for Pending {
            name,
            query,
            command,
        } in self.door.take()
        {
            let outcome = command.and_then(|c| self.command(name, c));
            if let Err(why) = &outcome {
                tracing::warn!(command = name, "rejected: {why}");
                self.link.commands_rejected += 1;
            }
            answer(&query, name, &outcome);
        }
        Ok(())
    }

    fn command(&mut self, name: &str, cmd: Command) -> Result<(), Rejection> {
        let station = cmd.station().to_string();
        let alive = self.stations.contains(&station);
        let ctx = Context {
            state: self.state.as_ref(),
            reference: self.reference.value.as_ref(),
            now_unix_ns: unix_ns(),
            now_mono_s: monotonic_ns() as f64 * 1e-9,
            station_alive: alive,
        };
        let out = self.checker.check(&cmd, &ctx)?;
        self.publish_command(out)
            .map_err(|e| Rejection::Internal(e.to_string()))?;
        tracing::info!(command = name, %station, seq = out.station_seq, kind = out.kind, "accepted");
        self.link.commands_accepted += 1;
        if alive {
            self.commanding = Some(station);
        }
        Ok(())
    }

    fn publish_command(&self, cmd: GuidanceCommand) -> anyhow::Result<()> {
        self.commands.publish(cmd)?;
        Ok(())
    }

    /// The commanding station's token went away: hold, land or carry on, as configured.
    fn station_lost(&mut self, station: &str) -> anyhow::Result<()> {
        let kind = match self.on_loss {
            StationLoss::Hold => command_kind::HOLD,
            StationLoss::Land => command_kind::LAND,
            StationLoss::Continue => {
                tracing::warn!(%station, "commanding station lost: carrying on (commands.on_station_loss = continue)");
                return Ok(());
            }
        };
        tracing::warn!(%station, ?self.on_loss, "commanding station lost");
        let t_sim_ns = self.state.map_or(0, |s| s.header.t_sim_ns);
        let header = Header {
            seq: 0,
            t_sim_ns,
            t_pub_ns: 0,
            source: source::BRIDGE,
            flags: flags::VALID | flags::FAILSAFE,
        };
        self.publish_command(GuidanceCommand {
            header,
            kind,
            ..Default::default()
        })
    }
}
