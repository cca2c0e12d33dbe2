//! Every `unsafe` of this crate, each with why it holds. The crate root denies `unsafe_code`
//! and allows it here alone, so it cannot spread: what nix leaves unsafe, or lacks, is
//! wrapped once, in a safe function whose name says what it does.

use std::ffi::c_int;
use std::sync::atomic::{AtomicBool, Ordering};

use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};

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
