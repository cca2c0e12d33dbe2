//! Link latency and jitter, measured on the ground without a clock shared with the vehicle.
//!
//! Every command carries the ground's clock when it was sent (`sent_us`); every state echoes
//! the newest command's `sent_us` and how long the vehicle held it before sending (`held_us`).
//! At a state's arrival, `now − echo − held` is the round trip of the link alone (uplink plus
//! downlink, the vehicle's hold taken out); half of it is the one-way latency when both
//! directions are alike. Jitter is how far a state's arrival interval strays from the interval
//! at which the vehicle sent it (its ticks apart times the physics step).

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Longest duration recorded as such, µs (60 s).
const MAX_US: u64 = 60_000_000;
/// Significant digits kept: quantiles within 0.1 %.
const SIGNIFICANT_DIGITS: u8 = 3;

/// Quantiles of a distribution, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub count: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// One distribution of durations, µs.
#[derive(Debug, Clone)]
pub struct Durations(Histogram<u64>);

impl Default for Durations {
    fn default() -> Self {
        Self(
            Histogram::new_with_bounds(1, MAX_US, SIGNIFICANT_DIGITS)
                .expect("valid histogram bounds"),
        )
    }
}

impl Durations {
    pub fn record(&mut self, us: u64) {
        self.0.saturating_record(us.clamp(1, MAX_US));
    }

    pub fn quantiles(&self) -> Quantiles {
        let h = &self.0;
        let q = |p: f64| {
            if h.is_empty() {
                0.0
            } else {
                h.value_at_quantile(p) as f64
            }
        };
        Quantiles {
            count: h.len(),
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: if h.is_empty() { 0.0 } else { h.max() as f64 },
        }
    }

    /// The histogram as `(value µs, count)` buckets, for a reader that merges or plots it.
    pub fn buckets(&self) -> Vec<(u64, u64)> {
        self.0
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_at_value()))
            .collect()
    }
}

/// The ground's clock on the link: CLOCK_MONOTONIC in µs, wrapping at 2³² (71 min); only
/// differences of it are used.
pub fn link_clock_us(monotonic_ns: u64) -> u32 {
    (monotonic_ns / 1000) as u32
}

/// The link's timing as the bridge sees it.
#[derive(Debug, Clone, Default)]
pub struct LinkTiming {
    pub round_trip: Durations,
    /// Half of each round trip.
    pub one_way: Durations,
    pub jitter: Durations,
    /// (vehicle tick, arrival µs) of the previous new state.
    previous: Option<(u64, u64)>,
}

/// What [`LinkTiming`] summarises to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingSummary {
    /// Uplink plus downlink, the vehicle's hold taken out.
    pub round_trip: Quantiles,
    /// Half the round trip.
    pub one_way: Quantiles,
    pub jitter: Quantiles,
}

impl LinkTiming {
    /// A new state of vehicle tick `seq` arrived at `now_us` (ground clock, wrapping), echoing
    /// `echo_us` held `held_us`; ticks are `dt_s` apart.
    pub fn arrived(&mut self, seq: u64, now_us: u32, echo_us: u32, held_us: u32, dt_s: f64) {
        if echo_us != 0 {
            let rtt = now_us.wrapping_sub(echo_us).wrapping_sub(held_us);
            // A wrapped difference beyond half the range is an echo from before a restart.
            if rtt < u32::MAX / 2 {
                self.round_trip.record(rtt.into());
                self.one_way.record(u64::from(rtt).div_ceil(2));
            }
        }
        let now = u64::from(now_us);
        if let Some((prev_seq, prev_at)) = self.previous
            && seq > prev_seq
        {
            let sent_apart = (seq - prev_seq) as f64 * dt_s * 1e6;
            let arrived_apart = f64::from((now as u32).wrapping_sub(prev_at as u32));
            self.jitter
                .record((arrived_apart - sent_apart).abs().round() as u64);
        }
        self.previous = Some((seq, now));
    }

    /// The vehicle restarted: intervals across the restart mean nothing.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            round_trip: self.round_trip.quantiles(),
            one_way: self.one_way.quantiles(),
            jitter: self.jitter.quantiles(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_takes_the_hold_out_and_survives_the_clock_wrap() {
        let mut t = LinkTiming::default();
        // Sent at u32::MAX − 100 µs, held 300 µs on board, back 1 000 µs after sending: 700 µs.
        let sent = u32::MAX - 100;
        t.arrived(4, sent.wrapping_add(1000), sent, 300, 0.001);
        let s = t.summary();
        assert_eq!(s.round_trip.count, 1);
        assert!((s.round_trip.p50_us - 700.0).abs() <= 1.0, "{s:?}");
        assert!((s.one_way.p50_us - 350.0).abs() <= 1.0);
    }

    #[test]
    fn jitter_is_the_stray_from_the_send_interval() {
        let mut t = LinkTiming::default();
        // States every 4 ticks of 1 ms: arrivals 4 000 µs apart but one 4 500 and one 3 700.
        for (seq, at) in [
            (0, 10_000),
            (4, 14_000),
            (8, 18_500),
            (12, 22_200),
            (16, 26_200),
        ] {
            t.arrived(seq, at, 0, 0, 0.001);
        }
        let j = t.summary().jitter;
        assert_eq!(j.count, 4);
        assert!(
            (j.max_us - 500.0).abs() <= 1.0 && j.p50_us <= 300.0 + 1.0,
            "{j:?}"
        );
        assert_eq!(t.summary().round_trip.count, 0, "no echo, no round trip");
    }
}
