//! What a run leaves behind: the time series of the paper's figures, the tracking metrics,
//! and the summary that `skyloop sim`, `skyloop run` and `skyloop report` print alike.

pub mod metrics;
pub mod trace;

pub use metrics::{Metrics, Rms, Summary};
pub use trace::{Trace, TraceRow};
