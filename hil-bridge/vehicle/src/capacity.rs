//! What a link needs of its line, and the checks of a link's configuration against the scenario
//! and the line, naming the field and the limit. Each transport states its own [`Budget`] (the
//! bytes per second each way at the configured rates with its widest encodings) and its own
//! limits; what is checked here holds for all of them.

use skyloop_types::{ConfigError, Cut, HilParams, Scenario, check};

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

/// Checks `hil` against the scenario and, on a serial line, against its capacity (`budget`, the
/// transport's); the error names the field and the limit.
pub fn check(hil: &HilParams, scenario: &Scenario, budget: Budget) -> Result<(), ConfigError> {
    check::rate_dividing("hil", "state_rate_hz", hil.state_rate_hz, scenario.dt_s)?;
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
        let b = budget;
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

    /// A transport that needs nothing of its line: only the rates are checked.
    const IDLE: Budget = Budget {
        down: 0.0,
        up: 0.0,
        capacity: 1.0,
    };

    #[test]
    fn ground_rates_must_divide_the_state_rate() {
        let e = check(&HilParams::default(), &Scenario::default(), IDLE)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("scenario.position_rate_hz") && e.contains("250"),
            "{e}"
        );
    }
}
