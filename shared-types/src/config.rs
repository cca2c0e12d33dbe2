//! The whole configuration of a run: one TOML document, every field defaulted.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::params::*;

/// Why a configuration was refused. Every variant names the field or the file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("`{field}` = {value} is out of range: it must be {limit}")]
    OutOfRange {
        field: String,
        value: String,
        limit: String,
    },
    #[error("override `{0}`: expected KEY=VALUE with a dotted key, e.g. vehicle.mass_kg=0.7")]
    BadOverride(String),
}

/// A run's configuration. `Config::default()` is the paper's scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Seed of every random stream (the wind, the sensors). Same scenario and seed, same bits.
    pub seed: u64,
    pub scenario: Scenario,
    pub vehicle: Vehicle,
    pub wind: WindParams,
    pub mission: MissionParams,
    pub controllers: Controllers,
    /// What the controllers measure: off (the exact state), or a sensor preset.
    pub sensors: Sensors,
    pub failsafe: Failsafe,
    /// Remote commands: geofence, envelope, rate and expiry limits, how they are flown.
    pub commands: CommandLimits,
    /// The Zenoh gateway.
    pub gateway: GatewayParams,
    /// The MAVLink endpoint for ground stations.
    pub mavlink: MavlinkParams,
    /// The vehicle link of a HIL run.
    pub hil: HilParams,
    /// The MCAP log's chunks and their compression.
    pub log: LogParams,
    /// The Foxglove live view and the log's 3D channels.
    pub foxglove: FoxgloveParams,
    /// The training ground: a batch of vehicles as a vector environment.
    pub train: TrainParams,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 1,
            scenario: Scenario::default(),
            vehicle: Vehicle::default(),
            wind: WindParams::default(),
            mission: MissionParams::default(),
            controllers: Controllers::default(),
            sensors: Sensors::default(),
            failsafe: Failsafe::default(),
            commands: CommandLimits::default(),
            gateway: GatewayParams::default(),
            mavlink: MavlinkParams::default(),
            hil: HilParams::default(),
            log: LogParams::default(),
            foxglove: FoxgloveParams::default(),
            train: TrainParams::default(),
        }
    }
}

impl Config {
    /// Parses and validates a TOML document; `origin` names it in errors (a file path).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate("")?;
        Ok(cfg)
    }

    /// Reads, parses and validates a TOML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The default configuration as a commented-free TOML document.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("Config serializes to TOML")
    }

    /// Applies `key=value` overrides (dotted keys, TOML values; a bare word is a string) and
    /// re-validates.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ConfigError> {
        let values = overrides
            .iter()
            .map(|o| parse_override(o))
            .collect::<Result<Vec<_>, _>>()?;
        self.with_values(&values, "override")
    }

    /// Sets each dotted key to its value and re-validates; every error starts with `origin`,
    /// where the values came from (e.g. `override`, or a sweep's study and axis).
    pub fn with_values(
        &self,
        values: &[(String, toml::Value)],
        origin: &str,
    ) -> Result<Self, ConfigError> {
        if values.is_empty() {
            return Ok(self.clone());
        }
        let fail = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        let mut doc = toml::Table::try_from(self).expect("Config serializes to TOML");
        for (key, value) in values {
            let mut parts: Vec<&str> = key.split('.').collect();
            let last = parts
                .pop()
                .filter(|l| !l.is_empty())
                .ok_or_else(|| ConfigError::BadOverride(key.clone()))?;
            let mut table = &mut doc;
            for p in parts {
                table = table
                    .get_mut(p)
                    .and_then(|v| v.as_table_mut())
                    .ok_or_else(|| fail(format!("`{key}`: no section `{p}`")))?;
            }
            if !table.contains_key(last) {
                return Err(fail(format!("unknown field `{key}`")));
            }
            table.insert(last.to_string(), value.clone());
        }
        let cfg: Config = toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| fail(e.to_string().trim().replace('\n', " ")))?;
        cfg.validate("").map_err(|e| fail(e.to_string()))?;
        Ok(cfg)
    }
}

/// Splits `key=value` into the dotted key and its TOML value (a bare word is a string).
pub fn parse_override(o: &str) -> Result<(String, toml::Value), ConfigError> {
    let (key, value) = o
        .split_once('=')
        .ok_or_else(|| ConfigError::BadOverride(o.to_string()))?;
    let value = toml::from_str::<toml::Table>(&format!("v = {}", value.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
    Ok((key.trim().to_string(), value))
}

impl Validate for Config {
    fn validate(&self, _path: &str) -> Result<(), ConfigError> {
        self.scenario.validate("scenario")?;
        self.vehicle.validate("vehicle")?;
        self.wind.validate("wind")?;
        self.mission.validate("mission")?;
        self.controllers.validate("controllers")?;
        self.sensors.validate("sensors")?;
        self.sensors.check_rates("sensors", self.scenario.dt_s)?;
        self.failsafe.validate("failsafe")?;
        self.commands.validate("commands")?;
        self.gateway.validate("gateway")?;
        self.mavlink.validate("mavlink")?;
        self.hil.validate("hil")?;
        self.log.validate("log")?;
        self.log.check_queue("log", self.scenario.dt_s)?;
        self.foxglove.validate("foxglove")?;
        self.train.validate("train")?;
        check::rate_dividing(
            "train",
            "action_rate_hz",
            self.train.action_rate_hz,
            self.scenario.dt_s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = Config::default();
        assert_eq!(Config::from_toml(&c.to_toml(), "roundtrip").unwrap(), c);
    }

    #[test]
    fn empty_document_is_the_paper_scenario() {
        let c = Config::from_toml("", "empty").unwrap();
        assert_eq!(c.vehicle.mass_kg, 0.65);
        assert_eq!(c.controllers.iibsmc.attitude.k2, [45.0, 45.0, 33.0]);
    }

    fn field_of(e: ConfigError) -> String {
        match e {
            ConfigError::OutOfRange { field, limit, .. } => format!("{field}: {limit}"),
            other => panic!("expected OutOfRange, got {other}"),
        }
    }

    #[test]
    fn bad_values_name_field_and_limit() {
        let e = Config::from_toml("[vehicle]\nmass_kg = -1.0", "t").unwrap_err();
        assert_eq!(field_of(e), "vehicle.mass_kg: finite and > 0");
        let e = Config::from_toml("[vehicle]\nmass_kg = 0.0", "t").unwrap_err();
        assert_eq!(field_of(e), "vehicle.mass_kg: finite and > 0");
        let e = Config::from_toml("[scenario]\ndt_s = 0.0", "t").unwrap_err();
        assert_eq!(field_of(e), "scenario.dt_s: finite and > 0");
        let e = Config::from_toml(
            "[controllers.iibsmc.position]\nlambda = [1.2, nan, 1.2]",
            "t",
        )
        .unwrap_err();
        assert!(field_of(e).starts_with("controllers.iibsmc.position.lambda"));
        let e = Config::from_toml("[scenario]\nposition_rate_hz = 300.0", "t").unwrap_err();
        assert!(field_of(e).starts_with("scenario.position_rate_hz"));
        // A sensor cannot sample faster than the plant steps (1 kHz).
        let e = Config::from_toml("[sensors.gnss_imu]\nfix_rate_hz = 5000.0", "t").unwrap_err();
        assert_eq!(
            field_of(e),
            "sensors.gnss_imu.fix_rate_hz: finite and in [0.001, 1000]"
        );
        let e = Config::from_toml("[sensors.mocap]\nfix_delay_s = -0.1", "t").unwrap_err();
        assert!(field_of(e).starts_with("sensors.mocap.fix_delay_s"));
        // The logger's queues hold at most 2048 samples a topic: 1.984 s at 1 kHz.
        let e = Config::from_toml("[log]\nstall_budget_s = 5.0", "t").unwrap_err();
        assert_eq!(
            field_of(e),
            "log.stall_budget_s: finite and in [0.001, 1.984]"
        );
    }

    #[test]
    fn malformed_toml_names_origin_and_line() {
        let e = Config::from_toml("[vehicle\nmass_kg = 1", "my.toml").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("my.toml:") && msg.contains("line 1"),
            "{msg}"
        );
        let e = Config::from_toml("[vehicle]\nmas_kg = 1.0", "my.toml").unwrap_err();
        assert!(e.to_string().contains("mas_kg"), "{e}");
    }

    #[test]
    fn overrides_apply_and_validate() {
        let c = Config::default()
            .with_overrides(&["vehicle.mass_kg=0.7".into(), "seed=9".into()])
            .unwrap();
        assert_eq!((c.vehicle.mass_kg, c.seed), (0.7, 9));
        assert!(
            Config::default()
                .with_overrides(&["vehicle.mass_kg=-1".into()])
                .is_err()
        );
        assert!(
            Config::default()
                .with_overrides(&["vehicle.nope=1".into()])
                .is_err()
        );
        let c = Config::default()
            .with_overrides(&["mission.trajectory=hover".into()])
            .unwrap();
        assert_eq!(c.mission.trajectory, Trajectory::Hover);
    }
}
