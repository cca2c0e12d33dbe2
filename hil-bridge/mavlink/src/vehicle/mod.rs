//! The vehicle link over MAVLink to an autopilot: what goes on its wire ([`offboard`]: PX4's and
//! ArduPilot's offboard rules, the state and setpoint frames) and the bridge's end as a
//! transport ([`companion`]), with what its frames need of a serial line.

pub mod companion;
pub mod offboard;

use skyloop_types::{ConfigError, HilParams, Scenario};
use skyloop_vehicle_link::capacity::{self, Budget};

/// Highest state rate over MAVLink, Hz: one state per millisecond stamp.
pub const MAX_STATE_RATE_HZ: f64 = 1000.0;

/// What the link's frames need of the line at `hil`'s rates: the widest state and setpoint
/// frames, and the link's upkeep (heartbeats, TIMESYNC).
pub fn budget(hil: &HilParams) -> Budget {
    let (state, setpoint) = offboard::widest_frames();
    let upkeep = offboard::upkeep_bytes_per_s(hil.mavlink.timesync_hz);
    Budget {
        down: state as f64 * hil.state_rate_hz + upkeep,
        up: setpoint as f64 * hil.state_rate_hz + upkeep,
        capacity: hil.line_bytes_per_s(),
    }
}

/// Checks `hil` for a link over MAVLink, against the scenario and the line.
pub fn check(hil: &HilParams, scenario: &Scenario) -> Result<(), ConfigError> {
    // MAVLink stamps a state with its time in whole milliseconds: that names the tick only if
    // states are at least a millisecond apart.
    if hil.state_rate_hz > MAX_STATE_RATE_HZ {
        return Err(ConfigError::OutOfRange {
            field: "hil.state_rate_hz".into(),
            value: format!("{}", hil.state_rate_hz),
            limit: format!(
                "at most {MAX_STATE_RATE_HZ} Hz with hil.link = \"mavlink\" (its time stamps are whole milliseconds)"
            ),
        });
    }
    capacity::check(hil, scenario, budget(hil))
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_types::LinkProtocol;

    #[test]
    fn mavlink_at_250_hz_fits_921600_baud_and_the_limit_is_named() {
        let hil = HilParams {
            link: LinkProtocol::Mavlink,
            ..HilParams::default()
        };
        let b = budget(&hil);
        // ATTITUDE_QUATERNION (32 B payload) and LOCAL_POSITION_NED (28 B), 12 B of MAVLink 2
        // framing each: 84 B a state; SET_ATTITUDE_TARGET (39 B): 51 B a setpoint.
        let (state, setpoint) = offboard::widest_frames();
        assert_eq!((state, setpoint), (84, 51));
        assert!(b.load() < 0.25, "{b:?}");
        let scenario = Scenario {
            position_rate_hz: 250.0,
            ..Scenario::default()
        };
        check(&hil, &scenario).unwrap();
        // 1 kHz of states needs 84 kB/s of 92.16: beyond the half the line may carry.
        let fast = HilParams {
            state_rate_hz: 1000.0,
            ..hil.clone()
        };
        let e = check(&fast, &Scenario::default()).unwrap_err().to_string();
        assert!(
            e.contains("hil.state_rate_hz") && e.contains("at most 54"),
            "{e}"
        );
    }
}
