//! Every `unsafe` of this crate, each with why it holds. The crate root denies `unsafe_code`
//! and allows it here alone, so it cannot spread: what nix or iceoryx2 leave unsafe is wrapped
//! once, in a safe function whose name says what it does.

use std::os::unix::process::CommandExt;
use std::process::Command;

use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction, signal};

/// Runs `handler` (`shutdown`'s) on `sig`, restarting interrupted system calls (`SA_RESTART`,
/// see `shutdown`) and blocking no other signal while it runs.
pub(crate) fn install_termination_handler(
    sig: Signal,
    handler: extern "C" fn(nix::libc::c_int),
) -> nix::Result<()> {
    let action = SigAction::new(
        SigHandler::Handler(handler),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    // SAFETY: the handler may interrupt any code of any thread, so it must be
    // async-signal-safe, and it is: it touches only atomics, errno, a `OnceLock` it reads
    // (`get` never blocks), write(2), signal(2) and raise(3); no allocation, no lock. The
    // disposition it replaces is nobody's: iceoryx2's own signal handling is disabled (see
    // `shutdown`), and the standard library installs no SIGINT/SIGTERM handler.
    unsafe { sigaction(sig, &action) }.map(drop)
}

/// Gives `sig` its default action back (for a termination signal: end the process).
/// Async-signal-safe: the termination handler calls it.
pub(crate) fn restore_default_action(sig: Signal) {
    // SAFETY: nix marks `signal` unsafe for the handler functions it can install; SIG_DFL
    // runs none of our code, so there is nothing whose safety could matter. It cannot fail
    // for a valid `Signal`, and a handler has no one to report to anyway.
    let _ = unsafe { signal(sig, SigHandler::SigDfl) };
}

/// Has SIGXFSZ ignored, so that a write past the file-size limit (RLIMIT_FSIZE) fails with
/// EFBIG instead of killing the process.
pub(crate) fn ignore_file_size_signal() -> nix::Result<()> {
    // SAFETY: as in `restore_default_action`: SIG_IGN runs none of our code. SIGXFSZ is only
    // ever raised by the kernel for a write past the limit, which then fails with EFBIG.
    unsafe { signal(Signal::SIGXFSZ, SigHandler::SigIgn) }.map(drop)
}

/// The explicit type name a sample's `#[derive(ZeroCopySend)]` gives it (`#[type_name(..)]`).
pub(crate) fn zero_copy_type_name<T: iceoryx2::prelude::ZeroCopySend>() -> &'static str {
    // SAFETY: the precondition iceoryx2 states for `type_name` is that every type carrying
    // this name, in every process and language, has the same memory layout. It is what the
    // name is for: the shared-types samples are `#[repr(C)]`, their sizes are checked at
    // compile time, and the `@vN` in the name changes with the layout (shared-types'
    // samples.rs). Calling it only reads a `&'static str`.
    unsafe { <T as iceoryx2::prelude::ZeroCopySend>::type_name() }
}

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

/// A sample's bytes as they lie in shared memory.
pub(crate) fn bytes_of<T: crate::Message>(s: &T) -> &[u8] {
    // SAFETY: every `Message` is a shared-types sample: `#[repr(C)]`, made of integers, floats
    // and arrays of them, with its padding named as `reserved` fields (its size is checked at
    // compile time), so all of its bytes are initialised; the slice borrows `s` and has its size.
    unsafe { std::slice::from_raw_parts((s as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// A sample's bytes, to be written in place (by a node in C).
pub(crate) fn bytes_of_mut<T: crate::Message>(s: &mut T) -> &mut [u8] {
    // SAFETY: as `bytes_of`; and any bit pattern is a valid value of every field (integers and
    // floats, no bool, enum or pointer), so whatever is written leaves a valid sample.
    unsafe { std::slice::from_raw_parts_mut((s as *mut T).cast::<u8>(), std::mem::size_of::<T>()) }
}
