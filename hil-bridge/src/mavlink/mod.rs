//! MAVLink, the protocol of PX4, ArduPilot and their ground stations, all through the frame
//! conversions of [`frames`]:
//! - the ground-station endpoint ([`endpoint`], the `mavlink` node) as a PX4 multicopter
//!   ([`profile`]): what it sends ([`telemetry`]), what it accepts ([`commands`]), its
//!   parameters ([`params`]) and missions ([`mission`]), over UDP with every frame accounted
//!   for ([`udp`]);
//!
//! The vehicle link to an autopilot builds on the same frames: what goes on its wire and the
//! ground's end are the vehicle link's ([`crate::vehicle`]), the emulator's PX4 is test
//! equipment (the `skyloop-testbed` crate).

pub mod commands;
pub mod endpoint;
pub mod frames;
pub mod mission;
pub mod params;
pub mod profile;
pub mod telemetry;
pub mod udp;

/// HEARTBEAT's period on the vehicle link, s: MAVLink's convention (a link is taken as lost
/// after about three missed beats).
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
