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

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

use iceoryx2::prelude::{FileDescriptor, FileDescriptorBased, SynchronousMultiplexing};

use crate::error::{Result, RuntimeError};

static SHUTDOWN: AtomicBool = AtomicBool::new(false);
/// Write end of the wake pipe, read by the signal handler (an atomic: async-signal-safe).
static WAKE_WRITE_FD: AtomicI32 = AtomicI32::new(-1);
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

/// Ask the process to stop as a signal would: sets the flag and wakes every waiter.
/// Process-wide and irreversible — meant for a shell's own fatal conditions, not for tests
/// that share a process with others.
pub fn request_shutdown() {
    SHUTDOWN.store(true, Ordering::SeqCst);
    wake_all();
}

fn wake_all() {
    let fd = WAKE_WRITE_FD.load(Ordering::SeqCst);
    if fd >= 0 {
        let byte = 1u8;
        // SAFETY: writing one byte from a valid buffer; a full pipe (EAGAIN) is fine since it
        // is then readable already.
        unsafe { libc::write(fd, (&byte as *const u8).cast(), 1) };
    }
}

extern "C" fn on_termination_signal(signal: libc::c_int) {
    // Only async-signal-safe calls here: atomics, write, sigaction (via signal), raise.
    // SAFETY: __errno_location returns this thread's errno; we restore it so the
    // interrupted code does not see our write's errno.
    let errno = unsafe { *libc::__errno_location() };
    if SHUTDOWN.swap(true, Ordering::SeqCst) {
        // Second request: the process did not stop after the first, let the default act.
        unsafe {
            libc::signal(signal, libc::SIG_DFL);
            libc::raise(signal);
        }
    }
    wake_all();
    unsafe { *libc::__errno_location() = errno };
}

fn create_pipe_and_handlers() -> std::result::Result<WakePipe, String> {
    let mut fds = [-1 as libc::c_int; 2];
    // SAFETY: `fds` has room for the two descriptors pipe2 writes.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC | libc::O_NONBLOCK) } != 0 {
        return Err(format!("pipe2: {}", std::io::Error::last_os_error()));
    }
    let read = FileDescriptor::new(fds[0]).ok_or("pipe2 returned an invalid read end")?;
    WAKE_WRITE_FD.store(fds[1], Ordering::SeqCst);

    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction is a valid starting point; we set handler, mask and flags.
        let mut action: libc::sigaction = unsafe { std::mem::zeroed() };
        action.sa_sigaction = on_termination_signal as extern "C" fn(libc::c_int) as usize;
        action.sa_flags = libc::SA_RESTART;
        unsafe { libc::sigemptyset(&mut action.sa_mask) };
        if unsafe { libc::sigaction(signal, &action, std::ptr::null_mut()) } != 0 {
            return Err(format!(
                "sigaction({signal}): {}",
                std::io::Error::last_os_error()
            ));
        }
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
