//! The resolved launch every node of a run reads: which nodes run, in which mode, with which
//! configuration and supervision. The launcher writes it to the run folder (`launch.toml`);
//! parsing a user's launch file, with its errors, is the `skyloop` command's business.

use std::path::Path;

use serde::{Deserialize, Serialize};
use skyloop_types::{Config, ControllerKind};

use crate::topology::NodeKind;

/// How time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant owns time and steps once it holds the command of the tick (simulation).
    Lockstep,
    /// The plant steps on the wall clock; consumers react to new samples (HIL).
    Realtime,
}

/// What the launcher does when a node exits or dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnExit {
    /// Stop the whole run with an error (the default in lockstep, where a lost tick is fatal).
    Stop,
    /// Restart the node with exponential backoff, up to `max_restarts` (the default in real time).
    Restart,
}

/// Whether the nodes spin before they block in a lockstep wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Spin {
    /// On with two CPUs or more ([`Waiting::spins`]); with one, the producer of the awaited
    /// sample always runs on the waiter's CPU, and there is no cross-CPU wake-up to save.
    #[default]
    Auto,
    On,
    Off,
}

/// How the nodes wait for their inputs in lockstep. In real time a node waits for the next
/// period's sample, which a spin would never see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Waiting {
    pub spin: Spin,
    /// How long a wait checks for its sample, yielding its CPU between checks, before it
    /// blocks, µs. Above the p90 of a hop here (30-40 µs at the median), so that most samples
    /// are seen while spinning.
    pub spin_us: u64,
}

impl Default for Waiting {
    fn default() -> Self {
        Self {
            spin: Spin::Auto,
            spin_us: 100,
        }
    }
}

impl Waiting {
    /// The spin of each wait on a machine with `cpus` CPUs (`None`: no spin).
    pub fn spins(&self, cpus: usize) -> Option<std::time::Duration> {
        let on = match self.spin {
            Spin::On => true,
            Spin::Off => false,
            Spin::Auto => cpus >= 2,
        };
        (on && self.spin_us > 0).then(|| std::time::Duration::from_micros(self.spin_us))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Supervision {
    /// Default: `stop` in lockstep, `restart` in real time.
    pub on_exit: Option<OnExit>,
    /// Restarts allowed per node before the run stops.
    pub max_restarts: u32,
    /// First restart delay, doubled after each restart, ms.
    pub backoff_ms: u64,
    /// How long a node may take to start (create its ports, see its readers), ms.
    pub startup_timeout_ms: u64,
    /// How long a lockstep node waits for one tick's input before it gives up, ms.
    pub tick_timeout_ms: u64,
    /// Real time: a node that sends no heartbeat for this long is reported stalled (nodes beat
    /// every 100 ms), ms.
    pub heartbeat_timeout_ms: u64,
}

impl Default for Supervision {
    fn default() -> Self {
        Self {
            on_exit: None,
            max_restarts: 3,
            backoff_ms: 200,
            startup_timeout_ms: 10_000,
            tick_timeout_ms: 5_000,
            heartbeat_timeout_ms: 500,
        }
    }
}

/// One node of the graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub kind: NodeKind,
    /// Update rate for the controllers, Hz (overrides scenario.position_rate_hz / attitude_rate_hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// For `external`: the executable (a path, or a name on PATH).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec: Option<String>,
    /// Extra arguments (for `external`, the whole command line after the executable).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub args: Vec<String>,
    /// For `external`: the topics it subscribes to. The publishers of these wait for it before
    /// their first sample, as for the built-in readers, so it sees every tick from tick 0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reads: Vec<String>,
}

impl NodeSpec {
    /// Topics the node reads: its kind's, or an external node's declared `reads`.
    pub fn subscribes(&self) -> Vec<&str> {
        match self.kind {
            NodeKind::External => self.reads.iter().map(String::as_str).collect(),
            kind => kind.subscribes(),
        }
    }
}

/// A resolved launch: everything a run needs, written to the run folder for the nodes to read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Launch {
    pub mode: Mode,
    pub vehicle: String,
    pub controller: ControllerKind,
    /// iceoryx2 prefix of the run (unique per run).
    pub prefix: String,
    pub supervision: Supervision,
    pub waiting: Waiting,
    pub nodes: Vec<NodeSpec>,
    pub config: Config,
}

impl Launch {
    pub fn kinds(&self) -> Vec<NodeKind> {
        self.nodes.iter().map(|n| n.kind).collect()
    }

    pub fn on_exit(&self) -> OnExit {
        self.supervision.on_exit.unwrap_or(match self.mode {
            Mode::Lockstep => OnExit::Stop,
            Mode::Realtime => OnExit::Restart,
        })
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a launch serializes")
    }

    /// The launch as a TOML table, to compare parts of two launches.
    pub fn to_value(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a launch serializes")
    }

    pub fn from_resolved(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spin_is_on_with_two_cpus_or_more_unless_forced() {
        let us100 = Some(std::time::Duration::from_micros(100));
        let auto = Waiting::default();
        assert_eq!(auto.spins(1), None, "one CPU: nothing to save");
        assert_eq!(auto.spins(2), us100);
        let on = Waiting {
            spin: Spin::On,
            ..Waiting::default()
        };
        assert_eq!(on.spins(1), us100);
        let off = Waiting {
            spin: Spin::Off,
            ..Waiting::default()
        };
        assert_eq!(off.spins(64), None);
        let zero = Waiting { spin_us: 0, ..on };
        assert_eq!(zero.spins(64), None, "a spin of 0 µs is no spin");
    }
}
