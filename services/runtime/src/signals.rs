//! Signal dispositions a shell sets for itself, beyond the SIGINT/SIGTERM handling that
//! [`Runtime::new`](crate::Runtime::new) installs (see [`shutdown_requested`](crate::shutdown_requested)).

use crate::error::{Result, RuntimeError};

/// Has a write past the process's file-size limit (RLIMIT_FSIZE) fail with EFBIG, which the
/// writer can handle, instead of SIGXFSZ's default action killing the process. Process-wide,
/// and inherited by children.
pub fn ignore_file_size_signal() -> Result<()> {
    crate::sys::ignore_file_size_signal()
        .map_err(|e| RuntimeError::io("ignoring SIGXFSZ", e.into()))
}
