//! Blocking waits: an iceoryx2 WaitSet (epoll) over the subscribers' listeners plus the
//! shutdown pipe, with timeouts. A wait sleeps in the kernel until a publisher notifies,
//! the timeout passes, or a termination signal arrives; it never sleeps-and-polls.
//!
//! Two types because an iceoryx2 WaitSet hands out guards that borrow it: the [`Waiter`]
//! owns the WaitSet, the [`WaitList`] holds the attachments and borrows the waiter and the
//! subscribers. Attaching once and waiting many times keeps the `epoll_ctl` calls out of
//! the loop:
//!
//! ```no_run
//! # use skyloop_runtime::*;
//! # use skyloop_types::{VehicleState, Reference, topics};
//! # use std::time::Duration;
//! # fn demo(rt: &Runtime) -> Result<()> {
//! let state = rt.subscriber(&topics::STATE)?;
//! let reference = rt.subscriber(&topics::REFERENCE)?;
//! let mut waiter = Waiter::new()?;
//! let inputs = waiter.attach(&[&state, &reference])?;
//! for k in 0..1000 {
//!     let s = inputs.wait_for_seq(&state, k, Duration::from_secs(5))?;   // lockstep barrier
//!     let r = inputs.wait_for_seq(&reference, k, Duration::from_secs(5))?;
//!     // ... step the core, publish the output stamped k
//! }
//! # Ok(()) }
//! ```

use std::cell::Cell;
use std::os::fd::{AsFd, AsRawFd};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

use crate::error::{Result, RuntimeError};
use crate::message::Message;
use crate::ports::Subscriber;
use crate::shutdown::{self, shutdown_requested};

mod sealed {
    use super::*;

    /// What a WaitList needs from a port. Sealed: only this crate's subscribers qualify, so
    /// no iceoryx2 type leaks into the public API.
    pub trait Sealed {
        fn listener(&self) -> &Listener<ipc::Service>;
        fn drain_wakeups(&self) -> Result<()>;
        fn has_samples(&self) -> Result<bool>;
        fn service_name(&self) -> &str;
        fn last_seq(&self) -> Option<u64>;
        fn polled(&self) -> bool;
    }
}
use sealed::Sealed;

/// Something a [`WaitList`] can wait on: any [`Subscriber`].
pub trait Wakeable: Sealed {}

impl<T: Message> Sealed for Subscriber<T> {
    fn listener(&self) -> &Listener<ipc::Service> {
        Subscriber::listener(self)
    }
    fn drain_wakeups(&self) -> Result<()> {
        Subscriber::drain_wakeups(self)
    }
    fn has_samples(&self) -> Result<bool> {
        Subscriber::has_samples(self)
    }
    fn service_name(&self) -> &str {
        Subscriber::service_name(self)
    }
    fn last_seq(&self) -> Option<u64> {
        Subscriber::last_seq(self)
    }
    fn polled(&self) -> bool {
        Subscriber::wake(self) == crate::Wake::Polled
    }
}

impl<T: Message> Wakeable for Subscriber<T> {}

/// Most subscribers one WaitList takes (the width of [`ReadySet`]).
pub const MAX_ATTACHED: usize = 64;

/// Which attached subscribers (by their index in the `attach` slice) have unread samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReadySet(u64);

impl ReadySet {
    pub fn contains(&self, index: usize) -> bool {
        index < MAX_ATTACHED && self.0 & (1 << index) != 0
    }
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
    pub fn len(&self) -> usize {
        self.0.count_ones() as usize
    }
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        (0..MAX_ATTACHED).filter(|i| self.contains(*i))
    }
    fn insert(&mut self, index: usize) {
        self.0 |= 1 << index;
    }
}

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// These subscribers have unread samples.
    Ready(ReadySet),
    /// The timeout passed with nothing to read.
    TimedOut,
    /// SIGINT/SIGTERM arrived (or `request_shutdown`): wind down.
    Shutdown,
}

/// A wait for a [`crate::Wake::Polled`] subscriber re-checks this often: its sample is due, but
/// the batch notification that would announce it may be up to a batch away, and a producer that
/// is behind (or a reply that overtook it) would leave the wait asleep. The check costs a
/// wake-up only then, since such an input is there already when it is read.
pub const BATCH_POLL: Duration = Duration::from_millis(1);

/// Every other blocked wait re-checks this often, as iceoryx2 0.10's listener can lose
/// wake-ups. It coalesces notifications: a notifier that finds the listener flagged "notified"
/// sends nothing. A drain that clears the flag and then empties the socket can run while a
/// notification lands between the two; the flag then says "notified", the socket is empty, and
/// every later notification is dropped until the next drain. A wait asleep in that state slept
/// out its whole timeout (a 5 s lockstep stall, seen once in CI); now it loses at most this
/// much. Long enough that a healthy wait (a tick is tens of µs, a batch under a millisecond)
/// never pays for it.
pub const LOST_WAKEUP_BOUND: Duration = Duration::from_millis(10);

/// A CLOCK_MONOTONIC timerfd attached to the WaitSet, armed for a sleep that ends at its wait's
/// deadline (one within [`BATCH_POLL`] or [`LOST_WAKEUP_BOUND`]): the WaitSet's own timeout is
/// whole milliseconds, rounded up, which would make a real-time loop that waits out the rest of
/// its period oversleep it by up to 1 ms. Arming (or disarming) it also clears an expiry not yet
/// read, so a fired timer cannot keep the level-triggered epoll awake.
#[derive(Debug)]
struct Timer {
    timer: TimerFd,
    /// The timer's fd as the WaitSet takes it. Not owning: `timer` closes it, and outlives
    /// every attachment (a `WaitList` borrows the `Waiter` that holds both).
    fd: FileDescriptor,
    armed: Cell<bool>,
}

impl FileDescriptorBased for Timer {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for Timer {}

impl Timer {
    fn new() -> Result<Self> {
        let creating = |e: std::io::Error| RuntimeError::io("creating a timerfd", e);
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )
        .map_err(|e| creating(e.into()))?;
        let fd = FileDescriptor::non_owning_new(timer.as_fd().as_raw_fd())
            .ok_or_else(|| creating(std::io::Error::other("an invalid timerfd")))?;
        Ok(Self {
            timer,
            fd,
            armed: Cell::new(false),
        })
    }

    /// Fires `after` from now; `None` disarms (if armed).
    fn set(&self, after: Option<Duration>) -> Result<()> {
        if after.is_none() && !self.armed.get() {
            return Ok(());
        }
        let after = after.unwrap_or(Duration::ZERO);
        // A zero expiry disarms, as timerfd_settime(2) takes it.
        let armed = if after.is_zero() {
            self.timer.unset()
        } else {
            self.timer.set(
                Expiration::OneShot(TimeSpec::from_duration(after)),
                TimerSetTimeFlags::empty(),
            )
        };
        armed.map_err(|e| RuntimeError::io("arming a timerfd", e.into()))?;
        self.armed.set(!after.is_zero());
        Ok(())
    }
}

/// Owns one iceoryx2 WaitSet (and its precise timer). Make one per waiting loop (per
/// thread), then [`attach`](Self::attach).
#[derive(Debug)]
pub struct Waiter {
    waitset: WaitSet<ipc::Service>,
    timer: Timer,
    spin: Option<Duration>,
}

impl Waiter {
    pub fn new() -> Result<Self> {
        shutdown::install_shutdown_handler()?;
        let waitset = WaitSetBuilder::new()
            // Ours is the SIGINT/SIGTERM handling (see `shutdown`): with the default mode
            // iceoryx2 would install its own handlers on the first wait and swallow the flag.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| RuntimeError::ipc("creating a WaitSet", e))?;
        Ok(Self {
            waitset,
            timer: Timer::new()?,
            spin: None,
        })
    }

    /// Each wait of its lists checks for its sample for up to `spin` before it blocks
    /// ([`Waiting::spins`](crate::launch::Waiting::spins)), yielding its CPU between checks.
    pub fn spinning(mut self, spin: Option<Duration>) -> Self {
        self.spin = spin;
        self
    }

    /// Attaches `subscribers` (and the shutdown pipe). `&mut self` because one WaitSet serves
    /// one list at a time: a second list would see the first one's wake-ups.
    pub fn attach<'w>(&'w mut self, subscribers: &[&'w dyn Wakeable]) -> Result<WaitList<'w>> {
        if subscribers.len() > MAX_ATTACHED {
            return Err(RuntimeError::InvalidOption {
                service: "WaitList".into(),
                reason: format!("{} subscribers, at most {MAX_ATTACHED}", subscribers.len()),
            });
        }
        let waitset: &'w WaitSet<ipc::Service> = &self.waitset;
        let shutdown_guard = waitset
            .attach_notification(shutdown::wake_pipe()?)
            .map_err(|e| RuntimeError::ipc("attaching the shutdown pipe to a WaitSet", e))?;
        let timer: &'w Timer = &self.timer;
        let timer_guard = waitset
            .attach_notification(timer)
            .map_err(|e| RuntimeError::ipc("attaching a timer to a WaitSet", e))?;
        let mut guards = Vec::with_capacity(subscribers.len());
        for sub in subscribers {
            guards.push(waitset.attach_notification(sub.listener()).map_err(|e| {
                RuntimeError::ipc(format!("attaching {} to a WaitSet", sub.service_name()), e)
            })?);
        }
        Ok(WaitList {
            waitset,
            timer,
            spin: self.spin,
            subscribers: subscribers.to_vec(),
            _guards: guards,
            _shutdown_guard: shutdown_guard,
            _timer_guard: timer_guard,
        })
    }
}

/// Subscribers attached to a [`Waiter`]; wait on any of them, or for one tick of one.
pub struct WaitList<'w> {
    waitset: &'w WaitSet<ipc::Service>,
    timer: &'w Timer,
    spin: Option<Duration>,
    subscribers: Vec<&'w dyn Wakeable>,
    _guards: Vec<WaitSetGuard<'w, 'w, ipc::Service>>,
    _shutdown_guard: WaitSetGuard<'w, 'static, ipc::Service>,
    _timer_guard: WaitSetGuard<'w, 'w, ipc::Service>,
}

impl std::fmt::Debug for WaitList<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.subscribers.iter().map(|s| s.service_name()).collect();
        f.debug_struct("WaitList")
            .field("subscribers", &names)
            .finish()
    }
}

impl WaitList<'_> {
    /// Blocks until an attached subscriber has unread samples, `timeout` passes, or shutdown
    /// is requested. Level-triggered: returns at once while any attached subscriber still
    /// holds unread samples, so consume what you were woken for.
    pub fn wait(&self, timeout: Duration) -> Result<WaitOutcome> {
        self.wait_for(u64::MAX, timeout)
    }

    /// The lockstep barrier: blocks until the sample stamped `seq` arrives on `sub` and
    /// returns it. Older samples (a previous tick, history) are dropped. Errors:
    /// [`Timeout`](RuntimeError::Timeout) naming the service,
    /// [`SeqSkipped`](RuntimeError::SeqSkipped) if a later tick arrives first (that sample is
    /// kept for the next `next`/`latest`), [`Shutdown`](RuntimeError::Shutdown).
    /// While waiting, other attached subscribers' samples stay queued.
    pub fn wait_for_seq<T: Message>(
        &self,
        sub: &Subscriber<T>,
        seq: u64,
        timeout: Duration,
    ) -> Result<T> {
        let index = self
            .index_of(sub)
            .ok_or_else(|| RuntimeError::NotAttached {
                service: sub.service_name().to_owned(),
            })?;
        let deadline = Instant::now().checked_add(timeout);
        loop {
            while let Some(sample) = sub.next()? {
                let got = sample.header().seq;
                if got == seq {
                    return Ok(sample);
                }
                if got > seq {
                    sub.put_back(sample);
                    return Err(RuntimeError::SeqSkipped {
                        service: sub.service_name().to_owned(),
                        wanted: seq,
                        got,
                    });
                }
                tracing::trace!(
                    service = sub.service_name(),
                    got,
                    wanted = seq,
                    "dropping an older tick"
                );
            }
            match self.wait_for(1 << index, remaining(deadline))? {
                WaitOutcome::Ready(_) => {}
                WaitOutcome::TimedOut => {
                    return Err(RuntimeError::Timeout {
                        service: sub.service_name().to_owned(),
                        seq,
                        timeout,
                        last: sub.last_seq(),
                    });
                }
                WaitOutcome::Shutdown => {
                    return Err(RuntimeError::Shutdown {
                        service: sub.service_name().to_owned(),
                    });
                }
            }
        }
    }

    /// Lockstep: blocks until `sub` holds a sample (of tick `seq`, by the graph's order) and
    /// leaves it queued; errors as [`wait_for_seq`](Self::wait_for_seq) does.
    pub fn wait_on(&self, sub: &dyn Wakeable, seq: u64, timeout: Duration) -> Result<()> {
        let index = self
            .index_of(sub)
            .ok_or_else(|| RuntimeError::NotAttached {
                service: sub.service_name().to_owned(),
            })?;
        let service = || sub.service_name().to_owned();
        match self.wait_for(1 << index, timeout)? {
            WaitOutcome::Ready(_) => Ok(()),
            WaitOutcome::TimedOut => Err(RuntimeError::Timeout {
                service: service(),
                seq,
                timeout,
                last: sub.last_seq(),
            }),
            WaitOutcome::Shutdown => Err(RuntimeError::Shutdown { service: service() }),
        }
    }

    /// `interest` masks which subscribers count as "ready"; all of them have their wake-ups
    /// drained, or an unread one would keep the level-triggered epoll firing (a busy loop).
    ///
    /// Each round drains, *then* checks for samples, *then* sleeps. A publisher sends before it
    /// notifies, so a sample that the check missed comes with a notification that is still
    /// pending when we sleep; and the sleep is cut at [`LOST_WAKEUP_BOUND`] in case iceoryx2
    /// lost it.
    fn wait_for(&self, interest: u64, timeout: Duration) -> Result<WaitOutcome> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if shutdown_requested() {
                return Ok(WaitOutcome::Shutdown);
            }
            for sub in &self.subscribers {
                sub.drain_wakeups()?;
            }
            let ready = self.ready(interest)?;
            if !ready.is_empty() {
                return Ok(WaitOutcome::Ready(ready));
            }
            let left = remaining(deadline);
            if left.is_zero() {
                return Ok(WaitOutcome::TimedOut);
            }
            if let Some(ready) = self.spin_for(interest, left)? {
                return Ok(WaitOutcome::Ready(ready));
            }
            let polled = self.of_interest(interest).any(|(_, sub)| sub.polled());
            let bound = if polled {
                BATCH_POLL
            } else {
                LOST_WAKEUP_BOUND
            };
            self.timer.set((left < bound).then_some(left))?;
            let left = left.min(bound);
            crate::stats::IpcCounts::add_blocked();
            // Whatever woke us (a notification, the shutdown pipe, the timer, EINTR, the
            // timeout), the next round re-checks everything; the callback need not sort it out.
            self.waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, left)
                .map_err(|e| RuntimeError::ipc("waiting on a WaitSet", e))?;
        }
    }

    /// Spins for up to the list's spin (within `left`) until a subscriber of `interest` holds
    /// a sample; its wake-up, still pending, is drained by the next wait.
    ///
    /// Yielding, not busy: a producer runnable on this CPU runs at once, and the CPU does not
    /// go idle, whose wake-up (on a VM, a halted vCPU resumed) is most of what a blocking hop
    /// costs. A busy spin, by contrast, held producers back on two CPUs (docs/performance.md).
    fn spin_for(&self, interest: u64, left: Duration) -> Result<Option<ReadySet>> {
        let Some(spin) = self.spin else {
            return Ok(None);
        };
        let until = Instant::now() + spin.min(left);
        while Instant::now() < until {
            let ready = self.ready(interest)?;
            if !ready.is_empty() {
                return Ok(Some(ready));
            }
            std::thread::yield_now();
        }
        Ok(None)
    }

    /// The subscribers of `interest` (a bit per attached subscriber) with their indices.
    fn of_interest(&self, interest: u64) -> impl Iterator<Item = (usize, &dyn Wakeable)> {
        self.subscribers
            .iter()
            .copied()
            .enumerate()
            .filter(move |(i, _)| interest & (1 << i) != 0)
    }

    /// Those of `interest` that hold a sample.
    fn ready(&self, interest: u64) -> Result<ReadySet> {
        let mut ready = ReadySet::default();
        for (i, sub) in self.of_interest(interest) {
            if sub.has_samples()? {
                ready.insert(i);
            }
        }
        Ok(ready)
    }

    /// Whether `sub` is attached to this list.
    pub fn holds(&self, sub: &dyn Wakeable) -> bool {
        self.index_of(sub).is_some()
    }

    fn index_of(&self, sub: &dyn Wakeable) -> Option<usize> {
        let wanted = sub as *const dyn Wakeable as *const ();
        self.subscribers
            .iter()
            .position(|s| std::ptr::eq(*s as *const dyn Wakeable as *const (), wanted))
    }
}

/// Time left until `deadline`; `None` (a timeout too large for `Instant`) waits forever.
fn remaining(deadline: Option<Instant>) -> Duration {
    match deadline {
        Some(d) => d.saturating_duration_since(Instant::now()),
        None => Duration::MAX,
    }
}

/// One-shot [`WaitList::wait_for_seq`] for code outside a hot loop: builds a WaitSet for this
/// call alone (an `epoll_create` and two `epoll_ctl`s more than a kept `WaitList`).
pub fn wait_for_seq<T: Message>(sub: &Subscriber<T>, seq: u64, timeout: Duration) -> Result<T> {
    let mut waiter = Waiter::new()?;
    let list = waiter.attach(&[sub])?;
    list.wait_for_seq(sub, seq, timeout)
}
