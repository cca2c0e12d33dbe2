//! Rate limits: per topic on the gateway's telemetry, per station on its commands.

/// Lets at most one event through per `interval`, on average exactly that many when offered
/// more: the next slot is scheduled from the last one, not from when it was used, unless the
/// limiter fell more than one interval behind (then it restarts from now instead of bursting).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimiter {
    interval_s: f64,
    next_s: f64,
}

impl RateLimiter {
    /// `rate_hz` = 0 lets nothing through.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            interval_s: if rate_hz > 0.0 {
                1.0 / rate_hz
            } else {
                f64::INFINITY
            },
            next_s: f64::NEG_INFINITY,
        }
    }

    pub fn enabled(&self) -> bool {
        self.interval_s.is_finite()
    }

    /// True if an event at time `now_s` may pass (and takes its slot).
    pub fn ready(&mut self, now_s: f64) -> bool {
        if !self.enabled() || now_s < self.next_s {
            return false;
        }
        self.next_s = if now_s - self.next_s > self.interval_s {
            now_s + self.interval_s
        } else {
            self.next_s + self.interval_s
        };
        true
    }
}

/// Lets `burst` events through at once and `rate_hz` on average: a station may send a few
/// commands together, but not keep sending faster than the rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TokenBucket {
    rate_hz: f64,
    burst: f64,
    tokens: f64,
    at_s: f64,
}

impl TokenBucket {
    /// A full bucket.
    pub fn new(rate_hz: f64, burst: u32) -> Self {
        Self {
            rate_hz,
            burst: f64::from(burst),
            tokens: f64::from(burst),
            at_s: f64::NEG_INFINITY,
        }
    }

    fn refill(&mut self, now_s: f64) {
        if now_s > self.at_s {
            let gained = (now_s - self.at_s) * self.rate_hz;
            self.tokens = (self.tokens + gained).min(self.burst);
            self.at_s = now_s;
        }
    }

    /// Takes a token at `now_s`, or says in how many seconds the next one will be there.
    pub fn take(&mut self, now_s: f64) -> Result<(), f64> {
        self.refill(now_s);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            Ok(())
        } else {
            Err((1.0 - self.tokens) / self.rate_hz)
        }
    }

    /// True if the bucket has refilled completely: it is then the same as a new one.
    pub fn is_full(&mut self, now_s: f64) -> bool {
        self.refill(now_s);
        self.tokens >= self.burst
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn passed(rate_hz: f64, offered_hz: f64, seconds: f64) -> usize {
        let mut r = RateLimiter::new(rate_hz);
        let n = (offered_hz * seconds) as usize;
        (0..n).filter(|i| r.ready(*i as f64 / offered_hz)).count()
    }

    #[test]
    fn passes_the_configured_rate_of_a_faster_stream() {
        assert_eq!(passed(50.0, 1000.0, 10.0), 500);
        assert_eq!(passed(30.0, 1000.0, 10.0), 300);
        // Offered slower than the limit: everything passes.
        assert_eq!(passed(100.0, 20.0, 10.0), 200);
        assert_eq!(passed(0.0, 1000.0, 1.0), 0);
    }

    #[test]
    fn does_not_burst_after_a_pause() {
        let mut r = RateLimiter::new(10.0);
        assert!(r.ready(0.0));
        assert!(r.ready(5.0));
        assert!(
            !r.ready(5.05),
            "one slot after a pause, not the fifty it missed"
        );
        assert!(r.ready(5.1));
    }

    #[test]
    fn a_bucket_passes_its_burst_then_its_rate() {
        let mut b = TokenBucket::new(10.0, 5);
        // 1000 requests offered at 1 kHz for 1 s: the burst, then one per 0.1 s.
        let passed = (0..1000)
            .filter(|i| b.take(*i as f64 * 1e-3).is_ok())
            .count();
        assert_eq!(
            passed,
            5 + 10 - 1,
            "5 at once, then 9 more refills within 0.999 s"
        );
        let wait = b.take(0.9995).unwrap_err();
        assert!((0.0..=0.1).contains(&wait), "{wait}");
        assert!(!b.is_full(1.0));
        assert!(b.is_full(1.5), "0.5 s refills 5 tokens");
        assert!(b.take(1.5).is_ok());
    }
}
