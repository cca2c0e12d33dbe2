//! The process shell: a [`Node`] behind shared memory, in lockstep or in real time.
//!
//! A node's crate says which ports it has and how one step's input is read from them
//! ([`Process`]); one loop here (`fly`) does the rest for every node alike: waiting, freshness,
//! the lockstep barrier, heartbeats, the end of the flight. What starts a tick is the one thing
//! that differs between nodes (`Pace`): [`drive`] runs a node that reacts to the state,
//! [`own_time`] the node whose ticks are the flight's (the plant).
//!
//! What differs between the modes is confined to how a tick begins, how an input is read
//! ([`At`]) and which clock a step is handed ([`Clock`]): in lockstep a step waits for exactly
//! its tick, in real time it takes the newest sample it has.

mod pace;

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skyloop_types::VehicleState;
use skyloop_types::topics::{LOGGER_PROGRESS, STATE, Topic};

use crate::graph::{published, publishers, readers};
use crate::launch::{Launch, Mode, NodeSpec, node_name};
use crate::node::Node;
use crate::stats::{IpcCounts, NodeCounts};
use crate::{
    HeartbeatPublisher, Message, NodeOptions, NodeStatus, Publisher, Runtime, RuntimeError,
    Subscriber, SubscriberOptions, WaitList, Waiter, Wake, Wakeable, shutdown_requested,
};
use pace::{Owning, Reacting, fly};

/// Heartbeat period of every node.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);
/// Queue depth for inputs that run ahead of the tick (wind, reference) and for the logger.
pub const DEEP_QUEUE: usize = 64;
/// In lockstep the plant stays at most this many ticks ahead of the logger, well inside its
/// queues, and two batches ([`crate::BATCH_TICKS`]) ahead, so that it never waits for a logger
/// that waits for the next batch.
pub const LOGGER_SLACK: u64 = 2 * crate::BATCH_TICKS;
/// Lockstep: how many ticks ahead of the state the nodes whose output is a function of time
/// (wind, mission) compute. Woken once per batch, they stay a batch ahead of their readers, who
/// then find each tick's sample there and need no wake-up for it.
pub const AHEAD: u64 = 2 * crate::BATCH_TICKS;

/// What every shell holds: its node, its heartbeat, and the run's settings.
pub struct Shell {
    rt: Runtime,
    run_dir: PathBuf,
    launch: Launch,
    heartbeat: HeartbeatPublisher,
    tick_timeout: Duration,
}

impl Shell {
    /// The shell of a node of kind `kind`, named as the launcher says ([`node_name`]).
    pub fn new(kind: &str, launch: &Launch, run_dir: &Path, source: u32) -> anyhow::Result<Self> {
        let id = node_name(kind);
        let rt = Runtime::new(NodeOptions::new(&launch.vehicle, &launch.prefix, &id))?;
        let heartbeat = HeartbeatPublisher::new(&rt, source, HEARTBEAT_PERIOD)?;
        Ok(Self {
            rt,
            run_dir: run_dir.to_path_buf(),
            launch: launch.clone(),
            heartbeat,
            tick_timeout: Duration::from_millis(launch.supervision.tick_timeout_ms),
        })
    }

    pub fn launch(&self) -> &Launch {
        &self.launch
    }

    pub fn lockstep(&self) -> bool {
        self.launch.mode == Mode::Lockstep
    }

    /// The run folder, where a node writes what it has to report.
    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }

    /// This node's name in the graph.
    pub fn id(&self) -> &str {
        self.rt.options().name.as_str()
    }

    /// Whether a node of the graph publishes `topic`.
    pub fn published(&self, topic: &str) -> bool {
        published(&self.launch.nodes, topic)
    }

    pub fn publisher<T: Message>(&self, topic: &Topic<T>) -> anyhow::Result<Publisher<T>> {
        Ok(self.rt.publisher::<T>(topic)?)
    }

    /// A subscriber woken by every sample.
    pub fn subscriber<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
    ) -> anyhow::Result<Subscriber<T>> {
        self.subscriber_woken(topic, depth, Wake::EverySample)
    }

    /// A subscriber off the critical path: in lockstep woken once per batch of samples
    /// ([`Wake::Batch`]), so that its publisher's every sample wakes only the node that needs
    /// it at once.
    pub fn batched<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
    ) -> anyhow::Result<Subscriber<T>> {
        self.subscriber_woken(topic, depth, Wake::Batch)
    }

    /// A recorder's subscriber, woken per batch in both modes: it wants every sample, not the
    /// newest at once, and drains its queue a batch at a time (the logger).
    pub fn recorded<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
    ) -> anyhow::Result<Subscriber<T>> {
        self.subscribed(topic, depth, Wake::Batch)
    }

    /// In real time every subscriber but a recorder's is woken by every sample: its input's
    /// freshness matters.
    fn subscriber_woken<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
        wake: Wake,
    ) -> anyhow::Result<Subscriber<T>> {
        let wake = if self.lockstep() {
            wake
        } else {
            Wake::EverySample
        };
        self.subscribed(topic, depth, wake)
    }

    fn subscribed<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
        wake: Wake,
    ) -> anyhow::Result<Subscriber<T>> {
        Ok(self.rt.subscriber_with::<T>(
            topic,
            SubscriberOptions {
                buffer_size: depth,
                history: 1,
                wake,
            },
        )?)
    }

    /// An input read at the tick of each step (see [`At::latest`]).
    pub fn latest<T: Message>(&self, topic: &Topic<T>, depth: usize) -> anyhow::Result<Latest<T>> {
        Ok(Latest {
            sub: self.subscriber(topic, depth)?,
            newest: Cell::new(None),
        })
    }

    /// [`latest`](Self::latest) for an input that is published ahead of time: in lockstep woken
    /// per batch and polled ([`Wake::Polled`]), as it is there before the tick that reads it.
    /// A node of the user's own answers each state as it comes instead, so its samples wake
    /// their readers one by one.
    pub fn latest_ahead<T: Message>(
        &self,
        topic: &Topic<T>,
        depth: usize,
    ) -> anyhow::Result<Latest<T>> {
        let own = publishers(&self.launch.nodes, topic)
            .iter()
            .any(|n| n.kind.is_none());
        let wake = if own { Wake::EverySample } else { Wake::Polled };
        Ok(Latest {
            sub: self.subscriber_woken(topic, depth, wake)?,
            newest: Cell::new(None),
        })
    }

    /// Waits until every reader of the publisher's topic in the graph has subscribed, so that
    /// the first tick reaches all of them: each built-in reader by its node's name (an early
    /// outside subscriber cannot stand in for it), and as many subscribers as the graph has
    /// readers, declared outside nodes included. A start-up poll, never on the tick path.
    pub fn await_readers(&self, publisher: &dyn Outlet) -> anyhow::Result<()> {
        let topic = publisher.topic();
        let want = readers(&self.launch.nodes, topic);
        // A built-in reader by its name; a node of the user's own names itself as it likes.
        let named: Vec<&str> = (self.launch.nodes.iter())
            .filter(|n| n.kind.is_some() && n.reads(topic))
            .map(|n| n.id.as_str())
            .collect();
        let timeout_ms = self.launch.supervision.startup_timeout_ms;
        let deadline = Instant::now() + Duration::from_millis(timeout_ms);
        loop {
            let present = publisher.reader_names();
            let missing: Vec<&str> = named
                .iter()
                .copied()
                .filter(|n| !present.iter().any(|p| p == n))
                .collect();
            if present.len() >= want && missing.is_empty() {
                break;
            }
            if shutdown_requested() {
                bail!("shutdown requested while waiting for the readers of {topic}");
            }
            if Instant::now() > deadline {
                bail!(
                    "{topic}: {} of {want} readers subscribed within {timeout_ms} ms (missing: {})",
                    present.len(),
                    if missing.is_empty() {
                        "a declared outside reader".to_string()
                    } else {
                        missing.join(", ")
                    }
                );
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// How long this node's lockstep waits on its inputs spin before they block, if at all.
    pub fn spin(&self) -> Option<Duration> {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        self.launch.waiting.spins(cpus).filter(|_| self.lockstep())
    }

    /// This process's [`IpcCounts`] since `start` (its first tick: the start-up is not the
    /// tick's) into the run folder, at the end of its flight.
    fn write_ipc_counts(&self, start: IpcCounts) -> anyhow::Result<()> {
        let path = self
            .run_dir
            .join(IpcCounts::file(self.rt.options().name.as_str()));
        std::fs::write(
            &path,
            serde_json::to_string(&NodeCounts {
                ipc: IpcCounts::now().since(start),
                published: crate::stats::published(),
            })?,
        )
        .with_context(|| format!("writing {}", path.display()))
    }

    fn beat(&mut self, ticks: u64) -> anyhow::Result<()> {
        self.heartbeat.tick(NodeStatus::Running, ticks)?;
        Ok(())
    }
}

/// A publisher, as the start-up barrier sees it.
pub trait Outlet {
    fn topic(&self) -> &str;
    /// The node names of its subscribers ([`Publisher::reader_names`]).
    fn reader_names(&self) -> Vec<String>;
}

impl<T: Message> Outlet for Publisher<T> {
    fn topic(&self) -> &str {
        // `skyloop/<vehicle>/<topic>`
        self.service_name()
            .splitn(3, '/')
            .nth(2)
            .unwrap_or_default()
    }
    fn reader_names(&self) -> Vec<String> {
        Publisher::reader_names(self)
    }
}

/// An input a step reads at its tick; in real time the newest sample so far is kept.
pub struct Latest<T: Message> {
    sub: Subscriber<T>,
    newest: Cell<Option<T>>,
}

impl<T: Message> Latest<T> {
    pub fn subscriber(&self) -> &Subscriber<T> {
        &self.sub
    }
}

/// Where a step reads its inputs: the tick of the state it answers and the wait lists.
pub struct At<'a, 'w> {
    nodes: &'a [NodeSpec],
    waits: &'a WaitList<'w>,
    late: Option<&'a WaitList<'w>>,
    tick: u64,
    lockstep: bool,
    timeout: Duration,
}

impl At<'_, '_> {
    /// The tick whose inputs are read.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// The input of this tick. Lockstep: waits for exactly this tick (the port must be one the
    /// node [`waits_on`](Process::waits_on) or reads [`late`](Process::late)). Real time: the
    /// newest sample so far, `None` before the first.
    pub fn latest<T: Message>(&self, input: &Latest<T>) -> anyhow::Result<Option<T>> {
        if self.lockstep {
            let list = self
                .late
                .filter(|l| l.holds(&input.sub))
                .unwrap_or(self.waits);
            return (list.wait_for_seq(&input.sub, self.tick, self.timeout))
                .map(Some)
                .map_err(|e| blame(self.nodes, e));
        }
        if let Some(x) = input.sub.latest()? {
            input.newest.set(Some(x));
        }
        Ok(input.newest.get())
    }

    /// Lockstep: the sample of `tick` on a port the node reads without being woken by it
    /// ([`Process::late`]); it waits only when that sample is unexpectedly late.
    pub fn exact<T: Message>(&self, sub: &Subscriber<T>, tick: u64) -> anyhow::Result<T> {
        let Some(late) = self.late else {
            bail!("{} is read late but not declared so", sub.service_name());
        };
        (late.wait_for_seq(sub, tick, self.timeout)).map_err(|e| blame(self.nodes, e))
    }

    /// Every sample that arrived since the last step, oldest first; never waits.
    pub fn queued<T: Message>(&self, sub: &Subscriber<T>) -> anyhow::Result<Vec<T>> {
        let mut all = Vec::new();
        while let Some(x) = sub.next()? {
            all.push(x);
        }
        sub.drain_wakeups()?;
        Ok(all)
    }
}

/// A node's side of shared memory: its ports, how a step's input is read from them and how its
/// output is written.
pub trait Process: Node + Sized {
    /// Its kind's name: the node's name unless the launcher gives it another
    /// ([`node_name`](crate::launch::node_name)).
    const KIND: &'static str;
    /// The `source` of its samples and heartbeats.
    fn source(&self) -> u32;
    /// Lockstep: how many ticks ahead of the state the node computes. A node whose output is a
    /// function of time (wind, mission) leads by [`AHEAD`], off the critical path; its first
    /// ticks go out before the first state, and it is handed no state.
    const LEAD: u64 = 0;
    /// The logger: every state, the last one (END) too, from a queue of
    /// [`state_queue`](Self::state_queue) drained a batch at a time in both modes
    /// ([`Shell::recorded`]). Other nodes take the newest state in real time and stop at END.
    const EVERY_STATE: bool = false;
    /// Depth of the state queue.
    const STATE_QUEUE: usize = 4;
    type Ports;

    /// Lockstep: what wakes the node for a state. A node that computes ahead, or records, is
    /// woken per batch ([`Wake::Batch`]), one that has a [`trigger`](Self::trigger) only polls
    /// it ([`Wake::Polled`]), the position node is woken by every state.
    fn state_wake(ports: &Self::Ports) -> Wake {
        if Self::trigger(ports).is_some() {
            Wake::Polled
        } else {
            Wake::EverySample
        }
    }

    /// Depth of the state queue in `launch`: [`STATE_QUEUE`](Self::STATE_QUEUE) unless the
    /// node sizes it from the run (the logger, from its stall budget).
    fn state_queue(_: &Launch) -> usize {
        Self::STATE_QUEUE
    }
    fn open(&self, shell: &Shell) -> anyhow::Result<Self::Ports>;
    /// The publishers whose readers must be there before the first tick (lockstep).
    fn outlets(ports: &Self::Ports) -> Vec<&dyn Outlet>;
    /// Lockstep: the inputs a step waits for at its tick (the state aside).
    fn waits_on(_: &Self::Ports) -> Vec<&dyn Wakeable> {
        Vec::new()
    }
    /// Lockstep: the input whose arrival at a tick means that tick's state is out too, as it
    /// answers that state (the attitude node's setpoint). The node sleeps on it alone, and its
    /// state subscriber, then [`Wake::Polled`], costs the plant no notification.
    fn trigger(_: &Self::Ports) -> Option<&dyn Wakeable> {
        None
    }
    /// Lockstep: inputs read at a tick without waking the node for each sample ([`At::exact`],
    /// or [`At::latest`] of an input published ahead): their batch notifications then do not
    /// wake the node's wait for the state either.
    fn late(_: &Self::Ports) -> Vec<&dyn Wakeable> {
        Vec::new()
    }
    fn read(ports: &Self::Ports, state: &VehicleState, at: &At) -> anyhow::Result<Self::Input>;
    fn write(ports: &Self::Ports, output: &Self::Output) -> anyhow::Result<()>;
    /// After the last step.
    fn finish(self, _: Self::Ports) -> anyhow::Result<()> {
        Ok(())
    }
}

/// Runs a node that reacts to the state until the flight ends or shutdown is requested: in
/// lockstep every tick in order, in real time the newest state (every state for the logger).
pub fn drive<N: Process>(launch: &Launch, run_dir: &Path, mut node: N) -> anyhow::Result<()> {
    let mut sh = Shell::new(N::KIND, launch, run_dir, node.source())?;
    let ports = node.open(&sh)?;
    let depth = N::state_queue(launch);
    let state = if N::EVERY_STATE {
        sh.recorded(&STATE, depth)?
    } else {
        sh.subscriber_woken(&STATE, depth, N::state_wake(&ports))?
    };
    let mut attached: Vec<&dyn Wakeable> = vec![&state];
    let mut pace = Reacting {
        state: &state,
        trigger: None,
    };
    if sh.lockstep() {
        for outlet in N::outlets(&ports) {
            sh.await_readers(outlet)?;
        }
        // In real time only the state wakes a node and the other inputs are read without
        // waiting: a level-triggered wait on them would spin while they hold samples read at
        // the next state.
        attached.extend(N::waits_on(&ports));
        pace.trigger = N::trigger(&ports);
    }
    fly(&mut sh, &ports, &mut node, &mut pace, &attached)?;
    node.finish(ports)
}

/// What the time owner's step gives: the state of the next tick, with the samples that go out
/// with it (the plant's measurement).
pub trait Ticked {
    fn state(&self) -> &VehicleState;
    fn state_mut(&mut self) -> &mut VehicleState;
}

impl<T: Copy> Ticked for (VehicleState, T) {
    fn state(&self) -> &VehicleState {
        &self.0
    }
    fn state_mut(&mut self) -> &mut VehicleState {
        &mut self.0
    }
}

/// Runs the node whose ticks are the flight's: it publishes the state of a tick, reads the
/// tick's inputs (lockstep: waits for them; real time: waits out the period, taking the newest)
/// and steps to the next, until the scenario's last tick, whose state goes out flagged END.
/// `first` is the output of the first tick (a restarted plant resumes from its predecessor's).
pub fn own_time<N: Process>(
    launch: &Launch,
    run_dir: &Path,
    mut node: N,
    first: N::Output,
) -> anyhow::Result<()>
where
    N::Output: Ticked,
{
    let mut sh = Shell::new(N::KIND, launch, run_dir, node.source())?;
    let ports = node.open(&sh)?;
    let progress = sh.subscriber(&LOGGER_PROGRESS, 4)?;
    let barrier: anyhow::Result<()> = N::outlets(&ports)
        .into_iter()
        .try_for_each(|o| sh.await_readers(o));
    // In real time a missing reader joins when it can; the flight does not wait for it.
    if sh.lockstep() {
        barrier?;
    }
    // A wait list of its own: a level-triggered wait that also watched the inputs (the wind
    // runs ahead) would spin while the plant waits for the logger.
    let mut logger_waiter = Waiter::new()?;
    let logger = if sh.lockstep() && sh.published(&LOGGER_PROGRESS) {
        Some((logger_waiter.attach(&[&progress])?, &progress))
    } else {
        None
    };
    let mut pace = Owning {
        logger,
        logged: None,
        first_tick: first.state().header.seq,
        out: first,
        start: Instant::now(),
    };
    fly(&mut sh, &ports, &mut node, &mut pace, &N::waits_on(&ports))?;
    node.finish(ports)
}

/// Lockstep: the tick the logger must have recorded before the plant publishes state `k`, so
/// that no topic outruns the logger's queues: the logger is then at most [`LOGGER_SLACK`] ticks
/// behind the state and `LOGGER_SLACK + AHEAD` behind the inputs published ahead.
fn logger_must_have(k: u64) -> Option<u64> {
    k.checked_sub(LOGGER_SLACK)
}

/// A lockstep wait that timed out, said as what it is: a node that did not answer a tick, named
/// with the tick and the topic it did not publish.
fn blame(nodes: &[NodeSpec], e: RuntimeError) -> anyhow::Error {
    let RuntimeError::Timeout {
        service,
        seq,
        timeout,
        ..
    } = &e
    else {
        return e.into();
    };
    // `skyloop/<vehicle>/<topic>`
    let topic = service.splitn(3, '/').nth(2).unwrap_or(service);
    let by: Vec<&str> = publishers(nodes, topic)
        .iter()
        .map(|n| n.id.as_str())
        .collect();
    anyhow::anyhow!(
        "node {} did not answer tick {seq} within {timeout:?}: no {topic:?} ({e})",
        if by.is_empty() {
            "(none publishes it)".to_string()
        } else {
            by.join(", ")
        }
    )
}

/// Reads the pending wake-ups of ports read late (never waited on unless a sample is late), so
/// that they cannot pile up in their sockets: once a batch, as they come once a batch.
fn drain_batch_wakeups(late: &[&dyn Wakeable], tick: u64) -> anyhow::Result<()> {
    if tick.is_multiple_of(crate::BATCH_TICKS) {
        for port in late {
            port.drain_wakeups()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples the logger holds unread, of a topic published `ahead` ticks ahead of the state,
    /// when the plant publishes state `k`: ticks `recorded + 1 ..= k + ahead`, all of them
    /// before the logger has recorded anything.
    fn unread(k: u64, ahead: u64) -> u64 {
        match logger_must_have(k) {
            Some(recorded) => k + ahead - recorded,
            None => k + ahead + 1,
        }
    }

    #[test]
    fn the_logger_never_falls_behind_its_queues() {
        for k in 0..10 * LOGGER_SLACK {
            assert!(unread(k, 0) <= DEEP_QUEUE as u64, "state, tick {k}");
            assert!(
                unread(k, AHEAD) <= DEEP_QUEUE as u64,
                "inputs published ahead (wind, reference), tick {k}: {} unread",
                unread(k, AHEAD)
            );
        }
    }
}
