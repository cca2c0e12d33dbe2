//! The node contract as a library: a node whose ports its declaration gives (a role's, or its
//! own), run by the same shell loops as every built-in node ([`crate::shell`]) and stepping a
//! function of the caller's per tick. The Python package and the C library bind to this; they
//! re-implement none of the protocol (waits, batch events, the start barrier, headers and
//! flags, END, heartbeats).
//!
//! A step is handed the tick's inputs in the order the node declares them and returns its
//! outputs in theirs. In lockstep a node that reacts is handed the state of tick k with every
//! input of tick k and answers with the outputs of tick k; a node that owns time (it publishes
//! the state) is handed the inputs of tick k and answers with the outputs of tick k + 1.

use std::path::Path;

use anyhow::{Context, anyhow, bail};
use skyloop_types::topics::{LOGGER_PROGRESS, STATE, Topic};
use skyloop_types::{VehicleState, flags};

use crate::graph::{Arrival, topic_type};
use crate::launch::{Launch, NodeSpec, node_name};
use crate::node::{Clock, Node};
use crate::sample::Sample;
use crate::shell::{self, At, DEEP_QUEUE, Latest, Outlet, Process, Shell, Ticked};
use crate::{Message, Publisher, Subscriber, Wakeable};

/// What a step is handed of one input.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// The input's sample at the tick (lockstep), or the newest so far (real time); `None`
    /// before the first, or when the graph does not publish an optional input.
    One(Option<Sample>),
    /// A recorded input: every sample since the last step, oldest first.
    Batch(Vec<Sample>),
}

/// One tick as a step sees it.
pub struct Tick<'a> {
    pub clock: Clock,
    /// The inputs, in the order the node declares them.
    pub inputs: &'a [Received],
}

/// A step's answer: one entry per declared output, in their order. An output it leaves `None`
/// goes out as an invalid sample (its flags without VALID), so that its readers' tick completes.
pub type Answer = Vec<Option<Sample>>;

/// A node of the user's own: its declaration and its step.
pub struct Contract<F> {
    spec: NodeSpec,
    /// The sample type of each output, resolved from the graph.
    outputs: Vec<&'static str>,
    step: F,
}

impl<F> Contract<F>
where
    F: FnMut(&Tick) -> anyhow::Result<Answer>,
{
    /// The node named by the launcher ([`node_name`]) in `launch`.
    pub fn new(launch: &Launch, step: F) -> anyhow::Result<Self> {
        let id = node_name("external");
        let spec = launch
            .node(&id)
            .with_context(|| format!("the launch has no node {id:?}"))?
            .clone();
        let outputs = (spec.outputs.iter())
            .map(|o| {
                topic_type(&launch.nodes, &o.topic)
                    .with_context(|| format!("output {:?} has no sample type", o.topic))
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Self {
            spec,
            outputs,
            step,
        })
    }

    /// Runs the node until the flight ends: as the time owner if it publishes the state, from
    /// `first` (its outputs of the first tick), else as a node that reacts to the state.
    pub fn run(self, launch: &Launch, run_dir: &Path, first: Option<Answer>) -> anyhow::Result<()> {
        if !self.spec.owns_time() {
            return shell::drive(launch, run_dir, self);
        }
        let first = first.context("a node that owns time needs its first state")?;
        let first = self.emitted(first, 0, launch.config.scenario.dt_s)?;
        shell::own_time(launch, run_dir, self, first)
    }

    /// The step's answer as it goes out: stamped with the tick, its source and flags, and
    /// checked against the declared outputs.
    fn emitted(&self, answer: Answer, tick: u64, dt_s: f64) -> anyhow::Result<Emitted> {
        if answer.len() != self.outputs.len() {
            bail!(
                "node {} answered {} outputs; it declares {} ({})",
                self.spec.id,
                answer.len(),
                self.outputs.len(),
                self.output_names()
            );
        }
        let header = Clock::tick(tick, dt_s).header(self.spec.source);
        let mut samples = Vec::with_capacity(answer.len());
        let mut state = None;
        for ((sample, ty), out) in answer
            .into_iter()
            .zip(&self.outputs)
            .zip(&self.spec.outputs)
        {
            let (mut s, answered) = match sample {
                Some(s) if s.type_name() != *ty => bail!(
                    "node {}, tick {tick}: {:?} carries {ty}, not {}",
                    self.spec.id,
                    out.topic,
                    s.type_name()
                ),
                Some(s) => (s, true),
                None => (Sample::default_of(ty).expect("a resolved type"), false),
            };
            // The node's own flags, VALID when it set none; none at all when it did not answer.
            let given = s.header().flags;
            *s.header_mut() = header;
            s.header_mut().flags = match (answered, given) {
                (false, _) => 0,
                (true, 0) => flags::VALID,
                (true, f) => f,
            };
            if !s.finite() {
                s.header_mut().flags |= flags::NON_FINITE;
                tracing::error!(
                    node = %self.spec.id,
                    tick,
                    topic = %out.topic,
                    "the node's output is not finite (NaN or infinity); flagged NON_FINITE"
                );
            }
            if let Sample::VehicleState(v) = s {
                state = Some(v);
            }
            samples.push(s);
        }
        Ok(Emitted {
            samples,
            state: state.unwrap_or_default(),
            error: None,
        })
    }

    fn output_names(&self) -> String {
        (self.spec.outputs.iter())
            .map(|o| o.topic.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A step's output on its way out; `error` fails the run when it is written.
pub struct Emitted {
    samples: Vec<Sample>,
    /// The time owner's state (its END flag is set here).
    state: VehicleState,
    error: Option<String>,
}

impl Ticked for Emitted {
    fn state(&self) -> &VehicleState {
        &self.state
    }
    fn state_mut(&mut self) -> &mut VehicleState {
        &mut self.state
    }
}

impl<F> Node for Contract<F>
where
    F: FnMut(&Tick) -> anyhow::Result<Answer>,
{
    type Input = Vec<Received>;
    type Output = Emitted;

    fn step(&mut self, clock: &Clock, inputs: &Vec<Received>) -> Emitted {
        let tick = clock.tick + u64::from(self.spec.owns_time());
        let answer = (self.step)(&Tick {
            clock: *clock,
            inputs,
        })
        .with_context(|| format!("node {}, tick {}", self.spec.id, clock.tick));
        match answer.and_then(|a| self.emitted(a, tick, clock.dt_s)) {
            Ok(e) => e,
            Err(e) => Emitted {
                samples: Vec::new(),
                state: VehicleState::default(),
                error: Some(format!("{e:#}")),
            },
        }
    }
}

/// One input port, whatever its type.
trait AnyInput {
    fn read(&self, at: &At) -> anyhow::Result<Received>;
    fn wakeable(&self) -> &dyn Wakeable;
}

impl<T: Message + Into<Sample>> AnyInput for Latest<T> {
    fn read(&self, at: &At) -> anyhow::Result<Received> {
        Ok(Received::One(at.latest(self)?.map(Into::into)))
    }
    fn wakeable(&self) -> &dyn Wakeable {
        self.subscriber()
    }
}

/// A recorded input.
struct Recorded<T: Message>(Subscriber<T>);

impl<T: Message + Into<Sample>> AnyInput for Recorded<T> {
    fn read(&self, at: &At) -> anyhow::Result<Received> {
        Ok(Received::Batch(
            at.queued(&self.0)?.into_iter().map(Into::into).collect(),
        ))
    }
    fn wakeable(&self) -> &dyn Wakeable {
        &self.0
    }
}

/// One output port, whatever its type.
trait AnyOutput: Outlet {
    fn publish(&self, s: &Sample) -> anyhow::Result<()>;
    fn outlet(&self) -> &dyn Outlet;
}

impl<T: Message + TryFrom<Sample>> AnyOutput for Publisher<T> {
    fn publish(&self, s: &Sample) -> anyhow::Result<()> {
        let x = T::try_from(*s).map_err(|_| anyhow!("{} carries another type", self.topic()))?;
        Publisher::publish(self, x)?;
        Ok(())
    }
    fn outlet(&self) -> &dyn Outlet {
        self
    }
}

/// How a declared input is read.
enum Port {
    /// The state the tick begins with (the shell's own subscriber).
    State,
    /// An optional input the graph does not publish, or one the shell reads itself (the time
    /// owner's logger progress): handed as `None`.
    Absent,
    Open {
        port: Box<dyn AnyInput>,
        wake: Arrival,
    },
}

pub struct ContractPorts {
    inputs: Vec<Port>,
    outputs: Vec<Box<dyn AnyOutput>>,
}

/// The port of a topic of type `ty`, chosen by name: one arm per sample type.
macro_rules! open_port {
    ($($t:ident),*) => {
        fn input(sh: &Shell, topic: &str, ty: &str, wake: Arrival) -> anyhow::Result<Box<dyn AnyInput>> {
            $(if ty == crate::type_name::<skyloop_types::$t>() {
                let topic = Topic::<skyloop_types::$t>::named(topic);
                return Ok(match wake {
                    Arrival::Trigger => Box::new(sh.latest(&topic, 4)?),
                    Arrival::Polled => Box::new(sh.latest_ahead(&topic, DEEP_QUEUE)?),
                    Arrival::Batch => Box::new(Recorded(sh.recorded(&topic, DEEP_QUEUE)?)),
                });
            })*
            bail!("{topic:?}: no sample type {ty}")
        }

        fn output(sh: &Shell, topic: &str, ty: &str) -> anyhow::Result<Box<dyn AnyOutput>> {
            $(if ty == crate::type_name::<skyloop_types::$t>() {
                return Ok(Box::new(sh.publisher(&Topic::<skyloop_types::$t>::named(topic))?));
            })*
            bail!("{topic:?}: no sample type {ty}")
        }
    };
}

crate::each_sample!(open_port);

impl<F> Process for Contract<F>
where
    F: FnMut(&Tick) -> anyhow::Result<Answer>,
{
    const KIND: &'static str = "external";
    type Ports = ContractPorts;

    fn source(&self) -> u32 {
        self.spec.source
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<ContractPorts> {
        let nodes = &sh.launch().nodes;
        let mut inputs = Vec::new();
        for i in &self.spec.inputs {
            let owns_time = self.spec.owns_time();
            inputs.push(if i.topic == STATE.name() && !owns_time {
                Port::State
            } else if !sh.published(&i.topic)
                // The time owner's shell keeps to the logger's progress itself.
                || (owns_time && i.topic == LOGGER_PROGRESS.name())
            {
                Port::Absent
            } else {
                let ty = topic_type(nodes, &i.topic)
                    .with_context(|| format!("input {:?} has no sample type", i.topic))?;
                Port::Open {
                    port: input(sh, &i.topic, ty, i.wake)?,
                    wake: i.wake,
                }
            });
        }
        let outputs = (self.spec.outputs.iter().zip(&self.outputs))
            .map(|(o, ty)| output(sh, &o.topic, ty))
            .collect::<anyhow::Result<_>>()?;
        Ok(ContractPorts { inputs, outputs })
    }

    fn outlets(p: &ContractPorts) -> Vec<&dyn Outlet> {
        p.outputs.iter().map(|o| o.outlet()).collect()
    }

    fn waits_on(p: &ContractPorts) -> Vec<&dyn Wakeable> {
        p.woken_by(Arrival::Trigger)
    }

    fn trigger(p: &ContractPorts) -> Option<&dyn Wakeable> {
        p.woken_by(Arrival::Trigger).first().copied()
    }

    fn late(p: &ContractPorts) -> Vec<&dyn Wakeable> {
        p.woken_by(Arrival::Polled)
    }

    fn read(p: &ContractPorts, state: &VehicleState, at: &At) -> anyhow::Result<Vec<Received>> {
        (p.inputs.iter())
            .map(|port| match port {
                Port::State => Ok(Received::One(Some(Sample::VehicleState(*state)))),
                Port::Absent => Ok(Received::One(None)),
                Port::Open { port, .. } => port.read(at),
            })
            .collect()
    }

    fn write(p: &ContractPorts, out: &Emitted) -> anyhow::Result<()> {
        if let Some(e) = &out.error {
            bail!("{e}");
        }
        for (port, s) in p.outputs.iter().zip(&out.samples) {
            match s {
                // The time owner's state carries what the shell set on it (END).
                Sample::VehicleState(_) => port.publish(&Sample::VehicleState(out.state))?,
                s => port.publish(s)?,
            }
        }
        Ok(())
    }
}

impl ContractPorts {
    fn woken_by(&self, wake: Arrival) -> Vec<&dyn Wakeable> {
        (self.inputs.iter())
            .filter_map(|p| match p {
                Port::Open { port, wake: w } if *w == wake => Some(port.wakeable()),
                _ => None,
            })
            .collect()
    }
}

/// The run this process was started into by the launcher: its resolved launch
/// ([`ENV_LAUNCH`](crate::launch::ENV_LAUNCH)) and the run folder that holds it.
pub fn started_run() -> anyhow::Result<(Launch, std::path::PathBuf)> {
    let path = std::env::var_os(crate::launch::ENV_LAUNCH).with_context(|| {
        format!(
            "{} is not set: a node of your own is started by `skyloop run` from a launch file that declares it",
            crate::launch::ENV_LAUNCH
        )
    })?;
    let path = std::path::PathBuf::from(path);
    let launch = Launch::from_resolved(&path)?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok((launch, dir))
}
