//! The controller nodes' process entries: their ports, and how a step reads and writes them.

use std::path::Path;

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, At, DEEP_QUEUE, Latest, Outlet, Process, Shell};
use skyloop_runtime::{Publisher, Wakeable};
use skyloop_types::topics::{
    ACTUATOR, ATTITUDE_SETPOINT, ATTITUDE_STATUS, CONTROLLER_STATUS, MEASUREMENT, REFERENCE, STATE,
};
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, Measurement, Reference,
    VehicleState, source,
};

use crate::node::{AttitudeInput, AttitudeNode, PositionInput, PositionNode, controller_nodes};

/// The plant's measurement, with the sensor stage on. It goes out just before the state, so a
/// step finds its tick's measurement there: polled, read late, never woken by it.
fn measurement(sh: &Shell) -> anyhow::Result<Option<Latest<Measurement>>> {
    (sh.launch().config.sensors.on())
        .then(|| sh.latest_ahead(&MEASUREMENT, 4))
        .transpose()
}

fn read_measurement(
    port: &Option<Latest<Measurement>>,
    at: &At,
) -> anyhow::Result<Option<Measurement>> {
    Ok(match port {
        Some(m) => at.latest(m)?,
        None => None,
    })
}

/// What both controllers reread on a reload.
const CONTROLLER_READS: [&str; 4] = [
    "controller",
    "config.scenario",
    "config.vehicle",
    "config.controllers",
];

/// The sensor stage's measurement, with it on, read at the tick (it goes out just before the
/// state).
fn measured(config: &Config) -> Option<Input> {
    (config.sensors.on()).then(|| Input::new(&MEASUREMENT, Arrival::Polled))
}

/// The position controller: the state of a tick (and its measurement) and the reference,
/// published ahead, to the attitude setpoint of the tick.
pub const POSITION: Kind = Kind {
    name: "position",
    ports: |config: &Config| Ports {
        inputs: [Input::new(&STATE, Arrival::Trigger)]
            .into_iter()
            .chain(measured(config))
            .chain([Input::new(&REFERENCE, Arrival::Polled)])
            .collect(),
        // Status first, as they are written.
        outputs: vec![
            Output::new(&CONTROLLER_STATUS),
            Output::new(&ATTITUDE_SETPOINT),
        ],
    },
    reads: &[
        CONTROLLER_READS[0],
        CONTROLLER_READS[1],
        CONTROLLER_READS[2],
        CONTROLLER_READS[3],
        "config.sensors",
    ],
    source: source::POSITION,
    realtime_only: false,
    beats: true,
    role: true,
};

/// The attitude controller: the setpoint of a tick (which says the tick's state is out too)
/// to the actuator command of the tick.
pub const ATTITUDE: Kind = Kind {
    name: "attitude",
    ports: |config: &Config| Ports {
        inputs: [Input::new(&STATE, Arrival::Polled)]
            .into_iter()
            .chain(measured(config))
            .chain([Input::new(&ATTITUDE_SETPOINT, Arrival::Trigger)])
            .collect(),
        outputs: vec![Output::new(&ATTITUDE_STATUS), Output::new(&ACTUATOR)],
    },
    reads: &[
        CONTROLLER_READS[0],
        CONTROLLER_READS[1],
        CONTROLLER_READS[2],
        CONTROLLER_READS[3],
        "config.failsafe",
        "config.sensors",
    ],
    source: source::ATTITUDE,
    realtime_only: false,
    beats: true,
    role: true,
};

pub struct PositionPorts {
    setpoint: Publisher<AttitudeSetpoint>,
    status: Publisher<ControllerStatus>,
    reference: Latest<Reference>,
    measurement: Option<Latest<Measurement>>,
}

impl Process for PositionNode {
    const KIND: &'static str = POSITION.name;
    type Ports = PositionPorts;

    fn source(&self) -> u32 {
        POSITION.source
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<PositionPorts> {
        Ok(PositionPorts {
            setpoint: sh.publisher(&ATTITUDE_SETPOINT)?,
            status: sh.publisher(&CONTROLLER_STATUS)?,
            reference: sh.latest_ahead(&REFERENCE, DEEP_QUEUE)?,
            measurement: measurement(sh)?,
        })
    }

    fn outlets(p: &PositionPorts) -> Vec<&dyn Outlet> {
        vec![&p.setpoint, &p.status]
    }

    fn late(p: &PositionPorts) -> Vec<&dyn Wakeable> {
        let mut late: Vec<&dyn Wakeable> = vec![p.reference.subscriber()];
        late.extend(
            p.measurement
                .iter()
                .map(|m| m.subscriber() as &dyn Wakeable),
        );
        late
    }

    fn read(p: &PositionPorts, state: &VehicleState, at: &At) -> anyhow::Result<PositionInput> {
        Ok(PositionInput {
            state: *state,
            measured: read_measurement(&p.measurement, at)?,
            reference: at.latest(&p.reference)?,
        })
    }

    fn write(p: &PositionPorts, (setpoint, status): &Self::Output) -> anyhow::Result<()> {
        // Status first: every sample of tick k is out before the plant can publish state(k+1),
        // which lets the logger read tick k without waiting for it.
        p.status.publish(*status)?;
        p.setpoint.publish(*setpoint)?;
        Ok(())
    }
}

pub struct AttitudePorts {
    actuator: Publisher<ActuatorCommand>,
    status: Publisher<ControllerStatus>,
    setpoint: Latest<AttitudeSetpoint>,
    measurement: Option<Latest<Measurement>>,
}

impl Process for AttitudeNode {
    const KIND: &'static str = ATTITUDE.name;
    type Ports = AttitudePorts;

    fn source(&self) -> u32 {
        ATTITUDE.source
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<AttitudePorts> {
        Ok(AttitudePorts {
            actuator: sh.publisher(&ACTUATOR)?,
            status: sh.publisher(&ATTITUDE_STATUS)?,
            setpoint: sh.latest(&ATTITUDE_SETPOINT, 4)?,
            measurement: measurement(sh)?,
        })
    }

    fn outlets(p: &AttitudePorts) -> Vec<&dyn Outlet> {
        vec![&p.actuator, &p.status]
    }

    fn waits_on(p: &AttitudePorts) -> Vec<&dyn Wakeable> {
        vec![p.setpoint.subscriber()]
    }

    fn trigger(p: &AttitudePorts) -> Option<&dyn Wakeable> {
        Some(p.setpoint.subscriber())
    }

    fn late(p: &AttitudePorts) -> Vec<&dyn Wakeable> {
        p.measurement
            .iter()
            .map(|m| m.subscriber() as &dyn Wakeable)
            .collect()
    }

    fn read(p: &AttitudePorts, state: &VehicleState, at: &At) -> anyhow::Result<AttitudeInput> {
        Ok(AttitudeInput {
            state: *state,
            measured: read_measurement(&p.measurement, at)?,
            setpoint: at.latest(&p.setpoint)?,
        })
    }

    fn write(p: &AttitudePorts, (actuator, status): &Self::Output) -> anyhow::Result<()> {
        p.status.publish(*status)?;
        p.actuator.publish(*actuator)?;
        Ok(())
    }
}

/// A position law of your own as the position node, in the built-in node's shell (its estimator,
/// rate, believed model and output checks): the process a launch file's `role = "position"`
/// node starts.
/// `law` makes the law from the run's configuration.
pub fn run_position_law(
    law: impl FnOnce(&Config) -> Box<dyn crate::PositionLaw>,
) -> anyhow::Result<()> {
    let (launch, run_dir) = skyloop_runtime::contract::started_run()?;
    skyloop_runtime::init_tracing(&skyloop_runtime::launch::node_name(POSITION.name));
    let node = PositionNode::new(&launch.config, law(&launch.config));
    shell::drive(&launch, &run_dir, node)
}

/// An attitude law of your own as the attitude node (with the failsafe around it), for a
/// launch file's `role = "attitude"` node.
pub fn run_attitude_law(
    law: impl FnOnce(&Config) -> Box<dyn crate::AttitudeLaw>,
) -> anyhow::Result<()> {
    let (launch, run_dir) = skyloop_runtime::contract::started_run()?;
    skyloop_runtime::init_tracing(&skyloop_runtime::launch::node_name(ATTITUDE.name));
    let node = AttitudeNode::new(&launch.config, law(&launch.config));
    shell::drive(&launch, &run_dir, node)
}

/// `skyloop node position`.
pub fn run_position(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    let law = crate::laws::named(&launch.controller)?;
    shell::drive(launch, run_dir, controller_nodes(&launch.config, law).0)
}

/// `skyloop node attitude`.
pub fn run_attitude(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    let law = crate::laws::named(&launch.controller)?;
    shell::drive(launch, run_dir, controller_nodes(&launch.config, law).1)
}
