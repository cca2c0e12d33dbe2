//! Rate limits: per topic on the gateway's telemetry, per station on its commands.

pub use skyloop_runtime::RateLimiter;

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
