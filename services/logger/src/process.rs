//! The logger node's process entry. In lockstep the plant publishes state(k+1) only after every
//! sample of tick k, so the logger is woken by the state alone and reads tick k then; in real
//! time it takes every sample as it comes, from queues that hold its stall budget
//! ([`LogParams::queue_depth`](skyloop_types::LogParams::queue_depth)), woken a batch at a time.

use std::cell::Cell;
use std::path::Path;

use skyloop_runtime::graph::{Arrival, Input, Kind, Output, Ports};
use skyloop_runtime::launch::Launch;
use skyloop_runtime::shell::{self, At, Outlet, Process, Shell};
use skyloop_runtime::{Publisher, Subscriber, Wakeable};
use skyloop_types::topics::*;
use skyloop_types::{
    ActuatorCommand, AttitudeSetpoint, Config, ControllerStatus, GuidanceCommand, Header,
    Heartbeat, LinkStatus, Measurement, Reference, VehicleState, Wind, flags, source, tick_time,
};

use crate::node::{LoggerInput, LoggerNode, Scored};

/// The logger reports its progress every this many ticks: once per batch it is woken for, well
/// inside the plant's [`LOGGER_SLACK`](skyloop_runtime::shell::LOGGER_SLACK).
const ACK_EVERY: u64 = skyloop_runtime::BATCH_TICKS;

/// The topics of a tick the logger records, if the graph publishes them: in lockstep it waits
/// for each of them at every tick.
const RECORDED: [&str; 6] = [
    WIND.name(),
    REFERENCE.name(),
    CONTROLLER_STATUS.name(),
    ATTITUDE_SETPOINT.name(),
    ATTITUDE_STATUS.name(),
    ACTUATOR.name(),
];

/// The logger: every state and every sample of each tick, whoever publishes them, and the
/// commands and link status as they come.
pub const NODE: Kind = Kind {
    name: "logger",
    ports: |config: &Config| Ports {
        inputs: [STATE.name()]
            .into_iter()
            .map(|t| Input::new(t, Arrival::Batch))
            .chain(
                (RECORDED.into_iter())
                    .chain((config.sensors.on()).then(|| MEASUREMENT.name()))
                    .chain([COMMAND.name(), LINK_STATUS.name()])
                    .map(|t| Input::new(t, Arrival::Batch).optional()),
            )
            .collect(),
        outputs: vec![Output::new(&LOGGER_PROGRESS)],
    },
    // It records the whole launch in its metadata: a new one starts a new file.
    reads: &["controller", "config"],
    source: source::LOGGER,
    realtime_only: false,
    beats: true,
    role: false,
};

pub struct LoggerPorts {
    progress: Publisher<Heartbeat>,
    wind: Subscriber<Wind>,
    reference: Subscriber<Reference>,
    setpoint: Subscriber<AttitudeSetpoint>,
    status: Subscriber<ControllerStatus>,
    attitude_status: Subscriber<ControllerStatus>,
    actuator: Subscriber<ActuatorCommand>,
    commands: Subscriber<GuidanceCommand>,
    link: Subscriber<LinkStatus>,
    /// `[sensors]` on: the plant's measurement, logged beside the truth.
    measurement: Option<Subscriber<Measurement>>,
    /// Which of the [`RECORDED`] topics the graph publishes (lockstep waits for those only).
    has: [bool; 6],
    steps: u64,
    dt_s: f64,
    previous: Cell<Option<VehicleState>>,
}

impl LoggerPorts {
    fn tick_topics(&self) -> Vec<&dyn Wakeable> {
        let mut topics: Vec<&dyn Wakeable> = vec![
            &self.wind,
            &self.reference,
            &self.setpoint,
            &self.status,
            &self.attitude_status,
            &self.actuator,
        ];
        topics.extend(self.measurement.iter().map(|m| m as &dyn Wakeable));
        topics
    }

    /// Lockstep: every sample of tick `j`, scored against state `j`.
    fn tick(&self, input: &mut LoggerInput, prev: &VehicleState, at: &At) -> anyhow::Result<()> {
        let j = prev.header.seq;
        let [w_on, m_on, status_on, p_on, a_status_on, a_on] = self.has;
        if let Some(m) = &self.measurement {
            input.measurement.push(at.exact(m, j)?);
        }
        if w_on {
            input.wind.push(at.exact(&self.wind, j)?);
        }
        let reference = if m_on {
            let r = at.exact(&self.reference, j)?;
            input.reference.push(r);
            r
        } else {
            Reference::default()
        };
        if status_on {
            input.status.push(at.exact(&self.status, j)?);
        }
        if p_on {
            input.setpoint.push(at.exact(&self.setpoint, j)?);
        }
        if a_status_on {
            input
                .attitude_status
                .push(at.exact(&self.attitude_status, j)?);
        }
        let actuator = if a_on {
            let a = at.exact(&self.actuator, j)?;
            input.actuator.push(a);
            a
        } else {
            ActuatorCommand::default()
        };
        input.scored = Some(Scored {
            tick: j,
            t: tick_time(j, self.dt_s),
            p: prev.p,
            p_ref: reference.p,
            thrust: actuator.thrust,
            torque: actuator.torque,
        });
        Ok(())
    }

    /// Real time: whatever arrived; the node scores it once each tick is answered.
    fn arrived(&self, input: &mut LoggerInput, at: &At) -> anyhow::Result<()> {
        input.wind = at.queued(&self.wind)?;
        input.reference = at.queued(&self.reference)?;
        input.setpoint = at.queued(&self.setpoint)?;
        input.status = at.queued(&self.status)?;
        input.actuator = at.queued(&self.actuator)?;
        input.attitude_status = at.queued(&self.attitude_status)?;
        input.link = at.queued(&self.link)?;
        if let Some(m) = &self.measurement {
            input.measurement = at.queued(m)?;
        }
        Ok(())
    }
}

/// Lockstep: the progress reported at state `k`, once per batch and at the END state: the last
/// tick recorded, which is `k - 1` (tick k is recorded at state k + 1), and none before the first.
/// The plant's back-pressure trusts it: a tick acked before it is recorded would let the inputs
/// published ahead overrun this node's queues.
fn lockstep_ack(k: u64, steps: u64) -> Option<u64> {
    if k >= steps {
        Some(k)
    } else if k.is_multiple_of(ACK_EVERY) {
        k.checked_sub(1)
    } else {
        None
    }
}

impl Process for LoggerNode {
    const KIND: &'static str = NODE.name;
    const EVERY_STATE: bool = true;
    type Ports = LoggerPorts;

    fn source(&self) -> u32 {
        NODE.source
    }

    fn state_queue(launch: &Launch) -> usize {
        let cfg = &launch.config;
        cfg.log.queue_depth(cfg.scenario.dt_s)
    }

    fn open(&self, sh: &Shell) -> anyhow::Result<LoggerPorts> {
        let cfg = &sh.launch().config;
        let depth = Self::state_queue(sh.launch());
        Ok(LoggerPorts {
            progress: sh.publisher(&LOGGER_PROGRESS)?,
            wind: sh.recorded(&WIND, depth)?,
            reference: sh.recorded(&REFERENCE, depth)?,
            setpoint: sh.recorded(&ATTITUDE_SETPOINT, depth)?,
            status: sh.recorded(&CONTROLLER_STATUS, depth)?,
            attitude_status: sh.recorded(&ATTITUDE_STATUS, depth)?,
            actuator: sh.recorded(&ACTUATOR, depth)?,
            commands: sh.recorded(&COMMAND, depth)?,
            link: sh.recorded(&LINK_STATUS, depth)?,
            measurement: (cfg.sensors.on())
                .then(|| sh.recorded(&MEASUREMENT, depth))
                .transpose()?,
            has: RECORDED.map(|t| sh.published(t)),
            steps: cfg.scenario.steps(),
            dt_s: cfg.scenario.dt_s,
            previous: Cell::new(None),
        })
    }

    fn outlets(p: &LoggerPorts) -> Vec<&dyn Outlet> {
        vec![&p.progress]
    }

    fn late(p: &LoggerPorts) -> Vec<&dyn Wakeable> {
        p.tick_topics()
    }

    fn read(p: &LoggerPorts, s: &VehicleState, at: &At) -> anyhow::Result<LoggerInput> {
        let k = s.header.seq;
        let mut input = LoggerInput {
            state: *s,
            commands: at.queued(&p.commands)?,
            ..Default::default()
        };
        if at.lockstep() {
            if let Some(prev) = p.previous.get().filter(|q| q.header.seq + 1 == k) {
                p.tick(&mut input, &prev, at)?;
            }
            p.previous.set(Some(*s));
            input.ack = lockstep_ack(k, p.steps);
        } else {
            p.arrived(&mut input, at)?;
            if k.is_multiple_of(ACK_EVERY) || s.header.flags & flags::END != 0 {
                input.ack = Some(k);
            }
        }
        Ok(input)
    }

    fn write(p: &LoggerPorts, ack: &Option<u64>) -> anyhow::Result<()> {
        if let Some(seq) = *ack {
            p.progress.publish(Heartbeat {
                header: Header {
                    seq,
                    ..Default::default()
                },
                pid: std::process::id(),
                state: 1,
                ticks: seq,
            })?;
        }
        Ok(())
    }

    fn finish(self, _: LoggerPorts) -> anyhow::Result<()> {
        LoggerNode::finish(self)
    }
}

/// `skyloop node logger`.
pub fn run(launch: &Launch, run_dir: &Path) -> anyhow::Result<()> {
    // A file-size limit (RLIMIT_FSIZE) must fail the write (EFBIG), which the recording handles,
    // instead of killing the logger by SIGXFSZ's default action.
    skyloop_runtime::signals::ignore_file_size_signal()?;
    shell::drive(launch, run_dir, LoggerNode::new(launch, run_dir)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_never_names_a_tick_not_yet_recorded() {
        let steps = 1000;
        assert_eq!(
            lockstep_ack(0, steps),
            None,
            "at state 0 nothing is recorded yet"
        );
        for k in 1..=steps {
            if let Some(acked) = lockstep_ack(k, steps) {
                // At state k the logger has recorded ticks 0..k (and at END, END itself).
                assert!(acked < k || k == steps, "state {k}: acked {acked}");
            }
        }
        assert_eq!(lockstep_ack(ACK_EVERY, steps), Some(ACK_EVERY - 1));
        assert_eq!(lockstep_ack(ACK_EVERY + 1, steps), None);
        assert_eq!(lockstep_ack(steps, steps), Some(steps));
    }
}
