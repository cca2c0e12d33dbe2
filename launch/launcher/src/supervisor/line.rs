//! The emulated serial line of a HIL run: opened before the nodes start, its account written to
//! the run folder at the end.

use anyhow::Context as _;
use skyloop_testbed::line::{Relay, RelayStats, serial_endpoint};
use skyloop_types::{LinkProtocol, PTY_ENDPOINT};

use super::Supervisor;
use crate::launchfile::Launch;
use crate::registry;

/// The emulated serial line's account of the run (`LineReport`), in the run folder.
pub const LINE_FILE: &str = "line.json";

/// What the emulated serial line carried and did to it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LineReport {
    /// CLOCK_MONOTONIC when the line opened, s: its fault windows count from there.
    pub opened_s: f64,
    pub baud: u32,
    pub bridge_end: String,
    pub vehicle_end: String,
    pub stats: RelayStats,
}

/// The emulated serial line of a HIL run and when it opened.
pub(super) struct Line {
    relay: Relay,
    opened_s: f64,
}

impl Supervisor {
    /// A HIL run over `"pty"` gets its serial line here: two pseudo-terminals and a relay between
    /// them, paced to `hil.baud` and injecting `hil.faults` from the run's seed; the bridge and
    /// the emulator are given its two ends.
    pub(super) fn open_line(launch: &mut Launch) -> anyhow::Result<Option<Line>> {
        let uses_link = registry::uses_link(launch);
        let hil = &mut launch.config.hil;
        if !uses_link || hil.listen != PTY_ENDPOINT {
            return Ok(None);
        }
        let relay = Relay::open(hil.baud, &hil.faults, launch.config.seed)
            .context("opening the emulated serial line (two pseudo-terminals)")?;
        let endpoint = |path: &std::path::Path| match hil.link {
            LinkProtocol::Zenoh => serial_endpoint(path, hil.baud),
            // rust-mavlink's name of a serial port.
            LinkProtocol::Mavlink => format!("serial:{}:{}", path.display(), hil.baud),
        };
        (hil.listen, hil.connect) = (
            endpoint(relay.bridge_path()),
            endpoint(relay.vehicle_path()),
        );
        tracing::info!(bridge = %hil.listen, vehicle = %hil.connect, "emulated serial line open");
        Ok(Some(Line {
            relay,
            opened_s: skyloop_runtime::monotonic_ns() as f64 * 1e-9,
        }))
    }

    pub(super) fn write_line_report(&self) -> anyhow::Result<()> {
        let Some(line) = &self.line else {
            return Ok(());
        };
        let hil = &self.launch.config.hil;
        let report = LineReport {
            opened_s: line.opened_s,
            baud: hil.baud,
            bridge_end: hil.listen.clone(),
            vehicle_end: hil.connect.clone(),
            stats: line.relay.stats(),
        };
        let path = self.run_dir.join(LINE_FILE);
        std::fs::write(&path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))
    }
}
