//! The graph of a run, from its nodes' declarations: what each node reads, how each input wakes
//! it, and what it writes. Built-in kinds declare theirs in their own crate ([`Kind`]); a node of
//! the user's own takes a built-in's role, declares its own ports, or both. Everything the
//! runtime once kept in tables (subscriber counts and start barriers, who owns time, what the
//! logger records, reload keys) is read from here, and a graph that cannot fly is refused
//! before anything starts ([`check`]).

use serde::{Deserialize, Serialize};
use skyloop_types::Config;

use crate::sample;

/// How an input's samples reach its node in lockstep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arrival {
    /// The sample of the tick starts the node's step: it waits for exactly that tick.
    #[default]
    Trigger,
    /// Already there when the tick's state is (published ahead, or just before the state):
    /// read at the tick without a wake-up of its own; waited for only when unexpectedly late.
    Polled,
    /// Recorded: every sample since the last step, drained a batch at a time.
    Batch,
}

/// One input of a node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "InputDecl")]
pub struct Input {
    pub topic: String,
    pub wake: Arrival,
    /// Read when the graph publishes it; a graph without its publisher still flies.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub optional: bool,
    /// The sample type (for a topic of the user's own; a built-in topic has its own).
    #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
    pub sample: Option<String>,
}

/// What a launch file may write for an input: its topic alone (woken by it), or the table.
#[derive(Deserialize)]
#[serde(untagged)]
enum InputDecl {
    Topic(String),
    Table(InputTable),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputTable {
    topic: String,
    #[serde(default)]
    wake: Arrival,
    #[serde(default)]
    optional: bool,
    #[serde(rename = "type", default)]
    sample: Option<String>,
}

impl From<InputDecl> for Input {
    fn from(d: InputDecl) -> Self {
        match d {
            InputDecl::Topic(topic) => Input::new(&topic, Arrival::Trigger),
            InputDecl::Table(t) => Input {
                topic: t.topic,
                wake: t.wake,
                optional: t.optional,
                sample: t.sample,
            },
        }
    }
}

impl Input {
    pub fn new(topic: &str, wake: Arrival) -> Self {
        Self {
            topic: topic.to_string(),
            wake,
            optional: false,
            sample: None,
        }
    }

    pub fn optional(self) -> Self {
        Self {
            optional: true,
            ..self
        }
    }
}

/// One output of a node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "OutputDecl")]
pub struct Output {
    pub topic: String,
    /// The sample type (required for a topic of the user's own).
    #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
    pub sample: Option<String>,
    /// One of several publishers of the topic (the ground stations' commands); a topic may have
    /// two publishers only if each says so.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub shared: bool,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OutputDecl {
    Topic(String),
    Table(OutputTable),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputTable {
    topic: String,
    #[serde(rename = "type", default)]
    sample: Option<String>,
    #[serde(default)]
    shared: bool,
}

impl From<OutputDecl> for Output {
    fn from(d: OutputDecl) -> Self {
        match d {
            OutputDecl::Topic(topic) => Output::new(&topic),
            OutputDecl::Table(t) => Output {
                topic: t.topic,
                sample: t.sample,
                shared: t.shared,
            },
        }
    }
}

impl Output {
    pub fn new(topic: &str) -> Self {
        Self {
            topic: topic.to_string(),
            sample: None,
            shared: false,
        }
    }

    pub fn shared(self) -> Self {
        Self {
            shared: true,
            ..self
        }
    }
}

/// A node's declared ports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ports {
    pub inputs: Vec<Input>,
    pub outputs: Vec<Output>,
}

/// A built-in node kind, declared by the crate that implements it and registered with the
/// `skyloop` binary.
#[derive(Debug)]
pub struct Kind {
    pub name: &'static str,
    /// Its ports in a run of `config` (the measurement exists only with the sensors on).
    pub ports: fn(&Config) -> Ports,
    /// The parts of a launch (dotted TOML keys) its behaviour depends on: a reload that changes
    /// one of them restarts it. `supervision` is the launcher's.
    pub reads: &'static [&'static str],
    /// The `source` of its samples and heartbeats (and of an outside node in its role).
    pub source: u32,
    /// It runs on the wall clock only (a link to a vehicle).
    pub realtime_only: bool,
    /// It joins the graph's shared memory and sends heartbeats (not the vehicle emulator,
    /// which is on the far end of a link).
    pub beats: bool,
    /// A node of the user's own may take its place (`role = "<name>"`).
    pub role: bool,
}

/// The parts of a launch an outside node is restarted for on a reload: all of it, as it may
/// read any of it.
pub const EXTERNAL_READS: &[&str] = &["controller", "config"];

/// What a graph that cannot fly is refused with: each names the nodes and topics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    #[error("two nodes are named {0:?}: give each node its own `id`")]
    DuplicateId(String),
    #[error(
        "topic {topic:?} has two publishers, {first} and {second}: a topic has one (or declare each output `shared`)"
    )]
    TwoPublishers {
        topic: String,
        first: String,
        second: String,
    },
    #[error(
        "node {node} reads {topic:?}, which no node publishes (declare the input `optional = true` if it may be absent)"
    )]
    Unpublished { node: String, topic: String },
    #[error(
        "no node owns time: a graph needs one node that publishes \"state\" (a plant, a hil-bridge, or a node in the plant role)"
    )]
    NoTimeOwner,
    #[error("topic {topic:?} carries {expected}, but node {node} declares {declared}")]
    TypeMismatch {
        topic: String,
        node: String,
        expected: String,
        declared: String,
    },
    #[error("node {node} publishes {topic:?}, a topic of its own: its output needs a `type` (one of {types})", types = sample::types().join(", "))]
    Untyped { node: String, topic: String },
    #[error("node {node}: {message}")]
    Port { node: String, message: String },
}

/// The declared node the checks see: its name and its ports.
pub trait Declared {
    fn id(&self) -> &str;
    fn inputs(&self) -> &[Input];
    fn outputs(&self) -> &[Output];
}

/// The publishers of `topic` among `nodes`.
pub fn publishers<'a, N: Declared>(nodes: &'a [N], topic: &str) -> Vec<&'a N> {
    nodes
        .iter()
        .filter(|n| n.outputs().iter().any(|o| o.topic == topic))
        .collect()
}

/// Whether any of `nodes` publishes `topic`.
pub fn published<N: Declared>(nodes: &[N], topic: &str) -> bool {
    !publishers(nodes, topic).is_empty()
}

/// How many of `nodes` read `topic`.
pub fn readers<N: Declared>(nodes: &[N], topic: &str) -> usize {
    nodes
        .iter()
        .filter(|n| n.inputs().iter().any(|i| i.topic == topic))
        .count()
}

/// The full type name (`skyloop::Wind@v1`) a declared type stands for: the short name (`Wind`)
/// or the full one.
fn resolve_type(declared: &str) -> Option<&'static str> {
    sample::types()
        .into_iter()
        .find(|t| *t == declared || sample::short(t) == declared)
}

/// The type each topic of the graph carries: a built-in topic's own, or what its publisher
/// declares.
pub fn topic_type<N: Declared>(nodes: &[N], topic: &str) -> Option<&'static str> {
    sample::of_topic(topic).or_else(|| {
        publishers(nodes, topic)
            .iter()
            .flat_map(|n| n.outputs())
            .find(|o| o.topic == topic)
            .and_then(|o| o.sample.as_deref())
            .and_then(resolve_type)
    })
}

/// Refuses a graph that cannot fly: duplicate ids, a topic with two publishers, an input no
/// one publishes, no node that owns time, a sample type that does not match.
pub fn check<N: Declared>(nodes: &[N]) -> Result<(), GraphError> {
    for (i, n) in nodes.iter().enumerate() {
        if nodes[..i].iter().any(|m| m.id() == n.id()) {
            return Err(GraphError::DuplicateId(n.id().to_string()));
        }
    }
    for n in nodes {
        for o in n.outputs() {
            let others: Vec<&N> = publishers(nodes, &o.topic);
            let shared = |m: &N| m.outputs().iter().any(|p| p.topic == o.topic && p.shared);
            if let [first, second, ..] = others[..]
                && !(shared(first) && shared(second))
            {
                return Err(GraphError::TwoPublishers {
                    topic: o.topic.clone(),
                    first: first.id().to_string(),
                    second: second.id().to_string(),
                });
            }
            check_type(n, &o.topic, o.sample.as_deref(), sample::of_topic(&o.topic))?;
            if sample::of_topic(&o.topic).is_none() && o.sample.is_none() {
                return Err(GraphError::Untyped {
                    node: n.id().to_string(),
                    topic: o.topic.clone(),
                });
            }
        }
    }
    for n in nodes {
        for i in n.inputs() {
            if !published(nodes, &i.topic) {
                if i.optional {
                    continue;
                }
                // A graph where nothing waits for a state (the vehicle's side of a link, alone
                // on its host) needs no time owner.
                if i.topic == skyloop_types::topics::STATE.name() {
                    return Err(GraphError::NoTimeOwner);
                }
                return Err(GraphError::Unpublished {
                    node: n.id().to_string(),
                    topic: i.topic.clone(),
                });
            }
            check_type(
                n,
                &i.topic,
                i.sample.as_deref(),
                topic_type(nodes, &i.topic),
            )?;
        }
    }
    Ok(())
}

fn check_type<N: Declared>(
    node: &N,
    topic: &str,
    declared: Option<&str>,
    expected: Option<&'static str>,
) -> Result<(), GraphError> {
    let Some(declared) = declared else {
        return Ok(());
    };
    let mismatch = |expected: &str| GraphError::TypeMismatch {
        topic: topic.to_string(),
        node: node.id().to_string(),
        expected: expected.to_string(),
        declared: declared.to_string(),
    };
    match (resolve_type(declared), expected) {
        (None, _) => Err(GraphError::Port {
            node: node.id().to_string(),
            message: format!(
                "{topic:?}: no sample type {declared:?} (one of {})",
                sample::types().join(", ")
            ),
        }),
        (Some(t), Some(e)) if t != e => Err(mismatch(e)),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct N(&'static str, Vec<Input>, Vec<Output>);

    impl Declared for N {
        fn id(&self) -> &str {
            self.0
        }
        fn inputs(&self) -> &[Input] {
            &self.1
        }
        fn outputs(&self) -> &[Output] {
            &self.2
        }
    }

    fn input(t: &str) -> Input {
        Input::new(t, Arrival::Trigger)
    }

    fn plant() -> N {
        N("plant", vec![input("actuator")], vec![Output::new("state")])
    }

    fn attitude() -> N {
        N(
            "attitude",
            vec![input("state")],
            vec![Output::new("actuator")],
        )
    }

    #[test]
    fn a_closed_loop_flies() {
        assert_eq!(check(&[plant(), attitude()]), Ok(()));
        assert_eq!(readers(&[plant(), attitude()], "state"), 1);
    }

    #[test]
    fn what_cannot_fly_is_named() {
        assert_eq!(
            check(&[plant()]),
            Err(GraphError::Unpublished {
                node: "plant".into(),
                topic: "actuator".into()
            })
        );
        assert_eq!(check(&[attitude()]), Err(GraphError::NoTimeOwner));
        let second = N("mine", vec![], vec![Output::new("actuator")]);
        assert_eq!(
            check(&[plant(), attitude(), second]),
            Err(GraphError::TwoPublishers {
                topic: "actuator".into(),
                first: "attitude".into(),
                second: "mine".into()
            })
        );
        let twin = N("plant", vec![], vec![]);
        assert_eq!(
            check(&[plant(), attitude(), twin]),
            Err(GraphError::DuplicateId("plant".into()))
        );
    }

    #[test]
    fn optional_inputs_and_shared_outputs_fly() {
        let mut p = plant();
        p.1.push(input("wind").optional());
        let a = N("a", vec![], vec![Output::new("command").shared()]);
        let b = N("b", vec![], vec![Output::new("command").shared()]);
        assert_eq!(check(&[p, attitude(), a, b]), Ok(()));
    }

    #[test]
    fn sample_types_must_match() {
        let mut a = attitude();
        a.1[0].sample = Some("Wind".into());
        assert!(matches!(
            check(&[plant(), a]),
            Err(GraphError::TypeMismatch { expected, .. }) if expected == "skyloop::VehicleState@v1"
        ));
        let own = N("own", vec![], vec![Output::new("gust")]);
        assert!(matches!(
            check(&[plant(), attitude(), own]),
            Err(GraphError::Untyped { .. })
        ));
        let own = N(
            "own",
            vec![],
            vec![Output {
                sample: Some("Wind".into()),
                ..Output::new("gust")
            }],
        );
        let mut reader = input("gust");
        reader.sample = Some("skyloop::Reference@v1".into());
        let r = N("r", vec![reader], vec![]);
        assert!(matches!(
            check(&[plant(), attitude(), own, r]),
            Err(GraphError::TypeMismatch { expected, node, .. }) if expected == "skyloop::Wind@v1" && node == "r"
        ));
    }

    #[test]
    fn a_launch_file_may_name_an_input_by_its_topic() {
        #[derive(Deserialize)]
        struct P {
            inputs: Vec<Input>,
            outputs: Vec<Output>,
        }
        let p: P = toml::from_str(
            "inputs = [\"state\", { topic = \"reference\", wake = \"polled\", optional = true }]\noutputs = [\"attitude_setpoint\"]",
        )
        .unwrap();
        assert_eq!(p.inputs[0], input("state"));
        assert_eq!(
            p.inputs[1],
            Input::new("reference", Arrival::Polled).optional()
        );
        assert_eq!(p.outputs, [Output::new("attitude_setpoint")]);
    }
}
