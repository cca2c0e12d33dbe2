//! skyloop's bridges to the outside:
//! - [`gateway`]: remote ground stations over Zenoh (telemetry out, checked commands in), and
//!   the station client the tools use; docs/zenoh.md is its wire contract;
//! - [`vehicle`]: the link to a vehicle that stands in for the plant, over Zenoh or MAVLink to
//!   an autopilot; docs/hil.md is its wire contract.
//!
//! The test equipment of HIL runs (the vehicle emulator, the emulated serial line) is
//! `skyloop-testbed`'s: what flies a real vehicle does not link it.
//!
//! [`command`] checks what a ground station asks (over Zenoh or MAVLink) and [`rate`] paces
//! what goes out to it; [`wire`] and [`zenoh_config`] serve the gateway and the link; [`mavlink`] is the MAVLink endpoint for ground
//! stations (docs/mavlink.md) and the frames a MAVLink vehicle link builds on; [`foxglove`]
//! is the live view for Foxglove (docs/foxglove.md).

#![forbid(unsafe_code)]

pub mod command;
pub mod foxglove;
pub mod gateway;
pub mod mavlink;
pub mod nodes;
pub mod rate;
pub mod vehicle;
pub mod wire;
pub mod zenoh_config;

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
    fn write_report(&self, file: &str, value: &impl serde::Serialize) -> anyhow::Result<()> {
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
const IDLE_WAIT: std::time::Duration = std::time::Duration::from_millis(2);

/// The loop of a node beside the graph (the Zenoh gateway, the MAVLink endpoint, Foxglove): woken by a
/// state or after [`IDLE_WAIT`], it hands `step` the states that came, oldest first (none when
/// idle), until shutdown or the flight's last state (END). It never holds the graph back: the
/// state queue overwrites its oldest sample.
fn beside_the_graph(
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
