//! The MAVLink mission protocol with MISSION_INT, as PX4 speaks it, for the mission type
//! MISSION: upload (MISSION_COUNT, then MISSION_REQUEST_INT for each item, MISSION_ITEM_INT
//! back, MISSION_ACK at the end), download (MISSION_REQUEST_LIST, MISSION_COUNT,
//! MISSION_REQUEST_INT / MISSION_ITEM_INT), clear (MISSION_CLEAR_ALL), set current
//! (MISSION_SET_CURRENT, MAV_CMD_DO_SET_MISSION_CURRENT), and what each item means to fly
//! ([`Step`]). Pure: the endpoint feeds in messages and the clock and sends what comes out; it
//! flies the items itself, each through the checker (endpoint.rs).
//!
//! The float twins (MISSION_REQUEST, MISSION_ITEM), which MAVProxy still sends, are served too.
//! Geofence and rally items are not supported: their lists are empty and uploads refused.

use mavlink::dialects::common::*;
use skyloop_types::{Home, MissionProtocol};

use crate::telemetry;

/// A mission item, as it came and as it goes back out.
pub type Item = MISSION_ITEM_INT_DATA;

/// What an item asks, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Fly to `p` and stay `hold_s` (param1) within `radius_m` (param2; `None`: NAV_ACC_RAD);
    /// `yaw` (param4, NaN: keep the heading) is the heading there.
    Waypoint {
        p: [f64; 3],
        yaw: Option<f64>,
        radius_m: Option<f64>,
        hold_s: f64,
    },
    /// Fly to `p` and hold there until told otherwise (NAV_LOITER_UNLIM).
    Loiter { p: [f64; 3], yaw: Option<f64> },
    /// Climb straight up to height `z` where the vehicle is (PX4 climbs first, then flies to
    /// the item's position; an item whose position is not where the vehicle is gets refused).
    Takeoff { z: f64, at: Option<(f64, f64)> },
    /// Land: at `at` (first flown to at the current height) or, with none, where it is.
    Land { at: Option<[f64; 2]> },
    /// Return to launch and land there.
    ReturnToLaunch,
}

/// The MAV_CMDs a mission item may be.
pub const SUPPORTED: [MavCmd; 5] = [
    MavCmd::MAV_CMD_NAV_WAYPOINT,
    MavCmd::MAV_CMD_NAV_LOITER_UNLIM,
    MavCmd::MAV_CMD_NAV_TAKEOFF,
    MavCmd::MAV_CMD_NAV_LAND,
    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
];

/// An altitude in a global frame, as a world z (m above home).
#[allow(deprecated)]
fn world_z(frame: MavFrame, z: f32, home: &Home) -> Option<f64> {
    match frame {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => {
            Some(f64::from(z) - home.alt_m)
        }
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            Some(f64::from(z))
        }
        _ => None,
    }
}

fn finite(v: f32) -> Option<f64> {
    v.is_finite().then_some(f64::from(v))
}

/// MISSION_ITEM_INT's x and y, when set: 0, 0 (and INT32_MAX, MAVLink's "unset") is none.
fn latlon(item: &Item) -> Option<(f64, f64)> {
    let unset = |v: i32| v == 0 || v == i32::MAX;
    (!(unset(item.x) && unset(item.y)))
        .then(|| (f64::from(item.x) * 1e-7, f64::from(item.y) * 1e-7))
}

impl Step {
    /// What `item` means, or why it cannot be flown (the result MISSION_ACK gives).
    pub fn of(item: &Item, home: &Home) -> Result<Self, (MavMissionResult, String)> {
        let n = item.seq;
        let unsupported_frame = || {
            (
                MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
                format!(
                    "mission item {n}: frame {:?}: only global frames (AMSL or above home)",
                    item.frame
                ),
            )
        };
        let position = || -> Result<[f64; 3], (MavMissionResult, String)> {
            let z = world_z(item.frame, item.z, home).ok_or_else(unsupported_frame)?;
            let Some((lat, lon)) = latlon(item) else {
                return Err((
                    MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
                    format!("mission item {n}: no latitude and longitude"),
                ));
            };
            if !z.is_finite() {
                return Err((
                    MavMissionResult::MAV_MISSION_INVALID_PARAM7,
                    format!("mission item {n}: altitude {} is not a number", item.z),
                ));
            }
            let p = telemetry::local(home, lat, lon, z + home.alt_m);
            Ok(p)
        };
        let yaw = finite(item.param4).map(|deg| crate::frames::yaw(deg.to_radians()));
        Ok(match item.command {
            MavCmd::MAV_CMD_NAV_WAYPOINT => Step::Waypoint {
                p: position()?,
                yaw,
                radius_m: finite(item.param2).filter(|r| *r > 0.0),
                hold_s: finite(item.param1).unwrap_or(0.0).max(0.0),
            },
            MavCmd::MAV_CMD_NAV_LOITER_UNLIM => Step::Loiter {
                p: position()?,
                yaw,
            },
            MavCmd::MAV_CMD_NAV_TAKEOFF => Step::Takeoff {
                z: world_z(item.frame, item.z, home).ok_or_else(unsupported_frame)?,
                at: latlon(item),
            },
            MavCmd::MAV_CMD_NAV_LAND => Step::Land {
                at: latlon(item).map(|(lat, lon)| {
                    let p = telemetry::local(home, lat, lon, home.alt_m);
                    [p[0], p[1]]
                }),
            },
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => Step::ReturnToLaunch,
            other => {
                return Err((
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    format!(
                        "mission item {n}: {other:?} is not supported (waypoint, loiter, takeoff, land, return to launch)"
                    ),
                ));
            }
        })
    }

    /// The points it flies to, for the geofence check at upload.
    pub fn targets(&self) -> Vec<[f64; 3]> {
        match *self {
            Step::Waypoint { p, .. } | Step::Loiter { p, .. } => vec![p],
            Step::Takeoff { .. } | Step::Land { .. } | Step::ReturnToLaunch => vec![],
        }
    }
}

/// An upload under way.
#[derive(Debug, Clone, PartialEq)]
struct Upload {
    count: u16,
    items: Vec<Item>,
    /// The station uploading (system, component).
    partner: (u8, u8),
    asked_at: f64,
    retries: u32,
}

/// What the protocol answers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reply {
    pub send: Vec<MavMessage>,
    /// A reason to say in a STATUSTEXT (a refusal, a cancelled upload).
    pub say: Option<String>,
    /// The stored mission was replaced or cleared.
    pub changed: bool,
}

impl Reply {
    fn send(msg: MavMessage) -> Self {
        Self {
            send: vec![msg],
            ..Default::default()
        }
    }
}

/// The stored mission and the protocol's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    cfg: MissionProtocol,
    items: Vec<Item>,
    current: u16,
    upload: Option<Upload>,
}

fn ack(partner: (u8, u8), result: MavMissionResult, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: partner.0,
        target_component: partner.1,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

/// Why a mission may not change now (it is being flown), if so.
pub type Busy<'a> = Option<&'a str>;

impl Mission {
    pub fn new(cfg: &MissionProtocol) -> Self {
        Self {
            cfg: cfg.clone(),
            items: Vec::new(),
            current: 0,
            upload: None,
        }
    }

    pub fn items(&self) -> &[Item] {
        &self.items
    }

    pub fn current(&self) -> u16 {
        self.current
    }

    /// Sets the current item; `Err` says why not.
    pub fn set_current(&mut self, seq: u16) -> Result<(), String> {
        if usize::from(seq) >= self.items.len() {
            return Err(format!(
                "mission item {seq} does not exist ({} items)",
                self.items.len()
            ));
        }
        self.current = seq;
        Ok(())
    }

    /// MISSION_CURRENT as it is now.
    pub fn current_message(&self, state: MissionState, in_mission_mode: bool) -> MavMessage {
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.current,
            total: self.items.len() as u16,
            mission_state: state,
            mission_mode: if in_mission_mode { 1 } else { 2 },
            ..Default::default()
        })
    }

    fn request(&self, u: &Upload) -> MavMessage {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            target_system: u.partner.0,
            target_component: u.partner.1,
            seq: u.items.len() as u16,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        })
    }

    /// A mission-protocol message from `from` (system, component) at `now` (s). `busy` says why
    /// the mission may not be replaced or cleared now; `check` judges an uploaded item
    /// (geofence).
    #[allow(deprecated)]
    pub fn handle(
        &mut self,
        msg: &MavMessage,
        from: (u8, u8),
        now: f64,
        busy: Busy,
        home: &Home,
        check: impl Fn(&Step) -> Result<(), String>,
    ) -> Reply {
        let mission = MavMissionType::MAV_MISSION_TYPE_MISSION;
        match msg {
            MavMessage::MISSION_COUNT(c) if c.mission_type != mission => Reply {
                send: vec![ack(
                    from,
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    c.mission_type,
                )],
                say: Some(format!(
                    "{:?} upload refused: the geofence is the launch file's, and there are no rally points",
                    c.mission_type
                )),
                changed: false,
            },
            MavMessage::MISSION_COUNT(c) => {
                if let Some(why) = busy {
                    return Reply {
                        send: vec![ack(from, MavMissionResult::MAV_MISSION_DENIED, mission)],
                        say: Some(format!("mission upload refused: {why}")),
                        changed: false,
                    };
                }
                if c.count > self.cfg.max_items {
                    return Reply {
                        send: vec![ack(from, MavMissionResult::MAV_MISSION_NO_SPACE, mission)],
                        say: Some(format!(
                            "mission upload refused: {} items, at most {} (mavlink.mission.max_items)",
                            c.count, self.cfg.max_items
                        )),
                        changed: false,
                    };
                }
                if c.count == 0 {
                    self.upload = None;
                    self.items.clear();
                    self.current = 0;
                    return Reply {
                        send: vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, mission)],
                        changed: true,
                        say: None,
                    };
                }
                let u = Upload {
                    count: c.count,
                    items: Vec::with_capacity(usize::from(c.count)),
                    partner: from,
                    asked_at: now,
                    retries: 0,
                };
                let reply = Reply::send(self.request(&u));
                self.upload = Some(u);
                reply
            }
            MavMessage::MISSION_ITEM_INT(item) if item.mission_type == mission => {
                self.item(item.clone(), from, now, home, check)
            }
            MavMessage::MISSION_ITEM(i) if i.mission_type == mission => {
                let item = Item {
                    param1: i.param1,
                    param2: i.param2,
                    param3: i.param3,
                    param4: i.param4,
                    x: (f64::from(i.x) * 1e7).round() as i32,
                    y: (f64::from(i.y) * 1e7).round() as i32,
                    z: i.z,
                    seq: i.seq,
                    command: i.command,
                    target_system: i.target_system,
                    target_component: i.target_component,
                    frame: i.frame,
                    current: i.current,
                    autocontinue: i.autocontinue,
                    mission_type: i.mission_type,
                };
                self.item(item, from, now, home, check)
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                let count = if r.mission_type == mission {
                    self.items.len() as u16
                } else {
                    0
                };
                Reply::send(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    target_system: from.0,
                    target_component: from.1,
                    count,
                    mission_type: r.mission_type,
                    opaque_id: 0,
                }))
            }
            MavMessage::MISSION_REQUEST_INT(r) if r.mission_type == mission => {
                match self.items.get(usize::from(r.seq)) {
                    Some(item) => Reply::send(MavMessage::MISSION_ITEM_INT(self.out(item, from))),
                    None => self.invalid_sequence(from, r.seq),
                }
            }
            MavMessage::MISSION_REQUEST(r) if r.mission_type == mission => {
                match self.items.get(usize::from(r.seq)) {
                    Some(item) => {
                        let i = self.out(item, from);
                        Reply::send(MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
                            param1: i.param1,
                            param2: i.param2,
                            param3: i.param3,
                            param4: i.param4,
                            x: (f64::from(i.x) * 1e-7) as f32,
                            y: (f64::from(i.y) * 1e-7) as f32,
                            z: i.z,
                            seq: i.seq,
                            command: i.command,
                            target_system: i.target_system,
                            target_component: i.target_component,
                            frame: i.frame,
                            current: i.current,
                            autocontinue: i.autocontinue,
                            mission_type: i.mission_type,
                        }))
                    }
                    None => self.invalid_sequence(from, r.seq),
                }
            }
            MavMessage::MISSION_CLEAR_ALL(c) if c.mission_type == mission => {
                if let Some(why) = busy {
                    return Reply {
                        send: vec![ack(from, MavMissionResult::MAV_MISSION_DENIED, mission)],
                        say: Some(format!("mission clear refused: {why}")),
                        changed: false,
                    };
                }
                self.items.clear();
                self.current = 0;
                self.upload = None;
                Reply {
                    send: vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, mission)],
                    changed: true,
                    say: None,
                }
            }
            // Nothing stored of these: clearing them is done at once.
            MavMessage::MISSION_CLEAR_ALL(c) => Reply::send(ack(
                from,
                MavMissionResult::MAV_MISSION_ACCEPTED,
                c.mission_type,
            )),
            _ => Reply::default(),
        }
    }

    fn invalid_sequence(&self, from: (u8, u8), seq: u16) -> Reply {
        Reply {
            send: vec![ack(
                from,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                MavMissionType::MAV_MISSION_TYPE_MISSION,
            )],
            say: Some(format!(
                "mission item {seq} does not exist ({} items)",
                self.items.len()
            )),
            changed: false,
        }
    }

    /// A stored item as it goes out: to `to`, marked current if it is.
    fn out(&self, item: &Item, to: (u8, u8)) -> Item {
        Item {
            target_system: to.0,
            target_component: to.1,
            current: u8::from(item.seq == self.current),
            ..item.clone()
        }
    }

    fn item(
        &mut self,
        item: Item,
        from: (u8, u8),
        now: f64,
        home: &Home,
        check: impl Fn(&Step) -> Result<(), String>,
    ) -> Reply {
        let mission = MavMissionType::MAV_MISSION_TYPE_MISSION;
        let Some(u) = self.upload.as_mut().filter(|u| u.partner == from) else {
            // No upload from this station: an item out of the blue.
            return Reply::send(ack(from, MavMissionResult::MAV_MISSION_ERROR, mission));
        };
        let want = u.items.len() as u16;
        if item.seq != want {
            // A repeat, or one ahead of a lost one: ask again for the one expected.
            u.asked_at = now;
            let u = u.clone();
            return Reply::send(self.request(&u));
        }
        let refuse = |this: &mut Self, result: MavMissionResult, why: String| {
            this.upload = None;
            Reply {
                send: vec![ack(from, result, mission)],
                say: Some(format!("mission upload refused: {why}")),
                changed: false,
            }
        };
        let step = match Step::of(&item, home) {
            Ok(s) => s,
            Err((result, why)) => return refuse(self, result, why),
        };
        if let Err(why) = check(&step) {
            return refuse(
                self,
                MavMissionResult::MAV_MISSION_DENIED,
                format!("mission item {}: {why}", item.seq),
            );
        }
        u.items.push(item);
        u.asked_at = now;
        u.retries = 0;
        if u.items.len() < usize::from(u.count) {
            let u = u.clone();
            return Reply::send(self.request(&u));
        }
        let u = self.upload.take().expect("an upload");
        self.items = u.items;
        self.current = 0;
        Reply {
            send: vec![ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, mission)],
            say: None,
            changed: true,
        }
    }

    /// Asks again for an item that has not come, or cancels the upload after the retries.
    pub fn tick(&mut self, now: f64) -> Reply {
        let Some(u) = self.upload.as_mut() else {
            return Reply::default();
        };
        if now - u.asked_at < self.cfg.item_timeout_s {
            return Reply::default();
        }
        if u.retries >= self.cfg.retries {
            let u = self.upload.take().expect("an upload");
            return Reply {
                send: vec![ack(
                    u.partner,
                    MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    MavMissionType::MAV_MISSION_TYPE_MISSION,
                )],
                say: Some(format!(
                    "mission upload cancelled: item {} did not come",
                    u.items.len()
                )),
                changed: false,
            };
        }
        u.retries += 1;
        u.asked_at = now;
        let u = u.clone();
        Reply::send(self.request(&u))
    }
}

#[cfg(test)]
mod tests;
