//! Case 1, the floor on this machine: one raw iceoryx2 hop between two processes, one way.
//! A source publishes [`Probe`]s of 64 B … 64 KiB at a fixed rate; a sink receives them
//! either busy-polling or blocked in a WaitSet (woken by the publisher's event), reads the
//! header and the last payload byte in place (zero-copy) and records the reception stamp
//! minus `t_pub_ns`. Both stamps are CLOCK_MONOTONIC of one host, so one way is exact.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use skyloop_runtime::{
    NodeOptions, Runtime, ServiceLimits, SubscriberOptions, WaitOutcome, Waiter, monotonic_ns,
    shutdown_requested,
};
use skyloop_types::Probe;
use skyloop_types::topics::Topic;

use super::peer::{Peer, Prefix, Series, reports};
use super::{Case, Group, Plan, Role, VEHICLE};
use skyloop_runtime::stats::Latency;

/// The sample sizes the floor can measure (header included), bytes.
pub const FLOOR_SIZES: [usize; 6] = [64, 256, 1024, 4096, 16384, 65536];
const TOPIC: &str = "floor";
/// Samples the sink's queue holds before the oldest is lost.
const BUFFER: usize = 16;
/// A sink that saw nothing for this long after its first sample stops and reports.
const IDLE: Duration = Duration::from_secs(2);
/// How long the two processes may take to find each other.
const STARTUP: Duration = Duration::from_secs(15);

/// One sink per service and nothing else: the data segment stays small even at 64 KiB.
const LIMITS: ServiceLimits = ServiceLimits {
    history_size: 0,
    subscriber_max_buffer_size: BUFFER,
    max_subscribers: 1,
    max_publishers: 1,
    max_nodes: 4,
};

/// How the sink waits for a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Wake {
    /// Spins on the subscriber's queue.
    BusyPoll,
    /// Sleeps in a WaitSet until the publisher's event wakes it.
    WaitSet,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FloorSpec {
    pub prefix: String,
    pub size: usize,
    pub wake: Wake,
    pub rate_hz: f64,
    pub warmup: u64,
    pub samples: u64,
}

impl FloorSpec {
    fn last(&self) -> u64 {
        self.warmup + self.samples
    }
}

/// Runs `f::<N>` for the probe of `size` bytes (N = size − 32).
macro_rules! by_size {
    ($size:expr, $f:ident($($arg:expr),*)) => {
        match $size {
            64 => $f::<32>($($arg),*),
            256 => $f::<224>($($arg),*),
            1024 => $f::<992>($($arg),*),
            4096 => $f::<4064>($($arg),*),
            16384 => $f::<16352>($($arg),*),
            65536 => $f::<65504>($($arg),*),
            s => bail!("floor size {s} B is not one of {FLOOR_SIZES:?}"),
        }
    };
}

pub fn size_label(size: usize) -> String {
    if size >= 1024 {
        format!("{} KiB", size / 1024)
    } else {
        format!("{size} B")
    }
}

fn runtime(spec: &FloorSpec, name: &str) -> anyhow::Result<Runtime> {
    Ok(Runtime::new(NodeOptions {
        limits: LIMITS,
        ..NodeOptions::new(VEHICLE, &spec.prefix, name)
    })?)
}

/// The bench side: one floor case, `wake` × `size`.
pub fn case(plan: &Plan, wake: Wake, size: usize, under_load: bool) -> anyhow::Result<Case> {
    let prefix = Prefix::new("bench-floor");
    let spec = FloorSpec {
        prefix: prefix.0.clone(),
        size,
        wake,
        rate_hz: plan.opts.floor_rate_hz,
        warmup: plan.opts.warmup,
        samples: plan.opts.floor_samples,
    };
    let label = size_label(size);
    let mut peers = vec![
        Peer::spawn(&plan.peer(
            format!("floor sink {label}"),
            0,
            Role::FloorSink(spec.clone()),
        ))?,
        Peer::spawn(&plan.peer(
            format!("floor source {label}"),
            1,
            Role::FloorSource(spec.clone()),
        ))?,
    ];
    let timeout = STARTUP + IDLE + Duration::from_secs_f64(spec.last() as f64 / spec.rate_hz);
    let mut got = reports(&mut peers, timeout)?;
    drop(peers);
    plan.note_rt(&got);
    let latency = got
        .swap_remove(0)
        .series
        .pop()
        .map(|(_, l)| l)
        .context("the floor sink reported no latency")?;
    let group = match wake {
        Wake::BusyPoll => Group::FloorBusyPoll,
        Wake::WaitSet => Group::FloorWaitSet,
    };
    Ok(Case {
        group,
        name: label,
        under_load,
        latency,
    })
}

/// Peer role: publishes `samples` probes (after `warmup` more) at `rate_hz`.
pub fn source(spec: &FloorSpec) -> anyhow::Result<Series> {
    by_size!(spec.size, source_of(spec))
}

/// Peer role: receives and times them.
pub fn sink(spec: &FloorSpec) -> anyhow::Result<Series> {
    by_size!(spec.size, sink_of(spec))
}

fn source_of<const N: usize>(spec: &FloorSpec) -> anyhow::Result<Series> {
    let rt = runtime(spec, "floor-source")?;
    let publisher = rt.publisher(&Topic::named(TOPIC))?;
    let deadline = Instant::now() + STARTUP;
    while publisher.subscriber_count() == 0 {
        if shutdown_requested() || Instant::now() > deadline {
            bail!("no floor sink subscribed within {STARTUP:?}");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let period = Duration::from_secs_f64(1.0 / spec.rate_hz);
    let start = Instant::now();
    for seq in 1..=spec.last() {
        if shutdown_requested() {
            bail!("interrupted");
        }
        std::thread::sleep((start + period * seq as u32).saturating_duration_since(Instant::now()));
        publisher.publish(Probe::<N>::new(seq))?;
    }
    Ok(Vec::new())
}

fn sink_of<const N: usize>(spec: &FloorSpec) -> anyhow::Result<Series> {
    let rt = runtime(spec, "floor-sink")?;
    let sub = rt.subscriber_with(
        &Topic::named(TOPIC),
        SubscriberOptions {
            buffer_size: BUFFER,
            history: 0,
            ..Default::default()
        },
    )?;
    let mut latency = Latency::expecting(spec.warmup + 1..=spec.last());
    // The stamp comes first, then the header and the last payload byte, read in place.
    let read = |p: &Probe<N>| {
        (
            monotonic_ns(),
            p.header.seq,
            p.header.t_pub_ns,
            p.payload[N - 1],
        )
    };
    // Records one probe; true when it was the last.
    let mut take = |(now, seq, t_pub, check): (u64, u64, u64, u8)| -> anyhow::Result<bool> {
        if check != seq as u8 {
            bail!(
                "probe {seq}: its last payload byte is {check}, not {}",
                seq as u8
            );
        }
        latency.record_stamps(seq, t_pub, now);
        Ok(seq >= spec.last())
    };
    let started = Instant::now();
    let mut last_seen: Option<Instant> = None;
    let timed_out = |last_seen: Option<Instant>| match last_seen {
        Some(t) => t.elapsed() > IDLE,
        None => started.elapsed() > STARTUP,
    };
    match spec.wake {
        Wake::BusyPoll => 'poll: loop {
            for _ in 0..4096 {
                match sub.next_with(read)? {
                    Some(x) => {
                        if take(x)? {
                            break 'poll;
                        }
                        last_seen = Some(Instant::now());
                    }
                    None => std::hint::spin_loop(),
                }
            }
            if shutdown_requested() {
                bail!("interrupted");
            }
            if timed_out(last_seen) {
                break;
            }
        },
        Wake::WaitSet => {
            let mut waiter = Waiter::new()?;
            let list = waiter.attach(&[&sub])?;
            'wait: loop {
                while let Some(x) = sub.next_with(read)? {
                    if take(x)? {
                        break 'wait;
                    }
                    last_seen = Some(Instant::now());
                }
                match list.wait(Duration::from_millis(100))? {
                    WaitOutcome::Shutdown => bail!("interrupted"),
                    WaitOutcome::TimedOut if timed_out(last_seen) => break,
                    _ => {}
                }
            }
        }
    }
    Ok(vec![("hop".into(), latency)])
}
