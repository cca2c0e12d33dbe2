//! Launch files: which nodes run, in which mode, with which configuration and supervision.
//! Errors name the file, the line and the field.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use skyloop_types::{Config, ControllerKind, Validate, topics};
use toml::Spanned;

pub use skyloop_runtime::launch::{Launch, Mode, NodeSpec, OnExit, Supervision, Waiting};
use skyloop_runtime::topology::NodeKind;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLaunch {
    mode: Option<Mode>,
    vehicle: Option<String>,
    controller: Option<Spanned<String>>,
    /// A configuration file (relative to the launch file) under the inline `[config]` tables.
    config_file: Option<Spanned<String>>,
    config: Option<toml::Table>,
    #[serde(default)]
    supervision: Supervision,
    #[serde(default)]
    waiting: Waiting,
    #[serde(default)]
    nodes: Vec<Spanned<NodeSpec>>,
}

/// Why a launch file was refused.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}:{line}: `{field}`: {message}")]
    Field {
        file: String,
        line: usize,
        field: String,
        message: String,
    },
}

/// The default launch file: the paper's scenario in lockstep with all six nodes.
pub const DEFAULT_LAUNCH: &str = include_str!("../../sim.toml");

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Merges `over` into `base`, table by table.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The value at a dotted `key` of a TOML table (`config.failsafe`).
pub fn value_at<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut value = table.get(parts.next()?)?;
    for part in parts {
        value = value.get(part)?;
    }
    Some(value)
}

fn find_executable(exec: &str, base_dir: &Path) -> Option<PathBuf> {
    let candidate = Path::new(exec);
    if exec.contains('/') {
        let p = if candidate.is_absolute() {
            candidate.to_path_buf()
        } else {
            base_dir.join(candidate)
        };
        return p.is_file().then_some(p);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(exec))
            .find(|p| p.is_file())
    })
}

/// Reading a user's launch file into the resolved [`Launch`] its nodes read.
pub trait LaunchFile: Sized {
    /// Parses and checks a launch file. `origin` names it in errors; `base_dir` resolves
    /// relative paths in it.
    fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Self, LaunchError>;
    /// Reads a launch file, or the embedded default when `path` is None.
    fn load(path: Option<&Path>) -> Result<Self, LaunchError>;
    /// A graph with a vehicle link: its configuration against the scenario and the line (also
    /// after command-line changes to the configuration).
    fn check_link(&self) -> Result<(), skyloop_types::ConfigError>;
}

impl LaunchFile for Launch {
    /// Parses and checks a launch file. `origin` names it in errors; `base_dir` resolves
    /// relative paths in it.
    fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Self, LaunchError> {
        let parse_err = |message: String| LaunchError::Parse {
            file: origin.to_string(),
            message,
        };
        let field_err = |offset: usize, field: String, message: String| LaunchError::Field {
            file: origin.to_string(),
            line: line_of(text, offset),
            field,
            message,
        };
        let raw: RawLaunch = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;

        let mode = raw.mode.unwrap_or(Mode::Lockstep);
        let controller = match &raw.controller {
            None => ControllerKind::Iibsmc,
            Some(c) => c
                .get_ref()
                .parse()
                .map_err(|e: skyloop_types::ConfigError| {
                    field_err(c.span().start, "controller".into(), e.to_string())
                })?,
        };

        let mut table = match &raw.config_file {
            None => toml::Table::new(),
            Some(f) => {
                let path = base_dir.join(f.get_ref());
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    field_err(
                        f.span().start,
                        "config_file".into(),
                        format!("cannot read {}: {e}", path.display()),
                    )
                })?;
                toml::from_str(&text).map_err(|e| {
                    field_err(
                        f.span().start,
                        "config_file".into(),
                        format!("{}: {e}", path.display()),
                    )
                })?
            }
        };
        merge(&mut table, raw.config.unwrap_or_default());
        let mut config: Config = table
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(format!("[config]: {e}")))?;

        if raw.nodes.is_empty() {
            return Err(parse_err(
                "no [[nodes]]: a graph needs at least a plant (or a hil-bridge in its place)"
                    .into(),
            ));
        }
        let mut nodes = Vec::new();
        let mut plants = 0;
        for (i, spanned) in raw.nodes.iter().enumerate() {
            let at = spanned.span().start;
            let node = spanned.get_ref().clone();
            if let Some(rate) = node.rate_hz {
                if !(rate.is_finite() && rate > 0.0) {
                    return Err(field_err(
                        at,
                        format!("nodes[{i}].rate_hz"),
                        format!("{rate} is out of range: it must be finite and > 0"),
                    ));
                }
                match node.kind {
                    NodeKind::Position => config.scenario.position_rate_hz = rate,
                    NodeKind::Attitude => config.scenario.attitude_rate_hz = rate,
                    k => {
                        return Err(field_err(
                            at,
                            format!("nodes[{i}].rate_hz"),
                            format!(
                                "a {k} node runs at the physics rate; only position and attitude take a rate"
                            ),
                        ));
                    }
                }
            }
            if matches!(node.kind, NodeKind::HilBridge | NodeKind::VehicleEmulator)
                && mode != Mode::Realtime
            {
                return Err(field_err(
                    at,
                    format!("nodes[{i}].kind"),
                    format!(
                        "a {} node runs on the wall clock: set mode = \"realtime\"",
                        node.kind
                    ),
                ));
            }
            match node.kind {
                k if k.owns_time() => {
                    plants += 1;
                    if plants > 1 {
                        return Err(field_err(
                            at,
                            format!("nodes[{i}].kind"),
                            format!(
                                "a second plant or hil-bridge for vehicle {:?}: one vehicle has one source of state",
                                raw.vehicle.as_deref().unwrap_or("uav1")
                            ),
                        ));
                    }
                }
                NodeKind::External => {
                    let exec = node.exec.as_deref().ok_or_else(|| {
                        field_err(
                            at,
                            format!("nodes[{i}].exec"),
                            "an external node needs `exec`".into(),
                        )
                    })?;
                    if find_executable(exec, base_dir).is_none() {
                        return Err(field_err(
                            at,
                            format!("nodes[{i}].exec"),
                            format!("executable {exec:?} not found"),
                        ));
                    }
                    if let Some(t) = node
                        .reads
                        .iter()
                        .find(|t| !topics::SHARED_MEMORY.contains(&t.as_str()))
                    {
                        return Err(field_err(
                            at,
                            format!("nodes[{i}].reads"),
                            format!(
                                "no topic {t:?}: expected one of {}",
                                topics::SHARED_MEMORY.join(", ")
                            ),
                        ));
                    }
                }
                _ if !node.reads.is_empty() => {
                    return Err(field_err(
                        at,
                        format!("nodes[{i}].reads"),
                        format!(
                            "only external nodes declare `reads`; a {} node's are built in",
                            node.kind
                        ),
                    ));
                }
                _ if node.exec.is_some() => {
                    return Err(field_err(
                        at,
                        format!("nodes[{i}].exec"),
                        format!(
                            "only external nodes take `exec`; a {} node is built in",
                            node.kind
                        ),
                    ));
                }
                _ => {}
            }
            nodes.push(node);
        }
        config
            .validate("config")
            .map_err(|e| parse_err(format!("[config] {e}")))?;
        let launch = Launch {
            mode,
            vehicle: raw.vehicle.unwrap_or_else(|| "uav1".into()),
            controller,
            prefix: String::new(),
            supervision: raw.supervision,
            waiting: raw.waiting,
            nodes,
            config,
        };
        launch
            .check_link()
            .map_err(|e| parse_err(format!("[config] {e}")))?;
        Ok(launch)
    }

    /// A graph with a vehicle link: its configuration against the scenario and the line (also
    /// after command-line changes to the configuration).
    fn check_link(&self) -> Result<(), skyloop_types::ConfigError> {
        if self
            .nodes
            .iter()
            .any(|n| matches!(n.kind, NodeKind::HilBridge | NodeKind::VehicleEmulator))
        {
            skyloop_hil_bridge::vehicle::link::check(&self.config.hil, &self.config.scenario)?;
        }
        Ok(())
    }

    /// Reads a launch file, or the embedded default when `path` is None.
    fn load(path: Option<&Path>) -> Result<Self, LaunchError> {
        match path {
            None => Self::parse(DEFAULT_LAUNCH, "launch/sim.toml (embedded)", Path::new(".")),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| LaunchError::Parse {
                    file: p.display().to_string(),
                    message: format!("cannot read: {e}"),
                })?;
                Self::parse(
                    &text,
                    &p.display().to_string(),
                    p.parent().unwrap_or(Path::new(".")),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Launch, LaunchError> {
        Launch::parse(text, "t.toml", Path::new("."))
    }

    const NODES: &str = "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"position\"\n";

    #[test]
    fn default_launch_is_the_six_node_lockstep_graph() {
        let l = Launch::load(None).unwrap();
        assert_eq!(l.mode, Mode::Lockstep);
        assert_eq!(l.kinds(), NodeKind::BUILT_IN.to_vec());
        assert_eq!(l.config, Config::default());
    }

    fn field_error(text: &str) -> (usize, String, String) {
        match parse(text).unwrap_err() {
            LaunchError::Field {
                line,
                field,
                message,
                ..
            } => (line, field, message),
            e => panic!("expected a field error, got {e}"),
        }
    }

    #[test]
    fn unknown_kind_names_file_and_line() {
        let e = parse("[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"rocket\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml:") && e.contains("line 4") && e.contains("rocket"),
            "{e}"
        );
    }

    #[test]
    fn reads_are_an_external_nodes_and_name_known_topics() {
        let (line, field, msg) = field_error(&format!(
            "{NODES}[[nodes]]\nkind = \"logger\"\nreads = [\"state\"]\n"
        ));
        assert_eq!((line, field.as_str()), (5, "nodes[2].reads"));
        assert!(msg.contains("only external nodes"), "{msg}");
        let (_, field, msg) = field_error(&format!(
            "{NODES}[[nodes]]\nkind = \"external\"\nexec = \"sh\"\nreads = [\"state\", \"sate\"]\n"
        ));
        assert_eq!(field, "nodes[2].reads");
        assert!(
            msg.contains("\"sate\"") && msg.contains("attitude_setpoint"),
            "{msg}"
        );
        let ok = parse(&format!(
            "{NODES}[[nodes]]\nkind = \"external\"\nexec = \"sh\"\nreads = [\"state\"]\n"
        ))
        .unwrap();
        assert_eq!(ok.nodes[2].subscribes(), ["state"]);
        // The state then has two readers in this graph: position and the external node.
        assert_eq!(skyloop_runtime::topology::readers(&ok.nodes, "state"), 2);
        // ... of which the plant waits for position by name, for the external node by count.
        assert_eq!(
            skyloop_runtime::topology::built_in_readers(&ok.nodes, "state"),
            ["position"]
        );
    }

    #[test]
    fn two_plants_are_refused_at_the_second() {
        let (line, field, msg) = field_error(&format!("{NODES}[[nodes]]\nkind = \"plant\"\n"));
        assert_eq!((line, field.as_str()), (5, "nodes[2].kind"));
        assert!(msg.contains("second plant"), "{msg}");
    }

    #[test]
    fn missing_executable_is_refused() {
        let (line, field, msg) = field_error(&format!(
            "{NODES}[[nodes]]\nkind = \"external\"\nexec = \"/no/such/tool\"\n"
        ));
        assert_eq!((line, field.as_str()), (5, "nodes[2].exec"));
        assert!(msg.contains("not found"), "{msg}");
    }

    #[test]
    fn zero_rate_is_refused() {
        let (line, field, msg) = field_error(
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"position\"\nrate_hz = 0\n",
        );
        assert_eq!((line, field.as_str()), (3, "nodes[1].rate_hz"));
        assert!(msg.contains("> 0"), "{msg}");
    }

    #[test]
    fn inline_config_and_rates_apply() {
        let l = parse("controller = \"pid\"\n[config.scenario]\nduration_s = 5.0\n[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"attitude\"\nrate_hz = 500\n").unwrap();
        assert_eq!(l.controller, ControllerKind::Pid);
        assert_eq!(l.config.scenario.duration_s, 5.0);
        assert_eq!(l.config.scenario.attitude_rate_hz, 500.0);
        let back: Launch = toml::from_str(&l.to_toml()).unwrap();
        assert_eq!(back, l);
    }

    /// A reload restarts a node when a part it reads changed: a misspelt part would never change.
    #[test]
    fn every_part_a_node_reads_is_in_a_launch() {
        let launch = Launch::load(None).unwrap().to_value();
        for kind in NodeKind::BUILT_IN.into_iter().chain([NodeKind::External]) {
            for key in kind.reads() {
                assert!(
                    value_at(&launch, key).is_some(),
                    "{kind} reads {key}, which a launch does not have"
                );
            }
        }
    }

    #[test]
    fn the_hil_launch_file_parses_and_the_bridge_needs_real_time() {
        let hil =
            Launch::parse(include_str!("../../hil.toml"), "hil.toml", Path::new(".")).unwrap();
        assert_eq!(hil.mode, Mode::Realtime);
        assert!(
            hil.kinds().contains(&NodeKind::HilBridge) && !hil.kinds().contains(&NodeKind::Plant)
        );
        let (line, field, msg) = field_error("[[nodes]]\nkind = \"hil-bridge\"\n");
        assert_eq!((line, field.as_str()), (1, "nodes[0].kind"));
        assert!(msg.contains("realtime"), "{msg}");
        let (_, field, msg) = field_error(
            "mode = \"realtime\"\n[[nodes]]\nkind = \"hil-bridge\"\n[[nodes]]\nkind = \"plant\"\n",
        );
        assert_eq!(field, "nodes[1].kind");
        assert!(msg.contains("one source of state"), "{msg}");
    }

    #[test]
    fn bad_config_value_names_the_field() {
        let e = parse(&format!("[config.vehicle]\nmass_kg = -1.0\n{NODES}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("vehicle.mass_kg") && e.contains("> 0"), "{e}");
    }
}
