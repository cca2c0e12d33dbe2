//! MAVLink, the protocol of PX4, ArduPilot and their ground stations, all through the frame
//! conversions of [`frames`]:
//! - the ground-station endpoint ([`endpoint`], the `mavlink` node) as a PX4 multicopter
//!   ([`profile`]): what it sends ([`telemetry`]), what it accepts ([`commands`]), its
//!   parameters ([`params`]) and missions ([`mission`]), over UDP with every frame accounted
//!   for ([`udp`]);
//!
//! - the vehicle link's MAVLink transport to an autopilot ([`vehicle`]), on the same frames; the
//!   emulator's PX4 is test equipment (the `skyloop-testbed` crate).

#![forbid(unsafe_code)]

pub mod commands;
pub mod endpoint;
pub mod frames;
pub mod mission;
pub mod params;
pub mod profile;
pub mod telemetry;
pub mod udp;
pub mod vehicle;

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_types::topics::{COMMAND, REFERENCE, STATE};
use skyloop_types::{Config, source};

/// HEARTBEAT's period on the vehicle link, s: MAVLink's convention (a link is taken as lost
/// after about three missed beats).
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;

/// The endpoint as a node of the graph: the graph as a quadrotor to a ground station. It reads
/// nothing the flight waits on.
pub const NODE: Kind = Kind {
    name: "mavlink",
    ports: |_: &Config| Ports {
        inputs: vec![
            Input::new(&STATE, Arrival::Batch),
            Input::new(&REFERENCE, Arrival::Batch).optional(),
            Input::new(&COMMAND, Arrival::Batch).optional(),
        ],
        outputs: vec![Output::new(&COMMAND).shared()],
    },
    reads: &["config.mavlink", "config.commands", "config.mission"],
    source: source::BRIDGE,
    realtime_only: false,
    beats: true,
    role: false,
};
