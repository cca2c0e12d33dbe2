//! Remote access as a team flies it: the gateway behind a secure transport (QUIC or TLS over
//! TCP, client certificates of the vehicle's CA, user and password), as `launch/remote.toml`
//! sets it up. Measured two ways: the telemetry hop over each transport beside plain TCP
//! ([`gateway`](super::gateway)), and floods: an operator sends [`FLOOD_QUERIES`] commands as
//! fast as it can, [`FLOODS`] times, while a viewer reads the state. Counted: commands that got
//! no answer, gateway restarts (a new pid in its health), and the viewer's telemetry rate.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use skyloop_bridge::command::Mode;
use skyloop_types::topics::HEALTH;
use skyloop_types::{TelemetryRates, source};
use skyloop_zenoh_bridge::gateway::health::Health;
use skyloop_zenoh_bridge::gateway::station::{self, Reply};
use skyloop_zenoh_bridge::keys;
use zenoh::Wait;

use super::gateway::{Graph, until_connected};
use super::pki::{Pki, Scheme};
use super::{Plan, VEHICLE};

/// Floods per transport, and commands per flood (issue 18's aims).
pub const FLOODS: usize = 20;
pub const FLOOD_QUERIES: usize = 2000;

/// What [`FLOODS`] floods over one transport came to.
#[derive(Debug, Clone, Serialize)]
pub struct Floods {
    pub transport: String,
    pub floods: usize,
    pub commands: usize,
    pub answered: usize,
    pub unanswered: usize,
    /// The most commands left unanswered by one flood.
    pub worst_flood_unanswered: usize,
    pub rate_limited: usize,
    /// Times the gateway's pid changed in its health (a crash the launcher restarted).
    pub gateway_restarts: usize,
    /// Seconds from a flood's first command to its last answer: median and longest.
    pub flood_s: [f64; 2],
    /// The viewer's state rate, Hz: configured, the lowest over the second before a flood, and
    /// the lowest over the second from its start.
    pub telemetry_hz: [f64; 3],
}

/// [`FLOODS`] floods over `scheme`, each after the operator's token bucket has refilled.
pub fn floods(plan: &Plan, scheme: Scheme) -> anyhow::Result<Floods> {
    let dir = plan.out.join(format!("flood-{}", scheme.name()));
    let pki = Pki::new(&dir.join("pki"))?;
    const GAP: Duration = Duration::from_millis(1500);
    // Room for floods whose answers time out; the graph is stopped when they are done.
    let per_flood = GAP + station::REPLY_TIMEOUT + Duration::from_secs(1);
    let seconds = FLOODS as f64 * per_flood.as_secs_f64() + 10.0;
    let vehicle = format!("{VEHICLE}flood{}", scheme.name());
    let graph = Graph::start(&dir, &vehicle, scheme, seconds, "", &pki.gateway_toml())?;
    let outcome = flood_run(&graph, &pki, &vehicle, GAP).map_err(|e| graph.explain(e));
    graph.stop()?;
    let mut f = outcome?;
    f.transport = scheme.name().into();
    Ok(f)
}

fn flood_run(graph: &Graph, pki: &Pki, vehicle: &str, gap: Duration) -> anyhow::Result<Floods> {
    let mut operator = until_connected(
        &graph.endpoint,
        vehicle,
        "operator",
        &pki.station("station", "operator", "operator-secret"),
    )?;
    let viewer = until_connected(
        &graph.endpoint,
        vehicle,
        "viewer",
        &pki.station("station", "viewer", "viewer-secret"),
    )?;
    let arrivals: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let pids: Arc<Mutex<Vec<u32>>> = Arc::default();
    let (a, p) = (arrivals.clone(), pids.clone());
    let session = viewer.session();
    let _states = session
        .declare_subscriber(keys::telemetry_key(vehicle, "state"))
        .callback(move |_| a.lock().expect("not poisoned").push(Instant::now()))
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the state: {e}"))?;
    let _health = session
        .declare_subscriber(keys::telemetry_key(vehicle, HEALTH))
        .callback(move |s| {
            let gateway = station::decode::<Health>(&s)
                .ok()
                .and_then(|h| h.nodes.into_iter().find(|n| n.source == source::BRIDGE));
            let mut pids = p.lock().expect("not poisoned");
            if let Some(n) = gateway
                && pids.last() != Some(&n.pid)
            {
                pids.push(n.pid);
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the health: {e}"))?;
    let deadline = Instant::now() + Duration::from_secs(10);
    while operator.send("mode", Mode::Hold, 2000)? != Reply::Accepted {
        anyhow::ensure!(
            Instant::now() < deadline,
            "the gateway never accepted a hold"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let mut out = Floods {
        transport: String::new(),
        floods: FLOODS,
        commands: FLOODS * FLOOD_QUERIES,
        answered: 0,
        unanswered: 0,
        worst_flood_unanswered: 0,
        rate_limited: 0,
        gateway_restarts: 0,
        flood_s: [0.0; 2],
        telemetry_hz: [
            TelemetryRates::default().state,
            f64::INFINITY,
            f64::INFINITY,
        ],
    };
    let mut durations = Vec::new();
    let mut starts = Vec::new();
    for _ in 0..FLOODS {
        std::thread::sleep(gap);
        let start = Instant::now();
        let burst = operator.burst("mode", &Mode::Hold, FLOOD_QUERIES, 5000)?;
        durations.push(start.elapsed().as_secs_f64());
        starts.push(start);
        out.answered += burst.answered();
        out.unanswered += burst.unanswered;
        out.worst_flood_unanswered = out.worst_flood_unanswered.max(burst.unanswered);
        out.rate_limited += burst.rate_limited;
    }
    std::thread::sleep(gap);
    let one = Duration::from_secs(1);
    let arrivals = arrivals.lock().expect("not poisoned");
    let rate = |from: Instant| {
        arrivals
            .iter()
            .filter(|t| **t >= from && **t < from + one)
            .count() as f64
    };
    for &s in &starts {
        out.telemetry_hz[1] = out.telemetry_hz[1].min(rate(s - one));
        out.telemetry_hz[2] = out.telemetry_hz[2].min(rate(s));
    }
    out.gateway_restarts = pids.lock().expect("not poisoned").len().saturating_sub(1);
    durations.sort_by(f64::total_cmp);
    out.flood_s = [
        durations[durations.len() / 2],
        durations[durations.len() - 1],
    ];
    Ok(out)
}
