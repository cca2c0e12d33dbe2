//! MAVLink's hops.
//!
//! The serial hop ([`case`]): two rust-mavlink endpoints on the emulated 921600-baud line of the
//! HIL runs (two pty pairs and a relay that paces bytes at the baud rate, no faults), beside the
//! Zenoh serial hop of [`super::hil`]. At 250 Hz, like the HIL link, the ground side sends what a
//! vehicle's telemetry tick carries, LOCAL_POSITION_NED and ATTITUDE_QUATERNION, then a TIMESYNC
//! stamped with the tick's send time; the far side records, at that TIMESYNC, how long the
//! tick's bytes took. Both ends share this process's clock, so the latency is one way.
//!
//! The ground-station endpoint's telemetry ([`endpoint_case`]): states published into shared
//! memory at 1 kHz, the `mavlink` node's core on its own thread, and a rust-mavlink station on UDP
//! loopback; each LOCAL_POSITION_NED names its state by its time stamp (the flight's time), so
//! `received − t_pub` of that state is the hop.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context;
use mavlink::dialects::common::*;
use mavlink::{MavConnection, MavHeader};
use skyloop_runtime::monotonic_ns;
use skyloop_runtime::stats::Latency;
use skyloop_testbed::line::Relay;
use skyloop_types::LineFaults;

use super::{Case, Group, Plan, VEHICLE};

/// The line's rate, as in `launch/hil.toml`.
const BAUD: u32 = 921_600;
/// Ticks per second, as the HIL link's state stream.
const RATE_HZ: f64 = 250.0;
/// The TIMESYNC `tc1` that tells the far side the run is over.
const END: i64 = -1;
/// How long the far side may take to report after the last tick.
const DRAIN: Duration = Duration::from_secs(5);

pub fn case(plan: &Plan, under_load: bool) -> anyhow::Result<Case> {
    Ok(Case {
        group: Group::MavlinkSerial,
        name: "LOCAL_POSITION_NED + ATTITUDE_QUATERNION + TIMESYNC, one way".into(),
        under_load,
        latency: run(plan.opts.realtime_s)?,
    })
}

fn connect(path: &std::path::Path) -> anyhow::Result<mavlink::Connection<MavMessage>> {
    let address = format!("serial:{}:{BAUD}", path.display());
    mavlink::connect::<MavMessage>(&address).with_context(|| format!("opening {address}"))
}

fn run(seconds: f64) -> anyhow::Result<Latency> {
    let relay = Relay::open(BAUD, &LineFaults::default(), 0).context("opening the line")?;
    let ground = connect(relay.bridge_path())?;
    let vehicle = connect(relay.vehicle_path())?;
    let ticks = (seconds * RATE_HZ).round() as u64;
    let (done_tx, done) = mpsc::channel();
    // The far side: every TIMESYNC until the end marker.
    std::thread::spawn(move || {
        let mut latency = Latency::expecting(0..=ticks.saturating_sub(1));
        while let Ok((_, msg)) = vehicle.recv() {
            if let MavMessage::TIMESYNC(t) = msg {
                if t.tc1 == END {
                    break;
                }
                let sent = u64::try_from(t.ts1).unwrap_or(0);
                latency.record(t.tc1 as u64, monotonic_ns().saturating_sub(sent));
            }
        }
        let _ = done_tx.send(latency);
    });
    let header = MavHeader::default();
    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let start = Instant::now();
    for k in 0..ticks {
        let t_ns = monotonic_ns() as i64;
        let sent = [
            // Non-zero fields: MAVLink 2 cuts a payload's trailing zeros, which would shrink the frames.
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: k as u32,
                x: 1.5,
                y: -2.5,
                z: -2.0,
                vx: 0.25,
                vy: -0.5,
                vz: 0.125,
            }),
            MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: k as u32,
                q1: 0.9,
                q2: 0.1,
                q3: -0.2,
                q4: 0.3,
                rollspeed: 0.01,
                pitchspeed: -0.02,
                yawspeed: 0.03,
                ..Default::default()
            }),
            MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: k as i64,
                ts1: t_ns,
                ..Default::default()
            }),
        ];
        for m in &sent {
            ground.send(&header, m).context("writing to the line")?;
        }
        let next = start + period * (k as u32 + 1);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    // The end marker, more than once: the line is faultless, but a marker lost would hang it.
    for _ in 0..3 {
        let end = MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: END,
            ..Default::default()
        });
        ground.send(&header, &end).context("writing to the line")?;
    }
    done.recv_timeout(DRAIN)
        .context("the far side of the MAVLink line did not report")
}

/// The endpoint's telemetry rate in this case, Hz: QGroundControl's highest stream rate.
const ENDPOINT_RATE_HZ: f64 = 50.0;
/// Physics rate of the published states, Hz (the graph's).
const STATE_RATE_HZ: f64 = 1000.0;

pub fn endpoint_case(plan: &Plan, under_load: bool) -> anyhow::Result<Case> {
    Ok(Case {
        group: Group::MavlinkEndpoint,
        name: format!(
            "iceoryx2 → mavlink node → LOCAL_POSITION_NED at {ENDPOINT_RATE_HZ} Hz (udp loopback)"
        ),
        under_load,
        latency: endpoint(plan.opts.realtime_s, &plan.out.join("mavlink-endpoint"))?,
    })
}

fn endpoint(seconds: f64, dir: &std::path::Path) -> anyhow::Result<Latency> {
    use skyloop_mavlink_bridge::endpoint;
    use skyloop_types::{VehicleState, flags, topics::STATE};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let prefix = super::peer::Prefix::new("bench-mavlink");
    let port = crate::net::free_port(crate::net::Protocol::Udp)?;
    let station = mavlink::connect::<MavMessage>(&format!("udpin:127.0.0.1:{port}"))
        .context("opening the station's socket")?;
    let mut config = skyloop_types::Config::default();
    config.mavlink.connect = format!("udpout:127.0.0.1:{port}");
    config.mavlink.rates_hz.position = ENDPOINT_RATE_HZ;
    let setup = skyloop_bridge::Setup {
        vehicle: VEHICLE.into(),
        prefix: prefix.0.clone(),
        config,
        report_dir: Some(dir.to_path_buf()),
    };
    let rt = skyloop_runtime::Runtime::new(skyloop_runtime::NodeOptions::new(
        VEHICLE,
        &prefix.0,
        "bench-plant",
    ))?;
    let states = rt.publisher(&STATE)?;
    let node = std::thread::spawn(move || endpoint::run(&setup));
    let (tx, heard) = mpsc::channel();
    std::thread::spawn(move || {
        while let Ok((_, msg)) = station.recv() {
            if let MavMessage::LOCAL_POSITION_NED(p) = msg
                && tx.send((p.time_boot_ms, monotonic_ns())).is_err()
            {
                return;
            }
        }
    });
    // The endpoint's subscription comes up before the measurement starts.
    std::thread::sleep(Duration::from_secs(1));
    let ticks = (seconds * STATE_RATE_HZ).round() as u64;
    let mut sent = vec![0; ticks as usize + 1];
    let period = Duration::from_secs_f64(1.0 / STATE_RATE_HZ);
    let start = Instant::now();
    for k in 0..=ticks {
        let mut s = VehicleState::default();
        s.header.seq = k;
        s.header.t_sim_ns = k * 1_000_000;
        s.header.flags = flags::VALID | if k == ticks { flags::END } else { 0 };
        s.q = [1.0, 0.0, 0.0, 0.0];
        s.p = [1.0, -1.0, 2.0];
        let t_pub = monotonic_ns();
        s.header.t_pub_ns = t_pub;
        states.publish(s)?;
        sent[k as usize] = t_pub;
        std::thread::sleep(
            (start + period * (k as u32 + 1)).saturating_duration_since(Instant::now()),
        );
    }
    node.join()
        .map_err(|_| anyhow::anyhow!("the endpoint's thread panicked"))??;
    // Each position names its state by its stamp, one state a millisecond. The endpoint sends
    // at its rate limit, not every state, so the positions are counted in arrival order: the
    // states it skips are not losses.
    let mut latency = Latency::new();
    for (i, (ms, received)) in heard.try_iter().enumerate() {
        if let Some(&t_pub) = sent.get(ms as usize) {
            latency.record_stamps(i as u64, t_pub, received);
        }
    }
    let _ = std::fs::remove_dir_all(dir);
    Ok(latency)
}
