//! The bridge's view of the link as a pure function of the silence since the last state.

use serde::{Deserialize, Serialize};
use skyloop_types::link_state::{CONNECTING, FAILSAFE, HOLDING, UP};

/// Missed state periods after which the link counts as silent and the bridge starts holding.
pub const LATE_PERIODS: f64 = 3.0;

/// One change of the link's state, for the log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub from: u32,
    pub to: u32,
    /// CLOCK_MONOTONIC, s.
    pub at_s: f64,
    /// Silence since the last state then, s (0 for the first state).
    pub silence_s: f64,
}

pub fn state_name(state: u32) -> &'static str {
    match state {
        CONNECTING => "connecting",
        UP => "up",
        HOLDING => "holding the last command",
        FAILSAFE => "failsafe",
        _ => "unknown",
    }
}

/// Up while states come; holding the last command from [`LATE_PERIODS`] periods of silence
/// up to `hold_s`; failsafe after.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkWatch {
    late_s: f64,
    hold_s: f64,
    state: u32,
}

impl LinkWatch {
    pub fn new(state_period_s: f64, hold_s: f64) -> Self {
        Self {
            late_s: (LATE_PERIODS * state_period_s).min(hold_s),
            hold_s,
            state: CONNECTING,
        }
    }

    pub fn state(&self) -> u32 {
        self.state
    }

    /// The state at `now_s` given the last state's arrival, and the change if there was one.
    pub fn update(&mut self, now_s: f64, last_state_s: Option<f64>) -> Option<Transition> {
        let silence = last_state_s.map(|t| (now_s - t).max(0.0));
        let to = match silence {
            None => CONNECTING,
            Some(s) if s <= self.late_s => UP,
            Some(s) if s <= self.hold_s => HOLDING,
            Some(_) => FAILSAFE,
        };
        (to != self.state).then(|| {
            let t = Transition {
                from: self.state,
                to,
                at_s: now_s,
                silence_s: silence.unwrap_or_default(),
            };
            self.state = to;
            t
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_then_holding_then_failsafe_then_up_again() {
        let mut w = LinkWatch::new(0.004, 0.1);
        assert_eq!(w.update(0.0, None), None, "connecting at first");
        assert_eq!(w.update(1.0, Some(1.0)).map(|t| t.to), Some(UP));
        assert_eq!(
            w.update(1.0119, Some(1.0)),
            None,
            "up to three periods late is still up"
        );
        assert_eq!(
            w.update(1.013, Some(1.0)).map(|t| (t.from, t.to)),
            Some((UP, HOLDING))
        );
        assert_eq!(w.update(1.0999, Some(1.0)), None);
        let t = w.update(1.101, Some(1.0)).unwrap();
        assert_eq!((t.from, t.to), (HOLDING, FAILSAFE));
        assert!((t.silence_s - 0.101).abs() < 1e-9);
        assert_eq!(
            w.update(3.0, Some(3.0)).map(|t| (t.from, t.to)),
            Some((FAILSAFE, UP))
        );
    }
}
