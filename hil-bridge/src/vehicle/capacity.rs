//! What a link needs of its line: bytes per second each way at the configured rates with the
//! widest encodings of its samples (skyloop's over Zenoh, or MAVLink's frames), and the checks
//! of a link's configuration against the scenario and the line, naming the field and the limit.

use skyloop_types::{
    ConfigError, Cut, HilParams, LINK_OVERHEAD_BYTES, LinkProtocol, Scenario, check,
};

use super::link::{LinkActuator, LinkSetpoint, LinkState, samples};
use super::offboard;

/// Highest state rate over MAVLink, Hz: one state per millisecond stamp.
pub const MAVLINK_MAX_STATE_RATE_HZ: f64 = 1000.0;

/// Bytes per second the link needs in each direction, against what the line carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Vehicle to ground, bytes/s.
    pub down: f64,
    /// Ground to vehicle, bytes/s.
    pub up: f64,
    /// The line's capacity in each direction, bytes/s.
    pub capacity: f64,
}

impl Budget {
    /// The busier direction's share of the line.
    pub fn load(&self) -> f64 {
        self.down.max(self.up) / self.capacity
    }
}

/// The link's needs at `hil`'s rates with the widest encodings of its samples.
pub fn budget(hil: &HilParams) -> Budget {
    if hil.link == LinkProtocol::Mavlink {
        let (state, setpoint) = offboard::widest_frames();
        let upkeep = offboard::upkeep_bytes_per_s(hil.mavlink.timesync_hz);
        return Budget {
            down: state as f64 * hil.state_rate_hz + upkeep,
            up: setpoint as f64 * hil.state_rate_hz + upkeep,
            capacity: hil.line_bytes_per_s(),
        };
    }
    let state = LinkState {
        boot: u32::MAX,
        seq: u32::MAX,
        flags: samples::LINK_FLAGS,
        echo_us: u32::MAX,
        held_us: u32::MAX,
        ..Default::default()
    };
    let command = match hil.cut {
        Cut::AttitudeSetpoint => samples::max_encoded_len(LinkSetpoint {
            seq: u32::MAX,
            sent_us: u32::MAX,
            flags: samples::LINK_FLAGS,
            ..Default::default()
        }),
        Cut::Actuator => samples::max_encoded_len(LinkActuator {
            seq: u32::MAX,
            sent_us: u32::MAX,
            flags: samples::LINK_FLAGS,
            ..Default::default()
        }),
    };
    let per_s = |bytes: usize| (bytes as f64 + LINK_OVERHEAD_BYTES) * hil.state_rate_hz;
    Budget {
        down: per_s(samples::max_encoded_len(state)),
        up: per_s(command),
        capacity: hil.line_bytes_per_s(),
    }
}

/// Checks `hil` against the scenario and, on a serial line, against its capacity; the error
/// names the field and the limit.
pub fn check(hil: &HilParams, scenario: &Scenario) -> Result<(), ConfigError> {
    check::rate_dividing("hil", "state_rate_hz", hil.state_rate_hz, scenario.dt_s)?;
    // MAVLink stamps a state with its time in whole milliseconds: that names the tick only if
    // states are at least a millisecond apart.
    if hil.link == LinkProtocol::Mavlink && hil.state_rate_hz > MAVLINK_MAX_STATE_RATE_HZ {
        return Err(ConfigError::OutOfRange {
            field: "hil.state_rate_hz".into(),
            value: format!("{}", hil.state_rate_hz),
            limit: format!(
                "at most {MAVLINK_MAX_STATE_RATE_HZ} Hz with hil.link = \"mavlink\" (its time stamps are whole milliseconds)"
            ),
        });
    }
    // The ground's controllers run on each state: their rate must divide the state rate, or
    // they would be stepped with a period the states do not have.
    let ground = match hil.cut {
        Cut::AttitudeSetpoint => vec![("position_rate_hz", scenario.position_rate_hz)],
        Cut::Actuator => vec![
            ("position_rate_hz", scenario.position_rate_hz),
            ("attitude_rate_hz", scenario.attitude_rate_hz),
        ],
    };
    for (field, rate) in ground {
        let ratio = hil.state_rate_hz / rate;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(ConfigError::OutOfRange {
                field: format!("scenario.{field}"),
                value: format!("{rate}"),
                limit: format!(
                    "a divisor of hil.state_rate_hz = {} Hz: the ground controllers step on the states the vehicle sends",
                    hil.state_rate_hz
                ),
            });
        }
    }
    if hil.is_serial() {
        let b = budget(hil);
        if b.load() > hil.max_line_load {
            return Err(ConfigError::OutOfRange {
                field: "hil.state_rate_hz".into(),
                value: format!("{}", hil.state_rate_hz),
                limit: format!(
                    "at most {:.0} Hz: the link needs {:.0} B/s down and {:.0} B/s up, and hil.baud = {} carries {:.0} B/s, of which hil.max_line_load = {} may be used",
                    hil.state_rate_hz * hil.max_line_load / b.load(),
                    b.down,
                    b.up,
                    hil.baud,
                    b.capacity,
                    hil.max_line_load
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn the_default_cut_fits_921600_baud_with_margin_and_the_actuator_cut_does_not() {
        let hil = HilParams::default();
        let b = budget(&hil);
        assert!(b.load() <= hil.max_line_load, "{b:?}");
        check(
            &hil,
            &Scenario {
                position_rate_hz: 250.0,
                ..Scenario::default()
            },
        )
        .unwrap();
        // The actuator cut needs the state at the attitude rate (1 kHz): more than the line carries.
        let actuator = HilParams {
            cut: Cut::Actuator,
            state_rate_hz: 1000.0,
            ..HilParams::default()
        };
        assert!(budget(&actuator).load() > 1.0);
        let e = check(&actuator, &Scenario::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hil.state_rate_hz") && e.contains("921600"),
            "{e}"
        );
        // ... and fits 3 Mbaud, or TCP, which has no budget to check.
        check(
            &HilParams {
                baud: 3_000_000,
                ..actuator.clone()
            },
            &Scenario::default(),
        )
        .unwrap();
        check(
            &HilParams {
                listen: "tcp/127.0.0.1:7450".into(),
                connect: "tcp/127.0.0.1:7450".into(),
                ..actuator
            },
            &Scenario::default(),
        )
        .unwrap();
    }

    #[test]
    fn ground_rates_must_divide_the_state_rate() {
        let e = check(&HilParams::default(), &Scenario::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("scenario.position_rate_hz") && e.contains("250"),
            "{e}"
        );
    }
}
