//! The autopilot the endpoint presents itself as: a PX4 multicopter. One table, [`MODES`],
//! names every custom mode PX4 defines (`px4_custom_mode.h`: the main mode in byte 2 of
//! HEARTBEAT's and SET_MODE's `custom_mode`, the sub-mode of AUTO in byte 3) and says what
//! skyloop does in it, or why it refuses it. The heartbeat encodes from it and SET_MODE and
//! DO_SET_MODE decode through it, so that no number means one thing going out and another
//! coming in, and no mode is ever flown as another.
//!
//! Why not ArduPilot as well: ArduCopter's modes are one number each with meanings of their
//! own (GUIDED flies position targets and takes off on NAV_TAKEOFF's relative altitude,
//! LOITER and POSHOLD are stick-driven, AUTO runs the mission with ArduPilot's item
//! semantics), and its stations expect ArduPilot's parameters, fence and rally protocols and
//! MAVLink-FTP parameter download. A second table would be easy; a second set of command
//! semantics behind it is a second autopilot (docs/mavlink.md, "Why PX4 and not ArduPilot").

use mavlink::dialects::common::{MavAutopilot, MavResult};

/// What HEARTBEAT's `autopilot` says.
pub const AUTOPILOT: MavAutopilot = MavAutopilot::MAV_AUTOPILOT_PX4;

/// PX4's main modes (`PX4_CUSTOM_MAIN_MODE`).
pub mod main {
    pub const MANUAL: u8 = 1;
    pub const ALTCTL: u8 = 2;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const ACRO: u8 = 5;
    pub const OFFBOARD: u8 = 6;
    pub const STABILIZED: u8 = 7;
    pub const RATTITUDE: u8 = 8;
}

/// PX4's sub-modes of AUTO (`PX4_CUSTOM_SUB_MODE_AUTO`), and POSCTL's orbit.
pub mod sub {
    pub const READY: u8 = 1;
    pub const TAKEOFF: u8 = 2;
    pub const LOITER: u8 = 3;
    pub const MISSION: u8 = 4;
    pub const RTL: u8 = 5;
    pub const LAND: u8 = 6;
    pub const FOLLOW_TARGET: u8 = 8;
    pub const PRECLAND: u8 = 9;
    pub const VTOL_TAKEOFF: u8 = 10;
    pub const ORBIT: u8 = 1;
}

/// What skyloop flies, as the heartbeat reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flight {
    /// Climbing straight up to the takeoff altitude; then [`Flight::Hold`], as PX4 does.
    Takeoff,
    /// Holding a position: after a hold, a reposition (go-to), a takeoff or a finished mission.
    Hold,
    /// The uploaded MAVLink mission, item by item; with none uploaded, the launch file's
    /// trajectory (skyloop's own mission).
    Mission,
    /// Flying to above home at the current height, then landing there.
    Rtl,
    /// Descending at the landing speed to the ground below, then disarming.
    Land,
    /// Flying the last SET_POSITION_TARGET_* it was sent.
    Offboard,
}

/// What a station's request to switch to a mode gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switch {
    /// Accepted: skyloop flies this.
    To(Flight),
    /// Refused with MAV_RESULT_UNSUPPORTED: skyloop has no such thing, and why.
    Unsupported(&'static str),
    /// Refused with MAV_RESULT_DENIED: a mode skyloop reports but enters otherwise, and how.
    Denied(&'static str),
}

/// One PX4 mode: its numbers, its name as QGroundControl and MAVSDK show it, what the
/// heartbeat means by it and what a switch to it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Px4Mode {
    pub main: u8,
    pub sub: u8,
    pub name: &'static str,
    /// The flight the heartbeat reports as this mode (`None`: never reported).
    pub reports: Option<Flight>,
    pub switch: Switch,
}

const STICKS: &str = "needs a pilot's sticks (RC or MANUAL_CONTROL): skyloop flies positions only";

const fn mode(
    main: u8,
    sub: u8,
    name: &'static str,
    reports: Option<Flight>,
    switch: Switch,
) -> Px4Mode {
    Px4Mode {
        main,
        sub,
        name,
        reports,
        switch,
    }
}

/// Every custom mode of PX4's multicopter, in PX4's order.
pub const MODES: [Px4Mode; 17] = {
    use Flight::*;
    use Switch::*;
    [
        mode(main::MANUAL, 0, "MANUAL", None, Unsupported(STICKS)),
        mode(main::ALTCTL, 0, "ALTCTL", None, Unsupported(STICKS)),
        mode(main::POSCTL, 0, "POSCTL", None, Unsupported(STICKS)),
        mode(
            main::POSCTL,
            sub::ORBIT,
            "POSCTL.ORBIT",
            None,
            Unsupported("orbits are not flown"),
        ),
        mode(
            main::AUTO,
            sub::READY,
            "AUTO.READY",
            None,
            Unsupported("AUTO.READY is PX4's internal state, not a mode to switch to"),
        ),
        mode(
            main::AUTO,
            sub::TAKEOFF,
            "AUTO.TAKEOFF",
            Some(Takeoff),
            To(Takeoff),
        ),
        mode(main::AUTO, sub::LOITER, "AUTO.LOITER", Some(Hold), To(Hold)),
        mode(
            main::AUTO,
            sub::MISSION,
            "AUTO.MISSION",
            Some(Mission),
            To(Mission),
        ),
        mode(main::AUTO, sub::RTL, "AUTO.RTL", Some(Rtl), To(Rtl)),
        mode(main::AUTO, sub::LAND, "AUTO.LAND", Some(Land), To(Land)),
        mode(
            main::AUTO,
            sub::FOLLOW_TARGET,
            "AUTO.FOLLOW_TARGET",
            None,
            Unsupported("no target to follow: send go-tos instead"),
        ),
        mode(
            main::AUTO,
            sub::PRECLAND,
            "AUTO.PRECLAND",
            None,
            Unsupported("no landing target sensor: use AUTO.LAND"),
        ),
        mode(
            main::AUTO,
            sub::VTOL_TAKEOFF,
            "AUTO.VTOL_TAKEOFF",
            None,
            Unsupported("a multicopter, not a VTOL: use AUTO.TAKEOFF"),
        ),
        mode(main::ACRO, 0, "ACRO", None, Unsupported(STICKS)),
        mode(
            main::OFFBOARD,
            0,
            "OFFBOARD",
            Some(Offboard),
            Denied(
                "OFFBOARD is entered by sending SET_POSITION_TARGET_*, each flown as a checked go-to",
            ),
        ),
        mode(main::STABILIZED, 0, "STABILIZED", None, Unsupported(STICKS)),
        mode(main::RATTITUDE, 0, "RATTITUDE", None, Unsupported(STICKS)),
    ]
};

/// `custom_mode` as PX4 lays it out: main mode in byte 2, sub-mode in byte 3.
pub fn custom_mode(main: u8, sub: u8) -> u32 {
    (u32::from(main) << 16) | (u32::from(sub) << 24)
}

/// The main and sub-mode of a `custom_mode`.
pub fn split(custom_mode: u32) -> (u8, u8) {
    ((custom_mode >> 16) as u8, (custom_mode >> 24) as u8)
}

impl Flight {
    /// The table's entry that reports this flight.
    pub fn mode(self) -> &'static Px4Mode {
        MODES
            .iter()
            .find(|m| m.reports == Some(self))
            .expect("every flight is in the table (tested)")
    }

    /// HEARTBEAT's `custom_mode` for this flight.
    pub fn custom_mode(self) -> u32 {
        let m = self.mode();
        custom_mode(m.main, m.sub)
    }
}

/// The mode a station asks for by number. PX4 reads the sub-mode only for AUTO and POSCTL
/// (and MAVProxy, QGroundControl and MAVSDK send 0 for the others), so for any other main
/// mode the sub-mode is not looked at.
pub fn lookup(main: u8, sub: u8) -> Option<&'static Px4Mode> {
    let sub = if main == main::AUTO || main == main::POSCTL {
        sub
    } else {
        0
    };
    MODES.iter().find(|m| m.main == main && m.sub == sub)
}

/// A request to switch to (`main`, `sub`): the flight, or the result and reason of a refusal.
pub fn switch(main: u8, sub: u8) -> Result<Flight, (MavResult, String)> {
    let Some(m) = lookup(main, sub) else {
        return Err((
            MavResult::MAV_RESULT_UNSUPPORTED,
            format!("custom mode {main}.{sub} is not a PX4 multicopter mode"),
        ));
    };
    match m.switch {
        Switch::To(f) => Ok(f),
        Switch::Unsupported(why) => Err((
            MavResult::MAV_RESULT_UNSUPPORTED,
            format!("{}: {why}", m.name),
        )),
        Switch::Denied(why) => Err((MavResult::MAV_RESULT_DENIED, format!("{}: {why}", m.name))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FLIGHTS: [Flight; 6] = [
        Flight::Takeoff,
        Flight::Hold,
        Flight::Mission,
        Flight::Rtl,
        Flight::Land,
        Flight::Offboard,
    ];

    #[test]
    fn every_mode_of_the_table_means_the_same_going_out_and_coming_in() {
        for m in &MODES {
            // Unique numbers: the lookup finds this very entry.
            assert_eq!(lookup(m.main, m.sub), Some(m), "{}", m.name);
            let (main, sub) = split(custom_mode(m.main, m.sub));
            assert_eq!((main, sub), (m.main, m.sub));
            match (m.switch, m.reports) {
                // A mode switched to is the mode then reported, under the same numbers.
                (Switch::To(f), Some(r)) => {
                    assert_eq!(f, r, "{}", m.name);
                    assert_eq!(switch(m.main, m.sub), Ok(f));
                    assert_eq!(f.custom_mode(), custom_mode(m.main, m.sub));
                }
                (Switch::To(_), None) => panic!("{} is flown but never reported", m.name),
                (Switch::Unsupported(why), _) => {
                    assert_eq!(
                        switch(m.main, m.sub),
                        Err((
                            MavResult::MAV_RESULT_UNSUPPORTED,
                            format!("{}: {why}", m.name)
                        ))
                    );
                }
                (Switch::Denied(why), _) => {
                    assert_eq!(
                        switch(m.main, m.sub),
                        Err((MavResult::MAV_RESULT_DENIED, format!("{}: {why}", m.name)))
                    );
                }
            }
        }
        // Every flight is reported as exactly one mode.
        for f in FLIGHTS {
            let n = MODES.iter().filter(|m| m.reports == Some(f)).count();
            assert_eq!(n, 1, "{f:?}");
        }
    }

    #[test]
    fn px4_numbers_as_px4_custom_mode_h_has_them() {
        // PX4's AUTO.LOITER (what MAVSDK's hold() asks for) is hold, never land.
        assert_eq!(switch(4, 3), Ok(Flight::Hold));
        assert_eq!(switch(4, 6), Ok(Flight::Land));
        assert_eq!(switch(4, 5), Ok(Flight::Rtl));
        assert_eq!(Flight::Hold.custom_mode(), 0x0304_0000);
        assert_eq!(Flight::Mission.custom_mode(), 0x0404_0000);
        assert_eq!(Flight::Offboard.custom_mode(), 0x0006_0000);
        // A sub-mode outside AUTO and POSCTL is not read; a number PX4 lacks is refused.
        assert_eq!(lookup(main::MANUAL, 7).map(|m| m.name), Some("MANUAL"));
        assert!(matches!(
            switch(4, 7),
            Err((MavResult::MAV_RESULT_UNSUPPORTED, _))
        ));
        assert!(matches!(
            switch(42, 0),
            Err((MavResult::MAV_RESULT_UNSUPPORTED, _))
        ));
    }
}
