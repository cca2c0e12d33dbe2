//! `skyloop/<vehicle>/health`: the gateway's view of the graph and of its own link.

use serde::{Deserialize, Serialize};
use skyloop_types::{Heartbeat, source};

/// One node, from its latest heartbeat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeHealth {
    /// The node's source id (see `Header::source`) and its name.
    pub source: u32,
    pub name: String,
    pub pid: u32,
    /// 0 starting, 1 running, 2 failsafe, 3 stopping.
    pub state: u32,
    pub ticks: u64,
    /// Time since its last heartbeat, ms.
    pub age_ms: f64,
}

/// The gateway's counters since it started.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkHealth {
    /// Telemetry samples put on Zenoh, and those held back by the rate limits.
    pub published: u64,
    pub rate_limited: u64,
    pub commands_accepted: u64,
    pub commands_rejected: u64,
    /// Stations with a liveliness token, and the one whose command was accepted last while it had one.
    pub stations: Vec<String>,
    pub commanding: Option<String>,
    /// Rate at which states arrive from shared memory, Hz.
    pub state_rate_hz: f64,
    /// Commands refused before the checks: over a station's rate limit, or past the cap on
    /// commands in flight. Last, because postcard is positional: older stations still decode.
    pub commands_rate_limited: u64,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Health {
    /// The gateway's monotonic clock, ns.
    pub t_mono_ns: u64,
    /// Simulated (or vehicle) time of the latest state, s.
    pub t_sim_s: f64,
    pub nodes: Vec<NodeHealth>,
    pub link: LinkHealth,
}

/// The name of a node's source id.
pub fn source_name(id: u32) -> &'static str {
    match id {
        source::PLANT => "plant",
        source::WIND => "wind",
        source::MISSION => "mission",
        source::POSITION => "position",
        source::ATTITUDE => "attitude",
        source::LOGGER => "logger",
        source::BRIDGE => "gateway",
        source::LAUNCHER => "launcher",
        source::VEHICLE_LINK => "hil-bridge",
        _ => "external",
    }
}

impl NodeHealth {
    pub fn from_heartbeat(hb: &Heartbeat, now_mono_ns: u64) -> Self {
        Self {
            source: hb.header.source,
            name: source_name(hb.header.source).into(),
            pid: hb.pid,
            state: hb.state,
            ticks: hb.ticks,
            age_ms: now_mono_ns.saturating_sub(hb.header.t_pub_ns) as f64 / 1e6,
        }
    }
}
