//! What every bridge beside skyloop's graph shares, whatever it speaks:
//! - [`Setup`]: what a bridge needs to join a running graph, and [`beside_the_graph`], the loop
//!   of a node that watches the flight without ever holding it back;
//! - [`command`]: the checks of what a ground station asks, over Zenoh or MAVLink alike;
//! - [`rate`]: the pacing of what goes out to a station;
//! - [`wire`]: the versioned postcard (or JSON) codec of everything that leaves shared memory.
//!
//! The bridges themselves are crates of their own beside this one, each depending on the
//! protocol it speaks: `skyloop-zenoh-bridge` (the gateway, the vehicle link over Zenoh),
//! `skyloop-mavlink-bridge` (the ground-station endpoint, the vehicle link to an autopilot),
//! `skyloop-foxglove-bridge` (the live view) and `skyloop-vehicle-link` (the link in the plant's
//! place, over either).

#![forbid(unsafe_code)]

pub mod command;
pub mod rate;
pub mod wire;

use skyloop_runtime::graph::{Arrival, Input};
use skyloop_types::topics::*;

/// What a bridge needs to join a running graph: the gateway, the MAVLink endpoint and Foxglove
/// beside it, the vehicle link in the plant's place.
#[derive(Debug, Clone)]
pub struct Setup {
    pub vehicle: String,
    /// The graph's iceoryx2 prefix.
    pub prefix: String,
    pub config: skyloop_types::Config,
    /// Where the bridge leaves its report (the run folder); none: not written.
    pub report_dir: Option<std::path::PathBuf>,
}

impl Setup {
    /// Writes `value` as `file` (JSON) into the report folder, if there is one.
    pub fn write_report(&self, file: &str, value: &impl serde::Serialize) -> anyhow::Result<()> {
        use anyhow::Context as _;
        let Some(dir) = &self.report_dir else {
            return Ok(());
        };
        let path = dir.join(file);
        std::fs::write(&path, serde_json::to_string_pretty(value)?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

/// Longest a node beside the graph sleeps without a new state, so that its stations (queries,
/// liveliness, MAVLink requests) are served within this even when the graph is idle.
pub const IDLE_WAIT: std::time::Duration = std::time::Duration::from_millis(2);

/// The loop of a node beside the graph (the Zenoh gateway, the MAVLink endpoint, Foxglove): woken by a
/// state or after [`IDLE_WAIT`], it hands `step` the states that came, oldest first (none when
/// idle), until shutdown or the flight's last state (END). It never holds the graph back: the
/// state queue overwrites its oldest sample.
pub fn beside_the_graph(
    state: &skyloop_runtime::Subscriber<skyloop_types::VehicleState>,
    mut step: impl FnMut(&[skyloop_types::VehicleState]) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use skyloop_runtime::{WaitOutcome, Waiter, shutdown_requested};
    let mut waiter = Waiter::new()?;
    let wake = waiter.attach(&[state])?;
    let mut states = Vec::new();
    loop {
        if wake.wait(IDLE_WAIT)? == WaitOutcome::Shutdown || shutdown_requested() {
            return Ok(());
        }
        states.clear();
        while let Some(s) = state.next()? {
            states.push(s);
        }
        step(&states)?;
        if states
            .iter()
            .any(|s| s.header.flags & skyloop_types::flags::END != 0)
        {
            tracing::info!("the run ended");
            return Ok(());
        }
    }
}

/// The wall clock, ns since the Unix epoch: commands' expiry is stated in wall time, the one
/// clock a station and the gateway share.
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// What the nodes that show the flight outside (the gateway, Foxglove) read of it: whatever of
/// it the graph publishes, none of it waited on, so that a slow station never holds back a tick.
pub fn telemetry_inputs() -> Vec<Input> {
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
