//! What the emulated line does to the bytes it carries, and when they arrive: pure functions of
//! the configuration, a seed and the time, so they are tested without a pty and a run's faults
//! follow from its seed.

use std::ops::AddAssign;

use rand::distr::{Bernoulli, Distribution};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skyloop_types::LineFaults;

/// Bits on the wire per byte: a UART at 8N1 sends a start bit, eight data bits and a stop bit.
pub const BITS_PER_BYTE: f64 = 10.0;

/// Bits in the byte a flip fault picks from.
const BITS_IN_A_BYTE: u32 = 8;

/// How many bytes each fault touched. `bytes_out = bytes_in - dropped - blacked_out - truncated
/// + duplicated`: every lost byte is counted exactly once, by the first fault that took it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultCounts {
    /// Bytes lost one by one (`drop`).
    pub dropped: u64,
    /// Bytes delivered with one bit inverted (`flip`).
    pub flipped: u64,
    /// Extra copies delivered (`duplicate`).
    pub duplicated: u64,
    /// Bytes lost because their chunk was cut short (`truncate`); bytes, not chunks, so the
    /// balance above holds.
    pub truncated: u64,
    /// Bytes lost inside a blackout window.
    pub blacked_out: u64,
}

impl AddAssign for FaultCounts {
    fn add_assign(&mut self, other: Self) {
        self.dropped += other.dropped;
        self.flipped += other.flipped;
        self.duplicated += other.duplicated;
        self.truncated += other.truncated;
        self.blacked_out += other.blacked_out;
    }
}

/// What became of one byte, before blackouts and truncation (which depend on time and chunking).
enum Fate {
    Lost,
    Delivered {
        value: u8,
        flipped: bool,
        twice: bool,
    },
}

/// The faults of one direction of the line, drawn from a ChaCha8 stream.
///
/// Two generators, so that a byte's fate depends on its position in the direction's byte stream
/// only: `bytes` draws the per-byte faults for every byte (even one a blackout or a truncation
/// then takes), and `chunks` draws what depends on how the relay happened to read the bytes (cut
/// points, jitter). With the same seed, the same bytes are dropped, flipped and duplicated
/// whatever the scheduling was.
#[derive(Debug, Clone)]
pub struct FaultModel {
    drop: Option<Bernoulli>,
    flip: Option<Bernoulli>,
    duplicate: Option<Bernoulli>,
    truncate: Option<Bernoulli>,
    delay_s: f64,
    jitter_s: f64,
    /// `[start_s, end_s)` after the line opened.
    blackouts: Vec<(f64, f64)>,
    bytes: ChaCha8Rng,
    chunks: ChaCha8Rng,
}

/// A probability that never fires is `None`, so that a clean line draws nothing. Out-of-range
/// values (the configuration validates them, but this type does not rely on it) are clamped
/// rather than panicking.
fn bernoulli(p: f64) -> Option<Bernoulli> {
    if p.is_finite() && p > 0.0 {
        Bernoulli::new(p.min(1.0)).ok()
    } else {
        None
    }
}

fn non_negative(x: f64) -> f64 {
    if x.is_finite() { x.max(0.0) } else { 0.0 }
}

fn ms_to_s(ms: f64) -> f64 {
    non_negative(ms) / 1000.0
}

/// The generator of `stream`'s `half` (0: bytes, 1: chunks): distinct ChaCha streams of one key,
/// so the two never share a draw and every (seed, stream) is its own sequence.
fn generator(seed: u64, stream: u64, half: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream.wrapping_mul(2).wrapping_add(half));
    rng
}

impl FaultModel {
    /// The faults of one direction; `stream` tells the directions of one line apart.
    pub fn new(faults: &LineFaults, seed: u64, stream: u64) -> Self {
        let blackouts = faults
            .blackouts
            .iter()
            .map(|&[start, duration]| {
                (
                    non_negative(start),
                    non_negative(start) + non_negative(duration),
                )
            })
            .collect();
        Self {
            drop: bernoulli(faults.drop),
            flip: bernoulli(faults.flip),
            duplicate: bernoulli(faults.duplicate),
            truncate: bernoulli(faults.truncate),
            delay_s: ms_to_s(faults.delay_ms),
            jitter_s: ms_to_s(faults.jitter_ms),
            blackouts,
            bytes: generator(seed, stream, 0),
            chunks: generator(seed, stream, 1),
        }
    }

    /// True if `apply` passes every byte through unchanged (delay and jitter aside).
    pub fn is_transparent(&self) -> bool {
        self.drop.is_none()
            && self.flip.is_none()
            && self.duplicate.is_none()
            && self.truncate.is_none()
            && self.blackouts.is_empty()
    }

    /// Appends to `out` what reaches the far end of `chunk`, a read of the line at `t_s` (s since
    /// the line opened), and says what was done to it.
    pub fn apply(&mut self, chunk: &[u8], t_s: f64, out: &mut Vec<u8>) -> FaultCounts {
        let mut counts = FaultCounts::default();
        if self.is_transparent() {
            out.extend_from_slice(chunk);
            return counts;
        }
        let dark = self.in_blackout(t_s);
        let kept = if dark { 0 } else { self.cut_point(chunk.len()) };
        for (i, &byte) in chunk.iter().enumerate() {
            let fate = self.fate(byte);
            if dark {
                counts.blacked_out += 1;
            } else if i >= kept {
                counts.truncated += 1;
            } else {
                deliver(fate, out, &mut counts);
            }
        }
        counts
    }

    /// Latency added to a chunk beyond its time on the wire, s: `delay_ms` plus U[0, `jitter_ms`].
    pub fn extra_delay_s(&mut self) -> f64 {
        if self.jitter_s > 0.0 {
            self.delay_s + self.chunks.random_range(0.0..=self.jitter_s)
        } else {
            self.delay_s
        }
    }

    /// The largest `extra_delay_s` can be, s: how long bytes may stay on the wire.
    pub fn max_extra_delay_s(&self) -> f64 {
        self.delay_s + self.jitter_s
    }

    fn in_blackout(&self, t_s: f64) -> bool {
        self.blackouts
            .iter()
            .any(|&(start, end)| (start..end).contains(&t_s))
    }

    /// How many leading bytes of a chunk of `len` survive truncation: all of them, or with
    /// probability `truncate` a uniformly chosen `0..len` (at least one byte is lost).
    fn cut_point(&mut self, len: usize) -> usize {
        match &self.truncate {
            Some(truncate) if len > 0 && truncate.sample(&mut self.chunks) => {
                self.chunks.random_range(0..len)
            }
            _ => len,
        }
    }

    fn fate(&mut self, byte: u8) -> Fate {
        if self.drop.is_some_and(|d| d.sample(&mut self.bytes)) {
            return Fate::Lost;
        }
        let flipped = self.flip.is_some_and(|f| f.sample(&mut self.bytes));
        let value = if flipped {
            byte ^ (1 << self.bytes.random_range(0..BITS_IN_A_BYTE))
        } else {
            byte
        };
        let twice = self.duplicate.is_some_and(|d| d.sample(&mut self.bytes));
        Fate::Delivered {
            value,
            flipped,
            twice,
        }
    }
}

fn deliver(fate: Fate, out: &mut Vec<u8>, counts: &mut FaultCounts) {
    match fate {
        Fate::Lost => counts.dropped += 1,
        Fate::Delivered {
            value,
            flipped,
            twice,
        } => {
            out.push(value);
            counts.flipped += u64::from(flipped);
            if twice {
                out.push(value);
                counts.duplicated += 1;
            }
        }
    }
}

/// The line's clock: a UART shifts out one byte every `byte_time_s`, so bytes handed to it while
/// it is busy wait their turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacer {
    /// Time on the wire of one byte, s.
    pub byte_time_s: f64,
    /// When the line has sent everything it was given, s (same clock as the arrivals).
    pub free_at_s: f64,
}

impl Pacer {
    /// A line at `baud` (8N1); a baud of 0 is taken as 1 rather than dividing by zero.
    pub fn new(baud: u32) -> Self {
        Self {
            byte_time_s: BITS_PER_BYTE / f64::from(baud.max(1)),
            free_at_s: 0.0,
        }
    }

    /// When the last of `n_bytes` handed to the line at `arrival_s` has left it, s.
    pub fn deliver_at(&mut self, arrival_s: f64, n_bytes: usize) -> f64 {
        self.free_at_s = arrival_s.max(self.free_at_s) + n_bytes as f64 * self.byte_time_s;
        self.free_at_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEED: u64 = 7;
    const BAUD: u32 = 921_600;

    fn pattern(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i * 31 % 251) as u8).collect()
    }

    fn run(faults: &LineFaults, seed: u64, input: &[u8], t_s: f64) -> (Vec<u8>, FaultCounts) {
        let mut model = FaultModel::new(faults, seed, 0);
        let mut out = Vec::new();
        let counts = model.apply(input, t_s, &mut out);
        (out, counts)
    }

    fn faulty() -> LineFaults {
        LineFaults {
            drop: 0.01,
            flip: 0.01,
            duplicate: 0.01,
            truncate: 0.05,
            ..LineFaults::default()
        }
    }

    #[test]
    fn clean_line_is_the_identity() {
        let input = pattern(10_000);
        let (out, counts) = run(&LineFaults::default(), SEED, &input, 1.0);
        assert_eq!(out, input);
        assert_eq!(counts, FaultCounts::default());
    }

    #[test]
    fn same_seed_same_output_other_seed_or_stream_differs() {
        let input = pattern(10_000);
        let (a, ca) = run(&faulty(), SEED, &input, 0.0);
        let (b, cb) = run(&faulty(), SEED, &input, 0.0);
        let (c, _) = run(&faulty(), SEED + 1, &input, 0.0);
        let mut other_stream = Vec::new();
        FaultModel::new(&faulty(), SEED, 1).apply(&input, 0.0, &mut other_stream);
        assert_eq!((&a, ca), (&b, cb));
        assert_ne!(a, c);
        assert_ne!(a, other_stream);
    }

    #[test]
    fn byte_faults_do_not_depend_on_chunking() {
        let faults = LineFaults {
            drop: 0.02,
            flip: 0.02,
            duplicate: 0.02,
            ..LineFaults::default()
        };
        let input = pattern(5_000);
        let (whole, whole_counts) = run(&faults, SEED, &input, 0.0);
        let mut model = FaultModel::new(&faults, SEED, 0);
        let (mut pieces, mut piece_counts) = (Vec::new(), FaultCounts::default());
        for piece in input.chunks(37) {
            piece_counts += model.apply(piece, 0.0, &mut pieces);
        }
        assert_eq!(pieces, whole);
        assert_eq!(piece_counts, whole_counts);
    }

    #[test]
    fn drop_rate_is_within_five_sigma() {
        const N: usize = 200_000;
        const P: f64 = 0.03;
        let faults = LineFaults {
            drop: P,
            ..LineFaults::default()
        };
        let (out, counts) = run(&faults, SEED, &pattern(N), 0.0);
        let mean = N as f64 * P;
        let sigma = (N as f64 * P * (1.0 - P)).sqrt();
        assert!(
            (counts.dropped as f64 - mean).abs() < 5.0 * sigma,
            "dropped {} vs {mean} ± 5·{sigma}",
            counts.dropped
        );
        assert_eq!(out.len() as u64, N as u64 - counts.dropped);
    }

    #[test]
    fn a_flipped_byte_differs_in_exactly_one_bit() {
        let input = pattern(10_000);
        let (every, counts) = run(
            &LineFaults {
                flip: 1.0,
                ..LineFaults::default()
            },
            SEED,
            &input,
            0.0,
        );
        assert_eq!(counts.flipped, input.len() as u64);
        assert!(
            input
                .iter()
                .zip(&every)
                .all(|(a, b)| (a ^ b).count_ones() == 1)
        );

        let (some, counts) = run(
            &LineFaults {
                flip: 0.05,
                ..LineFaults::default()
            },
            SEED,
            &input,
            0.0,
        );
        let differing: Vec<u32> = input
            .iter()
            .zip(&some)
            .map(|(a, b)| (a ^ b).count_ones())
            .filter(|&d| d > 0)
            .collect();
        assert_eq!(differing.len() as u64, counts.flipped);
        assert!(counts.flipped > 0 && differing.iter().all(|&d| d == 1));
    }

    #[test]
    fn blackout_drops_every_byte_inside_and_none_outside() {
        let faults = LineFaults {
            blackouts: vec![[1.0, 0.5], [3.0, 0.25]],
            ..LineFaults::default()
        };
        let mut model = FaultModel::new(&faults, SEED, 0);
        let input = pattern(100);
        for step in 0..400 {
            let t = f64::from(step) * 0.01;
            let inside = (1.0..1.5).contains(&t) || (3.0..3.25).contains(&t);
            let mut out = Vec::new();
            let counts = model.apply(&input, t, &mut out);
            if inside {
                assert!(out.is_empty(), "t = {t}");
                assert_eq!(
                    counts,
                    FaultCounts {
                        blacked_out: input.len() as u64,
                        ..FaultCounts::default()
                    }
                );
            } else {
                assert_eq!(out, input, "t = {t}");
                assert_eq!(counts, FaultCounts::default());
            }
        }
    }

    #[test]
    fn duplicate_lengthens_the_output_by_the_count() {
        let input = pattern(10_000);
        let (out, counts) = run(
            &LineFaults {
                duplicate: 0.1,
                ..LineFaults::default()
            },
            SEED,
            &input,
            0.0,
        );
        assert!(counts.duplicated > 0);
        assert_eq!(out.len() as u64, input.len() as u64 + counts.duplicated);
        let mut undone = out.clone();
        undone.dedup();
        let mut input_runs = input.clone();
        input_runs.dedup();
        assert_eq!(
            undone, input_runs,
            "a duplicate is the same byte, next to its original"
        );
    }

    #[test]
    fn truncation_keeps_a_strict_prefix() {
        let input = pattern(500);
        let mut model = FaultModel::new(
            &LineFaults {
                truncate: 1.0,
                ..LineFaults::default()
            },
            SEED,
            0,
        );
        for _ in 0..100 {
            let mut out = Vec::new();
            let counts = model.apply(&input, 0.0, &mut out);
            assert!(out.len() < input.len());
            assert_eq!(out[..], input[..out.len()]);
            assert_eq!(counts.truncated, (input.len() - out.len()) as u64);
        }
    }

    #[test]
    fn counts_balance_the_byte_totals() {
        let faults = LineFaults {
            blackouts: vec![[0.5, 0.1]],
            ..faulty()
        };
        let mut model = FaultModel::new(&faults, SEED, 0);
        let input = pattern(300);
        let (mut out, mut counts) = (Vec::new(), FaultCounts::default());
        for step in 0..100 {
            counts += model.apply(&input, f64::from(step) * 0.01, &mut out);
        }
        let bytes_in = 100 * input.len() as u64;
        assert!(
            counts.dropped > 0
                && counts.flipped > 0
                && counts.duplicated > 0
                && counts.truncated > 0
                && counts.blacked_out > 0
        );
        assert_eq!(
            out.len() as u64,
            bytes_in - counts.dropped - counts.blacked_out - counts.truncated + counts.duplicated
        );
    }

    #[test]
    fn extra_delay_is_delay_plus_bounded_jitter() {
        let faults = LineFaults {
            delay_ms: 5.0,
            jitter_ms: 2.0,
            ..LineFaults::default()
        };
        let mut model = FaultModel::new(&faults, SEED, 0);
        let delays: Vec<f64> = (0..1000).map(|_| model.extra_delay_s()).collect();
        assert!(delays.iter().all(|d| (0.005..=0.007).contains(d)));
        assert!(delays.iter().any(|&d| d != delays[0]), "jitter varies");
        assert_eq!(model.max_extra_delay_s(), 0.007);
        assert_eq!(
            FaultModel::new(
                &LineFaults {
                    delay_ms: 5.0,
                    ..LineFaults::default()
                },
                SEED,
                0
            )
            .extra_delay_s(),
            0.005
        );
    }

    #[test]
    fn pacer_queues_back_to_back_chunks() {
        let mut pacer = Pacer::new(BAUD);
        let byte_s = 10.0 / f64::from(BAUD);
        let t0 = 2.0;
        assert_eq!(pacer.deliver_at(t0, 100), t0 + 100.0 * byte_s);
        // Handed over while the first chunk is still on the wire: it waits its turn.
        let second = pacer.deliver_at(t0 + 10.0 * byte_s, 50);
        assert!((second - (t0 + 150.0 * byte_s)).abs() < 1e-12);
        let third = pacer.deliver_at(t0 + 20.0 * byte_s, 1);
        assert!((third - (t0 + 151.0 * byte_s)).abs() < 1e-12);
    }

    #[test]
    fn pacer_idle_gap_restarts_at_the_arrival() {
        let mut pacer = Pacer::new(BAUD);
        let byte_s = 10.0 / f64::from(BAUD);
        pacer.deliver_at(1.0, 100);
        let later = 1.5;
        assert_eq!(pacer.deliver_at(later, 10), later + 10.0 * byte_s);
        assert_eq!(pacer.free_at_s, later + 10.0 * byte_s);
    }
}
