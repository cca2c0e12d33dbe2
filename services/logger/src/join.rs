//! Which reference and control output a real-time tick is scored with, one rule for the logger
//! (as the samples arrive) and for [`replay`](crate::replay) (from the log), so that a run's
//! summary and `skyloop report` on its log agree.
//!
//! In lockstep every node answers every tick, and tick k joins state(k), reference(k) and
//! actuator(k) by seq. In real time a node that fell behind answers the newest state and skips
//! the ones between, so tick k joins state(k) with the newest reference and actuator command
//! stamped at or before k: what the vehicle was flying then. The logger can score tick k only
//! once no such sample can still arrive: each publisher's seqs increase, so once it has a
//! reference and an actuator command stamped k or later (or the flight is over).
//!
//! A graph with no actuator command on the ground (HIL cut at the attitude setpoint: the
//! vehicle's own attitude law drives its motors) scores its ticks on the reference alone.

use std::collections::VecDeque;

use skyloop_types::{ActuatorCommand, Reference, VehicleState, flags};

/// Real-time ticks waiting for their reference and control output, and what they are scored with.
#[derive(Debug, Clone)]
pub struct NewestBefore {
    states: VecDeque<VehicleState>,
    references: VecDeque<Reference>,
    actuators: VecDeque<ActuatorCommand>,
    /// The newest of each at or before the last tick settled.
    reference: Option<Reference>,
    actuator: Option<ActuatorCommand>,
    /// The highest seq received of each.
    seen: [Option<u64>; 2],
    /// Ticks kept waiting at most: past them, a tick whose publishers went quiet (a node down)
    /// is settled with what there is.
    patience: usize,
    /// Whether the graph publishes actuator commands (else no tick waits for one).
    actuated: bool,
}

impl NewestBefore {
    pub fn new(patience: usize, actuated: bool) -> Self {
        Self {
            states: VecDeque::new(),
            references: VecDeque::new(),
            actuators: VecDeque::new(),
            reference: None,
            actuator: None,
            seen: [None; 2],
            patience,
            actuated,
        }
    }

    /// A state; the last one (END) ends the flight and is no tick.
    pub fn state(&mut self, s: &VehicleState) {
        if s.header.flags & flags::END == 0 {
            self.states.push_back(*s);
        }
    }

    /// A reference; one not yet valid (before the mission's first) tracks nothing.
    pub fn reference(&mut self, r: &Reference) {
        if r.header.flags & flags::VALID != 0 {
            self.seen[0] = self.seen[0].max(Some(r.header.seq));
            self.references.push_back(*r);
        }
    }

    pub fn actuator(&mut self, a: &ActuatorCommand) {
        self.seen[1] = self.seen[1].max(Some(a.header.seq));
        self.actuators.push_back(*a);
    }

    /// Scores every tick that can be (all of them once the flight is `over`), in order.
    pub fn settle(
        &mut self,
        over: bool,
        mut score: impl FnMut(&VehicleState, &Reference, Option<&ActuatorCommand>),
    ) {
        let waited = if self.actuated { 2 } else { 1 };
        while let Some(s) = self.states.front() {
            let k = s.header.seq;
            let answered = (self.seen[..waited].iter()).all(|seen| seen.is_some_and(|x| x >= k));
            if !(over || answered || self.states.len() > self.patience) {
                break;
            }
            let s = self.states.pop_front().expect("a front state");
            newest_at(&mut self.references, &mut self.reference, k, |r| {
                r.header.seq
            });
            newest_at(&mut self.actuators, &mut self.actuator, k, |a| a.header.seq);
            match (&self.reference, &self.actuator) {
                (Some(r), Some(a)) => score(&s, r, Some(a)),
                (Some(r), None) if !self.actuated => score(&s, r, None),
                _ => {}
            }
        }
    }
}

/// Moves `newest` on to the last of `queue` stamped at or before `k`.
fn newest_at<T>(queue: &mut VecDeque<T>, newest: &mut Option<T>, k: u64, seq: impl Fn(&T) -> u64) {
    while queue.front().is_some_and(|x| seq(x) <= k) {
        *newest = queue.pop_front();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_types::Header;

    fn header(seq: u64, flags: u32) -> Header {
        Header {
            seq,
            flags,
            ..Default::default()
        }
    }

    fn state(k: u64) -> VehicleState {
        VehicleState {
            header: header(k, 0),
            ..Default::default()
        }
    }

    fn reference(k: u64) -> Reference {
        Reference {
            header: header(k, flags::VALID),
            ..Default::default()
        }
    }

    fn actuator(k: u64) -> ActuatorCommand {
        ActuatorCommand {
            header: header(k, 0),
            ..Default::default()
        }
    }

    fn settled(j: &mut NewestBefore, over: bool) -> Vec<[u64; 3]> {
        let mut out = Vec::new();
        j.settle(over, |s, r, a| {
            out.push([
                s.header.seq,
                r.header.seq,
                a.map_or(u64::MAX, |a| a.header.seq),
            ])
        });
        out
    }

    #[test]
    fn a_tick_is_scored_with_the_newest_answers_at_or_before_it_once_both_came() {
        let mut j = NewestBefore::new(100, true);
        for k in 0..4 {
            j.state(&state(k));
        }
        j.reference(&reference(0));
        j.reference(&reference(2));
        j.actuator(&actuator(1));
        // Tick 0 has no actuator yet at or before it; tick 1 is answered by both.
        assert_eq!(settled(&mut j, false), vec![[1, 0, 1]]);
        j.actuator(&actuator(3));
        j.reference(&reference(3));
        assert_eq!(settled(&mut j, false), vec![[2, 2, 1], [3, 3, 3]]);
    }

    #[test]
    fn the_end_of_the_flight_or_a_silent_node_settles_what_waits() {
        let mut j = NewestBefore::new(1, true);
        j.reference(&reference(0));
        j.actuator(&actuator(0));
        for k in 0..3 {
            j.state(&state(k));
        }
        // The actuator's publisher went quiet: past the patience the oldest tick settles.
        assert_eq!(settled(&mut j, false), vec![[0, 0, 0], [1, 0, 0]]);
        let mut end = state(3);
        end.header.flags = flags::END;
        j.state(&end);
        assert_eq!(settled(&mut j, true), vec![[2, 0, 0]], "END is no tick");
    }

    #[test]
    fn with_no_actuator_on_the_ground_a_tick_waits_for_its_reference_alone() {
        let mut j = NewestBefore::new(100, false);
        for k in 0..3 {
            j.state(&state(k));
        }
        j.reference(&reference(1));
        assert_eq!(
            settled(&mut j, false),
            vec![[1, 1, u64::MAX]],
            "tick 0 has no reference"
        );
        j.reference(&reference(2));
        assert_eq!(settled(&mut j, false), vec![[2, 2, u64::MAX]]);
    }
}
