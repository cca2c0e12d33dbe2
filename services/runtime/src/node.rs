//! The node interface: a core that is handed its inputs and a [`Clock`] and returns its outputs.
//! The same `step` runs behind shared memory (the shell loops of [`crate::shell`]) and in the
//! in-process runner, so the two give the same bits.

use skyloop_types::{Header, flags, tick_time};

/// The time a node is handed at each step. In lockstep only ticks count; in real time the wall
/// clock is there too, for what ages on it (a command's freshness).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// The tick this step computes.
    pub tick: u64,
    /// The physics period, s.
    pub dt_s: f64,
    /// Real time: CLOCK_MONOTONIC when the step began, ns. `None` in lockstep.
    pub wall_ns: Option<u64>,
}

impl Clock {
    /// A tick clock (lockstep, and the in-process runner).
    pub fn tick(tick: u64, dt_s: f64) -> Self {
        Self {
            tick,
            dt_s,
            wall_ns: None,
        }
    }

    /// A wall clock at tick `tick` (real time).
    pub fn wall(tick: u64, dt_s: f64) -> Self {
        Self {
            tick,
            dt_s,
            wall_ns: Some(crate::monotonic_ns()),
        }
    }

    /// Simulated time of the tick, s.
    pub fn t_s(&self) -> f64 {
        tick_time(self.tick, self.dt_s)
    }

    /// The header of a sample of this tick from `source` (valid, no other flag).
    pub fn header(&self, source: u32) -> Header {
        Header {
            seq: self.tick,
            t_sim_ns: (self.t_s() * 1e9).round() as u64,
            t_pub_ns: 0,
            source,
            flags: flags::VALID,
        }
    }
}

/// A node's core: what it makes of one tick's inputs. No shared memory, no waiting: the shell
/// reads `Input` from its ports and writes `Output` to them.
pub trait Node {
    type Input;
    type Output;
    fn step(&mut self, clock: &Clock, input: &Self::Input) -> Self::Output;
}
