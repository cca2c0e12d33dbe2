//! The logger node: records every sample of a run and scores the tracking. Not on the control
//! path: a write that fails ends the recording, never the flight.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::Context;
use skyloop_runtime::Message;
use skyloop_runtime::launch::{Launch, Mode};
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::topics::Topic;
use skyloop_types::topics::*;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Header, LinkStatus,
    Measurement, Reference, VehicleState, Wind, tick_time,
};

use crate::join::NewestBefore;
use crate::lost::{LogLost, LossBook};
use crate::mcap_log::records;
use crate::scene::{Pacer, Scene, WellKnown};
use crate::{LogError, McapWriter, Metrics, RunMetadata, reading};

/// The MCAP file of a run, in its run folder.
pub const LOG_FILE: &str = "run.mcap";
/// The run summary, in its run folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// The MCAP file being written, by a thread of its own: the logger's reading of its queues
/// never waits on compression or the disk, and a writer that falls behind holds up the reading
/// only once [`WRITER_BACKLOG`] steps wait for it.
///
/// A write that fails (a full disk, a file-size limit) ends the recording, not the logger: the
/// error is reported once, the file keeps every chunk completed before it (`read_log` recovers
/// them, `skyloop report` reads them), every sample of the open chunk and after it is counted
/// unwritten ([`crate::lost`]), and the logger goes on with its other work: the run's metrics and
/// summary, and in lockstep the progress the plant waits for.
struct Recording {
    /// One step's messages, handed over whole.
    step: Vec<Entry>,
    to_writer: Option<SyncSender<ToWriter>>,
    writer: Option<JoinHandle<LogLost>>,
}

/// How one message is written, run on the writer's thread.
type Write = Box<dyn FnOnce(&mut McapWriter) -> Result<(), LogError> + Send>;

/// One message for the writer: what it is, for the books if it is lost, and how it is written.
struct Entry {
    topic: &'static str,
    tick: u64,
    write: Write,
}

enum ToWriter {
    Step(Vec<Entry>),
    /// The reader's books: the writer adds its own, writes them into the log and finishes it.
    Finish(LogLost),
}

/// Steps the writer may fall behind by; each holds one tick's messages (a dozen).
const WRITER_BACKLOG: usize = 4096;

impl Recording {
    fn start(writer: McapWriter, path: PathBuf) -> anyhow::Result<Self> {
        let (tx, rx) = mpsc::sync_channel(WRITER_BACKLOG);
        let writer = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || write_all(writer, &path, rx))
            .context("starting the log writer")?;
        Ok(Self {
            step: Vec::new(),
            to_writer: Some(tx),
            writer: Some(writer),
        })
    }

    fn write<T: serde::Serialize + Default + Copy + Send + 'static>(
        &mut self,
        topic: &'static str,
        header: &Header,
        sample: &T,
    ) {
        let (header, sample) = (*header, *sample);
        self.step.push(Entry {
            topic,
            tick: header.seq,
            write: Box::new(move |w| w.write(topic, &header, &sample)),
        });
    }

    /// One of the 3D channels' messages, stamped with the state's tick.
    fn well_known(&mut self, m: WellKnown, header: &Header) {
        let (t, seq) = (header.t_sim_ns, header.seq as u32);
        let topic = m.topic();
        self.step.push(Entry {
            topic,
            tick: header.seq,
            write: Box::new(move |w| match m {
                WellKnown::Transforms(x) => w.write_encoded(topic, t, seq, &x),
                WellKnown::Pose(x) => w.write_encoded(topic, t, seq, &x),
                WellKnown::Scene(topic, x) => w.write_encoded(topic, t, seq, &x),
            }),
        });
    }

    /// Every sample of `topic` in `samples`, in order; the topic's type is the samples'.
    fn all<T: Message + serde::Serialize + Default + Send + 'static>(
        &mut self,
        topic: &Topic<T>,
        samples: &[T],
    ) {
        for x in samples {
            self.write(topic.name(), x.header(), x);
        }
    }

    /// Hands the step's messages to the writer.
    fn end_step(&mut self) {
        if self.step.is_empty() {
            return;
        }
        let step = ToWriter::Step(std::mem::take(&mut self.step));
        if let Some(tx) = &self.to_writer
            && tx.send(step).is_err()
        {
            // The writer is gone (it panicked): it said so, and finish counts what it took.
            self.to_writer = None;
        }
    }

    /// Finishes the log with the reader's books in it; returns every loss, the writer's too.
    fn finish(mut self, lost: &LogLost) -> LogLost {
        self.end_step();
        let finished = (self.to_writer.take())
            .is_some_and(|tx| tx.send(ToWriter::Finish(lost.clone())).is_ok());
        let mut all = LossBook::default();
        all.merge(lost.clone());
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(writer_lost)) if finished => return writer_lost,
            Some(Ok(writer_lost)) => all.merge(writer_lost),
            _ => tracing::error!("the log writer failed; the log ends where it stopped"),
        }
        all.lost().clone()
    }
}

/// The writer thread: every step's messages into the file, in order, until told to finish.
/// Returns every loss, the reader's it was handed and the writes that failed.
fn write_all(writer: McapWriter, path: &Path, steps: Receiver<ToWriter>) -> LogLost {
    let mut writer = Some(writer);
    let mut book = LossBook::default();
    // The messages of the open chunk, which a failed write loses with it.
    let mut open: Vec<(&'static str, u64)> = Vec::new();
    let failed = |what: &str, e: LogError| {
        let e = anyhow::Error::from(e);
        tracing::error!(
            "{what}: {e:#}; {} keeps what it holds up to its last complete chunk, and the flight goes on",
            path.display()
        );
    };
    for msg in steps {
        match msg {
            ToWriter::Step(entries) => {
                for e in entries {
                    let Some(w) = writer.as_mut() else {
                        book.unwritten(e.topic, e.tick);
                        continue;
                    };
                    let chunks = w.chunks();
                    match (e.write)(w) {
                        Ok(()) => {
                            if w.chunks() != chunks {
                                open.clear();
                            }
                            open.push((e.topic, e.tick));
                        }
                        Err(err) => {
                            open.push((e.topic, e.tick));
                            open.drain(..).for_each(|(t, k)| book.unwritten(t, k));
                            failed(&format!("logging stopped at tick {}", e.tick), err);
                            writer = None;
                        }
                    }
                }
            }
            ToWriter::Finish(read_lost) => {
                book.merge(read_lost);
                if let Some(mut w) = writer.take() {
                    let json = serde_json::to_string(book.lost()).unwrap_or_default();
                    let record = BTreeMap::from([("json".to_string(), json)]);
                    let finished = w
                        .write_metadata(records::LOG_LOST, record)
                        .and_then(|()| w.finish());
                    if let Err(e) = finished {
                        open.drain(..).for_each(|(t, k)| book.unwritten(t, k));
                        failed("finishing the log", e);
                    }
                }
                break;
            }
        }
    }
    book.lost().clone()
}

/// The tick the metrics score: where the vehicle was, where it should have been, and the effort.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    pub tick: u64,
    pub t: f64,
    pub p: [f64; 3],
    pub p_ref: [f64; 3],
    pub thrust: f64,
    pub torque: [f64; 3],
}

/// One step's worth of samples to record, by topic, and what to score and acknowledge.
#[derive(Debug, Clone, Default)]
pub struct LoggerInput {
    pub state: VehicleState,
    pub commands: Vec<GuidanceCommand>,
    pub wind: Vec<Wind>,
    pub reference: Vec<Reference>,
    pub status: Vec<ControllerStatus>,
    pub setpoint: Vec<AttitudeSetpoint>,
    pub attitude_status: Vec<ControllerStatus>,
    pub actuator: Vec<ActuatorCommand>,
    pub link: Vec<LinkStatus>,
    /// `[sensors]` on: what the sensors gave, beside the truth in `state`.
    pub measurement: Vec<Measurement>,
    pub scored: Option<Scored>,
    /// The last tick the log now holds in full, when it is time to say so.
    pub ack: Option<u64>,
}

pub struct LoggerNode {
    log: Recording,
    /// What did not reach the logger ([`crate::lost`]).
    book: LossBook,
    /// The depth of its queues, for the books.
    depth: usize,
    /// Real time: the ticks waiting for their reference and control output ([`crate::join`]).
    join: Option<NewestBefore>,
    /// The last tick scored.
    scored: Option<u64>,
    /// Ticks between two states: 1, or a HIL vehicle's state period.
    state_stride: u64,
    scene: Scene,
    pacer: Pacer,
    metrics: Metrics,
    final_state: VehicleState,
    started: Instant,
    controller: String,
    seed: u64,
    dt_s: f64,
    reading: String,
    summary_path: PathBuf,
}

impl LoggerNode {
    /// A logger of `launch` writing into `run_dir`. A restarted logger (real time) must not
    /// overwrite its predecessor's log: it starts run-1.mcap, run-2.mcap, ...
    pub fn new(launch: &Launch, run_dir: &Path) -> anyhow::Result<Self> {
        let cfg = &launch.config;
        let meta = RunMetadata {
            vehicle: launch.vehicle.clone(),
            controller: launch.controller.clone(),
            seed: cfg.seed,
            mode: match launch.mode {
                Mode::Lockstep => "lockstep",
                Mode::Realtime => "realtime",
            }
            .into(),
            scenario_toml: cfg.to_toml(),
            launch_toml: launch.to_toml(),
            reading: reading(cfg),
            extra: Default::default(),
        };
        let path = std::iter::once(run_dir.join(LOG_FILE))
            .chain((1..).map(|n| run_dir.join(format!("run-{n}.mcap"))))
            .find(|p| !p.exists())
            .context("no unused log name")?;
        let writer = McapWriter::create_with(&path, &meta, (&cfg.log).into())
            .with_context(|| format!("creating {}", path.display()))?;
        let depth = cfg.log.queue_depth(cfg.scenario.dt_s);
        Ok(Self {
            log: Recording::start(writer, path)?,
            book: LossBook::default(),
            depth,
            join: (launch.mode == Mode::Realtime).then(|| {
                let actuated = (launch.nodes.iter())
                    .any(|n| n.outputs.iter().any(|o| o.topic == ACTUATOR.name()));
                NewestBefore::new(depth, actuated)
            }),
            scored: None,
            state_stride: if launch
                .nodes
                .iter()
                .any(|n| n.kind.as_deref() == Some("hil-bridge"))
            {
                cfg.scenario.ticks_per_update(cfg.hil.state_rate_hz)
            } else {
                1
            },
            scene: Scene::new(cfg),
            pacer: Pacer::new(&cfg.foxglove.log_hz),
            metrics: Metrics::new(cfg.scenario.rms_window_start_s),
            final_state: VehicleState::default(),
            started: Instant::now(),
            controller: launch.controller.clone(),
            seed: cfg.seed,
            dt_s: cfg.scenario.dt_s,
            reading: reading(cfg),
            summary_path: run_dir.join(SUMMARY_FILE),
        })
    }

    /// Closes the log and writes the run's summary.
    pub fn finish(mut self) -> anyhow::Result<()> {
        if let Some(mut join) = self.join.take() {
            join.settle(true, |s, r, a| {
                score(&mut self.metrics, &mut self.scored, self.dt_s, s, r, a)
            });
        }
        let lost = self.log.finish(self.book.lost());
        if !lost.is_empty() {
            tracing::warn!("the log lost samples: {}", serde_json::to_string(&lost)?);
        }
        let mut summary = self.metrics.summary(
            &self.controller,
            self.seed,
            // Where the last tick scored ends, as a report on the log reckons it.
            self.scored.map_or(0.0, |k| tick_time(k + 1, self.dt_s)),
            self.started.elapsed().as_secs_f64(),
            &self.final_state,
            self.reading,
        );
        summary.log_lost = lost;
        let path = &self.summary_path;
        std::fs::write(path, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

impl Node for LoggerNode {
    type Input = LoggerInput;
    type Output = Option<u64>;

    fn step(&mut self, _: &Clock, input: &LoggerInput) -> Option<u64> {
        let s = &input.state;
        self.final_state = *s;
        self.book
            .every_tick(STATE.name(), self.state_stride, [s.header.seq]);
        for (topic, ticks) in [
            (ACTUATOR.name(), seqs(&input.actuator)),
            (ATTITUDE_SETPOINT.name(), seqs(&input.setpoint)),
            (REFERENCE.name(), seqs(&input.reference)),
            (WIND.name(), seqs(&input.wind)),
            (CONTROLLER_STATUS.name(), seqs(&input.status)),
            (ATTITUDE_STATUS.name(), seqs(&input.attitude_status)),
            (MEASUREMENT.name(), seqs(&input.measurement)),
        ] {
            self.book.drained(topic, self.depth, &ticks);
        }
        let log = &mut self.log;
        log.write(STATE.name(), &s.header, s);
        // Commands are rare and off the tick: whatever arrived goes to the log (the audit trail).
        log.all(&COMMAND, &input.commands);
        log.all(&WIND, &input.wind);
        log.all(&REFERENCE, &input.reference);
        log.all(&CONTROLLER_STATUS, &input.status);
        log.all(&ATTITUDE_SETPOINT, &input.setpoint);
        log.all(&ATTITUDE_STATUS, &input.attitude_status);
        log.all(&ACTUATOR, &input.actuator);
        log.all(&LINK_STATUS, &input.link);
        log.all(&MEASUREMENT, &input.measurement);
        let scene = &mut self.scene;
        scene.observe(s);
        scene.wind = input.wind.last().copied().or(scene.wind);
        scene.reference = input.reference.last().copied().or(scene.reference);
        scene.actuator = input.actuator.last().copied().or(scene.actuator);
        for m in self.pacer.due(scene, s.header.t_sim_ns as f64 * 1e-9) {
            log.well_known(m, &s.header);
        }
        log.end_step();
        if let Some(m) = input.scored {
            self.metrics
                .add(m.t, m.p, m.p_ref, Some((m.thrust, m.torque)));
            self.scored = Some(m.tick);
        }
        if let Some(join) = &mut self.join {
            join.state(s);
            input.reference.iter().for_each(|r| join.reference(r));
            input.actuator.iter().for_each(|a| join.actuator(a));
            let (metrics, scored, dt) = (&mut self.metrics, &mut self.scored, self.dt_s);
            join.settle(false, |s, r, a| score(metrics, scored, dt, s, r, a));
        }
        input.ack
    }
}

/// Scores a real-time tick: state `s` against the reference and control output it joined.
fn score(
    metrics: &mut Metrics,
    scored: &mut Option<u64>,
    dt_s: f64,
    s: &VehicleState,
    r: &Reference,
    a: Option<&ActuatorCommand>,
) {
    let k = s.header.seq;
    let output = a.map(|a| (a.thrust, a.torque));
    metrics.add(tick_time(k, dt_s), s.p, r.p, output);
    *scored = Some(k);
}

fn seqs<T: Message>(samples: &[T]) -> Vec<u64> {
    samples.iter().map(|x| x.header().seq).collect()
}
