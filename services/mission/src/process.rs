//! The mission node's process entry.

use std::path::Path;

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, AHEAD, At, DEEP_QUEUE, Outlet, Process, Shell};
use skyloop_runtime::{Publisher, Subscriber, Wake};
use skyloop_types::topics::{COMMAND, REFERENCE, STATE};
use skyloop_types::{Config, GuidanceCommand, Reference, VehicleState, source};

use crate::node::MissionNode;

pub struct MissionPorts {
    reference: Publisher<Reference>,
    commands: Subscriber<GuidanceCommand>,
}

/// The mission node: the reference of each tick, computed ahead, and the checked commands of
/// the ground stations, if the graph has any.
pub const NODE: Kind = Kind {
    name: "mission",
    ports: |_: &Config| Ports {
        inputs: vec![
            Input::new(&STATE, Arrival::Batch),
            Input::new(&COMMAND, Arrival::Batch).optional(),
        ],
        outputs: vec![Output::new(&REFERENCE)],
    },
    reads: &["config.scenario", "config.mission", "config.commands"],
    source: source::MISSION,
    realtime_only: false,
    beats: true,
    role: true,
};

impl Process for MissionNode {
    const KIND: &'static str = NODE.name;
    const LEAD: u64 = AHEAD;
    const STATE_QUEUE: usize = DEEP_QUEUE;
    type Ports = MissionPorts;

    fn source(&self) -> u32 {
        NODE.source
    }

    fn state_wake(_: &Self::Ports) -> Wake {
        Wake::Batch
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<MissionPorts> {
        Ok(MissionPorts {
            reference: sh.publisher(&REFERENCE)?,
            commands: sh.subscriber(&COMMAND, DEEP_QUEUE)?,
        })
    }

    fn outlets(p: &MissionPorts) -> Vec<&dyn Outlet> {
        vec![&p.reference]
    }

    fn read(p: &MissionPorts, _: &VehicleState, at: &At) -> anyhow::Result<Vec<GuidanceCommand>> {
        at.queued(&p.commands)
    }

    fn write(p: &MissionPorts, reference: &Reference) -> anyhow::Result<()> {
        p.reference.publish(*reference)?;
        Ok(())
    }
}

/// `skyloop node mission`.
pub fn run(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    shell::drive(launch, run_dir, MissionNode::new(&launch.config))
}
