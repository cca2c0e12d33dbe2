//! The built-in node kinds the `skyloop` binary runs (`skyloop node <kind>`): each declared by
//! the crate that implements it ([`Kind`]), registered here with its process entry. Adding a
//! kind is one line here and its own crate's declaration.

use std::path::Path;

use skyloop_runtime::graph::Kind;
use skyloop_runtime::launch::Launch;
use skyloop_types::VehicleState;

/// What a node's process entry is handed.
pub struct NodeRun<'a> {
    pub launch: &'a Launch,
    pub run_dir: &'a Path,
    /// The plant or emulator of a restarted real-time run: the state to continue from.
    pub resume: Option<VehicleState>,
    /// Vehicle emulator: keep every state sent.
    pub record: bool,
}

impl NodeRun<'_> {
    /// What a bridge needs to join the graph, its report going into the run folder.
    fn bridge(&self) -> skyloop_bridge::Setup {
        skyloop_bridge::Setup {
            vehicle: self.launch.vehicle.clone(),
            prefix: self.launch.prefix.clone(),
            config: self.launch.config.clone(),
            report_dir: Some(self.run_dir.to_path_buf()),
        }
    }
}

pub struct BuiltIn {
    pub kind: &'static Kind,
    pub run: fn(&NodeRun) -> anyhow::Result<()>,
    /// A restarted one continues the flight from the last state the launcher saw.
    pub resumes: bool,
}

pub static BUILT_IN: [BuiltIn; 11] = [
    BuiltIn {
        kind: &skyloop_plant::process::NODE,
        run: |r| skyloop_plant::process::run(r.launch, r.run_dir, r.resume),
        resumes: true,
    },
    BuiltIn {
        kind: &skyloop_wind::process::NODE,
        run: |r| skyloop_wind::process::run(r.launch, r.run_dir),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_mission::process::NODE,
        run: |r| skyloop_mission::process::run(r.launch, r.run_dir),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_control::process::POSITION,
        run: |r| skyloop_control::process::run_position(r.launch, r.run_dir),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_control::process::ATTITUDE,
        run: |r| skyloop_control::process::run_attitude(r.launch, r.run_dir),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_logger::process::NODE,
        run: |r| skyloop_logger::process::run(r.launch, r.run_dir),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_zenoh_bridge::gateway::NODE,
        run: |r| skyloop_zenoh_bridge::gateway::run(&r.bridge()),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_mavlink_bridge::NODE,
        run: |r| skyloop_mavlink_bridge::endpoint::run(&r.bridge()),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_foxglove_bridge::NODE,
        run: |r| skyloop_foxglove_bridge::run(&r.bridge()),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_vehicle_link::NODE,
        run: |r| crate::link::run(&r.bridge()),
        resumes: false,
    },
    BuiltIn {
        kind: &skyloop_testbed::VEHICLE_EMULATOR,
        run: |r| {
            let config = &r.launch.config;
            crate::link::check(&config.hil, &config.scenario)?;
            skyloop_testbed::run(r.launch, r.run_dir, r.resume, r.record)
        },
        resumes: true,
    },
];

/// Whether the graph has a vehicle link (the bridge, or the vehicle on its far end).
pub fn uses_link(launch: &Launch) -> bool {
    launch.has_kind(skyloop_vehicle_link::NODE.name)
        || launch.has_kind(skyloop_testbed::VEHICLE_EMULATOR.name)
}

/// The built-in kind named `name`.
pub fn find(name: &str) -> Option<&'static BuiltIn> {
    BUILT_IN.iter().find(|b| b.kind.name == name)
}

/// Every kind's name, for errors.
pub fn names() -> String {
    (BUILT_IN.iter())
        .map(|b| b.kind.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The names of the kinds whose place a node of the user's own may take.
pub fn roles() -> String {
    (BUILT_IN.iter())
        .filter(|b| b.kind.role)
        .map(|b| b.kind.name)
        .collect::<Vec<_>>()
        .join(", ")
}
