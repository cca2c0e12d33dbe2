//! The suite's statistics, pure: latencies from monotonic stamps accumulated in an HDR
//! histogram, and the samples that never arrived, counted from their sequence numbers.

use std::collections::BTreeMap;
use std::ops::RangeInclusive;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use skyloop_types::Header;

/// Longest latency recorded as such (60 s); a longer one is recorded as 60 s.
const MAX_NS: u64 = 60_000_000_000;
/// Significant decimal digits the histogram keeps: every quantile is within 0.1 % of the
/// exact order statistic.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// The latencies of one hop and the count of its samples that never arrived.
///
/// A sample is known by its sequence number, and none is sent twice. With an expected range
/// ([`Latency::expecting`]), samples outside it are ignored (warm-up) and every number of the
/// range that was not recorded is a drop; without one ([`Latency::new`]), drops are the
/// numbers missing between the first and the last sample seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "Wire", try_from = "Wire")]
pub struct Latency {
    hist: Histogram<u64>,
    expected: Option<(u64, u64)>,
    /// Smallest and largest sequence number recorded.
    seen: Option<(u64, u64)>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// Drops counted between the first and the last sample seen.
    pub fn new() -> Self {
        let hist = Histogram::new_with_bounds(1, MAX_NS, SIGNIFICANT_DIGITS)
            .expect("valid histogram bounds");
        Self {
            hist,
            expected: None,
            seen: None,
        }
    }

    /// Only samples numbered in `range` count; each one of them not recorded is a drop.
    pub fn expecting(range: RangeInclusive<u64>) -> Self {
        Self {
            expected: Some((*range.start(), *range.end())),
            ..Self::new()
        }
    }

    /// Records that sample `seq` took `latency_ns`.
    pub fn record(&mut self, seq: u64, latency_ns: u64) {
        if let Some((first, last)) = self.expected
            && !(first..=last).contains(&seq)
        {
            return;
        }
        self.hist.saturating_record(latency_ns.min(MAX_NS));
        self.seen = Some(match self.seen {
            None => (seq, seq),
            Some((lo, hi)) => (lo.min(seq), hi.max(seq)),
        });
    }

    /// A distribution measured elsewhere: `(value µs, count)` buckets and the samples known lost.
    pub fn from_buckets_us(buckets: &[(u64, u64)], lost: u64) -> Self {
        let mut l = Self::new();
        for &(us, count) in buckets {
            l.hist.saturating_record_n((us * 1000).min(MAX_NS), count);
        }
        let n = l.hist.len();
        if n > 0 {
            l.seen = Some((0, n + lost - 1));
        }
        l
    }

    /// Records sample `seq`, sent at `sent_ns` and received at `received_ns` (CLOCK_MONOTONIC).
    /// A reception stamped before the sending (impossible on one clock) counts as 0.
    pub fn record_stamps(&mut self, seq: u64, sent_ns: u64, received_ns: u64) {
        self.record(seq, received_ns.saturating_sub(sent_ns));
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// Samples that never arrived (see the type's documentation).
    pub fn dropped(&self) -> u64 {
        let span = match (self.expected, self.seen) {
            (Some((first, last)), _) => (last + 1).saturating_sub(first),
            (None, Some((lo, hi))) => hi - lo + 1,
            (None, None) => 0,
        };
        span.saturating_sub(self.count())
    }

    /// The latency at quantile `q` (0..=1), ns; `None` when nothing was recorded.
    pub fn quantile_ns(&self, q: f64) -> Option<u64> {
        (self.count() > 0).then(|| self.hist.value_at_quantile(q))
    }

    /// The summary row of this hop.
    pub fn summary(&self, name: &str) -> Distribution {
        let us = |q: f64| self.quantile_ns(q).map(|ns| ns as f64 / 1e3);
        Distribution {
            name: name.to_owned(),
            count: self.count(),
            dropped: self.dropped(),
            p50_us: us(0.5),
            p90_us: us(0.9),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: us(1.0),
        }
    }

    /// The percentile curve for a figure: (x, y) with x the quantile as "nines"
    /// (−log10(1 − q): 1 = p90, 2 = p99, 3 = p99.9) and y = log10 of the latency in µs, up to
    /// the resolution the sample count supports.
    pub fn percentile_curve(&self) -> Vec<(f64, f64)> {
        let n = self.count();
        if n == 0 {
            return Vec::new();
        }
        let top = (n as f64).log10();
        let steps = (top / 0.05).ceil() as usize;
        (0..=steps)
            .map(|i| (i as f64 * 0.05).min(top))
            .map(|nines| {
                let q = 1.0 - 10f64.powf(-nines);
                (
                    nines,
                    (self.hist.value_at_quantile(q).max(1) as f64 / 1e3).log10(),
                )
            })
            .collect()
    }
}

/// One row of the suite's tables: a hop's quantiles (µs), sample count and drops. Quantiles
/// are `None` (JSON `null`) when nothing arrived.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub name: String,
    pub count: u64,
    pub dropped: u64,
    pub p50_us: Option<f64>,
    pub p90_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub p999_us: Option<f64>,
    pub max_us: Option<f64>,
}

/// The closing of a control loop, seen from the stage that publishes the state and gets the
/// command back (the plant): three latencies per tick, every tick of the expected range whose
/// command never came back counted as a drop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopReturns {
    /// The command published → the plant has it.
    pub command: Latency,
    /// State k published → command k published (sensor to actuator).
    pub sensor_to_actuator: Latency,
    /// State k published → the plant has command k.
    pub closed_loop: Latency,
    #[serde(skip)]
    sent: SentStamps<256>,
}

impl LoopReturns {
    pub fn expecting(ticks: RangeInclusive<u64>) -> Self {
        let l = Latency::expecting(ticks);
        Self {
            command: l.clone(),
            sensor_to_actuator: l.clone(),
            closed_loop: l,
            sent: SentStamps::default(),
        }
    }

    /// State `seq` was published at `t_pub_ns`.
    pub fn sent(&mut self, seq: u64, t_pub_ns: u64) {
        self.sent.insert(seq, t_pub_ns);
    }

    /// The command with header `h` arrived at `received_ns`; returns its tick.
    pub fn received(&mut self, h: &Header, received_ns: u64) -> u64 {
        self.command.record_stamps(h.seq, h.t_pub_ns, received_ns);
        if let Some(t) = self.sent.get(h.seq) {
            self.sensor_to_actuator.record_stamps(h.seq, t, h.t_pub_ns);
            self.closed_loop.record_stamps(h.seq, t, received_ns);
        }
        h.seq
    }
}

/// When each tick's stimulus left, for the latency of its response: the last `N` ticks.
#[derive(Debug, Clone)]
pub struct SentStamps<const N: usize> {
    slots: [(u64, u64); N],
}

impl<const N: usize> Default for SentStamps<N> {
    fn default() -> Self {
        Self {
            slots: [(u64::MAX, 0); N],
        }
    }
}

impl<const N: usize> SentStamps<N> {
    pub fn insert(&mut self, seq: u64, sent_ns: u64) {
        self.slots[(seq % N as u64) as usize] = (seq, sent_ns);
    }

    /// When tick `seq` was sent, if it is one of the last `N`.
    pub fn get(&self, seq: u64) -> Option<u64> {
        let (s, t) = self.slots[(seq % N as u64) as usize];
        (s == seq).then_some(t)
    }
}

/// How a [`Latency`] crosses a process boundary (bench peers report theirs as JSON): the
/// histogram as (value, count) pairs, one per non-empty bucket.
#[derive(Serialize, Deserialize)]
struct Wire {
    expected: Option<(u64, u64)>,
    seen: Option<(u64, u64)>,
    buckets: Vec<(u64, u64)>,
}

impl From<Latency> for Wire {
    fn from(l: Latency) -> Self {
        let buckets = l
            .hist
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_at_value()))
            .collect();
        Self {
            expected: l.expected,
            seen: l.seen,
            buckets,
        }
    }
}

impl TryFrom<Wire> for Latency {
    type Error = String;
    fn try_from(w: Wire) -> Result<Self, String> {
        let mut l = Latency {
            expected: w.expected,
            seen: w.seen,
            ..Latency::new()
        };
        for (value, count) in w.buckets {
            l.hist
                .record_n(value, count)
                .map_err(|e| format!("latency bucket {value} ns: {e}"))?;
        }
        Ok(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact nearest-rank quantile of sorted samples.
    fn exact(sorted: &[u64], q: f64) -> u64 {
        let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
        sorted[rank - 1]
    }

    fn assert_within_precision(l: &Latency, sorted: &[u64]) {
        for q in [0.5, 0.9, 0.99, 0.999, 1.0] {
            let (got, want) = (l.quantile_ns(q).unwrap() as f64, exact(sorted, q) as f64);
            assert!(
                (got - want).abs() <= 1e-3 * want,
                "q {q}: {got} ns, exact {want} ns"
            );
        }
    }

    #[test]
    fn uniform_quantiles_within_hdr_precision() {
        // 1..=100 000 ns, shuffled by a stride coprime with the length.
        let n = 100_000u64;
        let mut l = Latency::new();
        for i in 0..n {
            let v = (i * 7919) % n + 1;
            l.record(i, v);
        }
        let sorted: Vec<u64> = (1..=n).collect();
        assert_within_precision(&l, &sorted);
        let d = l.summary("u");
        assert_eq!((d.count, d.dropped), (n, 0));
        assert!(
            (d.p50_us.unwrap() - 50.0).abs() <= 0.05 && (d.p99_us.unwrap() - 99.0).abs() <= 0.1,
            "{d:?}"
        );
    }

    #[test]
    fn exponential_quantiles_match_the_distribution() {
        // The inverse CDF at evenly spaced probabilities: an exponential of mean 20 µs.
        let (n, mean_ns) = (200_000u64, 20_000.0);
        let mut samples: Vec<u64> = (0..n)
            .map(|i| (-mean_ns * (1.0 - (i as f64 + 0.5) / n as f64).ln()).round() as u64)
            .collect();
        let mut l = Latency::new();
        for (seq, v) in samples.iter().enumerate().rev() {
            l.record(seq as u64, *v);
        }
        samples.sort_unstable();
        assert_within_precision(&l, &samples);
        for q in [0.5f64, 0.9, 0.99, 0.999] {
            let analytic = -mean_ns * (1.0 - q).ln();
            let got = l.quantile_ns(q).unwrap() as f64;
            assert!(
                (got - analytic).abs() <= 2e-3 * analytic,
                "q {q}: {got} ns, analytic {analytic} ns"
            );
        }
    }

    #[test]
    fn sequence_gaps_are_counted_exactly() {
        let lost = |seq: u64| seq == 17 || (500..510).contains(&seq) || seq == 998;
        let mut inside = Latency::new();
        let mut expected = Latency::expecting(100..=999);
        for seq in (0..1000).filter(|s| !lost(*s)) {
            inside.record(seq, 1_000);
            expected.record(seq, 1_000);
        }
        assert_eq!(inside.dropped(), 12);
        assert_eq!(inside.count(), 988);
        // Warm-up 0..100 is ignored, so 17 is not a drop there.
        assert_eq!((expected.count(), expected.dropped()), (889, 11));

        // Losses at the ends count only against an expected range; out of order is no loss.
        let mut tail = Latency::expecting(1..=10);
        for seq in [5, 3, 4, 2] {
            tail.record(seq, 10);
        }
        assert_eq!((tail.count(), tail.dropped()), (4, 6));
        let mut seen = Latency::new();
        for seq in [5, 3, 4, 2] {
            seen.record(seq, 10);
        }
        assert_eq!(seen.dropped(), 0);
        assert_eq!(Latency::new().dropped(), 0);
        assert_eq!(Latency::expecting(1..=3).summary("none").p50_us, None);
    }

    #[test]
    fn stamps_and_saturation() {
        let mut l = Latency::new();
        l.record_stamps(0, 5_000, 4_000);
        l.record_stamps(1, 1_000, 3_500);
        l.record(2, u64::MAX);
        assert_eq!(l.quantile_ns(0.0), Some(0));
        assert!(l.quantile_ns(0.5).unwrap().abs_diff(2_500) <= 3);
        assert!(l.quantile_ns(1.0).unwrap().abs_diff(MAX_NS) <= MAX_NS / 1000);
    }

    #[test]
    fn survives_the_trip_between_processes() {
        let mut l = Latency::expecting(10..=1009);
        for seq in (0..2000).filter(|s| s % 100 != 3) {
            l.record(seq, 1_000 + seq * seq);
        }
        let back: Latency = serde_json::from_str(&serde_json::to_string(&l).unwrap()).unwrap();
        assert_eq!(back.summary("x"), l.summary("x"));
        assert_eq!(back, l);
    }

    #[test]
    fn percentile_curve_is_monotonic_and_ends_at_the_resolution() {
        let mut l = Latency::new();
        for i in 0..1000 {
            l.record(i, 1_000 + i * 10);
        }
        let c = l.percentile_curve();
        assert_eq!(c.first().unwrap().0, 0.0);
        assert!((c.last().unwrap().0 - 3.0).abs() < 1e-9);
        assert!(c.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 >= w[0].1));
    }

    #[test]
    fn loop_returns_join_commands_to_their_states() {
        let mut r = LoopReturns::expecting(1..=3);
        for k in 0..=3 {
            r.sent(k, 1_000 * k);
        }
        let cmd = |seq, t_pub_ns| Header {
            seq,
            t_pub_ns,
            ..Header::default()
        };
        assert_eq!(r.received(&cmd(1, 1_200), 1_500), 1);
        r.received(&cmd(3, 3_100), 3_400);
        assert_eq!((r.closed_loop.count(), r.closed_loop.dropped()), (2, 1));
        assert_eq!(r.closed_loop.quantile_ns(1.0), Some(500));
        assert_eq!(r.sensor_to_actuator.quantile_ns(0.0), Some(100));
        assert_eq!(r.command.quantile_ns(1.0), Some(300));
        // A run shorter than its warm-up expects nothing (the range is empty).
        let (first, last) = (100, 49);
        assert_eq!(Latency::expecting(first..=last).dropped(), 0);
    }

    #[test]
    fn sent_stamps_remember_the_last_ticks() {
        let mut s = SentStamps::<4>::default();
        for k in 0..10 {
            s.insert(k, 100 * k);
        }
        assert_eq!((s.get(9), s.get(6), s.get(5)), (Some(900), Some(600), None));
    }
}

/// What this process's ports did, counted by themselves (`skyloop bench` divides them by the
/// ticks): listeners notified (each a `sendto` to a listener's socket) by the per-sample events
/// and by the per-batch ones ([`crate::Wake`]), and waits that blocked (each a wake-up when it
/// returns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IpcCounts {
    pub notified: u64,
    pub batch_notified: u64,
    /// Heartbeats' notifications: supervision's, ten a second of wall time, not the tick's.
    pub supervision_notified: u64,
    pub blocked: u64,
}

/// Which count a notification goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Notified {
    Sample,
    Batch,
    Supervision,
}

/// What a node leaves in the run folder ([`IpcCounts::file`]): its IPC counts, and the
/// samples each of its publishers sent, by service name, which a recorder's log is checked
/// against.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NodeCounts {
    #[serde(flatten)]
    pub ipc: IpcCounts,
    #[serde(default)]
    pub published: BTreeMap<String, u64>,
}

/// Every data publisher of this process and its count of samples sent.
static PUBLISHED: Mutex<Vec<(String, Arc<AtomicU64>)>> = Mutex::new(Vec::new());

/// The counter a new publisher on `service` adds its samples to; publishers on one service
/// share it.
pub(crate) fn published_counter(service: &str) -> Arc<AtomicU64> {
    let mut all = PUBLISHED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, c)) = all.iter().find(|(s, _)| s == service) {
        return c.clone();
    }
    let c = Arc::new(AtomicU64::new(0));
    all.push((service.to_owned(), c.clone()));
    c
}

/// Samples sent so far by this process's publishers, by service name (heartbeats' publishers,
/// which count nothing, left out).
pub fn published() -> BTreeMap<String, u64> {
    let all = PUBLISHED.lock().unwrap_or_else(|e| e.into_inner());
    all.iter()
        .map(|(s, c)| (s.clone(), c.load(Relaxed)))
        .filter(|&(_, n)| n > 0)
        .collect()
}

static NOTIFIED: AtomicU64 = AtomicU64::new(0);
static BATCH_NOTIFIED: AtomicU64 = AtomicU64::new(0);
static SUPERVISION_NOTIFIED: AtomicU64 = AtomicU64::new(0);
static BLOCKED: AtomicU64 = AtomicU64::new(0);

impl IpcCounts {
    /// The counts of this process so far.
    pub fn now() -> Self {
        Self {
            notified: NOTIFIED.load(Relaxed),
            batch_notified: BATCH_NOTIFIED.load(Relaxed),
            supervision_notified: SUPERVISION_NOTIFIED.load(Relaxed),
            blocked: BLOCKED.load(Relaxed),
        }
    }

    /// What was counted after `earlier`.
    pub fn since(self, earlier: Self) -> Self {
        Self {
            notified: self.notified - earlier.notified,
            batch_notified: self.batch_notified - earlier.batch_notified,
            supervision_notified: self.supervision_notified - earlier.supervision_notified,
            blocked: self.blocked - earlier.blocked,
        }
    }

    pub(crate) fn add_notified(n: usize, counted: Notified) {
        let counter = match counted {
            Notified::Sample => &NOTIFIED,
            Notified::Batch => &BATCH_NOTIFIED,
            Notified::Supervision => &SUPERVISION_NOTIFIED,
        };
        counter.fetch_add(n as u64, Relaxed);
    }

    pub(crate) fn add_blocked() {
        BLOCKED.fetch_add(1, Relaxed);
    }

    /// Where a node of kind `kind` leaves its counts in the run folder.
    pub fn file(kind: &str) -> String {
        format!("ipc-{kind}.json")
    }
}
