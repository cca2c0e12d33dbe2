//! What a run leaves behind: the MCAP log of every topic, the time series of the paper's
//! figures, the tracking metrics, and the summary that `skyloop sim`, `skyloop run` and
//! `skyloop report` print alike. [`node`] is the logger node of a graph, [`process`] its entry.

#![forbid(unsafe_code)]

pub mod error;
pub mod join;
pub mod lost;
pub mod mcap_log;
pub mod metrics;
pub mod node;
pub mod process;
mod reading;
pub mod replay;
pub mod ros2msg;
pub mod run_log;
pub mod scene;
pub mod trace;

pub use error::LogError;
pub use lost::{LogLost, TopicLoss};
pub use mcap_log::{McapWriter, RunMetadata, WriterOptions};
pub use metrics::{Metrics, NonFinite, Rms, Summary, state_hash};
pub use reading::reading;
pub use replay::{TRACE_RATE_HZ, replay};
pub use run_log::{Recovery, RunLog, read_log};
pub use trace::{Trace, TraceRow};
