//! What the endpoint decides as an autopilot, checked as a station's command is: an uploaded
//! mission flown item by item (each item's legs, reached, held, the next), aborted when refused,
//! and a landed vehicle disarmed.

use mavlink::dialects::common::{
    MISSION_ITEM_REACHED_DATA, MavCmd, MavMessage, MavResult, MavSeverity, MissionState,
};
use skyloop_bridge::command::{Mode, Rejection};
use skyloop_types::{VehicleState, flags};

use super::{Endpoint, Sender};
use crate::commands::Body;
use crate::mission::Step;
use crate::params;
use crate::profile::Flight;
use skyloop_bridge::command::{Arm, Setpoint};

/// One leg of a mission item: what is sent to the checker, and when it is reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Leg {
    /// A go-to, reached within `radius_m` of `p`.
    Goto {
        p: [f64; 3],
        yaw: Option<f64>,
        radius_m: f64,
    },
    /// A climb, reached within `radius_m` of height `z`.
    Climb { z: f64, radius_m: f64 },
    /// A landing (or a return and landing), reached on the ground.
    Down { rtl: bool },
}

/// The uploaded mission being flown: the current item's progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Run {
    /// The current item's legs, planned from where it starts (empty: not yet planned); a land
    /// item at a position is two, there and then down.
    legs: Vec<Leg>,
    /// The leg being flown or to fly.
    next: usize,
    /// `next` was accepted by the checker and is being flown.
    flying: bool,
    /// When the item was reached: its hold time runs from then.
    reached_at: Option<f64>,
}

impl Endpoint<'_> {
    /// PX4's COM_DISARM_LAND: on the ground after a landing for that long, disarm.
    pub(super) fn disarm_when_landed(&mut self, now: f64, s: &VehicleState) {
        let on_ground = s.header.flags & flags::ON_GROUND != 0;
        if !(self.landing && on_ground && self.vehicle.armed()) {
            self.ground_since = None;
            return;
        }
        let after = self.params.get(params::DISARM_LAND);
        let since = *self.ground_since.get_or_insert(now);
        if after <= 0.0 || now - since < after {
            return;
        }
        match self.fly(Body::Arm(Arm { armed: false }), Sender::Autopilot, None) {
            Ok(_) => {
                self.landing = false;
                self.say(MavSeverity::MAV_SEVERITY_INFO, "Disarmed by landing");
            }
            // Spacing: asked again on the next loop.
            Err(Rejection::TooSoon { .. }) => {}
            Err(why) => {
                self.landing = false;
                self.refuse(
                    None,
                    MavResult::MAV_RESULT_DENIED,
                    "Rejected",
                    &format!("disarm after landing: {why}"),
                );
            }
        }
    }

    /// The legs of mission item `step` (a land item at a position: there first, then down).
    pub(super) fn legs(&self, step: &Step) -> Vec<Leg> {
        let radius = self.params.get(params::ACCEPTANCE_RADIUS);
        let here = self.vehicle.reference.map_or([0.0; 3], |r| r.p);
        match *step {
            Step::Waypoint {
                p, yaw, radius_m, ..
            } => vec![Leg::Goto {
                p,
                yaw,
                radius_m: radius_m.unwrap_or(radius),
            }],
            Step::Loiter { p, yaw } => vec![Leg::Goto {
                p,
                yaw,
                radius_m: radius,
            }],
            Step::Takeoff { z, .. } => vec![Leg::Climb {
                z: z.max(here[2]),
                radius_m: radius,
            }],
            Step::Land { at: Some([x, y]) } if (x - here[0]).hypot(y - here[1]) > radius => {
                vec![
                    Leg::Goto {
                        p: [x, y, here[2]],
                        yaw: None,
                        radius_m: radius,
                    },
                    Leg::Down { rtl: false },
                ]
            }
            Step::Land { .. } => vec![Leg::Down { rtl: false }],
            Step::ReturnToLaunch => vec![Leg::Down { rtl: true }],
        }
    }

    /// Flies the current item of the uploaded mission: each leg through the checker, then
    /// MISSION_ITEM_REACHED once reached, and after its hold time the next item.
    pub(super) fn fly_mission(&mut self, now: f64, s: &VehicleState) {
        let Some(mut run) = self.run.clone() else {
            return;
        };
        let index = self.mission.current();
        let home = self.setup.config.mavlink.home.clone();
        let Some(step) = self
            .mission
            .items()
            .get(usize::from(index))
            .and_then(|item| Step::of(item, &home).ok())
        else {
            self.abort_mission(index, "no such item");
            return;
        };
        if run.legs.is_empty() {
            run.legs = self.legs(&step);
        }
        let leg = run.legs[run.next];
        if !run.flying {
            let yaw = self.vehicle.reference.map_or(0.0, |r| r.yaw);
            let body = match leg {
                Leg::Goto { p, yaw: y, .. } => Body::Setpoint(Setpoint::Position {
                    p,
                    yaw: y.unwrap_or(yaw),
                }),
                Leg::Climb { z, .. } => Body::Setpoint(Setpoint::Takeoff { z }),
                Leg::Down { rtl: false } => Body::Mode(Mode::Land),
                Leg::Down { rtl: true } => Body::Mode(Mode::Rtl),
            };
            match self.fly(body, Sender::Autopilot, Some(Flight::Mission)) {
                Ok(_) => {
                    run.flying = true;
                    self.run = Some(run);
                }
                // The checker's spacing: the leg is asked again on the next loop.
                Err(Rejection::TooSoon { .. } | Rejection::RateLimit { .. }) => {
                    self.run = Some(run);
                }
                Err(why) => self.abort_mission(index, &why.to_string()),
            }
            return;
        }
        let reached = match leg {
            Leg::Goto { p, radius_m, .. } => {
                (0..3).map(|i| (s.p[i] - p[i]).powi(2)).sum::<f64>().sqrt() <= radius_m
            }
            Leg::Climb { z, radius_m } => (s.p[2] - z).abs() <= radius_m,
            Leg::Down { .. } => s.header.flags & flags::ON_GROUND != 0,
        };
        if !reached {
            self.run = Some(run);
            return;
        }
        if run.next + 1 < run.legs.len() {
            run.next += 1;
            run.flying = false;
            self.run = Some(run);
            return;
        }
        let reached_at = match run.reached_at {
            Some(t) => t,
            None => {
                self.send(&MavMessage::MISSION_ITEM_REACHED(
                    MISSION_ITEM_REACHED_DATA { seq: index },
                ));
                self.counts.mission_reached.push(index);
                tracing::info!(item = index, "mission item reached");
                run.reached_at = Some(now);
                now
            }
        };
        let hold_s = match step {
            // A loiter holds until told otherwise: the mission goes no further.
            Step::Loiter { .. } => f64::INFINITY,
            Step::Waypoint { hold_s, .. } => hold_s,
            _ => 0.0,
        };
        if now - reached_at < hold_s {
            self.run = Some(run);
            return;
        }
        let count = self.mission.items().len() as u16;
        if index + 1 < count {
            let _ = self.mission.set_current(index + 1);
            self.run = Some(Run::default());
        } else {
            // The end, as PX4's multicopter: holding where the last item left it (or landed).
            self.run = None;
            self.mission_state = MissionState::MISSION_STATE_COMPLETE;
            if !matches!(leg, Leg::Down { .. }) {
                self.flown_flight(Flight::Hold);
            }
        }
        self.send_mission_current();
    }

    pub(super) fn abort_mission(&mut self, index: u16, why: &str) {
        self.run = None;
        self.mission_state = MissionState::MISSION_STATE_PAUSED;
        self.tell(
            "MissionItem",
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("mission item {index} refused: {why}; holding"),
        );
        // Hold is a safety command: the checker passes it whatever the spacing.
        let _ = self.fly(
            Body::Mode(Mode::Hold),
            Sender::Autopilot,
            Some(Flight::Hold),
        );
        self.flown_flight(Flight::Hold);
        self.send_mission_current();
    }

    pub(super) fn send_mission_current(&mut self) {
        let m = self
            .mission
            .current_message(self.mission_state, self.vehicle.flight == Flight::Mission);
        self.send(&m);
    }

    /// AUTO.MISSION: the uploaded mission from its current item (or `first`), or with none
    /// uploaded the launch file's trajectory, which the checker judges as a mode command.
    pub(super) fn start_mission(&mut self, station: u32, ack: MavCmd, first: Option<u16>) {
        if self.mission.items().is_empty() {
            match self.fly(
                Body::Mode(Mode::Mission),
                Sender::Station(station),
                Some(Flight::Mission),
            ) {
                Ok(_) => self.ack(ack, MavResult::MAV_RESULT_ACCEPTED),
                Err(why) => self.rejected(Some(ack), &why),
            }
            return;
        }
        if !self.vehicle.armed() {
            return self.rejected(Some(ack), &Rejection::Disarmed);
        }
        if let Some(f) = first
            && let Err(why) = self.mission.set_current(f)
        {
            return self.refuse(Some(ack), MavResult::MAV_RESULT_DENIED, "Mission", &why);
        }
        if first.is_none() && self.mission_state == MissionState::MISSION_STATE_COMPLETE {
            // A finished mission flown again starts over, as PX4 restarts it.
            let _ = self.mission.set_current(0);
        }
        if self.run.is_some() && self.vehicle.flight == Flight::Mission && first.is_none() {
            return self.ack(ack, MavResult::MAV_RESULT_ACCEPTED);
        }
        self.run = Some(Run::default());
        self.mission_state = MissionState::MISSION_STATE_ACTIVE;
        self.flown_flight(Flight::Mission);
        self.ack(ack, MavResult::MAV_RESULT_ACCEPTED);
        self.send_mission_current();
        // The first leg goes to the checker now; a refusal is said and the vehicle holds.
        if let Some(s) = self.vehicle.state {
            self.fly_mission(Self::now(), &s);
        }
    }
}
