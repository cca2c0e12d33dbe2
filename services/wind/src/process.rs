//! The wind node's process entry.

use std::path::Path;

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, AHEAD, At, DEEP_QUEUE, Outlet, Process, Shell};
use skyloop_runtime::{Publisher, Wake};
use skyloop_types::topics::{STATE, WIND};
use skyloop_types::{Config, VehicleState, Wind, source};

use crate::node::WindNode;

/// The wind node: the wind of each tick, computed ahead of the state it is read at.
pub const NODE: Kind = Kind {
    name: "wind",
    ports: |_: &Config| Ports {
        inputs: vec![Input::new(&STATE, Arrival::Batch)],
        outputs: vec![Output::new(&WIND)],
    },
    reads: &[
        "config.seed",
        "config.scenario",
        "config.wind",
        "config.mission",
    ],
    source: source::WIND,
    realtime_only: false,
    beats: true,
    role: true,
};

impl Process for WindNode {
    const KIND: &'static str = NODE.name;
    const LEAD: u64 = AHEAD;
    const STATE_QUEUE: usize = DEEP_QUEUE;
    type Ports = Publisher<Wind>;

    fn source(&self) -> u32 {
        NODE.source
    }

    fn state_wake(_: &Self::Ports) -> Wake {
        Wake::Batch
    }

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
