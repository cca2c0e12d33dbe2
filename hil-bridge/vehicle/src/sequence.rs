//! Loss, duplication and reordering on the link, told from sequence numbers alone.

use serde::{Deserialize, Serialize};

/// What one arrival was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// The first sample (or the first after a reset).
    First,
    /// Newer than every sample before it; `lost` samples of the stride were skipped.
    Next { lost: u64 },
    /// The newest sample again.
    Duplicate,
    /// Older than the newest: it arrived out of order (or is an older duplicate). Not used.
    Late,
}

impl Arrival {
    /// True if the sample is new and may be used.
    pub fn is_new(self) -> bool {
        matches!(self, Self::First | Self::Next { .. })
    }
}

/// Counts of a stream's arrivals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SequenceCounts {
    pub received: u64,
    pub lost: u64,
    pub duplicated: u64,
    pub late: u64,
}

/// A stream whose senders number their samples in steps of `stride` (the vehicle sends every
/// `stride`-th physics tick).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SequenceTracker {
    stride: u64,
    newest: Option<u64>,
    pub counts: SequenceCounts,
}

impl SequenceTracker {
    pub fn new(stride: u64) -> Self {
        Self {
            stride: stride.max(1),
            newest: None,
            counts: SequenceCounts::default(),
        }
    }

    /// Classifies sample `seq` and counts it.
    pub fn observe(&mut self, seq: u64) -> Arrival {
        self.counts.received += 1;
        let arrival = match self.newest {
            None => Arrival::First,
            Some(n) if seq == n => Arrival::Duplicate,
            Some(n) if seq < n => Arrival::Late,
            Some(n) => Arrival::Next {
                lost: ((seq - n) / self.stride).saturating_sub(1),
            },
        };
        match arrival {
            Arrival::First => self.newest = Some(seq),
            Arrival::Next { lost } => {
                self.counts.lost += lost;
                self.newest = Some(seq);
            }
            Arrival::Duplicate => self.counts.duplicated += 1,
            Arrival::Late => self.counts.late += 1,
        }
        arrival
    }

    /// The sender restarted: its numbers start again; the counts stay.
    pub fn reset(&mut self) {
        self.newest = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_duplicates_and_reordering_are_told_apart() {
        let mut t = SequenceTracker::new(4);
        assert_eq!(t.observe(100), Arrival::First);
        assert_eq!(t.observe(104), Arrival::Next { lost: 0 });
        assert_eq!(t.observe(116), Arrival::Next { lost: 2 });
        assert_eq!(t.observe(116), Arrival::Duplicate);
        assert_eq!(t.observe(112), Arrival::Late);
        assert_eq!(t.observe(120), Arrival::Next { lost: 0 });
        assert_eq!(
            t.counts,
            SequenceCounts {
                received: 6,
                lost: 2,
                duplicated: 1,
                late: 1
            }
        );
        t.reset();
        assert_eq!(
            t.observe(8),
            Arrival::First,
            "a restarted sender starts again"
        );
        assert_eq!(t.counts.received, 7);
    }
}
