//! The process shells: read samples from shared memory, call the node's core, write samples.
//! One function per node kind and mode; all IPC goes through `skyloop-runtime`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use skyloop_logger::{McapWriter, Metrics, RunMetadata};
use skyloop_runtime::{
    HeartbeatPublisher, Message, NodeOptions, NodeStatus, Publisher, Runtime, RuntimeError,
    Subscriber, SubscriberOptions, WaitList, WaitOutcome, Waiter, Wakeable, monotonic_ns,
    shutdown_requested,
};
use skyloop_types::topics::*;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Heartbeat, LinkStatus,
    Reference, VehicleState, Wind, flags, source,
};

use super::launchfile::{Launch, Mode};
use super::topology::{NodeKind, readers};
use crate::bench::stats::LoopReturns;
use crate::nodes::{self, MissionNode, PlantNode, WindNode, controller_nodes, tick_time};

/// Heartbeat period of every node.
const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);
/// Queue depth for inputs that run ahead of the tick (wind, reference) and for the logger.
const DEEP_QUEUE: usize = 64;
/// In lockstep the plant stays at most this many ticks ahead of the logger, well inside its queues.
const LOGGER_SLACK: u64 = 32;
/// The logger reports its progress every this many ticks.
const LOGGER_ACK_EVERY: u64 = 8;

/// What every shell holds: its node, its heartbeat, and the run's settings.
struct Shell {
    rt: Runtime,
    launch: Launch,
    graph: Vec<NodeKind>,
    heartbeat: HeartbeatPublisher,
    tick_timeout: Duration,
}

impl Shell {
    fn new(kind: NodeKind, launch: &Launch, source: u32) -> anyhow::Result<Self> {
        let rt = Runtime::new(NodeOptions::new(
            &launch.vehicle,
            &launch.prefix,
            kind.name(),
        ))?;
        let heartbeat = HeartbeatPublisher::new(&rt, source, HEARTBEAT_PERIOD)?;
        Ok(Self {
            rt,
            launch: launch.clone(),
            graph: launch.kinds(),
            heartbeat,
            tick_timeout: Duration::from_millis(launch.supervision.tick_timeout_ms),
        })
    }

    fn publisher<T: Message>(&self, topic: &str) -> anyhow::Result<Publisher<T>> {
        Ok(self.rt.publisher::<T>(topic)?)
    }

    fn subscriber<T: Message>(&self, topic: &str, depth: usize) -> anyhow::Result<Subscriber<T>> {
        Ok(self.rt.subscriber_with::<T>(
            topic,
            SubscriberOptions {
                buffer_size: depth,
                history: 1,
            },
        )?)
    }

    fn has(&self, kind: NodeKind) -> bool {
        self.graph.contains(&kind)
    }

    /// Lockstep only: waits until every reader of `topic` in the graph has subscribed, so that
    /// the first tick reaches all of them. A start-up poll, never on the tick path.
    fn await_readers<T: Message>(
        &self,
        publisher: &Publisher<T>,
        topic: &str,
    ) -> anyhow::Result<()> {
        let want = readers(&self.graph, topic);
        let deadline =
            Instant::now() + Duration::from_millis(self.launch.supervision.startup_timeout_ms);
        while publisher.subscriber_count() < want {
            if shutdown_requested() {
                bail!("shutdown requested while waiting for the readers of {topic}");
            }
            if Instant::now() > deadline {
                bail!(
                    "{topic}: {} of {want} readers subscribed within {} ms",
                    publisher.subscriber_count(),
                    self.launch.supervision.startup_timeout_ms
                );
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    fn beat(&mut self, ticks: u64) -> anyhow::Result<()> {
        self.heartbeat.tick(NodeStatus::Running, ticks)?;
        Ok(())
    }
}

/// Runs node `kind` of `launch` until the run ends or shutdown is requested. `resume`: the
/// state a restarted plant continues from (real time).
/// `record`: the emulator keeps every state it sends (`emulator::sent_file`).
pub fn run(
    kind: NodeKind,
    launch: &Launch,
    run_dir: &Path,
    resume: Option<VehicleState>,
    record: bool,
) -> anyhow::Result<()> {
    match (kind, launch.mode) {
        (NodeKind::Plant, Mode::Lockstep) if resume.is_some() => {
            bail!("a lockstep plant cannot resume: the run stops when a node dies")
        }
        (NodeKind::Plant, Mode::Lockstep) => plant_lockstep(launch),
        (NodeKind::Plant, Mode::Realtime) => plant_realtime(launch, run_dir, resume),
        (NodeKind::Wind, _) => wind(launch),
        (NodeKind::Mission, _) => mission(launch),
        (NodeKind::Position, _) => position(launch),
        (NodeKind::Attitude, _) => attitude(launch),
        (NodeKind::Logger, _) => logger(launch, run_dir),
        (NodeKind::Gateway, _) => {
            skyloop_hil_bridge::gateway::run(&skyloop_hil_bridge::gateway::Setup {
                vehicle: launch.vehicle.clone(),
                prefix: launch.prefix.clone(),
                config: launch.config.clone(),
            })
        }
        (NodeKind::HilBridge, _) => {
            skyloop_hil_bridge::vehicle::run(&skyloop_hil_bridge::vehicle::Setup {
                vehicle: launch.vehicle.clone(),
                prefix: launch.prefix.clone(),
                config: launch.config.clone(),
                out_dir: Some(run_dir.to_path_buf()),
            })
        }
        (NodeKind::VehicleEmulator, _) => crate::emulator::run(launch, run_dir, resume, record),
        (NodeKind::External, _) => {
            bail!("external nodes are executables of their own, not `skyloop node external`")
        }
    }
}

/// Lockstep inputs wait on the exact tick; in real time a node takes what is newest.
fn is_lockstep(launch: &Launch) -> bool {
    launch.mode == Mode::Lockstep
}

fn plant_lockstep(launch: &Launch) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Plant, launch, source::PLANT)?;
    let mut plant = PlantNode::new(&launch.config)?;
    let steps = launch.config.scenario.steps();
    let state_pub = sh.publisher::<VehicleState>(STATE)?;
    let actuator = sh.subscriber::<ActuatorCommand>(ACTUATOR, 4)?;
    let wind = sh.subscriber::<Wind>(WIND, DEEP_QUEUE)?;
    let progress = sh.subscriber::<Heartbeat>(LOGGER_PROGRESS, 4)?;
    let (with_wind, with_logger) = (sh.has(NodeKind::Wind), sh.has(NodeKind::Logger));
    sh.await_readers(&state_pub, STATE)?;
    let mut waiter = Waiter::new()?;
    let inputs = waiter.attach(&[&actuator, &wind])?;
    // A wait list of its own: a level-triggered wait that also watched the wind (which runs a
    // tick ahead) would spin while the plant waits for the logger.
    let mut logger_waiter = Waiter::new()?;
    let from_logger = logger_waiter.attach(&[&progress])?;
    let mut logged: Option<u64> = None;
    let timeout = sh.tick_timeout;
    let mut await_logger = |upto: u64| -> anyhow::Result<bool> {
        while logged.is_none_or(|l| l < upto) {
            match from_logger.wait(timeout)? {
                WaitOutcome::Ready(_) => logged = progress.latest()?.map(|p| p.ticks).or(logged),
                WaitOutcome::TimedOut => {
                    bail!("the logger stopped reporting progress at tick {logged:?}, wanted {upto}")
                }
                WaitOutcome::Shutdown => return Ok(false),
            }
        }
        Ok(true)
    };
    for k in 0..steps {
        if with_logger && k > LOGGER_SLACK && !await_logger(k - LOGGER_SLACK)? {
            return Ok(());
        }
        state_pub.publish(plant.state())?;
        let w = if with_wind {
            inputs.wait_for_seq(&wind, k, sh.tick_timeout)?
        } else {
            Wind::default()
        };
        let cmd = inputs.wait_for_seq(&actuator, k, sh.tick_timeout)?;
        plant.step(&cmd, &w);
        sh.beat(k)?;
    }
    let mut last = plant.state();
    last.header.flags |= flags::END;
    state_pub.publish(last)?;
    // The last sample must reach the logger before this publisher (and its samples) go away.
    if with_logger {
        await_logger(steps)?;
    }
    Ok(())
}

/// The real-time plant's view of the loop ([`LoopReturns`] as JSON), written to the run folder
/// when the run ends: how long each command took to reach the plant, and which never did.
pub const LOOP_FILE: &str = "plant-loop.json";
/// Ticks of a real-time run before [`LOOP_FILE`] counts: the nodes are still connecting.
pub const STARTUP_TICKS: u64 = 100;

fn plant_realtime(
    launch: &Launch,
    run_dir: &Path,
    resume: Option<VehicleState>,
) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Plant, launch, source::PLANT)?;
    let mut plant = match &resume {
        Some(last) => {
            tracing::warn!(
                tick = last.header.seq + 1,
                "resuming the flight from the last state published before the restart"
            );
            PlantNode::resume(&launch.config, last)?
        }
        None => PlantNode::new(&launch.config)?,
    };
    let steps = launch.config.scenario.steps();
    let dt = Duration::from_secs_f64(launch.config.scenario.dt_s);
    let stale_after = Duration::from_secs_f64(launch.config.failsafe.command_timeout_s);
    let state_pub = sh.publisher::<VehicleState>(STATE)?;
    let actuator = sh.subscriber::<ActuatorCommand>(ACTUATOR, 4)?;
    let wind = sh.subscriber::<Wind>(WIND, 4)?;
    let _ = sh.await_readers(&state_pub, STATE);
    let mut waiter = Waiter::new()?;
    let inputs = waiter.attach(&[&actuator, &wind])?;
    let (mut cmd, mut w) = (ActuatorCommand::default(), Wind::default());
    let start = Instant::now();
    let mut last_cmd_at = start;
    let mut was_stale = false;
    let first = plant.seq();
    let mut returns = LoopReturns::expecting((first + STARTUP_TICKS)..=steps.saturating_sub(1));
    for k in first..steps {
        let mut s = plant.state();
        let stale = last_cmd_at.elapsed() > stale_after;
        if stale {
            s.header.flags |= flags::STALE_INPUT;
        }
        if stale != was_stale {
            tracing::warn!(
                tick = k,
                stale,
                "actuator command {}",
                if stale {
                    "stale: holding the last one"
                } else {
                    "fresh again"
                }
            );
            was_stale = stale;
        }
        returns.sent(k, state_pub.publish_stamped(s)?);
        let deadline = start + dt * ((k - first) as u32 + 1);
        loop {
            if let Some(c) = actuator.latest()? {
                returns.received(&c.header, monotonic_ns());
                cmd = c;
                last_cmd_at = Instant::now();
            }
            if let Some(x) = wind.latest()? {
                w = x;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            if let WaitOutcome::Shutdown = inputs.wait(left)? {
                return Ok(());
            }
        }
        plant.step(&cmd, &w);
        sh.beat(k)?;
    }
    let mut last = plant.state();
    last.header.flags |= flags::END;
    state_pub.publish(last)?;
    let path = run_dir.join(LOOP_FILE);
    std::fs::write(&path, serde_json::to_string(&returns)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Loop of a node driven by the state: in lockstep every tick in order, in real time the newest.
/// Returns after the plant's last sample (flagged END), which only the logger handles
/// (`logger`: it also takes every state in real time, where the controllers take the newest). `on_state` gets the wait list with `extra` attached, to wait for the tick's
/// other inputs without building a WaitSet per tick.
fn each_state(
    sh: &mut Shell,
    state: &Subscriber<VehicleState>,
    extra: &[&dyn Wakeable],
    logger: bool,
    mut on_state: impl FnMut(&WaitList, VehicleState) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let lockstep = is_lockstep(&sh.launch);
    let mut waiter = Waiter::new()?;
    let mut attached: Vec<&dyn Wakeable> = vec![state];
    // Only lockstep waits on the other inputs; in real time they are read without waiting,
    // and a level-triggered wait on them would spin while they hold unread samples.
    if lockstep {
        attached.extend_from_slice(extra);
    }
    let inputs = waiter.attach(&attached)?;
    let mut k = 0;
    loop {
        let s = if lockstep {
            match inputs.wait_for_seq(state, k, sh.tick_timeout) {
                Ok(s) => s,
                Err(RuntimeError::Shutdown { .. }) => return Ok(()),
                Err(e) => return Err(e.into()),
            }
        } else {
            // Bounded by the heartbeat period: a node whose input stops (the plant is down)
            // must keep beating, or the launcher would report it stalled.
            match inputs.wait(sh.tick_timeout.min(HEARTBEAT_PERIOD))? {
                WaitOutcome::Shutdown => return Ok(()),
                WaitOutcome::TimedOut => {
                    sh.beat(k)?;
                    continue;
                }
                WaitOutcome::Ready(_) => match if logger {
                    state.next()?
                } else {
                    state.latest()?
                } {
                    Some(s) => s,
                    None => continue,
                },
            }
        };
        k = s.header.seq;
        let end = s.header.flags & flags::END != 0;
        if end && !logger {
            return Ok(());
        }
        on_state(&inputs, s)?;
        sh.beat(k)?;
        if end {
            return Ok(());
        }
        k += 1;
    }
}

fn wind(launch: &Launch) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Wind, launch, source::WIND)?;
    let mut core = WindNode::new(&launch.config);
    let out = sh.publisher::<Wind>(WIND)?;
    let state = sh.subscriber::<VehicleState>(STATE, 4)?;
    if is_lockstep(launch) {
        // The wind depends on time alone: publish tick k+1 as soon as tick k starts, off the
        // critical path of the control loop.
        sh.await_readers(&out, WIND)?;
        out.publish(core.step())?;
        let steps = launch.config.scenario.steps();
        each_state(&mut sh, &state, &[], false, |_, s| {
            if s.header.seq + 1 < steps {
                out.publish(core.step())?;
            }
            Ok(())
        })
    } else {
        let mut next = core.step();
        each_state(&mut sh, &state, &[], false, |_, s| {
            while next.header.seq < s.header.seq {
                next = core.step();
            }
            out.publish(next)?;
            Ok(())
        })
    }
}

fn mission(launch: &Launch) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Mission, launch, source::MISSION)?;
    let mut core = MissionNode::new(&launch.config);
    let out = sh.publisher::<Reference>(REFERENCE)?;
    let state = sh.subscriber::<VehicleState>(STATE, 4)?;
    let commands = sh.subscriber::<GuidanceCommand>(COMMAND, DEEP_QUEUE)?;
    let lockstep = is_lockstep(launch);
    if lockstep {
        sh.await_readers(&out, REFERENCE)?;
        out.publish(core.reference(0))?;
    }
    each_state(&mut sh, &state, &[], false, |_, s| {
        // Lockstep: one tick ahead, like the wind. Real time: the reference of the state's tick.
        let seq = s.header.seq + lockstep as u64;
        while let Some(c) = commands.next()? {
            match core.apply(&c, seq) {
                Ok(()) => tracing::info!(
                    tick = seq,
                    kind = c.kind,
                    station_seq = c.station_seq,
                    "command flown"
                ),
                Err(e) => tracing::warn!(tick = seq, "command not flown: {e}"),
            }
        }
        commands.drain_wakeups()?;
        out.publish(core.reference(seq))?;
        Ok(())
    })
}

fn position(launch: &Launch) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Position, launch, source::POSITION)?;
    let (mut core, _) = controller_nodes(&launch.config, launch.controller);
    let setpoint = sh.publisher::<AttitudeSetpoint>(ATTITUDE_SETPOINT)?;
    let status = sh.publisher::<ControllerStatus>(CONTROLLER_STATUS)?;
    let state = sh.subscriber::<VehicleState>(STATE, 4)?;
    let reference = sh.subscriber::<Reference>(REFERENCE, DEEP_QUEUE)?;
    let lockstep = is_lockstep(launch);
    if lockstep {
        sh.await_readers(&setpoint, ATTITUDE_SETPOINT)?;
        sh.await_readers(&status, CONTROLLER_STATUS)?;
    }
    let timeout = sh.tick_timeout;
    let mut latest_ref: Option<Reference> = None;
    each_state(&mut sh, &state, &[&reference], false, |inputs, s| {
        let r = if lockstep {
            inputs.wait_for_seq(&reference, s.header.seq, timeout)?
        } else {
            if let Some(r) = reference.latest()? {
                latest_ref = Some(r);
            }
            // Before any reference arrives, hold where the vehicle is.
            latest_ref.unwrap_or(Reference {
                header: s.header,
                p: s.p,
                ..Default::default()
            })
        };
        let (sp, st) = core.step(&s, &r);
        // Status first: every sample of tick k is out before the plant can publish state(k+1),
        // which lets the logger read tick k without waiting for it.
        status.publish(st)?;
        setpoint.publish(sp)?;
        Ok(())
    })
}

fn attitude(launch: &Launch) -> anyhow::Result<()> {
    let mut sh = Shell::new(NodeKind::Attitude, launch, source::ATTITUDE)?;
    let (_, mut core) = controller_nodes(&launch.config, launch.controller);
    let actuator = sh.publisher::<ActuatorCommand>(ACTUATOR)?;
    let status = sh.publisher::<ControllerStatus>(ATTITUDE_STATUS)?;
    let state = sh.subscriber::<VehicleState>(STATE, 4)?;
    let setpoint = sh.subscriber::<AttitudeSetpoint>(ATTITUDE_SETPOINT, 4)?;
    let lockstep = is_lockstep(launch);
    if lockstep {
        sh.await_readers(&actuator, ACTUATOR)?;
        sh.await_readers(&status, ATTITUDE_STATUS)?;
    }
    let cfg = launch.config.clone();
    let timeout = sh.tick_timeout;
    let stale_after_ns = (cfg.failsafe.setpoint_timeout_s * 1e9) as u64;
    let mut last: Option<AttitudeSetpoint> = None;
    let mut in_failsafe = false;
    each_state(&mut sh, &state, &[&setpoint], false, |inputs, s| {
        let sp = if lockstep {
            inputs.wait_for_seq(&setpoint, s.header.seq, timeout)?
        } else {
            if let Some(sp) = setpoint.latest()? {
                last = Some(sp);
            }
            // A setpoint's age is the plant's time since the state it was computed from, not
            // the wall's: while the plant is down (restarting) no tick passes and no setpoint
            // goes stale, so the first states after it do not trip the failsafe.
            let fresh = last.filter(|sp| {
                s.header.t_sim_ns.saturating_sub(sp.header.t_sim_ns) <= stale_after_ns
            });
            if fresh.is_none() != in_failsafe {
                in_failsafe = fresh.is_none();
                tracing::warn!(
                    tick = s.header.seq,
                    "{}",
                    if in_failsafe {
                        "setpoints stopped: failsafe, levelling and descending"
                    } else {
                        "setpoints back: failsafe cleared"
                    }
                );
            }
            fresh.unwrap_or_else(|| {
                let model = nodes::believed_model(
                    &cfg.vehicle,
                    &cfg.scenario.model_error,
                    tick_time(s.header.seq, cfg.scenario.dt_s),
                );
                nodes::failsafe_setpoint(&s, &model, &cfg.failsafe)
            })
        };
        let mut st = ControllerStatus {
            header: s.header,
            ..Default::default()
        };
        let mut cmd = core.step(&s, &sp, &mut st);
        if sp.header.flags & flags::FAILSAFE != 0 {
            cmd.header.flags |= flags::FAILSAFE;
        }
        st.header = cmd.header;
        status.publish(st)?;
        actuator.publish(cmd)?;
        Ok(())
    })
}

/// Every topic of one tick, as the logger gathers them.
#[derive(Default)]
struct Tick {
    link: LinkStatus,
    wind: Wind,
    reference: Reference,
    setpoint: AttitudeSetpoint,
    status: ControllerStatus,
    attitude_status: ControllerStatus,
    actuator: ActuatorCommand,
}

/// The MCAP file of a run, in its run folder.
pub const LOG_FILE: &str = "run.mcap";

/// The logger's MCAP file. A write that fails (a full disk, a file-size limit) ends the
/// recording, not the logger: the error is reported once, the file keeps every chunk completed
/// before it (`read_log` recovers them, `skyloop report` reads them), and the logger goes on with
/// its other work: the run's metrics and summary, and in lockstep the progress the plant waits
/// for. The logger is not on the control path; a full disk must not end a flight.
struct Recording {
    path: PathBuf,
    writer: Option<McapWriter>,
}

impl Recording {
    fn write<T: serde::Serialize + Default>(
        &mut self,
        topic: &str,
        header: &skyloop_types::Header,
        sample: &T,
    ) {
        if let Some(w) = self.writer.as_mut()
            && let Err(e) = w.write(topic, header, sample)
        {
            self.failed(
                &format!(
                    "logging stopped at t = {:.3} s",
                    header.t_sim_ns as f64 * 1e-9
                ),
                e,
            );
        }
    }

    fn failed(&mut self, what: &str, e: skyloop_logger::LogError) {
        let (path, e) = (self.path.display(), anyhow::Error::from(e));
        tracing::error!(
            "{what}: {e:#}; {path} keeps what it holds up to its last complete chunk, and the flight goes on"
        );
        self.writer = None;
    }

    /// Writes the index and footer, if the recording is still going.
    fn finish(mut self) {
        if let Some(w) = self.writer.take()
            && let Err(e) = w.finish()
        {
            self.failed("finishing the log", e);
        }
    }
}

fn logger(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    let started = Instant::now();
    // A file-size limit (RLIMIT_FSIZE) must fail the write (EFBIG), which `Recording` handles,
    // instead of killing the logger by SIGXFSZ's default action.
    // SAFETY: sets a signal's disposition; no handler runs.
    unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) };
    let mut sh = Shell::new(NodeKind::Logger, launch, source::LOGGER)?;
    let progress = sh.publisher::<Heartbeat>(LOGGER_PROGRESS)?;
    let state = sh.subscriber::<VehicleState>(STATE, DEEP_QUEUE)?;
    let wind = sh.subscriber::<Wind>(WIND, DEEP_QUEUE)?;
    let reference = sh.subscriber::<Reference>(REFERENCE, DEEP_QUEUE)?;
    let setpoint = sh.subscriber::<AttitudeSetpoint>(ATTITUDE_SETPOINT, DEEP_QUEUE)?;
    let status = sh.subscriber::<ControllerStatus>(CONTROLLER_STATUS, DEEP_QUEUE)?;
    let attitude_status = sh.subscriber::<ControllerStatus>(ATTITUDE_STATUS, DEEP_QUEUE)?;
    let actuator = sh.subscriber::<ActuatorCommand>(ACTUATOR, DEEP_QUEUE)?;
    let commands = sh.subscriber::<GuidanceCommand>(COMMAND, DEEP_QUEUE)?;
    let link_status = sh.subscriber::<LinkStatus>(LINK_STATUS, DEEP_QUEUE)?;
    let mut last_command = GuidanceCommand::default();
    let lockstep = is_lockstep(launch);
    let cfg = launch.config.clone();
    let steps = cfg.scenario.steps();
    let timeout = sh.tick_timeout;
    let (w_on, m_on, p_on, a_on) = (
        sh.has(NodeKind::Wind),
        sh.has(NodeKind::Mission),
        sh.has(NodeKind::Position),
        sh.has(NodeKind::Attitude),
    );
    let meta = RunMetadata {
        vehicle: launch.vehicle.clone(),
        controller: launch.controller.name().into(),
        seed: cfg.seed,
        mode: if lockstep { "lockstep" } else { "realtime" }.into(),
        scenario_toml: cfg.to_toml(),
        launch_toml: launch.to_toml(),
        reading: crate::sim::reading(&cfg),
        extra: Default::default(),
    };
    // A restarted logger (real time) must not overwrite its predecessor's log: it starts run-1.mcap, run-2.mcap, ...
    let log_path = std::iter::once(run_dir.join(LOG_FILE))
        .chain((1..).map(|n| run_dir.join(format!("run-{n}.mcap"))))
        .find(|p| !p.exists())
        .expect("an unused log name");
    let writer = McapWriter::create(&log_path, &meta)
        .with_context(|| format!("creating {}", log_path.display()))?;
    let mut log = Recording {
        path: log_path,
        writer: Some(writer),
    };
    let mut metrics = Metrics::new(cfg.scenario.rms_window_start_s);
    let mut tick = Tick::default();
    let mut final_state = VehicleState::default();
    let mut previous: Option<VehicleState> = None;
    let ack = |seq: u64| {
        progress.publish(Heartbeat {
            header: skyloop_types::Header {
                seq,
                ..Default::default()
            },
            pid: std::process::id(),
            state: 1,
            ticks: seq,
        })
    };
    let others: [&dyn Wakeable; 6] = [
        &wind,
        &reference,
        &setpoint,
        &status,
        &attitude_status,
        &actuator,
    ];
    // Lockstep: state(k+1) is published only after every sample of tick k, so the logger waits
    // on the state alone and reads tick k then, without waking for each of the other topics.
    // `fallback` waits for a sample that is unexpectedly late.
    let mut fallback_waiter = Waiter::new()?;
    let fallback = fallback_waiter.attach(&others)?;
    each_state(
        &mut sh,
        &state,
        if lockstep { &[] } else { &others },
        true,
        |_, s| {
            let k = s.header.seq;
            final_state = s;
            log.write(STATE, &s.header, &s);
            // Commands are rare and off the tick: whatever arrived goes to the log (the audit trail).
            drain_into(&commands, &mut last_command, &mut log, COMMAND)?;
            commands.drain_wakeups()?;
            if lockstep {
                for sub in others {
                    sub.drain_wakeups()?;
                }
                if let Some(prev) = previous.filter(|p| p.header.seq + 1 == k) {
                    let j = prev.header.seq;
                    if w_on {
                        tick.wind = fallback.wait_for_seq(&wind, j, timeout)?;
                        log.write(WIND, &tick.wind.header, &tick.wind);
                    }
                    if m_on {
                        tick.reference = fallback.wait_for_seq(&reference, j, timeout)?;
                        log.write(REFERENCE, &tick.reference.header, &tick.reference);
                    }
                    if p_on {
                        tick.status = fallback.wait_for_seq(&status, j, timeout)?;
                        tick.setpoint = fallback.wait_for_seq(&setpoint, j, timeout)?;
                        log.write(CONTROLLER_STATUS, &tick.status.header, &tick.status);
                        log.write(ATTITUDE_SETPOINT, &tick.setpoint.header, &tick.setpoint);
                    }
                    if a_on {
                        tick.attitude_status =
                            fallback.wait_for_seq(&attitude_status, j, timeout)?;
                        tick.actuator = fallback.wait_for_seq(&actuator, j, timeout)?;
                        log.write(
                            ATTITUDE_STATUS,
                            &tick.attitude_status.header,
                            &tick.attitude_status,
                        );
                        log.write(ACTUATOR, &tick.actuator.header, &tick.actuator);
                    }
                    metrics.add(
                        tick_time(j, cfg.scenario.dt_s),
                        prev.p,
                        tick.reference.p,
                        tick.actuator.thrust,
                        tick.actuator.torque,
                    );
                }
                previous = Some(s);
                let logged = k.saturating_sub(1);
                if k % LOGGER_ACK_EVERY == 0 || k >= steps {
                    ack(if k >= steps { k } else { logged })?;
                }
            } else {
                if k < steps {
                    drain_into(&wind, &mut tick.wind, &mut log, WIND)?;
                    drain_into(&reference, &mut tick.reference, &mut log, REFERENCE)?;
                    drain_into(&setpoint, &mut tick.setpoint, &mut log, ATTITUDE_SETPOINT)?;
                    drain_into(&status, &mut tick.status, &mut log, CONTROLLER_STATUS)?;
                    drain_into(&actuator, &mut tick.actuator, &mut log, ACTUATOR)?;
                    drain_into(
                        &attitude_status,
                        &mut tick.attitude_status,
                        &mut log,
                        ATTITUDE_STATUS,
                    )?;
                    drain_into(&link_status, &mut tick.link, &mut log, LINK_STATUS)?;
                    // Before the first reference there is nothing to track (the zero default is not one).
                    if tick.reference.header.flags & flags::VALID != 0 {
                        metrics.add(
                            tick_time(k, cfg.scenario.dt_s),
                            s.p,
                            tick.reference.p,
                            tick.actuator.thrust,
                            tick.actuator.torque,
                        );
                    }
                }
                if k % LOGGER_ACK_EVERY == 0 || s.header.flags & flags::END != 0 {
                    ack(k)?;
                }
            }
            Ok(())
        },
    )?;
    log.finish();
    let summary = metrics.summary(
        launch.controller.name(),
        cfg.seed,
        tick_time(final_state.header.seq, cfg.scenario.dt_s),
        started.elapsed().as_secs_f64(),
        &final_state,
        crate::sim::reading(&cfg),
    );
    let path = run_dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Real time: every sample that arrived goes to the log; the newest is the tick's.
fn drain_into<T: Message + serde::Serialize + Default>(
    sub: &Subscriber<T>,
    slot: &mut T,
    log: &mut Recording,
    topic: &str,
) -> anyhow::Result<()> {
    while let Some(x) = sub.next()? {
        log.write(topic, x.header(), &x);
        *slot = x;
    }
    Ok(())
}
