//! What starts a node's ticks and what becomes of its output (`Pace`), and the one loop that
//! flies every node alike (`fly`): waiting, freshness, the lockstep barrier, heartbeats, the end
//! of the flight.

use std::time::{Duration, Instant};

use anyhow::bail;
use skyloop_types::{Heartbeat, VehicleState, flags};

use super::{
    At, HEARTBEAT_PERIOD, Process, Shell, Ticked, blame, drain_batch_wakeups, logger_must_have,
};
use crate::node::Clock;
use crate::stats::IpcCounts;
use crate::{RuntimeError, Subscriber, WaitList, WaitOutcome, Waiter, Wakeable};

/// What starts a node's ticks and what becomes of its output, the one difference between the
/// graph's nodes: the plant owns the flight's time ([`Owning`]), every other node reacts to
/// its states ([`Reacting`]).
pub(super) trait Pace<N: Process> {
    fn first_tick(&self) -> u64;
    /// Begins tick `k`: the state its step answers; `None` once the flight is over or shutdown
    /// is requested.
    fn begin(
        &mut self,
        fl: &mut Flight,
        ports: &N::Ports,
        k: u64,
    ) -> anyhow::Result<Option<VehicleState>>;
    /// Reads the step's input; `None` on shutdown.
    fn read(
        &mut self,
        _: &Flight,
        ports: &N::Ports,
        state: &VehicleState,
        at: &At,
    ) -> anyhow::Result<Option<N::Input>> {
        Ok(Some(N::read(ports, state, at)?))
    }
    fn end(&mut self, ports: &N::Ports, out: N::Output) -> anyhow::Result<()>;
    /// After the loop, which stopped before tick `k`.
    fn land(&mut self, _: &Flight, _: &N::Ports, _: u64) -> anyhow::Result<()> {
        Ok(())
    }
}

/// What a pace is handed: the shell, the main wait list and the run's figures.
pub(super) struct Flight<'s, 'l, 'w> {
    sh: &'s mut Shell,
    waits: &'l WaitList<'w>,
    lockstep: bool,
    steps: u64,
    dt_s: f64,
}

impl Flight<'_, '_, '_> {
    fn clock(&self, tick: u64) -> Clock {
        if self.lockstep {
            Clock::tick(tick, self.dt_s)
        } else {
            Clock::wall(tick, self.dt_s)
        }
    }
}

/// The one loop behind every node, in both modes: a tick begins ([`Pace::begin`]), its inputs
/// are read at that tick ([`At`]), the core steps on the tick's [`Clock`], its output goes out
/// ([`Pace::end`]), and the node beats.
pub(super) fn fly<N: Process, P: Pace<N>>(
    sh: &mut Shell,
    ports: &N::Ports,
    node: &mut N,
    pace: &mut P,
    attached: &[&dyn Wakeable],
) -> anyhow::Result<()> {
    let lockstep = sh.lockstep();
    let (mut waiter, mut late_waiter) = (Waiter::new()?.spinning(sh.spin()), Waiter::new()?);
    let waits = waiter.attach(attached)?;
    let late_ports = if lockstep { N::late(ports) } else { Vec::new() };
    let late = late_waiter.attach(&late_ports)?;
    let timeout = sh.tick_timeout;
    let scenario = &sh.launch.config.scenario;
    let (steps, dt_s) = (scenario.steps(), scenario.dt_s);
    let lead = if lockstep { N::LEAD } else { 0 };
    let nodes = sh.launch.nodes.clone();
    let at = |tick| At {
        nodes: &nodes,
        waits: &waits,
        late: (!late_ports.is_empty()).then_some(&late),
        tick,
        lockstep,
        timeout,
    };
    let start = IpcCounts::now();
    let mut fl = Flight {
        sh,
        waits: &waits,
        lockstep,
        steps,
        dt_s,
    };
    // A node computing ahead sends its first ticks before the first state.
    for tick in 0..lead.min(steps) {
        let input = N::read(ports, &VehicleState::default(), &at(tick))?;
        N::write(ports, &node.step(&fl.clock(tick), &input))?;
    }
    let mut k = pace.first_tick();
    while let Some(state) = pace.begin(&mut fl, ports, k)? {
        k = state.header.seq;
        // ... and has nothing left to compute for the last ticks.
        if k + lead < steps || lead == 0 {
            let Some(input) = pace.read(&fl, ports, &state, &at(k))? else {
                break;
            };
            let out = node.step(&fl.clock(k + lead), &input);
            pace.end(ports, out)?;
        }
        drain_batch_wakeups(&late_ports, k)?;
        fl.sh.beat(k)?;
        if state.header.flags & flags::END != 0 {
            break;
        }
        k += 1;
    }
    pace.land(&fl, ports, k)?;
    drop((waits, late));
    sh.write_ipc_counts(start)
}

/// Every node but the plant: a tick begins with its state.
pub(super) struct Reacting<'p> {
    pub(super) state: &'p Subscriber<VehicleState>,
    /// Lockstep: what the node sleeps on instead of the state ([`Process::trigger`]).
    pub(super) trigger: Option<&'p dyn Wakeable>,
}

impl<N: Process> Pace<N> for Reacting<'_> {
    fn first_tick(&self) -> u64 {
        0
    }

    fn begin(
        &mut self,
        fl: &mut Flight,
        _: &N::Ports,
        k: u64,
    ) -> anyhow::Result<Option<VehicleState>> {
        let timeout = fl.sh.tick_timeout;
        let s = loop {
            if fl.lockstep {
                // The last state (END, tick `steps`) is answered by no one.
                let state = self
                    .trigger
                    .filter(|_| k < fl.steps)
                    .map_or(Ok(()), |t| fl.waits.wait_on(t, k, timeout))
                    .and_then(|()| fl.waits.wait_for_seq(self.state, k, timeout));
                match state {
                    Ok(s) => break s,
                    Err(RuntimeError::Shutdown { .. }) => return Ok(None),
                    Err(e) => return Err(blame(&fl.sh.launch.nodes, e)),
                }
            }
            // Bounded by the heartbeat period: a node whose input stops (the plant is down)
            // must keep beating, or the launcher would report it stalled.
            match fl.waits.wait(timeout.min(HEARTBEAT_PERIOD))? {
                WaitOutcome::Shutdown => return Ok(None),
                WaitOutcome::TimedOut => fl.sh.beat(k)?,
                WaitOutcome::Ready(_) => {
                    let s = if N::EVERY_STATE {
                        self.state.next()?
                    } else {
                        self.state.latest()?
                    };
                    if let Some(s) = s {
                        break s;
                    }
                }
            }
        };
        // The END state ends the flight; only the logger records it.
        let end = s.header.flags & flags::END != 0;
        Ok((!end || N::EVERY_STATE).then_some(s))
    }

    fn end(&mut self, ports: &N::Ports, out: N::Output) -> anyhow::Result<()> {
        N::write(ports, &out)
    }
}

/// The plant: a tick begins with the state it publishes, and its step's output is the next.
pub(super) struct Owning<'p, O> {
    /// Lockstep with a logger: its progress, which the plant stays at most [`LOGGER_SLACK`]
    /// ticks ahead of.
    pub(super) logger: Option<(WaitList<'p>, &'p Subscriber<Heartbeat>)>,
    pub(super) logged: Option<u64>,
    /// The output of the tick that begins next.
    pub(super) out: O,
    pub(super) first_tick: u64,
    /// Real time: when the first tick began; tick k's period ends k + 1 periods later.
    pub(super) start: Instant,
}

impl<O> Owning<'_, O> {
    /// Lockstep: waits until the logger has recorded tick `upto`; `false` on shutdown.
    fn await_logger(&mut self, upto: u64, timeout: Duration) -> anyhow::Result<bool> {
        let Some((from_logger, progress)) = &self.logger else {
            return Ok(true);
        };
        while self.logged.is_none_or(|l| l < upto) {
            match from_logger.wait(timeout)? {
                WaitOutcome::Ready(_) => {
                    self.logged = progress.latest()?.map(|p| p.ticks).or(self.logged)
                }
                WaitOutcome::TimedOut => bail!(
                    "the logger stopped reporting progress at tick {:?}, wanted {upto}",
                    self.logged
                ),
                WaitOutcome::Shutdown => return Ok(false),
            }
        }
        Ok(true)
    }
}

impl<N: Process> Pace<N> for Owning<'_, N::Output>
where
    N::Output: Ticked,
{
    fn first_tick(&self) -> u64 {
        self.first_tick
    }

    fn begin(
        &mut self,
        fl: &mut Flight,
        ports: &N::Ports,
        k: u64,
    ) -> anyhow::Result<Option<VehicleState>> {
        if k >= fl.steps {
            return Ok(None);
        }
        if let Some(l) = logger_must_have(k)
            && !self.await_logger(l, fl.sh.tick_timeout)?
        {
            return Ok(None);
        }
        N::write(ports, &self.out)?;
        Ok(Some(*self.out.state()))
    }

    fn read(
        &mut self,
        fl: &Flight,
        ports: &N::Ports,
        state: &VehicleState,
        at: &At,
    ) -> anyhow::Result<Option<N::Input>> {
        if fl.lockstep {
            return Ok(Some(N::read(ports, state, at)?));
        }
        // Real time: the newest inputs when the tick's period is out.
        let period = Duration::from_secs_f64(fl.dt_s);
        let deadline = self.start + period * ((at.tick() - self.first_tick) as u32 + 1);
        loop {
            let input = N::read(ports, state, at)?;
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(Some(input));
            }
            if let WaitOutcome::Shutdown = fl.waits.wait(left)? {
                return Ok(None);
            }
        }
    }

    fn end(&mut self, _: &N::Ports, out: N::Output) -> anyhow::Result<()> {
        self.out = out;
        Ok(())
    }

    /// After the last tick its state goes out flagged END, and must reach the logger before
    /// this publisher (and its samples) go away.
    fn land(&mut self, fl: &Flight, ports: &N::Ports, k: u64) -> anyhow::Result<()> {
        if k < fl.steps {
            return Ok(());
        }
        self.out.state_mut().header.flags |= flags::END;
        N::write(ports, &self.out)?;
        self.await_logger(fl.steps, fl.sh.tick_timeout)?;
        Ok(())
    }
}
