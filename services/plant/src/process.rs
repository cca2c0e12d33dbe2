//! The plant node's process entry: the time owner of the graph ([`shell::own_time`]).

use std::cell::RefCell;
use std::path::Path;

use anyhow::Context;
use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_runtime::launch::{Launch, Mode};
use skyloop_runtime::shell::{self, At, DEEP_QUEUE, Latest, Outlet, Process, Shell};
use skyloop_runtime::stats::LoopReturns;
use skyloop_runtime::{Publisher, Wakeable, monotonic_ns};
use skyloop_types::topics::{ACTUATOR, LOGGER_PROGRESS, MEASUREMENT, STATE, WIND};
use skyloop_types::{ActuatorCommand, Config, Measurement, VehicleState, Wind, source};

use crate::node::{PlantInput, PlantNode};

/// The real-time plant's view of the loop ([`LoopReturns`] as JSON), written to the run folder
/// when the run ends: how long each command took to reach the plant, and which never did.
pub const LOOP_FILE: &str = "plant-loop.json";
/// Ticks of a real-time run before [`LOOP_FILE`] counts: the nodes are still connecting.
pub const STARTUP_TICKS: u64 = 100;

/// The plant: the graph's time. It publishes the state of a tick, takes the tick's actuator
/// command and wind, and steps to the next; in lockstep it stays a few batches ahead of the
/// logger's progress.
pub const NODE: Kind = Kind {
    name: "plant",
    ports: |config: &Config| Ports {
        inputs: vec![
            Input::new(&ACTUATOR, Arrival::Trigger),
            Input::new(&WIND, Arrival::Polled).optional(),
            Input::new(&LOGGER_PROGRESS, Arrival::Polled).optional(),
        ],
        // The measurement first, as it is written.
        outputs: (config.sensors.on())
            .then(|| Output::new(&MEASUREMENT))
            .into_iter()
            .chain([Output::new(&STATE)])
            .collect(),
    },
    reads: &[
        "config.seed",
        "config.scenario",
        "config.vehicle",
        "config.failsafe",
        "config.sensors",
    ],
    source: source::PLANT,
    realtime_only: false,
    beats: true,
    role: true,
};

pub struct PlantPorts {
    state: Publisher<VehicleState>,
    /// `[sensors]` on.
    measurement: Option<Publisher<Measurement>>,
    actuator: Latest<ActuatorCommand>,
    wind: Latest<Wind>,
    with_wind: bool,
    /// Real time only: the loop's latencies, and the command last counted in them.
    returns: Option<(RefCell<LoopReturns>, std::cell::Cell<u64>)>,
    run_dir: std::path::PathBuf,
}

impl Process for PlantNode {
    const KIND: &'static str = NODE.name;
    type Ports = PlantPorts;

    fn source(&self) -> u32 {
        NODE.source
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<PlantPorts> {
        let steps = sh.launch().config.scenario.steps();
        let counted = (self.seq() + STARTUP_TICKS)..=steps.saturating_sub(1);
        Ok(PlantPorts {
            state: sh.publisher(&STATE)?,
            measurement: (sh.launch().config.sensors.on())
                .then(|| sh.publisher(&MEASUREMENT))
                .transpose()?,
            actuator: sh.latest(&ACTUATOR, 4)?,
            wind: sh.latest_ahead(&WIND, if sh.lockstep() { DEEP_QUEUE } else { 4 })?,
            with_wind: sh.published(&WIND),
            returns: (!sh.lockstep()).then(|| {
                (
                    RefCell::new(LoopReturns::expecting(counted)),
                    Default::default(),
                )
            }),
            run_dir: sh.run_dir().to_path_buf(),
        })
    }

    fn outlets(p: &PlantPorts) -> Vec<&dyn Outlet> {
        let mut outlets: Vec<&dyn Outlet> = vec![&p.state];
        outlets.extend(p.measurement.iter().map(|m| m as &dyn Outlet));
        outlets
    }

    fn waits_on(p: &PlantPorts) -> Vec<&dyn Wakeable> {
        vec![p.actuator.subscriber()]
    }

    fn late(p: &PlantPorts) -> Vec<&dyn Wakeable> {
        vec![p.wind.subscriber()]
    }

    fn read(p: &PlantPorts, _: &VehicleState, at: &At) -> anyhow::Result<PlantInput> {
        // In lockstep a graph without wind flies in still air; in real time the wind is
        // whatever arrived, if anything.
        let wind = if p.with_wind || !at.lockstep() {
            at.latest(&p.wind)?
        } else {
            None
        };
        let actuator = at.latest(&p.actuator)?;
        if let (Some((returns, counted)), Some(c)) = (&p.returns, &actuator)
            && counted.replace(c.header.t_pub_ns) != c.header.t_pub_ns
        {
            returns.borrow_mut().received(&c.header, monotonic_ns());
        }
        Ok(PlantInput { actuator, wind })
    }

    fn write(p: &PlantPorts, (state, measured): &Self::Output) -> anyhow::Result<()> {
        // The measurement first: a node woken by the state finds the tick's measurement there.
        if let (Some(publisher), Some(m)) = (&p.measurement, measured) {
            publisher.publish(*m)?;
        }
        let t_pub_ns = p.state.publish_stamped(*state)?;
        if let Some((returns, _)) = &p.returns {
            returns.borrow_mut().sent(state.header.seq, t_pub_ns);
        }
        Ok(())
    }

    fn finish(self, p: PlantPorts) -> anyhow::Result<()> {
        if let Some((returns, _)) = p.returns {
            let path = p.run_dir.join(LOOP_FILE);
            std::fs::write(&path, serde_json::to_string(&returns.into_inner())?)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(())
    }
}

/// `skyloop node plant`. `resume`: the state a restarted plant continues from (real time).
pub fn run(launch: &Launch, run_dir: &Path, resume: Option<VehicleState>) -> anyhow::Result<()> {
    let mut plant = match &resume {
        Some(_) if launch.mode == Mode::Lockstep => {
            anyhow::bail!("a lockstep plant cannot resume: the run stops when a node dies")
        }
        Some(last) => {
            tracing::warn!(
                tick = last.header.seq + 1,
                "resuming the flight from the last state published before the restart"
            );
            PlantNode::resume(&launch.config, last)?
        }
        None => PlantNode::new(&launch.config)?,
    };
    let first = plant.output();
    shell::own_time(launch, run_dir, plant, first)
}
