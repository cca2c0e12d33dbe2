//! The Foxglove node (`kind = "foxglove"`): the running graph on a Foxglove WebSocket server
//! (the Foxglove SDK's), for the Foxglove app, Lichtblick, or any client of the protocol.
//!
//! It serves the 3D channels of [`skyloop_logger::scene`] (`/tf`, `/pose`, `/scene`, `/paths`)
//! and every skyloop topic as its own channel, `skyloop/<vehicle>/<topic>` in CDR with the
//! ros2msg definition the log uses, so one layout serves a live flight and a recorded one. Each channel
//! has its rate limit (wall time); nothing is encoded for a channel no client subscribed to.
//! The server's time is the simulated time of the newest state (capability `time`), which
//! every message is stamped with, as in the log. Like the gateway it never holds the graph back:
//! every queue overwrites its oldest sample, and the server drops a slow client's oldest
//! messages beyond [`FoxgloveParams::backlog`](skyloop_types::FoxgloveParams).

#![forbid(unsafe_code)]

use std::sync::Arc;

use anyhow::Context as _;
use foxglove::websocket::{Capability, TlsIdentity};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde::Serialize;
use skyloop_logger::ros2msg;
use skyloop_logger::scene::{Pacer, Scene, WellKnown, topics};
use skyloop_runtime::{
    HeartbeatPublisher, Message, NodeOptions, NodeStatus, RateLimiter, Runtime, Subscriber,
    SubscriberOptions, monotonic_ns, shell,
};
use skyloop_types::topics::{self as sky, Topic, service_name};
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, LinkStatus, Reference, Wind,
    source,
};

/// Where the node says, in the run folder, which address it serves (the port when the
/// configuration asked for any free one).
pub const SERVER_FILE: &str = "foxglove.json";

/// The Foxglove live view.
pub const NODE: Kind = Kind {
    name: "foxglove",
    ports: |_: &Config| Ports {
        inputs: skyloop_bridge::telemetry_inputs()
            .into_iter()
            .chain([Input::new(&sky::LINK_STATUS, Arrival::Batch).optional()])
            .collect(),
        outputs: Vec::new(),
    },
    // The scene draws the planned mission and the vehicle's arms.
    reads: &[
        "config.foxglove",
        "config.mission",
        "config.scenario",
        "config.vehicle",
    ],
    source: source::BRIDGE,
    realtime_only: false,
    beats: true,
    role: false,
};

/// What the node needs to join a graph; [`SERVER_FILE`] goes to its run folder.
use skyloop_bridge::Setup;
use skyloop_runtime::graph::{Arrival, Input, Kind, Ports};

/// What [`SERVER_FILE`] holds.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Served {
    /// `ws://HOST:PORT` or `wss://HOST:PORT`.
    pub url: String,
    pub port: u16,
}

/// One skyloop topic as a Foxglove channel: CDR with the ros2msg definition the log has,
/// rate-limited.
struct Outlet {
    channel: Arc<RawChannel>,
    limit: RateLimiter,
    buf: Vec<u8>,
}

impl Outlet {
    fn new<T: Message + Serialize + Default>(
        ctx: &Arc<Context>,
        s: &Setup,
        topic: &Topic<T>,
    ) -> anyhow::Result<Self> {
        let name = service_name(&s.vehicle, topic.name());
        let (type_name, definition) = ros2msg::definition::<T>()?;
        let channel = ChannelBuilder::new(name.as_str())
            .context(ctx)
            .message_encoding("cdr")
            .schema(Schema::new(
                ros2msg::schema_name(type_name),
                "ros2msg",
                definition.into_bytes(),
            ))
            .build_raw()
            .with_context(|| format!("creating the Foxglove channel {name}"))?;
        Ok(Self {
            channel,
            limit: RateLimiter::new(s.config.foxglove.topic_hz),
            buf: Vec::with_capacity(512),
        })
    }

    /// Sends `x` if a client wants it and the rate allows.
    fn send<T: Message + Serialize>(&mut self, x: &T, now_s: f64) {
        if !self.channel.has_sinks() || !self.limit.ready(now_s) {
            return;
        }
        self.buf.clear();
        if ros2msg::encode(&mut self.buf, x).is_ok() {
            let log_time = Some(x.header().t_sim_ns);
            self.channel
                .log_with_meta(&self.buf, PartialMetadata { log_time });
        }
    }
}

/// A topic read beside the graph and sent on as it is.
struct Forward<T: Message> {
    sub: Subscriber<T>,
    out: Outlet,
}

impl<T: Message + Serialize + Default> Forward<T> {
    fn new(rt: &Runtime, ctx: &Arc<Context>, s: &Setup, topic: &Topic<T>) -> anyhow::Result<Self> {
        Ok(Self {
            sub: rt.subscriber_with(topic, queue(4))?,
            out: Outlet::new(ctx, s, topic)?,
        })
    }

    /// Sends the newest sample on (as the outlet allows) and returns it.
    fn forward(&mut self, now_s: f64) -> anyhow::Result<Option<T>> {
        let newest = self.sub.latest()?;
        if let Some(x) = &newest {
            self.out.send(x, now_s);
        }
        Ok(newest)
    }
}

fn queue(depth: usize) -> SubscriberOptions {
    SubscriberOptions {
        buffer_size: depth,
        history: 1,
        ..Default::default()
    }
}

/// The 3D channels, typed: the SDK encodes them (protobuf).
struct WellKnownChannels {
    tf: foxglove::Channel<foxglove::messages::FrameTransforms>,
    pose: foxglove::Channel<foxglove::messages::PoseInFrame>,
    scene: foxglove::Channel<foxglove::messages::SceneUpdate>,
    paths: foxglove::Channel<foxglove::messages::SceneUpdate>,
}

impl WellKnownChannels {
    fn new(ctx: &Arc<Context>) -> Self {
        Self {
            tf: ChannelBuilder::new(topics::TF).context(ctx).build(),
            pose: ChannelBuilder::new(topics::POSE).context(ctx).build(),
            scene: ChannelBuilder::new(topics::SCENE).context(ctx).build(),
            paths: ChannelBuilder::new(topics::PATHS).context(ctx).build(),
        }
    }

    fn log(&self, m: &WellKnown, t_sim_ns: u64) {
        let at = PartialMetadata {
            log_time: Some(t_sim_ns),
        };
        match m {
            WellKnown::Transforms(x) => self.tf.log_with_meta(x, at),
            WellKnown::Pose(x) => self.pose.log_with_meta(x, at),
            WellKnown::Scene(topics::PATHS, x) => self.paths.log_with_meta(x, at),
            WellKnown::Scene(_, x) => self.scene.log_with_meta(x, at),
        }
    }
}

/// Starts the server, or says which setting stops it.
fn serve(
    ctx: &Arc<Context>,
    setup: &Setup,
) -> anyhow::Result<(foxglove::WebSocketServerHandle, Served)> {
    let cfg = &setup.config.foxglove;
    let mut server = WebSocketServer::new()
        .name(format!("skyloop {}", setup.vehicle))
        .bind(cfg.host.clone(), cfg.port)
        .context(ctx)
        .message_backlog_size(cfg.backlog)
        .capabilities([Capability::Time]);
    if cfg.tls() {
        let read = |p: &str, what: &str| {
            std::fs::read(p).with_context(|| format!("reading foxglove.{what} = {p:?}"))
        };
        server = server.tls(TlsIdentity {
            cert: read(&cfg.tls_cert, "tls_cert")?,
            key: read(&cfg.tls_key, "tls_key")?,
        });
    }
    let handle = server.start_blocking().with_context(|| {
        format!(
            "starting the Foxglove server on foxglove.host = {:?}, foxglove.port = {} (is the port taken? 0 takes a free one)",
            cfg.host, cfg.port
        )
    })?;
    let scheme = if cfg.tls() { "wss" } else { "ws" };
    let host = if cfg.host.contains(':') {
        format!("[{}]", cfg.host)
    } else {
        cfg.host.clone()
    };
    let served = Served {
        url: format!("{scheme}://{host}:{}", handle.port()),
        port: handle.port(),
    };
    Ok((handle, served))
}

pub fn run(setup: &Setup) -> anyhow::Result<()> {
    let cfg = &setup.config.foxglove;
    let rt = Runtime::new(NodeOptions::new(
        &setup.vehicle,
        &setup.prefix,
        skyloop_runtime::launch::node_name("foxglove"),
    ))?;
    let mut heartbeat = HeartbeatPublisher::new(&rt, source::BRIDGE, shell::HEARTBEAT_PERIOD)?;
    let ctx = Context::new();
    let state = rt.subscriber_with(&sky::STATE, queue(16))?;
    let mut state_out = Outlet::new(&ctx, setup, &sky::STATE)?;
    let mut wind = Forward::<Wind>::new(&rt, &ctx, setup, &sky::WIND)?;
    let mut reference = Forward::<Reference>::new(&rt, &ctx, setup, &sky::REFERENCE)?;
    let mut setpoint = Forward::<AttitudeSetpoint>::new(&rt, &ctx, setup, &sky::ATTITUDE_SETPOINT)?;
    let mut status = Forward::<ControllerStatus>::new(&rt, &ctx, setup, &sky::CONTROLLER_STATUS)?;
    let mut attitude = Forward::<ControllerStatus>::new(&rt, &ctx, setup, &sky::ATTITUDE_STATUS)?;
    let mut actuator = Forward::<ActuatorCommand>::new(&rt, &ctx, setup, &sky::ACTUATOR)?;
    let mut link = Forward::<LinkStatus>::new(&rt, &ctx, setup, &sky::LINK_STATUS)?;
    let well_known = WellKnownChannels::new(&ctx);

    let (server, served) = serve(&ctx, setup)?;
    setup.write_report(SERVER_FILE, &served)?;
    tracing::info!(url = %served.url, "Foxglove server up: open it in Foxglove (Open connection → Foxglove WebSocket)");

    let mut scene = Scene::new(&setup.config);
    let mut pacer = Pacer::new(&cfg.live_hz);
    let served_loop = skyloop_bridge::beside_the_graph(&state, |states| {
        let now_s = monotonic_ns() as f64 * 1e-9;
        for s in states {
            scene.observe(s);
        }
        if let Some(s) = states.last() {
            state_out.send(s, now_s);
            server.broadcast_time(s.header.t_sim_ns);
        }
        scene.wind = wind.forward(now_s)?.or(scene.wind);
        scene.reference = reference.forward(now_s)?.or(scene.reference);
        scene.actuator = actuator.forward(now_s)?.or(scene.actuator);
        status.forward(now_s)?;
        attitude.forward(now_s)?;
        setpoint.forward(now_s)?;
        link.forward(now_s)?;
        if let Some(s) = scene.state {
            for m in pacer.due(&scene, now_s) {
                well_known.log(&m, s.header.t_sim_ns);
            }
        }
        let tick = scene.state.map_or(0, |s| s.header.seq);
        heartbeat.tick(NodeStatus::Running, tick)?;
        Ok(())
    });
    server.stop().wait_blocking();
    served_loop
}
