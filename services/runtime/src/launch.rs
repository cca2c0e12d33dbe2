//! The resolved launch every node of a run reads: which nodes run, in which mode, with which
//! configuration and supervision. The launcher writes it to the run folder (`launch.toml`);
//! parsing a user's launch file, with its errors, is the `skyloop` command's business.

use std::path::Path;

use serde::{Deserialize, Serialize};
use skyloop_types::Config;

use crate::graph::{Declared, Input, Output};

/// What the launcher hands every node it starts, so that it can join the run: its name in the
/// graph, the vehicle, the run's iceoryx2 prefix and the resolved launch (whose folder is the
/// run folder).
pub const ENV_NODE: &str = "SKYLOOP_NODE";
pub const ENV_VEHICLE: &str = "SKYLOOP_VEHICLE";
pub const ENV_PREFIX: &str = "SKYLOOP_PREFIX";
pub const ENV_LAUNCH: &str = "SKYLOOP_LAUNCH";

/// This process's node name in the graph: what the launcher set ([`ENV_NODE`]), or its kind's
/// name when started by hand.
pub fn node_name(kind: &str) -> String {
    std::env::var(ENV_NODE).unwrap_or_else(|_| kind.to_string())
}

/// Where a node that fails leaves its error for the launcher to quote.
pub fn failure_file(run_dir: &Path, id: &str) -> std::path::PathBuf {
    run_dir.join(format!("failed-{id}.txt"))
}

/// Leaves `error` where the launcher reads it when the node's process ends in failure.
pub fn report_failure(run_dir: &Path, id: &str, error: &anyhow::Error) {
    let _ = std::fs::write(failure_file(run_dir, id), format!("{error:#}"));
}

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

/// One node of the graph: a built-in `kind`, or an executable of the user's own (`exec`) that
/// may take a built-in's `role`; the launcher resolves its ports ([`crate::graph`]) into the
/// run's `launch.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    /// Its name in the graph (and its iceoryx2 node's): unique; by default its kind or role.
    #[serde(default)]
    pub id: String,
    /// A built-in kind (`plant`, `position`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// For `exec`: the built-in whose place it takes, with that kind's inputs and outputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub role: Option<String>,
    /// Update rate for the controllers, Hz (overrides scenario.position_rate_hz / attitude_rate_hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    /// A node of the user's own: the executable (a path, or a name on PATH).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exec: Option<String>,
    /// Extra arguments (for `exec`, the whole command line after the executable).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub args: Vec<String>,
    /// The topics it reads (beyond its role's), each with how it wakes the node. In lockstep
    /// the publishers of these wait for it before their first sample, as for the built-in
    /// readers, so that it sees every tick from tick 0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<Input>,
    /// The topics it writes (beyond its role's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<Output>,
    /// The `source` of its samples and heartbeats (resolved: its kind's or role's).
    #[serde(default)]
    pub source: u32,
}

impl NodeSpec {
    /// A built-in node of `kind`, ports unresolved.
    pub fn built_in(kind: &str) -> Self {
        Self {
            id: kind.to_string(),
            kind: Some(kind.to_string()),
            role: None,
            rate_hz: None,
            exec: None,
            args: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            source: 0,
        }
    }

    /// Its kind, or the role it takes.
    pub fn kind_or_role(&self) -> Option<&str> {
        self.kind.as_deref().or(self.role.as_deref())
    }

    /// Whether its ticks are the flight's: it publishes the state.
    pub fn owns_time(&self) -> bool {
        self.outputs
            .iter()
            .any(|o| o.topic == skyloop_types::topics::STATE.name())
    }

    pub fn reads(&self, topic: &str) -> bool {
        self.inputs.iter().any(|i| i.topic == topic)
    }
}

impl Declared for NodeSpec {
    fn id(&self) -> &str {
        &self.id
    }
    fn inputs(&self) -> &[Input] {
        &self.inputs
    }
    fn outputs(&self) -> &[Output] {
        &self.outputs
    }
}

/// A resolved launch: everything a run needs, written to the run folder for the nodes to read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Launch {
    pub mode: Mode,
    pub vehicle: String,
    /// The controller's name (the control crate's laws), checked when the launch is settled.
    pub controller: String,
    /// iceoryx2 prefix of the run (unique per run).
    pub prefix: String,
    pub supervision: Supervision,
    pub waiting: Waiting,
    pub nodes: Vec<NodeSpec>,
    pub config: Config,
}

impl Launch {
    /// Whether the graph has a built-in node of `kind`.
    pub fn has_kind(&self, kind: &str) -> bool {
        self.nodes.iter().any(|n| n.kind.as_deref() == Some(kind))
    }

    /// The node named `id`.
    pub fn node(&self, id: &str) -> Option<&NodeSpec> {
        self.nodes.iter().find(|n| n.id == id)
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
