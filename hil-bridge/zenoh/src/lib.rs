//! skyloop over Zenoh:
//! - [`gateway`]: remote ground stations (telemetry out, checked commands in), and the station
//!   client the tools use; docs/zenoh.md is its wire contract, [`keys`] where it goes;
//! - [`link`]: the vehicle link's Zenoh transport (skyloop's link samples, on a serial line, TCP
//!   or UDP); docs/hil.md is its contract.
//!
//! [`zenoh_config`] builds both ends' sessions from skyloop's configuration.

#![forbid(unsafe_code)]

pub mod gateway;
pub mod keys;
pub mod link;
pub mod zenoh_config;
