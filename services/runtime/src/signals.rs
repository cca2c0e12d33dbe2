//! Signal dispositions a node sets for itself (termination is [`crate::shutdown`]'s).

use crate::error::{Result, RuntimeError};

/// Makes a write past a file-size limit (RLIMIT_FSIZE) fail with EFBIG, which the caller can
/// handle, instead of killing the process by SIGXFSZ's default action.
pub fn ignore_file_size_signal() -> Result<()> {
    // SAFETY: sets a signal's disposition to "ignore"; no handler runs.
    if unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) } == libc::SIG_ERR {
        return Err(RuntimeError::Io {
            action: "ignoring SIGXFSZ".into(),
            source: std::io::Error::last_os_error(),
        });
    }
    Ok(())
}
