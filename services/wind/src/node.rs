//! The wind node: the Dryden wind of a tick. A function of time alone, so in lockstep it runs
//! ahead of the control path (by `shell::AHEAD` ticks, woken once per batch) and in real time it
//! catches up to the state's tick.

use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::arr3;
use skyloop_types::{Config, Wind, source};

use crate::Dryden;

pub struct WindNode {
    dryden: Dryden,
    /// The wind of the newest tick computed, `None` before the first.
    newest: Option<Wind>,
}

impl WindNode {
    pub fn new(cfg: &Config) -> Self {
        let dryden = Dryden::new(
            &cfg.wind,
            cfg.scenario.dt_s,
            cfg.mission.hover_position_m[2],
            cfg.seed,
        );
        Self {
            dryden,
            newest: None,
        }
    }
}

impl Node for WindNode {
    type Input = ();
    type Output = Wind;

    /// The wind of `clock.tick`: the filters step through every tick up to it, in order, so a
    /// tick's wind is the same however the ticks are asked for.
    fn step(&mut self, clock: &Clock, _: &()) -> Wind {
        loop {
            match self.newest {
                Some(w) if w.header.seq >= clock.tick => return w,
                _ => {
                    let seq = self.newest.map_or(0, |w| w.header.seq + 1);
                    let w = self.dryden.step();
                    let at = Clock {
                        tick: seq,
                        ..*clock
                    };
                    self.newest = Some(Wind {
                        header: at.header(source::WIND),
                        velocity: arr3(&w.velocity),
                        gust: arr3(&w.gust),
                    });
                }
            }
        }
    }
}
