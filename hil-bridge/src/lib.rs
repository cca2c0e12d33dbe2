//! skyloop's bridge to the outside: the Zenoh gateway (telemetry out, checked commands in) and
//! the vehicle link that stands in for the plant (`vehicle`, `link`, `line`). docs/zenoh.md
//! documents the wire contract for ground stations, docs/hil.md the one for vehicles.

#![forbid(unsafe_code)]

pub mod command;
pub mod gateway;
pub mod health;
pub mod line;
pub mod link;
pub mod rate;
pub mod station;
pub mod vehicle;
pub mod wire;
pub mod zenoh_config;

/// The wall clock, ns since the Unix epoch: commands' expiry is stated in wall time, the one
/// clock a station and the gateway share.
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
