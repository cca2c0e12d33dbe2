//! Liveness: each node publishes a shared-types `Heartbeat` on `skyloop/<vehicle>/heartbeat`
//! at a fixed period. It is driven from the caller's loop — no thread, so a heartbeat means
//! "the loop is turning", which is what a supervisor wants to know. A loop that blocks should
//! bound its waits by [`HeartbeatPublisher::time_until_due`].

use std::time::Duration;

use skyloop_types::{Header, Heartbeat, flags, topics};

use crate::clock::monotonic_ns;
use crate::error::Result;
use crate::ports::Publisher;
use crate::runtime::Runtime;

/// The `state` field of a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum NodeStatus {
    Starting = 0,
    Running = 1,
    Failsafe = 2,
    Stopping = 3,
}

#[derive(Debug)]
pub struct HeartbeatPublisher {
    publisher: Publisher<Heartbeat>,
    source: u32,
    period_ns: u64,
    /// CLOCK_MONOTONIC time at which the next heartbeat is due; 0 = now.
    next_due_ns: u64,
    seq: u64,
}

impl HeartbeatPublisher {
    /// `source` is the node's `skyloop_types::source::*` id.
    pub fn new(runtime: &Runtime, source: u32, period: Duration) -> Result<Self> {
        Ok(Self {
            publisher: runtime.publisher(&topics::HEARTBEAT)?.for_supervision(),
            source,
            period_ns: period.as_nanos().min(u64::MAX as u128) as u64,
            next_due_ns: 0,
            seq: 0,
        })
    }

    /// Publishes if a heartbeat is due; returns whether it did. After a stall the next one is
    /// due a full period after this one (no burst of catch-up heartbeats).
    pub fn tick(&mut self, status: NodeStatus, ticks: u64) -> Result<bool> {
        let now = monotonic_ns();
        if now < self.next_due_ns {
            return Ok(false);
        }
        self.publish_now(status, ticks)?;
        self.next_due_ns = now.saturating_add(self.period_ns);
        Ok(true)
    }

    /// Publishes regardless of the period (e.g. on a status change or before exiting).
    pub fn publish_now(&mut self, status: NodeStatus, ticks: u64) -> Result<()> {
        self.seq += 1;
        self.publisher.publish(Heartbeat {
            header: Header {
                seq: self.seq,
                source: self.source,
                flags: flags::VALID,
                ..Header::default()
            },
            pid: std::process::id(),
            state: status as u32,
            ticks,
        })?;
        Ok(())
    }

    /// How long until the next heartbeat is due (zero if it is due now).
    pub fn time_until_due(&self) -> Duration {
        Duration::from_nanos(self.next_due_ns.saturating_sub(monotonic_ns()))
    }
}
