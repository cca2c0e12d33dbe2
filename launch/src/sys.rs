//! Every `unsafe` of this crate, each with why it holds. The crate root denies `unsafe_code`
//! and allows it here alone, so it cannot spread: what nix leaves unsafe, or lacks, is
//! wrapped once, in a safe function whose name says what it does.

use std::ffi::c_int;
use std::os::unix::process::CommandExt;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};

use nix::errno::Errno;
use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};

/// Has the child that `cmd` starts receive SIGTERM when the thread that starts it ends, so
/// that no child outlives a launcher (or bench) that was itself killed.
pub(crate) fn terminate_with_parent(cmd: &mut Command) {
    // SAFETY: the closure runs in the forked child before exec, where the parent's other
    // threads are gone and may have left locks held (the allocator's among them), so only
    // async-signal-safe calls are sound there. It makes one: prctl(2), through a nix wrapper
    // that allocates nothing and takes no lock. Its result is ignored as it always was: a
    // child that cannot have it still runs, as an orphan if the parent dies first.
    unsafe {
        cmd.pre_exec(|| {
            let _ = nix::sys::prctl::set_pdeathsig(Signal::SIGTERM);
            Ok(())
        });
    }
}

/// Set by SIGHUP, cleared by [`take_hangup`].
static HANGUP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_hangup(_: c_int) {
    HANGUP.store(true, Ordering::SeqCst);
}

/// Notes SIGHUP instead of ending the process by it (see [`take_hangup`]), restarting the
/// system calls it interrupts (`SA_RESTART`). Children get the default action back on exec.
pub(crate) fn install_hangup_handler() -> nix::Result<()> {
    let action = SigAction::new(
        SigHandler::Handler(on_hangup),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    // SAFETY: the handler may interrupt any code of any thread, so it must be
    // async-signal-safe, and it is: it only stores an atomic. The disposition it replaces is
    // the default one; nothing in the process relies on it.
    unsafe { sigaction(Signal::SIGHUP, &action) }.map(drop)
}

/// Whether SIGHUP arrived since the last call.
pub(crate) fn take_hangup() -> bool {
    HANGUP.swap(false, Ordering::SeqCst)
}

/// A scheduling policy for [`set_scheduler`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Policy {
    /// Real time, first in first out.
    Fifo,
    /// The normal time-sharing policy.
    Other,
}

/// Sets the calling thread's scheduling policy and priority (threads and children created
/// later inherit them). Neither nix nor rustix wrap sched_setscheduler(2), hence libc here.
pub(crate) fn set_scheduler(policy: Policy, priority: i32) -> nix::Result<()> {
    let policy = match policy {
        Policy::Fifo => libc::SCHED_FIFO,
        Policy::Other => libc::SCHED_OTHER,
    };
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 is the calling thread; `param` is a valid sched_param that outlives the
    // call, which only reads it. Policy and priority are checked by the kernel (EINVAL, EPERM).
    Errno::result(unsafe { libc::sched_setscheduler(0, policy, &param) }).map(drop)
}
