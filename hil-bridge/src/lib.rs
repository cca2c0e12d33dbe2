//! skyloop's bridges to the outside, in two halves:
//! - [`gateway`]: remote ground stations over Zenoh (telemetry out, checked commands in), and
//!   the station client the tools use; docs/zenoh.md is its wire contract;
//! - [`vehicle`]: the link to a vehicle that stands in for the plant, the emulated serial line
//!   and the vehicle emulator; docs/hil.md is its wire contract.
//!
//! [`wire`] and [`zenoh_config`] serve both; [`mavlink`] holds what the MAVLink endpoint and
//! vehicle link build on, so far the frames.

#![forbid(unsafe_code)]

pub mod gateway;
pub mod mavlink;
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
