//! skyloop-runtime: everything a process shell shares, and the only crate that touches
//! iceoryx2 (0.10) directly.
//!
//! * [`Runtime`] — the process's node, configured by [`NodeOptions`] (vehicle, run prefix,
//!   name); services are named `skyloop/<vehicle>/<topic>`.
//! * [`Publisher`] / [`Subscriber`] — typed ports for the shared-types samples; publishing
//!   stamps `header.t_pub_ns` ([`monotonic_ns`]; `publish_stamped` returns it) and wakes
//!   subscribers through a paired event service; `next_with` reads a large sample in place.
//! * [`Waiter`] / [`WaitList`] — blocking waits with timeouts on an iceoryx2 WaitSet, and the
//!   lockstep barrier [`WaitList::wait_for_seq`] ([`wait_for_seq`] one-shot).
//! * [`HeartbeatPublisher`] — liveness from the caller's loop.
//! * [`shutdown_requested`] — SIGINT/SIGTERM, which also wake every wait.
//! * [`init_tracing`] — RUST_LOG, compact, stderr.
//! * [`node::Node`] and [`node::Clock`] — the interface of every node's core; [`shell`] — the
//!   loops that drive a node behind shared memory in lockstep and in real time.
//! * [`launch::Launch`] — the resolved launch every node of a run reads; [`graph`] — who reads
//!   and writes which topic, from the nodes' declarations, and the checks of a graph.
//! * [`contract`] — the node contract as a library: a node whose ports its declaration gives,
//!   stepping a function per tick (what the Python and C bindings run); [`sample`] — every
//!   sample type, chosen by name at run time.
//! * [`stats`] — latency histograms from monotonic stamps.
//! * [`cleanup_dead_nodes`] / [`remove_prefix_files`] — resource hygiene for a prefix;
//!   [`reclaim_stale_runs`] for what crashed runs of a vehicle left.
//!
//! A shell's loop, in lockstep:
//!
//! ```no_run
//! use std::time::Duration;
//! use skyloop_runtime::*;
//! use skyloop_types::{ActuatorCommand, VehicleState, source, topics};
//!
//! fn main() -> Result<()> {
//!     init_tracing("attitude");
//!     let rt = Runtime::new(NodeOptions::new("uav1", "sl-run42_", "attitude"))?;
//!     let state = rt.subscriber(&topics::STATE)?;
//!     let actuator = rt.publisher(&topics::ACTUATOR)?;
//!     let mut heartbeat = HeartbeatPublisher::new(&rt, source::ATTITUDE, Duration::from_millis(500))?;
//!     let mut waiter = Waiter::new()?;
//!     let inputs = waiter.attach(&[&state])?;
//!     let mut k = 0;
//!     while !shutdown_requested() {
//!         heartbeat.tick(NodeStatus::Running, k)?;
//!         let budget = heartbeat.time_until_due().max(Duration::from_millis(1));
//!         let s = match inputs.wait_for_seq(&state, k, budget) {
//!             Ok(s) => s,
//!             Err(RuntimeError::Timeout { .. }) => continue, // only the heartbeat was due
//!             Err(RuntimeError::Shutdown { .. }) => break,
//!             Err(e) => return Err(e),
//!         };
//!         let mut out = ActuatorCommand::default(); // = core.step(&s, dt)
//!         out.header = s.header;
//!         actuator.publish(out)?;
//!         k += 1;
//!     }
//!     Ok(())
//! }
//! ```

// What nix and iceoryx2 leave unsafe is wrapped once, in `sys`; nowhere else.
#![deny(unsafe_code)]

mod clock;
pub mod contract;
mod error;
pub mod graph;
mod heartbeat;
mod hygiene;
pub mod launch;
mod logging;
mod message;
pub mod names;
pub mod node;
mod ports;
mod runtime;
pub mod sample;
pub mod shell;
mod shutdown;
pub mod signals;
pub mod stats;
#[allow(unsafe_code)]
mod sys;
mod wait;

pub use clock::{RateLimiter, monotonic_ns};
pub use error::{Result, RuntimeError};
pub use heartbeat::{HeartbeatPublisher, NodeStatus};
pub use hygiene::{
    CleanupReport, SHM_DIR, cleanup_dead_nodes, list_prefix_files, reclaim_stale_runs,
    remove_prefix_files,
};
pub use logging::init_tracing;
pub use message::{HasHeader, Message, type_name};
pub use names::unique_prefix;
pub use ports::{BATCH_TICKS, Publisher, ServiceLimits, Subscriber, SubscriberOptions, Wake};
pub use runtime::{NodeOptions, Runtime};
pub use shutdown::{
    install_shutdown_handler, request_shutdown, shutdown_requested, shutdown_signal,
};
pub use wait::{MAX_ATTACHED, ReadySet, WaitList, WaitOutcome, Waiter, Wakeable, wait_for_seq};
