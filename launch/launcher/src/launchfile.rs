//! Launch files: which nodes run, in which mode, with which configuration and supervision.
//! Errors name the file, the line and the field.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use skyloop_control::laws;
use skyloop_runtime::graph;
use skyloop_types::{Config, Validate, source};
use toml::Spanned;

use super::registry;
pub use skyloop_runtime::launch::{Launch, Mode, NodeSpec, OnExit, Supervision, Waiting};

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
    /// The launch as its nodes read it, once its configuration is final (also after changes
    /// from the command line): every node's ports resolved from its kind, role and
    /// declarations, the graph checked ([`graph::check`]), and a vehicle link's configuration
    /// against the scenario and the line.
    fn settle(self) -> anyhow::Result<Self>;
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
            None => &skyloop_control::iibsmc::LAW,
            Some(c) => laws::named(c.get_ref())
                .map_err(|e| field_err(c.span().start, "controller".into(), e.to_string()))?,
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
        for (i, spanned) in raw.nodes.iter().enumerate() {
            let at = spanned.span().start;
            let err = |field: &str, message: String| {
                field_err(at, format!("nodes[{i}].{field}"), message)
            };
            let mut node = spanned.get_ref().clone();
            match (&node.kind, &node.exec) {
                (Some(kind), None) => {
                    let Some(b) = registry::find(kind) else {
                        return Err(err(
                            "kind",
                            format!(
                                "no built-in kind {kind:?}: one of {} (a node of your own has `exec` instead)",
                                registry::names()
                            ),
                        ));
                    };
                    if b.kind.realtime_only && mode != Mode::Realtime {
                        return Err(err(
                            "kind",
                            format!(
                                "a {kind} node runs on the wall clock: set mode = \"realtime\""
                            ),
                        ));
                    }
                    for (field, set) in [
                        ("role", node.role.is_some()),
                        ("inputs", !node.inputs.is_empty()),
                        ("outputs", !node.outputs.is_empty()),
                    ] {
                        if set {
                            return Err(err(
                                field,
                                format!(
                                    "a built-in {kind} node declares its own ports and takes no role; only a node with `exec` takes `{field}`"
                                ),
                            ));
                        }
                    }
                }
                (None, Some(exec)) => {
                    if find_executable(exec, base_dir).is_none() {
                        return Err(err("exec", format!("executable {exec:?} not found")));
                    }
                    if let Some(role) = &node.role
                        && registry::find(role).is_none_or(|b| !b.kind.role)
                    {
                        return Err(err(
                            "role",
                            format!("no role {role:?}: one of {}", registry::roles()),
                        ));
                    }
                    let topics = (node.inputs.iter().map(|i| &i.topic))
                        .chain(node.outputs.iter().map(|o| &o.topic));
                    for topic in topics {
                        skyloop_runtime::names::validate_topic(topic)
                            .map_err(|e| err("inputs", e.to_string()))?;
                    }
                    if node.role.is_none() && node.id.is_empty() {
                        return Err(err(
                            "id",
                            "a node of your own with no `role` needs an `id`, its name in the graph".into(),
                        ));
                    }
                }
                (Some(_), Some(_)) => {
                    return Err(err(
                        "exec",
                        "a node is a built-in `kind` or an `exec` of your own, not both".into(),
                    ));
                }
                (None, None) => {
                    return Err(err(
                        "kind",
                        format!(
                            "a node needs a built-in `kind` (one of {}) or an `exec`",
                            registry::names()
                        ),
                    ));
                }
            }
            if node.id.is_empty() {
                node.id = node.kind_or_role().unwrap_or_default().to_string();
            }
            if let Err(e) = skyloop_runtime::names::validate_node(&node.id) {
                return Err(err("id", e.to_string()));
            }
            if nodes.iter().any(|n: &NodeSpec| n.id == node.id) {
                return Err(err(
                    "id",
                    format!(
                        "a second node named {:?}: give each node its own `id`",
                        node.id
                    ),
                ));
            }
            if let Some(rate) = node.rate_hz {
                if !(rate.is_finite() && rate > 0.0) {
                    return Err(err(
                        "rate_hz",
                        format!("{rate} is out of range: it must be finite and > 0"),
                    ));
                }
                match node.kind_or_role() {
                    Some("position") => config.scenario.position_rate_hz = rate,
                    Some("attitude") => config.scenario.attitude_rate_hz = rate,
                    k => {
                        return Err(err(
                            "rate_hz",
                            format!(
                                "a {} node runs at the physics rate; only position and attitude take a rate",
                                k.unwrap_or("own")
                            ),
                        ));
                    }
                }
            }
            nodes.push(node);
        }
        config
            .validate("config")
            .map_err(|e| parse_err(format!("[config] {e}")))?;
        let launch = Launch {
            mode,
            vehicle: raw.vehicle.unwrap_or_else(|| "uav1".into()),
            controller: controller.name.to_string(),
            prefix: String::new(),
            supervision: raw.supervision,
            waiting: raw.waiting,
            nodes,
            config,
        };
        launch.settle().map_err(|e| parse_err(e.to_string()))
    }

    fn settle(mut self) -> anyhow::Result<Self> {
        for node in &mut self.nodes {
            let b = node.kind_or_role().and_then(registry::find);
            let ports = b.map(|b| (b.kind.ports)(&self.config)).unwrap_or_default();
            // Its own declarations after the role's, once each (a launch settles again after
            // changes from the command line).
            let own_inputs = node
                .inputs
                .iter()
                .filter(|i| !ports.inputs.iter().any(|p| p.topic == i.topic));
            let own_outputs = node
                .outputs
                .iter()
                .filter(|o| !ports.outputs.iter().any(|p| p.topic == o.topic));
            node.inputs = ports.inputs.iter().chain(own_inputs).cloned().collect();
            node.outputs = ports.outputs.iter().chain(own_outputs).cloned().collect();
            node.source = b.map_or(source::EXTERNAL, |b| b.kind.source);
        }
        graph::check(&self.nodes).map_err(|e| anyhow::anyhow!("the graph cannot fly: {e}"))?;
        if registry::uses_link(&self) {
            crate::link::check(&self.config.hil, &self.config.scenario)
                .map_err(|e| anyhow::anyhow!("[config] {e}"))?;
        }
        Ok(self)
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

    /// The closed loop: the plant, the mission, both controllers.
    const NODES: &str = "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"mission\"\n[[nodes]]\nkind = \"position\"\n[[nodes]]\nkind = \"attitude\"\n";

    #[test]
    fn default_launch_is_the_six_node_lockstep_graph() {
        let l = Launch::load(None).unwrap();
        assert_eq!(l.mode, Mode::Lockstep);
        let ids: Vec<&str> = l.nodes.iter().map(|n| n.id.as_str()).collect();
        assert_eq!(
            ids,
            ["plant", "wind", "mission", "position", "attitude", "logger"]
        );
        assert_eq!(l.config, Config::default());
        // Resolved: each node's ports are its kind's.
        let position = l.node("position").unwrap();
        assert_eq!(position.source, source::POSITION);
        assert!(position.reads("reference") && !position.owns_time());
        assert!(l.node("plant").unwrap().owns_time());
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

    fn graph_error(text: &str) -> String {
        match parse(text).unwrap_err() {
            LaunchError::Parse { message, .. } => message,
            e => panic!("expected a graph error, got {e}"),
        }
    }

    #[test]
    fn unknown_kind_names_file_and_line() {
        let e = parse("[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"rocket\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.toml:3: `nodes[1].kind`") && e.contains("rocket"),
            "{e}"
        );
    }

    #[test]
    fn ports_are_declared_by_nodes_of_your_own_only() {
        let (line, field, msg) = field_error(&format!(
            "{NODES}[[nodes]]\nkind = \"logger\"\ninputs = [\"state\"]\n"
        ));
        assert_eq!((line, field.as_str()), (9, "nodes[4].inputs"));
        assert!(msg.contains("only a node with `exec`"), "{msg}");
        let msg = graph_error(&format!(
            "{NODES}[[nodes]]\nid = \"mine\"\nexec = \"sh\"\ninputs = [\"state\", \"sate\"]\n"
        ));
        assert!(
            msg.contains("node mine reads \"sate\", which no node publishes"),
            "{msg}"
        );
        let ok = parse(&format!(
            "{NODES}[[nodes]]\nid = \"mine\"\nexec = \"sh\"\ninputs = [\"state\"]\n"
        ))
        .unwrap();
        assert_eq!(
            ok.nodes[4].inputs,
            [graph::Input::new("state", graph::Arrival::Trigger)]
        );
        assert_eq!(ok.nodes[4].source, source::EXTERNAL);
        // The state then has four readers: the mission, both controllers and the node of your own.
        assert_eq!(graph::readers(&ok.nodes, "state"), 4);
        let (_, field, msg) = field_error(&format!("{NODES}[[nodes]]\nexec = \"sh\"\n"));
        assert_eq!(field, "nodes[4].id");
        assert!(msg.contains("needs an `id`"), "{msg}");
    }

    #[test]
    fn a_node_of_your_own_takes_a_roles_ports_and_its_place() {
        let text = "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"mission\"\n[[nodes]]\nrole = \"position\"\nexec = \"sh\"\noutputs = [{ topic = \"gust\", type = \"Wind\" }]\n[[nodes]]\nkind = \"attitude\"\n";
        let l = parse(text).unwrap();
        let mine = l.node("position").unwrap();
        assert_eq!(mine.kind, None);
        assert_eq!(mine.source, source::POSITION);
        let position = (registry::find("position").unwrap().kind.ports)(&l.config);
        assert_eq!(mine.inputs, position.inputs);
        assert_eq!(mine.outputs[..2], position.outputs[..]);
        assert_eq!(mine.outputs[2].topic, "gust");
        // Settling again (after command-line changes) declares nothing twice.
        assert_eq!(l.clone().settle().unwrap(), l);
        let (_, field, msg) = field_error(
            "[[nodes]]\nkind = \"plant\"\n[[nodes]]\nrole = \"logger\"\nexec = \"sh\"\n",
        );
        assert_eq!(field, "nodes[1].role");
        assert!(
            msg.contains("no role \"logger\"") && msg.contains("position"),
            "{msg}"
        );
    }

    #[test]
    fn a_graph_that_cannot_fly_is_refused_naming_nodes_and_topics() {
        let msg = graph_error("[[nodes]]\nkind = \"plant\"\n[[nodes]]\nkind = \"position\"\n");
        assert!(
            msg.contains("node plant reads \"actuator\", which no node publishes"),
            "{msg}"
        );
        let msg = graph_error("[[nodes]]\nkind = \"position\"\n[[nodes]]\nkind = \"attitude\"\n");
        assert!(msg.contains("no node owns time"), "{msg}");
        let msg = graph_error(&format!(
            "{NODES}[[nodes]]\nid = \"second\"\nexec = \"sh\"\noutputs = [\"actuator\"]\n"
        ));
        assert!(
            msg.contains("\"actuator\" has two publishers, attitude and second"),
            "{msg}"
        );
        let msg = graph_error(&format!(
            "{NODES}[[nodes]]\nid = \"mine\"\nexec = \"sh\"\ninputs = [{{ topic = \"state\", type = \"Wind\" }}]\n"
        ));
        assert!(
            msg.contains("carries skyloop::VehicleState@v1, but node mine declares Wind"),
            "{msg}"
        );
    }

    #[test]
    fn two_plants_are_refused_at_the_second() {
        let (line, field, msg) = field_error(&format!("{NODES}[[nodes]]\nkind = \"plant\"\n"));
        assert_eq!((line, field.as_str()), (9, "nodes[4].id"));
        assert!(msg.contains("a second node named \"plant\""), "{msg}");
    }

    #[test]
    fn missing_executable_is_refused() {
        let (line, field, msg) = field_error(&format!(
            "{NODES}[[nodes]]\nid = \"mine\"\nexec = \"/no/such/tool\"\n"
        ));
        assert_eq!((line, field.as_str()), (9, "nodes[4].exec"));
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
        let l = parse(&format!(
            "controller = \"pid\"\n[config.scenario]\nduration_s = 5.0\n{NODES}rate_hz = 500\n"
        ))
        .unwrap();
        assert_eq!(l.controller, "pid");
        assert_eq!(l.config.scenario.duration_s, 5.0);
        assert_eq!(l.config.scenario.attitude_rate_hz, 500.0);
        let back: Launch = toml::from_str(&l.to_toml()).unwrap();
        assert_eq!(back, l);
    }

    /// A reload restarts a node when a part it reads changed: a misspelt part would never change.
    #[test]
    fn every_part_a_node_reads_is_in_a_launch() {
        let launch = Launch::load(None).unwrap().to_value();
        let kinds = registry::BUILT_IN
            .iter()
            .map(|b| (b.kind.name, b.kind.reads));
        for (kind, reads) in kinds.chain([("external", graph::EXTERNAL_READS)]) {
            for key in reads {
                assert!(
                    value_at(&launch, key).is_some(),
                    "{kind} reads {key}, which a launch does not have"
                );
            }
        }
    }

    /// Every launch file the repository ships (launch/*.toml) parses and settles, its
    /// `config_file` found from where it lies.
    #[test]
    fn every_launch_file_of_the_repository_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut files: Vec<_> = (std::fs::read_dir(&dir).unwrap().flatten())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("Cargo.toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 8, "{files:?}");
        for path in files {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.file_name().unwrap().to_string_lossy();
            if let Err(e) = Launch::parse(&text, &name, &dir) {
                panic!("{}: {e}", path.display());
            }
        }
    }

    #[test]
    fn the_hil_launch_file_parses_and_the_bridge_needs_real_time() {
        let hil =
            Launch::parse(include_str!("../../hil.toml"), "hil.toml", Path::new(".")).unwrap();
        assert_eq!(hil.mode, Mode::Realtime);
        assert!(hil.has_kind("hil-bridge") && !hil.has_kind("plant"));
        let (line, field, msg) = field_error("[[nodes]]\nkind = \"hil-bridge\"\n");
        assert_eq!((line, field.as_str()), (1, "nodes[0].kind"));
        assert!(msg.contains("realtime"), "{msg}");
        let msg = graph_error(
            "mode = \"realtime\"\n[[nodes]]\nkind = \"hil-bridge\"\n[[nodes]]\nkind = \"plant\"\n",
        );
        assert!(
            msg.contains("\"state\" has two publishers, hil-bridge and plant"),
            "{msg}"
        );
    }

    #[test]
    fn bad_config_value_names_the_field() {
        let e = parse(&format!("[config.vehicle]\nmass_kg = -1.0\n{NODES}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("vehicle.mass_kg") && e.contains("> 0"), "{e}");
    }
}
