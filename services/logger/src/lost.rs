//! What a recording lost, by topic and tick: PX4's logger counts its dropouts and rosbag2
//! reports its lost messages; skyloop's logger does both, in the run's summary and in the log
//! itself (the [`LOG_LOST`](crate::mcap_log::records::LOG_LOST) record).
//!
//! Two ways to lose a sample. It *overflowed* when the logger's queue of its topic was full (the
//! logger was kept from running for longer than its stall budget) and the oldest sample gave way
//! to the newest; it went *unwritten* when it reached the logger but not the file (a write
//! failed: a full disk, a file-size limit). The plant publishes a state every tick (a vehicle over
//! a HIL link every state period), so a gap in the states' ticks is an overflow, exactly (over a
//! link, or a state the link lost, which the log lacks too). The other topics' publishers may skip ticks of
//! their own accord in real time (a node that fell behind takes the newest state), so a gap there
//! counts only when it lies in front of a queue found full, the one case where the logger can
//! have dropped the samples.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// What the recording lost of one topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicLoss {
    /// Ticks whose sample never reached the logger: its queue overflowed.
    pub overflowed: u64,
    /// Samples that reached the logger but not the file.
    pub unwritten: u64,
    /// Every tick lost, as inclusive ranges `[first, last]` in increasing order.
    pub ticks: Vec<[u64; 2]>,
}

impl TopicLoss {
    /// How many ticks `ticks` covers.
    pub fn ticks_lost(&self) -> u64 {
        self.ticks.iter().map(|[a, b]| b - a + 1).sum()
    }

    fn add_ticks(&mut self, first: u64, last: u64) {
        match self.ticks.last_mut() {
            Some(r) if first <= r[1] + 1 => r[1] = r[1].max(last),
            _ => self.ticks.push([first, last]),
        }
    }
}

/// What a recording lost, by channel topic (`state`, `actuator_cmd`, ...); empty when nothing was.
pub type LogLost = BTreeMap<String, TopicLoss>;

/// Keeps the books of a recording's losses as samples arrive and as writes fail.
#[derive(Debug, Clone, Default)]
pub struct LossBook {
    lost: LogLost,
    /// The tick of the last sample received, by topic.
    last: BTreeMap<&'static str, u64>,
}

impl LossBook {
    /// Samples of a topic published every `stride` ticks from 0 on (the state: every tick in
    /// simulation, at the vehicle's state rate over a HIL link) arrived: every one skipped
    /// overflowed.
    pub fn every_tick(
        &mut self,
        topic: &'static str,
        stride: u64,
        ticks: impl IntoIterator<Item = u64>,
    ) {
        for k in ticks {
            let expected = self.last.get(topic).map_or(0, |l| l + stride);
            if k > expected {
                self.overflow(topic, expected, k - 1);
            }
            self.last.insert(topic, k);
        }
    }

    /// A batch drained from the queue of `depth` samples of a topic whose publisher may skip
    /// ticks: the gap in front of the batch overflowed if the queue was found full.
    pub fn drained(&mut self, topic: &'static str, depth: usize, ticks: &[u64]) {
        let (Some(&first), Some(&last)) = (ticks.first(), ticks.last()) else {
            return;
        };
        if ticks.len() >= depth
            && let Some(&before) = self.last.get(topic)
            && first > before + 1
        {
            self.overflow(topic, before + 1, first - 1);
        }
        self.last.insert(topic, last);
    }

    /// A sample of `topic` at `tick` reached the logger but not the file.
    pub fn unwritten(&mut self, topic: &str, tick: u64) {
        let t = self.lost.entry(topic.to_owned()).or_default();
        t.unwritten += 1;
        t.add_ticks(tick, tick);
    }

    fn overflow(&mut self, topic: &str, first: u64, last: u64) {
        let t = self.lost.entry(topic.to_owned()).or_default();
        t.overflowed += last - first + 1;
        t.add_ticks(first, last);
    }

    /// The books so far.
    pub fn lost(&self) -> &LogLost {
        &self.lost
    }

    /// Adds what another book (the writer's) counted.
    pub fn merge(&mut self, other: LogLost) {
        for (topic, loss) in other {
            let t = self.lost.entry(topic).or_default();
            t.overflowed += loss.overflowed;
            t.unwritten += loss.unwritten;
            let mut ranges: Vec<[u64; 2]> = t.ticks.drain(..).chain(loss.ticks).collect();
            ranges.sort_unstable();
            for [a, b] in ranges {
                t.add_ticks(a, b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_gap_in_the_states_is_an_overflow_counted_by_tick() {
        let mut b = LossBook::default();
        b.every_tick("state", 1, [0, 1, 2, 5, 6, 9]);
        let s = &b.lost()["state"];
        assert_eq!(s.ticks, vec![[3, 4], [7, 8]]);
        assert_eq!((s.overflowed, s.ticks_lost(), s.unwritten), (4, 4, 0));
        // A logger that joins late has lost the ticks before its first state.
        let mut late = LossBook::default();
        late.every_tick("state", 1, [3, 4]);
        assert_eq!(late.lost()["state"].ticks, vec![[0, 2]]);
    }

    #[test]
    fn a_skipping_publisher_loses_nothing_unless_its_queue_was_full() {
        let mut b = LossBook::default();
        b.drained("actuator_cmd", 4, &[0, 2, 5]);
        b.drained("actuator_cmd", 4, &[9]);
        assert!(b.lost().is_empty(), "skipped ticks are not lost ones");
        b.drained("actuator_cmd", 4, &[20, 21, 22, 23]);
        assert_eq!(b.lost()["actuator_cmd"].ticks, vec![[10, 19]]);
        assert_eq!(b.lost()["actuator_cmd"].overflowed, 10);
    }

    #[test]
    fn unwritten_samples_join_their_neighbours_and_books_merge_in_order() {
        let mut reader = LossBook::default();
        reader.every_tick("state", 1, [0, 1, 4]);
        let mut writer = LossBook::default();
        for k in [7, 8, 9, 10, 12] {
            writer.unwritten("state", k);
        }
        assert_eq!(writer.lost()["state"].ticks, vec![[7, 10], [12, 12]]);
        reader.merge(writer.lost().clone());
        let s = &reader.lost()["state"];
        assert_eq!(s.ticks, vec![[2, 3], [7, 10], [12, 12]]);
        assert_eq!((s.overflowed, s.unwritten, s.ticks_lost()), (2, 5, 7));
    }

    #[test]
    fn states_a_period_apart_lose_nothing_and_a_missing_one_its_period() {
        let mut b = LossBook::default();
        b.every_tick("state", 4, [0, 4, 8, 16, 20]);
        let lost = &b.lost()["state"];
        assert_eq!((lost.overflowed, lost.ticks.clone()), (4, vec![[12, 15]]));
    }
}
