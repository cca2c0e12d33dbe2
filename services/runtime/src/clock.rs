//! The latency clock of the design: `CLOCK_MONOTONIC` in nanoseconds, comparable across
//! processes on one host (unlike `std::time::Instant`, whose value cannot be put in a sample).

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, clock_gettime};

/// `CLOCK_MONOTONIC` now, in nanoseconds.
pub fn monotonic_ns() -> u64 {
    let now = clock_gettime(ClockId::CLOCK_MONOTONIC);
    debug_assert!(now.is_ok(), "clock_gettime(CLOCK_MONOTONIC) cannot fail");
    let ts = now.unwrap_or(TimeSpec::new(0, 0));
    ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
}

#[cfg(test)]
mod tests {
    #[test]
    fn monotonic_never_goes_back() {
        let a = super::monotonic_ns();
        let b = super::monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
