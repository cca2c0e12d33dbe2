//! MAVLink, the protocol of PX4, ArduPilot and their ground stations: the ground-station
//! endpoint ([`endpoint`], the `mavlink` node), what it sends ([`telemetry`]) and what it
//! accepts ([`commands`]), all through the frame conversions of [`frames`].

pub mod commands;
pub mod endpoint;
pub mod frames;
pub mod telemetry;
