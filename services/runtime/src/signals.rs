//! Signal dispositions a shell sets for itself, beyond the SIGINT/SIGTERM handling that
//! [`Runtime::new`](crate::Runtime::new) installs (see [`shutdown_requested`](crate::shutdown_requested)).

use std::process::Command;

use crate::error::{Result, RuntimeError};

/// Has a write past the process's file-size limit (RLIMIT_FSIZE) fail with EFBIG, which the
/// writer can handle, instead of SIGXFSZ's default action killing the process. Process-wide,
/// and inherited by children.
pub fn ignore_file_size_signal() -> Result<()> {
    crate::sys::ignore_file_size_signal()
        .map_err(|e| RuntimeError::io("ignoring SIGXFSZ", e.into()))
}

/// Has the child that `cmd` starts receive SIGTERM when the thread that starts it ends, so that
/// no child outlives the launcher (or the bench) that started it, even when that was killed.
pub fn terminate_with_parent(cmd: &mut Command) {
    crate::sys::terminate_with_parent(cmd);
}
