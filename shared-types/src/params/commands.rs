use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// What the vehicle does when the ground station that commanded it last goes away.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StationLoss {
    /// Stop and hold the current reference position.
    Hold,
    /// Land below the current reference position.
    Land,
    /// Carry on with what it was doing.
    Continue,
}

/// Limits on remote commands and how the mission flies them. The gateway checks every command
/// against these before it reaches shared memory; the mission node flies accepted ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandLimits {
    /// Geofence, lower corner (world frame), m. Every target must lie inside the box.
    pub geofence_min_m: [f64; 3],
    /// Geofence, upper corner, m.
    pub geofence_max_m: [f64; 3],
    /// Lowest altitude a go-to target may have (landing is its own command), m.
    pub min_altitude_m: f64,
    /// Largest distance between the current reference and a go-to target, m.
    pub max_step_m: f64,
    /// Commands closer together than this are refused, s. Hold, land and return to launch are
    /// exempt (a safety command must never wait behind a rate limit), and so are arming and
    /// disarming, which move nothing.
    pub min_interval_s: f64,
    /// Largest time-to-live a command may ask for, s.
    pub max_ttl_s: f64,
    /// A command issued further in the future than this (by the station's clock) is refused, s.
    pub max_clock_skew_s: f64,
    /// Cruise speed of a transfer to a new target, m/s.
    pub transfer_speed_mps: f64,
    /// Shortest transfer, s: small steps stay gentle.
    pub transfer_min_s: f64,
    /// Descent speed when landing, m/s.
    pub land_speed_mps: f64,
    /// Altitude of the ground where a landing ends, m.
    pub ground_z_m: f64,
    /// Refuse commands from a station that has no liveliness token.
    pub require_liveliness: bool,
    /// What happens when the commanding station's liveliness token disappears.
    pub on_station_loss: StationLoss,
    /// Commands a station may send per second on average (a token bucket per station name;
    /// holds and lands count too: a station that floods is not one to obey). Others are
    /// answered `rejected: rate limit …` at once, without reaching the checks.
    pub rate_limit_hz: f64,
    /// Commands a station may send at once, on top of the rate.
    pub rate_limit_burst: u32,
    /// Commands admitted but not yet answered, over all stations; past this a command is
    /// answered `rejected: rate limit …` at once, so that the gateway's queue stays short.
    pub max_in_flight: u32,
}

impl Default for CommandLimits {
    fn default() -> Self {
        Self {
            // The paper's square (x 1..5, y -1..3, z 2..4) with a few metres of margin.
            geofence_min_m: [-5.0, -7.0, 0.0],
            geofence_max_m: [11.0, 9.0, 8.0],
            min_altitude_m: 0.5,
            max_step_m: 6.0,
            min_interval_s: 0.1,
            max_ttl_s: 10.0,
            max_clock_skew_s: 1.0,
            transfer_speed_mps: 1.0,
            transfer_min_s: 2.0,
            land_speed_mps: 0.5,
            ground_z_m: 0.0,
            require_liveliness: false,
            on_station_loss: StationLoss::Hold,
            rate_limit_hz: 20.0,
            rate_limit_burst: 20,
            max_in_flight: 64,
        }
    }
}

impl Validate for CommandLimits {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        check::all_finite(path, "geofence_min_m", &self.geofence_min_m)?;
        check::all_finite(path, "geofence_max_m", &self.geofence_max_m)?;
        for i in 0..3 {
            check::in_range(
                path,
                &format!("geofence_max_m[{i}]"),
                self.geofence_max_m[i],
                self.geofence_min_m[i],
                f64::MAX,
            )?;
        }
        check::in_range(
            path,
            "min_altitude_m",
            self.min_altitude_m,
            self.geofence_min_m[2],
            self.geofence_max_m[2],
        )?;
        check::positive(path, "max_step_m", self.max_step_m)?;
        check::non_negative(path, "min_interval_s", self.min_interval_s)?;
        check::positive(path, "max_ttl_s", self.max_ttl_s)?;
        check::non_negative(path, "max_clock_skew_s", self.max_clock_skew_s)?;
        check::positive(path, "transfer_speed_mps", self.transfer_speed_mps)?;
        check::positive(path, "transfer_min_s", self.transfer_min_s)?;
        check::positive(path, "land_speed_mps", self.land_speed_mps)?;
        check::finite(path, "ground_z_m", self.ground_z_m)?;
        check::in_range(path, "rate_limit_hz", self.rate_limit_hz, 1e-3, 1e6)?;
        for (field, v) in [
            ("rate_limit_burst", self.rate_limit_burst),
            ("max_in_flight", self.max_in_flight),
        ] {
            check::in_range(path, field, f64::from(v), 1.0, 1e6)?;
        }
        Ok(())
    }
}
