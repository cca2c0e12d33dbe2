//! The mission node: the reference of a tick, under remote command ([`Guidance`]). Without a
//! command it is a function of time, so in lockstep it runs ahead of the control path (by
//! `shell::AHEAD` ticks, woken once per batch).

use skyloop_runtime::node::{Clock, Node};
use skyloop_types::convert::arr3;
use skyloop_types::{Config, GuidanceCommand, Reference, flags, source};

use crate::guidance::Guidance;

pub struct MissionNode {
    guidance: Guidance,
}

impl MissionNode {
    pub fn new(cfg: &Config) -> Self {
        Self {
            guidance: Guidance::new(&cfg.mission, &cfg.commands),
        }
    }
}

impl Node for MissionNode {
    /// The commands the gateway accepted since the last step, oldest first.
    type Input = Vec<GuidanceCommand>;
    type Output = Reference;

    /// Flies the new commands from this tick on, then gives the tick's reference.
    fn step(&mut self, clock: &Clock, commands: &Vec<GuidanceCommand>) -> Reference {
        for c in commands {
            match self.guidance.apply(c, clock.t_s()) {
                Ok(()) => tracing::info!(
                    tick = clock.tick,
                    kind = c.kind,
                    station_seq = c.station_seq,
                    "command flown"
                ),
                Err(e) => tracing::warn!(tick = clock.tick, "command not flown: {e}"),
            }
        }
        let r = self.guidance.reference(clock.t_s());
        let mut header = clock.header(source::MISSION);
        if !self.guidance.armed() {
            header.flags |= flags::DISARMED;
        }
        Reference {
            header,
            p: arr3(&r.p),
            v: arr3(&r.v),
            a: arr3(&r.a),
            yaw: r.yaw,
        }
    }
}
