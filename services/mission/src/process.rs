//! The mission node's process entry.

use std::path::Path;

use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, AHEAD, At, DEEP_QUEUE, Outlet, Process, Shell};
use skyloop_runtime::topology::NodeKind;
use skyloop_runtime::{Publisher, Subscriber, Wake};
use skyloop_types::topics::{COMMAND, REFERENCE};
use skyloop_types::{GuidanceCommand, Reference, VehicleState, source};

use crate::node::MissionNode;

pub struct MissionPorts {
    reference: Publisher<Reference>,
    commands: Subscriber<GuidanceCommand>,
}

impl Process for MissionNode {
    const KIND: NodeKind = NodeKind::Mission;
    const SOURCE: u32 = source::MISSION;
    const LEAD: u64 = AHEAD;
    const STATE_WAKE: Wake = Wake::Batch;
    const STATE_QUEUE: usize = DEEP_QUEUE;
    type Ports = MissionPorts;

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
