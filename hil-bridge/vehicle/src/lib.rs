//! The bridge in vehicle mode: it takes the plant's place in the graph. States from the vehicle
//! go into shared memory as `state`, with the plant's sample and name; the controllers' output
//! at the cut (`attitude_setpoint` or `actuator`) goes to the vehicle.
//!
//! The link speaks skyloop's samples over Zenoh or MAVLink to an autopilot (`hil.link`): each is
//! a [`Transport`] in the crate of its protocol (`skyloop-zenoh-bridge`, `skyloop-mavlink-bridge`),
//! and everything here is the same for both. This crate speaks neither.
//!
//! Two threads, because each waits on a different thing and neither may wait for the other:
//! the downlink blocks on the link for the vehicle's states and publishes each the moment it
//! arrives; the uplink blocks on shared memory for the controllers' commands and sends each the
//! moment it is published. The uplink also runs the link watch: when states stop it sends the
//! last command again for `hil.hold_s`, then stops and flags FAILSAFE, and the vehicle's
//! on-board failsafe flies.

#![forbid(unsafe_code)]

pub mod capacity;
pub mod samples;
pub mod sequence;
pub mod stats;
pub mod watch;

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use skyloop_bridge::Setup;
use skyloop_runtime::graph::{Arrival as Wakes, Input, Kind, Output, Ports};
use skyloop_runtime::{
    HeartbeatPublisher, NodeOptions, NodeStatus, Runtime, SubscriberOptions, WaitOutcome, Waiter,
    monotonic_ns, shutdown_requested,
};
use skyloop_types::topics::{ACTUATOR, ATTITUDE_SETPOINT, LINK_STATUS, STATE};
use skyloop_types::{Config, Header, HilParams, LinkStatus, Scenario, flags, link_state, source};

pub use samples::{Corrupt, LinkActuator, LinkCommand, LinkSample, LinkSetpoint, LinkState};
use sequence::{Arrival, SequenceCounts, SequenceTracker};
use stats::{LinkTiming, TimingSummary, link_clock_us};
use watch::{LinkWatch, Transition, state_name};

/// The bridge in the plant's place, talking to a vehicle over `hil.listen`.
pub const NODE: Kind = Kind {
    name: "hil-bridge",
    ports: |_: &Config| Ports {
        inputs: vec![
            Input::new(&ATTITUDE_SETPOINT, Wakes::Trigger).optional(),
            Input::new(&ACTUATOR, Wakes::Trigger).optional(),
        ],
        outputs: vec![Output::new(&STATE), Output::new(&LINK_STATUS)],
    },
    reads: &["config.scenario", "config.hil"],
    source: source::VEHICLE_LINK,
    realtime_only: true,
    beats: true,
    role: false,
};

/// Physics ticks between two states the vehicle sends.
pub fn state_stride(hil: &HilParams, scenario: &Scenario) -> u64 {
    scenario.ticks_per_update(hil.state_rate_hz)
}

/// The link status goes into shared memory this often (and at every change of state).
const STATUS_PERIOD_S: f64 = 1.0;
/// Longest the downlink blocks on Zenoh before it looks for a shutdown.
const DOWNLINK_POLL: Duration = Duration::from_millis(50);
/// The bridge's report at the end of the run, in its output folder.
pub const REPORT_FILE: &str = "link.json";

/// A restart of the vehicle's software, seen as a new boot id.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Restart {
    /// CLOCK_MONOTONIC, s.
    pub at_s: f64,
    pub from_boot: u32,
    pub to_boot: u32,
    /// The first tick of the new boot.
    pub seq: u64,
}

/// The whole run's account of the link ([`REPORT_FILE`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    pub endpoint: String,
    pub cut: String,
    pub states: SequenceCounts,
    /// States refused by their checks, by reason.
    pub corrupt: BTreeMap<String, u64>,
    pub restarts: Vec<Restart>,
    pub transitions: Vec<Transition>,
    pub timing: TimingSummary,
    /// The one-way latency's histogram, `(µs, count)` buckets (`skyloop bench` reads it).
    pub one_way_us: Vec<(u64, u64)>,
    /// Commands sent, and of those sent again while holding.
    pub commands_sent: u64,
    pub commands_held: u64,
}

impl LinkReport {
    pub fn corrupt_total(&self) -> u64 {
        self.corrupt.values().sum()
    }
}

/// What the downlink learns, for the uplink and the report.
#[derive(Default)]
struct Downlink {
    last_at_s: Option<f64>,
    boot: Option<u32>,
    newest: Option<LinkState>,
    report: LinkReport,
    timing: LinkTiming,
    ended: bool,
}

/// What the vehicle sent, as a link hands it to the bridge.
pub enum Heard {
    State(LinkState),
    /// Something that was not a state the vehicle could have sent.
    Corrupt(Corrupt),
    /// A measured round trip of the link, µs (MAVLink's TIMESYNC).
    RoundTrip(u64),
}

/// The bridge's end of a vehicle link, whatever it speaks: skyloop's samples over Zenoh or
/// MAVLink to an autopilot, each in its protocol's crate. The downlink thread receives, the
/// uplink thread sends, both at once.
pub trait Transport<C>: Sync {
    /// The next thing the vehicle sent, or none within `timeout`.
    fn receive(&self, timeout: Duration) -> anyhow::Result<Option<Heard>>;
    /// Sends a command to the vehicle.
    fn send(&self, c: &C) -> anyhow::Result<()>;
    /// The link's own business, on every pass of the uplink (at least once a state period).
    fn service(&self) -> anyhow::Result<()> {
        Ok(())
    }
    fn close(self) -> anyhow::Result<()>;
}

/// Runs the bridge over `link` until the vehicle's last state (END) or shutdown, and leaves its
/// report ([`REPORT_FILE`]).
pub fn run<C: LinkCommand, T: Transport<C>>(setup: &Setup, link: T) -> anyhow::Result<()> {
    let hil = &setup.config.hil;
    let shared = Mutex::new(Downlink {
        report: LinkReport {
            endpoint: hil.listen.clone(),
            cut: format!("{:?}", hil.cut),
            ..Default::default()
        },
        ..Default::default()
    });
    let stop = AtomicBool::new(false);
    let outcome = std::thread::scope(|scope| {
        let down = scope.spawn(|| {
            let r = downlink::<C, T>(setup, &link, &shared, &stop);
            stop.store(true, Ordering::SeqCst);
            r
        });
        let up = uplink::<C, T>(setup, &link, &shared, &stop);
        stop.store(true, Ordering::SeqCst);
        let down = down
            .join()
            .map_err(|_| anyhow::anyhow!("the downlink thread panicked"))?;
        up.and(down)
    });
    let report = {
        let mut d = shared.lock().expect("downlink lock");
        d.report.timing = d.timing.summary();
        d.report.one_way_us = d.timing.one_way.buckets();
        d.report.clone()
    };
    tracing::info!(
        received = report.states.received,
        lost = report.states.lost,
        corrupt = report.corrupt_total(),
        restarts = report.restarts.len(),
        latency_p50_us = report.timing.one_way.p50_us,
        latency_p99_us = report.timing.one_way.p99_us,
        "vehicle link closed"
    );
    setup.write_report(REPORT_FILE, &report)?;
    link.close()?;
    outcome
}

fn now_s() -> f64 {
    monotonic_ns() as f64 * 1e-9
}

/// Vehicle → shared memory, one state at a time as it arrives.
fn downlink<C, T: Transport<C>>(
    setup: &Setup,
    link: &T,
    shared: &Mutex<Downlink>,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let dt = setup.config.scenario.dt_s;
    let rt = Runtime::new(NodeOptions::new(
        &setup.vehicle,
        &setup.prefix,
        format!(
            "{}-downlink",
            skyloop_runtime::launch::node_name("hil-bridge")
        ),
    ))?;
    let publisher = rt.publisher(&STATE)?;
    let mut tracker = SequenceTracker::new(state_stride(&setup.config.hil, &setup.config.scenario));
    let steps = setup.config.scenario.steps();
    let hil = &setup.config.hil;
    let end_grace_s = (hil.lease_ms + hil.open_timeout_ms + hil.retry_ms) as f64 * 1e-3;
    while !stop.load(Ordering::SeqCst) && !shutdown_requested() {
        let Some(heard) = link.receive(DOWNLINK_POLL)? else {
            let mut d = shared.lock().expect("downlink lock");
            // When the flight ends if states had kept coming, plus the time the link gets to come
            // back: without its last state (END lost on a dead line) the bridge ends then.
            if let (Some(last_at), Some(last)) = (d.last_at_s, d.newest)
                && now_s()
                    > last_at + steps.saturating_sub(last.seq.into()) as f64 * dt + end_grace_s
            {
                // The graph's nodes finish on an END state: they get the last one known, flagged so.
                tracing::warn!(
                    tick = last.seq,
                    "the vehicle's last state never came (the link was down when the flight ended): the run ends"
                );
                let mut end = last.to_state(dt);
                end.header.flags |= flags::END | flags::STALE_INPUT;
                publisher.publish(end)?;
                d.ended = true;
                return Ok(());
            }
            continue;
        };
        let arrived_ns = monotonic_ns();
        let mut d = shared.lock().expect("downlink lock");
        let s = match heard {
            Heard::State(s) => s,
            Heard::Corrupt(why) => {
                samples::tally(&mut d.report.corrupt, "a state from the vehicle", &why);
                continue;
            }
            Heard::RoundTrip(us) => {
                d.timing.round_trip.record(us);
                d.timing.one_way.record(us.div_ceil(2));
                continue;
            }
        };
        if let Some(old) = d.boot
            && old != s.boot
        {
            tracing::warn!(
                from_boot = old,
                to_boot = s.boot,
                tick = s.seq,
                "the vehicle restarted"
            );
            d.report.restarts.push(Restart {
                at_s: arrived_ns as f64 * 1e-9,
                from_boot: old,
                to_boot: s.boot,
                seq: s.seq.into(),
            });
            tracker.reset();
            d.timing.reset();
        }
        d.boot = Some(s.boot);
        let arrival = tracker.observe(s.seq.into());
        d.report.states = tracker.counts;
        if let Arrival::Next { lost } = arrival
            && lost > 0
        {
            tracing::debug!(lost, tick = s.seq, "states lost on the link");
        }
        if !arrival.is_new() {
            continue;
        }
        publisher.publish(s.to_state(dt))?;
        d.timing.arrived(
            s.seq.into(),
            link_clock_us(arrived_ns),
            s.echo_us,
            s.held_us,
            dt,
        );
        d.last_at_s = Some(arrived_ns as f64 * 1e-9);
        d.newest = Some(s);
        if s.flags & flags::END != 0 {
            d.ended = true;
            tracing::info!(tick = s.seq, "the vehicle's last state: the run ended");
            return Ok(());
        }
    }
    Ok(())
}

/// Shared memory → vehicle, and the link watch.
fn uplink<C: LinkCommand, T: Transport<C>>(
    setup: &Setup,
    link: &T,
    shared: &Mutex<Downlink>,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let hil = &setup.config.hil;
    let rt = Runtime::new(NodeOptions::new(
        &setup.vehicle,
        &setup.prefix,
        skyloop_runtime::launch::node_name("hil-bridge"),
    ))?;
    let mut heartbeat = HeartbeatPublisher::new(
        &rt,
        source::VEHICLE_LINK,
        skyloop_runtime::shell::HEARTBEAT_PERIOD,
    )?;
    let input = rt.subscriber_with(
        &C::TOPIC,
        SubscriberOptions {
            buffer_size: 4,
            history: 1,
            ..Default::default()
        },
    )?;
    let status_pub = rt.publisher(&LINK_STATUS)?;
    let mut waiter = Waiter::new()?;
    let wake = waiter.attach(&[&input])?;
    let period_s = 1.0 / hil.state_rate_hz;
    let period = Duration::from_secs_f64(period_s);
    let mut watch = LinkWatch::new(period_s, hil.hold_s);
    let mut last: Option<C> = None;
    let mut last_sent_s = f64::NEG_INFINITY;
    let mut next_status_s = 0.0;
    let send = |c: &C| link.send(c);
    while !stop.load(Ordering::SeqCst) {
        if let WaitOutcome::Shutdown = wake.wait(period)? {
            break;
        }
        let mut sent = 0;
        if let Some(sample) = input.latest()? {
            let c = C::from_sample(&sample, link_clock_us(monotonic_ns()));
            send(&c)?;
            (last, last_sent_s, sent) = (Some(c), now_s(), 1);
        }
        let now = now_s();
        let (last_at, ticks) = {
            let d = shared.lock().expect("downlink lock");
            (d.last_at_s, d.newest.map_or(0, |s| u64::from(s.seq)))
        };
        let change = watch.update(now, last_at);
        let mut held = 0;
        if watch.state() == link_state::HOLDING
            && now - last_sent_s >= period_s
            && let Some(c) = last.as_mut()
        {
            // Sent again unchanged but flagged, so that the vehicle knows the ground is alive
            // and flying blind.
            *c.flags_mut() |= flags::STALE_INPUT;
            send(c)?;
            (last_sent_s, held) = (now, 1);
        }
        link.service()?;
        let mut d = shared.lock().expect("downlink lock");
        d.report.commands_sent += sent + held;
        d.report.commands_held += held;
        if let Some(t) = change {
            let log = format!(
                "vehicle link: {} -> {} after {:.0} ms of silence",
                state_name(t.from),
                state_name(t.to),
                t.silence_s * 1e3
            );
            match t.to {
                link_state::UP => tracing::info!("{log}"),
                _ => tracing::warn!("{log}"),
            }
            d.report.transitions.push(t);
        }
        if change.is_some() || now >= next_status_s {
            next_status_s = now + STATUS_PERIOD_S;
            status_pub.publish(status(&d, watch.state(), setup.config.scenario.dt_s))?;
        }
        let node = if watch.state() == link_state::FAILSAFE {
            NodeStatus::Failsafe
        } else {
            NodeStatus::Running
        };
        heartbeat.tick(node, ticks)?;
        if d.ended {
            break;
        }
    }
    Ok(())
}

fn status(d: &Downlink, state: u32, dt_s: f64) -> LinkStatus {
    let t = d.timing.summary();
    let c = d.report.states;
    let fs = if state == link_state::FAILSAFE {
        flags::FAILSAFE
    } else {
        0
    };
    LinkStatus {
        header: Header {
            seq: d.newest.map_or(0, |s| s.seq.into()),
            t_sim_ns: d.newest.map_or(0, |s| s.to_state(dt_s).header.t_sim_ns),
            t_pub_ns: 0,
            source: source::VEHICLE_LINK,
            flags: flags::VALID | fs,
        },
        state,
        boot: d.boot.unwrap_or_default(),
        restarts: d.report.restarts.len() as u64,
        received: c.received,
        lost: c.lost,
        duplicated: c.duplicated,
        late: c.late,
        corrupt: d.report.corrupt_total(),
        sent: d.report.commands_sent,
        latency_p50_us: t.one_way.p50_us,
        latency_p99_us: t.one_way.p99_us,
        jitter_p50_us: t.jitter.p50_us,
        jitter_p99_us: t.jitter.p99_us,
    }
}
