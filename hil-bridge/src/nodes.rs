//! The bridges as nodes of the graph: their declared ports and what a reload restarts them for.
//! None reads anything the flight waits on: a slow station can never hold back a tick.

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_types::topics::*;
use skyloop_types::{Config, source};

/// What the nodes that show the flight outside (the gateway, Foxglove) read of it: whatever of
/// it the graph publishes.
fn telemetry() -> Vec<Input> {
    [
        STATE.name(),
        WIND.name(),
        REFERENCE.name(),
        ATTITUDE_SETPOINT.name(),
        ACTUATOR.name(),
        CONTROLLER_STATUS.name(),
        ATTITUDE_STATUS.name(),
    ]
    .into_iter()
    .map(|t| Input::new(t, Arrival::Batch).optional())
    .collect()
}

/// The Zenoh gateway: telemetry out, checked commands in.
pub const GATEWAY: Kind = Kind {
    name: "gateway",
    ports: |_: &Config| Ports {
        inputs: telemetry(),
        outputs: vec![Output::new(&COMMAND).shared()],
    },
    reads: &["config.gateway", "config.commands", "config.mission"],
    source: source::BRIDGE,
    realtime_only: false,
    beats: true,
    role: false,
};

/// The MAVLink endpoint: the graph as a quadrotor to a ground station.
pub const MAVLINK: Kind = Kind {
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

/// The Foxglove live view.
pub const FOXGLOVE: Kind = Kind {
    name: "foxglove",
    ports: |_: &Config| Ports {
        inputs: telemetry()
            .into_iter()
            .chain([Input::new(&LINK_STATUS, Arrival::Batch).optional()])
            .collect(),
        outputs: Vec::new(),
    },
    // The scene draws the planned mission and the vehicle's arms.
    reads: &[
        "config.foxglove",
        "config.mission",
        "config.scenario",
        "config.vehicle",
    ],
    source: source::BRIDGE,
    realtime_only: false,
    beats: true,
    role: false,
};

/// The HIL bridge in vehicle mode: the plant's stand-in, talking to a vehicle over `hil.listen`.
pub const HIL_BRIDGE: Kind = Kind {
    name: "hil-bridge",
    ports: |_: &Config| Ports {
        inputs: vec![
            Input::new(&ATTITUDE_SETPOINT, Arrival::Trigger).optional(),
            Input::new(&ACTUATOR, Arrival::Trigger).optional(),
        ],
        outputs: vec![Output::new(&STATE), Output::new(&LINK_STATUS)],
    },
    reads: &["config.scenario", "config.hil"],
    source: source::VEHICLE_LINK,
    realtime_only: true,
    beats: true,
    role: false,
};
