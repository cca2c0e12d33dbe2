//! One error type for everything a process shell can hit in the runtime. Every variant names
//! the service (or prefix) it concerns, so that a failing lockstep graph says *where* it broke.

use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A vehicle, topic, node name or prefix that cannot become an iceoryx2 name.
    #[error("invalid {what} {value:?}: {reason}")]
    InvalidName {
        what: &'static str,
        value: String,
        reason: String,
    },

    /// An option that contradicts the service limits (e.g. a buffer larger than the service allows).
    #[error("invalid option for {service}: {reason}")]
    InvalidOption { service: String, reason: String },

    /// iceoryx2 refused an operation; `action` says what we were doing and on what.
    #[error("{action}: {detail}")]
    Ipc { action: String, detail: String },

    /// Nothing with the wanted tick arrived in time (lockstep barrier).
    #[error(
        "timed out after {timeout:?} waiting for seq {seq} on {service} ({})",
        last.map_or("nothing received yet".to_string(), |l| format!("last received: seq {l}"))
    )]
    Timeout {
        service: String,
        seq: u64,
        timeout: Duration,
        /// The newest tick the subscriber had received: tells a producer that stopped (or was
        /// never woken) from a sample lost on the way.
        last: Option<u64>,
    },

    /// A later tick arrived before the wanted one: the wanted tick was skipped (a publisher
    /// ran ahead or samples overflowed the buffer). The later sample is kept for the next
    /// `Subscriber::next`/`latest`.
    #[error(
        "{service}: waited for seq {wanted} but seq {got} arrived first (tick {wanted} was skipped)"
    )]
    SeqSkipped {
        service: String,
        wanted: u64,
        got: u64,
    },

    /// SIGINT/SIGTERM (or `request_shutdown`) ended the wait.
    #[error("shutdown requested while waiting on {service}")]
    Shutdown { service: String },

    /// `WaitList::wait_for_seq` was given a subscriber that is not attached to it.
    #[error("{service} is not attached to this wait list")]
    NotAttached { service: String },

    /// A file-system or OS call failed.
    #[error("{action}: {source}")]
    Io {
        action: String,
        #[source]
        source: std::io::Error,
    },
}

impl RuntimeError {
    pub(crate) fn ipc(action: impl Into<String>, detail: impl std::fmt::Display) -> Self {
        Self::Ipc {
            action: action.into(),
            detail: detail.to_string(),
        }
    }

    pub(crate) fn io(action: impl Into<String>, source: std::io::Error) -> Self {
        Self::Io {
            action: action.into(),
            source,
        }
    }
}

pub type Result<T, E = RuntimeError> = std::result::Result<T, E>;
