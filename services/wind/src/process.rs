//! The wind node's process entry.

use std::path::Path;

use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, AHEAD, At, DEEP_QUEUE, Outlet, Process, Shell};
use skyloop_runtime::topology::NodeKind;
use skyloop_runtime::{Publisher, Wake};
use skyloop_types::topics::WIND;
use skyloop_types::{VehicleState, Wind, source};

use crate::node::WindNode;

impl Process for WindNode {
    const KIND: NodeKind = NodeKind::Wind;
    const SOURCE: u32 = source::WIND;
    const LEAD: u64 = AHEAD;
    const STATE_WAKE: Wake = Wake::Batch;
    const STATE_QUEUE: usize = DEEP_QUEUE;
    type Ports = Publisher<Wind>;

    fn open(&self, sh: &Shell) -> anyhow::Result<Publisher<Wind>> {
        sh.publisher(&WIND)
    }

    fn outlets(p: &Publisher<Wind>) -> Vec<&dyn Outlet> {
        vec![p]
    }

    fn read(_: &Publisher<Wind>, _: &VehicleState, _: &At) -> anyhow::Result<()> {
        Ok(())
    }

    fn write(p: &Publisher<Wind>, wind: &Wind) -> anyhow::Result<()> {
        p.publish(*wind)?;
        Ok(())
    }
}

/// `skyloop node wind`.
pub fn run(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    shell::drive(launch, run_dir, WindNode::new(&launch.config))
}
