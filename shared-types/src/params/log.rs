use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// The MCAP log: how its chunks are cut and compressed (docs/foxglove.md, "Log size", has the
/// measurements behind the defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogParams {
    /// zstd level of the chunks, 1 to 19; 0 writes them plain.
    pub zstd_level: u32,
    /// zstd's worker threads, which compress a chunk while the logger fills it; 0 compresses
    /// on the logger's own thread, which the lockstep graph then waits for.
    pub zstd_threads: u32,
    /// A chunk is closed at this many uncompressed KiB...
    pub chunk_kib: u64,
    /// ... or once it spans this much simulated time, s: the most a killed logger loses.
    pub chunk_span_s: f64,
    /// Real time: how long the logger may be kept from running (descheduled on a loaded
    /// machine, a slow disk) and lose nothing, s. Its queue of every topic holds this much of
    /// the topic at one sample a tick; what a longer stall loses is counted by topic and tick
    /// in the summary's and the log's `log_lost`.
    pub stall_budget_s: f64,
}

/// Room in a logger's queue besides the stall budget: the batch it is woken for (16 ticks) and
/// the ticks the nodes computing ahead publish early (32), rounded up.
const QUEUE_SLACK: usize = 64;

impl LogParams {
    /// The depth of the logger's queue of a topic published once a tick of `dt_s`.
    pub fn queue_depth(&self, dt_s: f64) -> usize {
        (self.stall_budget_s / dt_s).ceil() as usize + QUEUE_SLACK
    }

    /// The stall budget fits the deepest queue a topic allows at the physics step `dt_s`.
    pub fn check_queue(&self, path: &str, dt_s: f64) -> Result<(), ConfigError> {
        let most = (crate::topics::MAX_QUEUE_DEPTH - QUEUE_SLACK) as f64 * dt_s;
        check::in_range(path, "stall_budget_s", self.stall_budget_s, dt_s, most)
    }
}

impl Default for LogParams {
    fn default() -> Self {
        Self {
            zstd_level: 1,
            zstd_threads: 0,
            chunk_kib: 256,
            chunk_span_s: 0.1,
            stall_budget_s: 1.0,
        }
    }
}

impl Validate for LogParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::in_range(path, "zstd_level", f64::from(self.zstd_level), 0.0, 19.0)?;
        check::in_range(
            path,
            "zstd_threads",
            f64::from(self.zstd_threads),
            0.0,
            16.0,
        )?;
        check::in_range(path, "chunk_kib", self.chunk_kib as f64, 1.0, 65536.0)?;
        check::in_range(path, "chunk_span_s", self.chunk_span_s, 0.001, 10.0)
    }
}
