//! Every `unsafe` of this crate, each with why it holds. The crate root denies `unsafe_code`
//! and allows it here alone.

use nix::errno::Errno;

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
