//! MAVLink, the protocol of PX4, ArduPilot and their ground stations, all through the frame
//! conversions of [`frames`]:
//! - the ground-station endpoint ([`endpoint`], the `mavlink` node) as a PX4 multicopter
//!   ([`profile`]): what it sends ([`telemetry`]), what it accepts ([`commands`]), its
//!   parameters ([`params`]) and missions ([`mission`]), over UDP with every frame accounted
//!   for ([`udp`]);
//! - the vehicle link to an autopilot (`hil.link = "mavlink"`): what goes on the wire
//!   ([`offboard`]), the ground's end as offboard companion ([`companion`]) and the emulator as a
//!   PX4 autopilot ([`autopilot`]).

pub mod autopilot;
pub mod commands;
pub mod companion;
pub mod endpoint;
pub mod frames;
pub mod mission;
pub mod offboard;
pub mod params;
pub mod profile;
pub mod telemetry;
pub mod udp;

/// HEARTBEAT's period on the vehicle link, s: MAVLink's convention (a link is taken as lost
/// after about three missed beats).
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
