//! Case 3, the control chain on three transports. Three processes stand for the critical path
//! of a tick, state → position → attitude → plant: a plant stage publishes a `VehicleState`
//! at 1 kHz; a position stage relays each one as an `AttitudeSetpoint` of the same tick; an
//! attitude stage relays that as an `ActuatorCommand`, which returns to the plant. The relays
//! compute nothing, so the chain measures transport and wake-ups alone: three process hops
//! per tick with the graph's own sample types (136, 96 and 96 B in shared memory).
//!
//! * iceoryx2: the runtime's ports, receivers blocked in a WaitSet (as the graph's nodes).
//! * Zenoh over TCP on 127.0.0.1: one peer session per process, multicast and gossip
//!   scouting off, explicit endpoints; publishers `express` (no batching); receivers block on
//!   the subscriber's FIFO channel; samples postcard-encoded.
//! * UDP on 127.0.0.1: one socket per process, blocking `recv`, postcard-encoded datagrams.
//!
//! Every sample is stamped (CLOCK_MONOTONIC) right before it is handed to the transport and
//! again when the receiver has it; encoding and decoding fall inside the hop.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow, bail};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use skyloop_runtime::{
    Message, NodeOptions, Runtime, SubscriberOptions, WaitOutcome, Waiter, monotonic_ns,
    shutdown_requested,
};
use skyloop_types::topics::Topic;
use skyloop_types::{Header, flags, source, topics};

use super::peer::{Peer, Prefix, Series, reports};
use super::{Case, Group, Plan, Role, VEHICLE};
use crate::net::Protocol;
use skyloop_runtime::stats::{Latency, LoopReturns};

/// The transports compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Transport {
    Iceoryx2,
    ZenohTcp,
    Udp,
}

impl Transport {
    pub const ALL: [Transport; 3] = [Self::Iceoryx2, Self::ZenohTcp, Self::Udp];

    pub fn name(self) -> &'static str {
        match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::ZenohTcp => "Zenoh TCP",
            Self::Udp => "UDP",
        }
    }
}

/// The three processes of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    Plant,
    Position,
    Attitude,
}

impl Stage {
    const ALL: [Stage; 3] = [Self::Plant, Self::Position, Self::Attitude];

    fn index(self) -> usize {
        self as usize
    }

    /// Where this stage's output goes.
    fn next(self) -> Stage {
        match self {
            Self::Plant => Self::Position,
            Self::Position => Self::Attitude,
            Self::Attitude => Self::Plant,
        }
    }
}

/// The series every transport reports, in table order.
pub const SERIES: [&str; 5] = [
    "state → position (received)",
    "setpoint → attitude (received)",
    "actuator → plant (received)",
    "sensor-to-actuator (state sent → actuator sent)",
    "loop (state sent → actuator back at the plant)",
];
/// The series the transports are ranked by.
pub const LOOP_SERIES: &str = SERIES[4];

/// How long the chain may take to close (Zenoh sessions connect in the background).
const STARTUP: Duration = Duration::from_secs(15);
/// A relay that saw nothing for this long after its first sample stops and reports.
const IDLE: Duration = Duration::from_secs(2);
/// The plant waits this long for the last tick's command after the last tick.
const LAST_REPLY: Duration = Duration::from_millis(500);
/// The plant repeats its handshake (tick 0) this often until tick 0 comes back.
const HANDSHAKE_EVERY: Duration = Duration::from_millis(20);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageSpec {
    pub transport: Transport,
    pub stage: Stage,
    /// iceoryx2 prefix of the run.
    pub prefix: String,
    /// UDP port or Zenoh TCP listen port of each stage, on 127.0.0.1.
    pub ports: [u16; 3],
    pub rate_hz: f64,
    pub warmup: u64,
    /// Ticks 1..=warmup+ticks follow the handshake (tick 0).
    pub ticks: u64,
}

impl StageSpec {
    fn last(&self) -> u64 {
        self.warmup + self.ticks
    }
    fn counted(&self) -> Latency {
        Latency::expecting(self.warmup + 1..=self.last())
    }
}

/// The bench side: the chain on `transport`, one case per series.
pub fn cases(plan: &Plan, transport: Transport, under_load: bool) -> anyhow::Result<Vec<Case>> {
    let prefix = Prefix::new("bench-chain");
    let base = StageSpec {
        transport,
        stage: Stage::Plant,
        prefix: prefix.0.clone(),
        ports: crate::net::free_ports(match transport {
            Transport::Udp => Protocol::Udp,
            _ => Protocol::Tcp,
        })
        .context("choosing loopback ports")?,
        rate_hz: plan.rate_hz,
        warmup: plan.opts.warmup,
        ticks: plan.opts.chain_ticks,
    };
    let mut peers = Stage::ALL
        .iter()
        .map(|&stage| {
            let name = format!("{} {stage:?} stage", transport.name());
            Peer::spawn(&plan.peer(
                name,
                stage.index(),
                Role::Stage(StageSpec {
                    stage,
                    ..base.clone()
                }),
            ))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let timeout =
        STARTUP + IDLE + LAST_REPLY + Duration::from_secs_f64(base.last() as f64 / base.rate_hz);
    let got = reports(&mut peers, timeout)?;
    drop(peers);
    plan.note_rt(&got);
    let mut all: Series = got.into_iter().flat_map(|r| r.series).collect();
    SERIES
        .iter()
        .map(|name| {
            let i = all
                .iter()
                .position(|(n, _)| n == name)
                .with_context(|| format!("no {name:?} from the {} chain", transport.name()))?;
            let (name, latency) = all.swap_remove(i);
            Ok(Case {
                group: Group::Chain(transport),
                name,
                under_load,
                latency,
            })
        })
        .collect()
}

/// Peer role: one stage of the chain.
pub fn stage(spec: &StageSpec) -> anyhow::Result<Series> {
    match spec.stage {
        Stage::Plant => on_transport(spec, topics::ACTUATOR, topics::STATE),
        Stage::Position => on_transport(spec, topics::STATE, topics::ATTITUDE_SETPOINT),
        Stage::Attitude => on_transport(spec, topics::ATTITUDE_SETPOINT, topics::ACTUATOR),
    }
}

/// What the chain's samples must be to cross every transport.
trait Sample: Message + Default + Serialize + DeserializeOwned {}
impl<T: Message + Default + Serialize + DeserializeOwned> Sample for T {}

fn on_transport<In: Sample, Out: Sample>(
    spec: &StageSpec,
    input: Topic<In>,
    output: Topic<Out>,
) -> anyhow::Result<Series> {
    match spec.transport {
        Transport::Iceoryx2 => {
            let rt = Runtime::new(NodeOptions::new(
                VEHICLE,
                &spec.prefix,
                format!("chain-{:?}", spec.stage).to_lowercase(),
            ))?;
            let publisher = rt.publisher(&output)?;
            let sub = rt.subscriber_with(
                &input,
                SubscriberOptions {
                    buffer_size: 16,
                    history: 0,
                    ..Default::default()
                },
            )?;
            let mut waiter = Waiter::new()?;
            let list = waiter.attach(&[&sub])?;
            let send = |out: Out| -> anyhow::Result<u64> { Ok(publisher.publish_stamped(out)?) };
            let recv = |timeout: Duration| -> anyhow::Result<Option<(In, u64)>> {
                let deadline = Instant::now() + timeout;
                loop {
                    if let Some(x) = sub.next()? {
                        return Ok(Some((x, monotonic_ns())));
                    }
                    match list.wait(deadline.saturating_duration_since(Instant::now()))? {
                        WaitOutcome::Ready(_) => {}
                        WaitOutcome::TimedOut => return Ok(None),
                        WaitOutcome::Shutdown => bail!("interrupted"),
                    }
                }
            };
            run_stage(spec, send, recv)
        }
        Transport::ZenohTcp => {
            use zenoh::Wait;
            let session = zenoh::open(zenoh_config(spec)?)
                .wait()
                .map_err(|e| anyhow!("opening a Zenoh session: {e}"))?;
            let key = |topic: &str| topics::service_name(VEHICLE, topic);
            let publisher = session
                .declare_publisher(key(&output))
                .express(true)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| anyhow!("declaring a Zenoh publisher: {e}"))?;
            let subscriber = session
                .declare_subscriber(key(&input))
                .wait()
                .map_err(|e| anyhow!("declaring a Zenoh subscriber: {e}"))?;
            let send = |mut out: Out| -> anyhow::Result<u64> {
                let t = monotonic_ns();
                out.header_mut().t_pub_ns = t;
                publisher
                    .put(postcard::to_allocvec(&out)?)
                    .wait()
                    .map_err(|e| anyhow!("Zenoh put: {e}"))?;
                Ok(t)
            };
            let recv = |timeout: Duration| -> anyhow::Result<Option<(In, u64)>> {
                match subscriber
                    .recv_timeout(timeout)
                    .map_err(|e| anyhow!("Zenoh receive: {e}"))?
                {
                    None => Ok(None),
                    Some(sample) => {
                        let now = monotonic_ns();
                        Ok(Some((
                            postcard::from_bytes(&sample.payload().to_bytes())?,
                            now,
                        )))
                    }
                }
            };
            let series = run_stage(spec, send, recv);
            let _ = session.close().wait();
            series
        }
        Transport::Udp => {
            let socket = UdpSocket::bind(("127.0.0.1", spec.ports[spec.stage.index()]))
                .context("binding the stage's UDP socket")?;
            let next = ("127.0.0.1", spec.ports[spec.stage.next().index()]);
            let mut buf = [0u8; 512];
            let send = |mut out: Out| -> anyhow::Result<u64> {
                let t = monotonic_ns();
                out.header_mut().t_pub_ns = t;
                let mut tx = [0u8; 512];
                socket.send_to(postcard::to_slice(&out, &mut tx)?, next)?;
                Ok(t)
            };
            let recv = |timeout: Duration| -> anyhow::Result<Option<(In, u64)>> {
                socket.set_read_timeout(Some(timeout.max(Duration::from_micros(1))))?;
                match socket.recv(&mut buf) {
                    Ok(n) => {
                        let now = monotonic_ns();
                        Ok(Some((postcard::from_bytes(&buf[..n])?, now)))
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                        ) =>
                    {
                        Ok(None)
                    }
                    Err(e) => Err(e.into()),
                }
            };
            run_stage(spec, send, recv)
        }
    }
}

/// A peer on 127.0.0.1 only: it listens on its own port and connects to the stages before it,
/// so that every pair is directly connected; no scouting of any kind.
fn zenoh_config(spec: &StageSpec) -> anyhow::Result<zenoh::Config> {
    let endpoint = |s: Stage| format!("tcp/127.0.0.1:{}", spec.ports[s.index()]);
    let connect: Vec<String> = Stage::ALL[..spec.stage.index()]
        .iter()
        .map(|&s| endpoint(s))
        .collect();
    let mut c = zenoh::Config::default();
    for (key, value) in [
        ("mode", serde_json::json!("peer")),
        ("scouting/multicast/enabled", serde_json::json!(false)),
        ("scouting/gossip/enabled", serde_json::json!(false)),
        (
            "listen/endpoints",
            serde_json::json!([endpoint(spec.stage)]),
        ),
        ("connect/endpoints", serde_json::json!(connect)),
    ] {
        c.insert_json5(key, &value.to_string())
            .map_err(|e| anyhow!("Zenoh config {key}: {e}"))?;
    }
    Ok(c)
}

fn run_stage<In: Sample, Out: Sample>(
    spec: &StageSpec,
    send: impl FnMut(Out) -> anyhow::Result<u64>,
    recv: impl FnMut(Duration) -> anyhow::Result<Option<(In, u64)>>,
) -> anyhow::Result<Series> {
    match spec.stage {
        Stage::Plant => plant(spec, send, recv),
        Stage::Position | Stage::Attitude => relay(spec, send, recv),
    }
}

fn sample_of<T: Sample>(seq: u64, source: u32) -> T {
    let mut x = T::default();
    *x.header_mut() = Header {
        seq,
        t_sim_ns: seq * 1_000_000,
        t_pub_ns: 0,
        source,
        flags: flags::VALID,
    };
    x
}

/// Relays every input as the next sample type of the same tick.
fn relay<In: Sample, Out: Sample>(
    spec: &StageSpec,
    mut send: impl FnMut(Out) -> anyhow::Result<u64>,
    mut recv: impl FnMut(Duration) -> anyhow::Result<Option<(In, u64)>>,
) -> anyhow::Result<Series> {
    let (name, src) = match spec.stage {
        Stage::Position => (SERIES[0], source::POSITION),
        _ => (SERIES[1], source::ATTITUDE),
    };
    let mut hop = spec.counted();
    let mut started = false;
    loop {
        if shutdown_requested() {
            bail!("interrupted");
        }
        let Some((input, received)) = recv(if started { IDLE } else { STARTUP })? else {
            if started {
                break;
            }
            bail!("{:?} stage: nothing arrived within {STARTUP:?}", spec.stage);
        };
        started = true;
        let h = *input.header();
        hop.record_stamps(h.seq, h.t_pub_ns, received);
        send(sample_of(h.seq, src))?;
        if h.seq >= spec.last() {
            break;
        }
    }
    Ok(vec![(name.into(), hop)])
}

/// Ticks at `rate_hz` and times each tick's command on its way back.
fn plant<In: Sample, Out: Sample>(
    spec: &StageSpec,
    mut send: impl FnMut(Out) -> anyhow::Result<u64>,
    mut recv: impl FnMut(Duration) -> anyhow::Result<Option<(In, u64)>>,
) -> anyhow::Result<Series> {
    // Handshake: tick 0 until it comes back, so that every link is up before tick 1.
    let deadline = Instant::now() + STARTUP;
    'closed: loop {
        if shutdown_requested() || Instant::now() > deadline {
            bail!(
                "the {} chain did not close within {STARTUP:?}",
                spec.transport.name()
            );
        }
        send(sample_of(0, source::PLANT))?;
        let resend = Instant::now() + HANDSHAKE_EVERY;
        while let Some((c, _)) = recv(resend.saturating_duration_since(Instant::now()))? {
            if c.header().seq == 0 {
                break 'closed;
            }
        }
    }
    let mut returns = LoopReturns::expecting(spec.warmup + 1..=spec.last());
    let period = Duration::from_secs_f64(1.0 / spec.rate_hz);
    let start = Instant::now();
    for k in 1..=spec.last() {
        if shutdown_requested() {
            bail!("interrupted");
        }
        let due = start + period * k as u32;
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        let t = send(sample_of(k, source::PLANT))?;
        returns.sent(k, t);
        // Wait for this tick's command until the next tick is due; after it, sleep.
        let next = due + period;
        let mut back = false;
        while !back
            && let Some((c, received)) = recv(next.saturating_duration_since(Instant::now()))?
        {
            back = returns.received(c.header(), received) >= k;
        }
    }
    let last = Instant::now() + LAST_REPLY;
    while let Some((c, received)) = recv(last.saturating_duration_since(Instant::now()))? {
        if returns.received(c.header(), received) >= spec.last() {
            break;
        }
    }
    Ok(vec![
        (SERIES[2].into(), returns.command),
        (SERIES[3].into(), returns.sensor_to_actuator),
        (SERIES[4].into(), returns.closed_loop),
    ])
}
