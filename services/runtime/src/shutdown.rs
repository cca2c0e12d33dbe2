//! Clean shutdown on SIGINT/SIGTERM: a process-wide flag plus a self-pipe that wakes every
//! blocked [`WaitList`](crate::WaitList).
//!
//! Why not iceoryx2's own signal handling: in 0.10 it keeps only the *last* signal in one
//! slot that is cleared when read (`SignalHandler::termination_requested()` swaps it out), so
//! whichever caller looks first consumes a Ctrl-C and everyone else misses it; it also
//! installs handlers for a dozen signals at once (SIGTSTP, SIGQUIT, SIGUSR1, SIGCONT, …),
//! and its wake-up is an `EINTR`, which only reaches the thread the kernel picked for the
//! signal. So every iceoryx2 WaitSet and Node this crate creates uses
//! `SignalHandlingMode::Disabled`, which keeps iceoryx2 from installing anything, and this
//! module owns SIGINT and SIGTERM:
//!
//! * the handler sets a sticky flag ([`shutdown_requested`]) and writes one byte to a
//!   non-blocking pipe whose read end is attached to every WaitSet, so any thread blocked in
//!   a wait wakes at once, whichever thread took the signal, with no window between
//!   "checked the flag" and "went to sleep";
//! * the pipe is never drained: once shutdown is requested every later wait returns
//!   immediately;
//! * a second SIGINT/SIGTERM restores the default action and re-raises it, so a process
//!   stuck outside a wait can still be stopped from the keyboard (its shared-memory files are
//!   then left for [`cleanup_dead_nodes`](crate::cleanup_dead_nodes)).
//!
//! `SA_RESTART` is set so unrelated blocking calls elsewhere in the process (file reads,
//! `Child::wait`) are restarted rather than failing with `EINTR`; `epoll_wait` is never
//! restarted by the kernel, so waits still return and re-check the flag.

use std::ffi::c_int;
use std::os::fd::{IntoRawFd, OwnedFd};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};
use nix::errno::Errno;
use nix::fcntl::OFlag;
use nix::sys::signal::{Signal, raise};

use crate::error::{Result, RuntimeError};
use crate::sys;

static SHUTDOWN: AtomicBool = AtomicBool::new(false);
/// The first SIGINT or SIGTERM taken (0: none), for the exit code a stopped run gives.
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Write end of the wake pipe. The signal handler reads it: `OnceLock::get` never blocks, and it
/// is set before the handler is installed.
static WAKE_WRITE: OnceLock<OwnedFd> = OnceLock::new();
static WAKE_PIPE: OnceLock<std::result::Result<WakePipe, String>> = OnceLock::new();

/// The read end of the self-pipe, attachable to an iceoryx2 WaitSet.
#[derive(Debug)]
pub(crate) struct WakePipe {
    read: FileDescriptor,
}

impl FileDescriptorBased for WakePipe {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.read
    }
}

impl SynchronousMultiplexing for WakePipe {}

/// True once SIGINT or SIGTERM arrived (or [`request_shutdown`] was called). Sticky.
pub fn shutdown_requested() -> bool {
    SHUTDOWN.load(Ordering::SeqCst)
}

/// The signal that requested the shutdown, if one did (not [`request_shutdown`]).
pub fn shutdown_signal() -> Option<Signal> {
    Signal::try_from(SIGNAL.load(Ordering::SeqCst)).ok()
}

/// Ask the process to stop as a signal would: sets the flag and wakes every waiter.
/// Process-wide and irreversible — meant for a shell's own fatal conditions, not for tests
/// that share a process with others.
pub fn request_shutdown() {
    SHUTDOWN.store(true, Ordering::SeqCst);
    wake_all();
}

fn wake_all() {
    if let Some(fd) = WAKE_WRITE.get() {
        // A full pipe (EAGAIN) is fine: it is then readable already.
        let _ = nix::unistd::write(fd, &[1u8]);
    }
}

/// The SIGINT/SIGTERM handler. It runs wherever the signal lands, so only async-signal-safe
/// calls here: atomics, errno, `OnceLock::get`, write, signal, raise
/// (`sys::install_termination_handler` relies on it).
extern "C" fn on_termination_signal(signal: c_int) {
    // Restored on the way out, so the interrupted code does not see our write's errno.
    let errno = Errno::last_raw();
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    if SHUTDOWN.swap(true, Ordering::SeqCst) {
        // Second request: the process did not stop after the first, let the default act.
        if let Ok(signal) = Signal::try_from(signal) {
            sys::restore_default_action(signal);
            let _ = raise(signal);
        }
    }
    wake_all();
    Errno::set_raw(errno);
}

fn create_pipe_and_handlers() -> std::result::Result<WakePipe, String> {
    let (read, write) = nix::unistd::pipe2(OFlag::O_CLOEXEC | OFlag::O_NONBLOCK)
        .map_err(|e| format!("pipe2: {}", std::io::Error::from(e)))?;
    // iceoryx2's descriptor owns the read end from here on.
    let read =
        FileDescriptor::new(read.into_raw_fd()).ok_or("pipe2 returned an invalid read end")?;
    WAKE_WRITE
        .set(write)
        .map_err(|_| "the wake pipe exists already")?;

    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        sys::install_termination_handler(signal, on_termination_signal).map_err(|e| {
            format!(
                "sigaction({}): {}",
                signal as c_int,
                std::io::Error::from(e)
            )
        })?;
    }
    Ok(WakePipe { read })
}

/// Install the SIGINT/SIGTERM handler and the wake pipe. Idempotent; [`Runtime::new`](crate::Runtime::new)
/// and [`Waiter::new`](crate::Waiter::new) call it, so shells need not.
pub fn install_shutdown_handler() -> Result<()> {
    wake_pipe().map(|_| ())
}

pub(crate) fn wake_pipe() -> Result<&'static WakePipe> {
    match WAKE_PIPE.get_or_init(create_pipe_and_handlers) {
        Ok(pipe) => Ok(pipe),
        Err(reason) => Err(RuntimeError::io(
            "installing the SIGINT/SIGTERM handler",
            std::io::Error::other(reason.clone()),
        )),
    }
}
