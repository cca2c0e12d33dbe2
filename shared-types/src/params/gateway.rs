use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;
use crate::topics;

/// Telemetry rate limit per topic, Hz (0 turns the topic off). The gateway publishes at most
/// this often, whatever the graph's rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TelemetryRates {
    pub state: f64,
    pub reference: f64,
    pub attitude_setpoint: f64,
    pub actuator: f64,
    pub wind: f64,
    pub controller_status: f64,
    pub health: f64,
}

impl Default for TelemetryRates {
    fn default() -> Self {
        Self {
            state: 50.0,
            reference: 10.0,
            attitude_setpoint: 50.0,
            actuator: 50.0,
            wind: 10.0,
            controller_status: 20.0,
            health: 2.0,
        }
    }
}

impl TelemetryRates {
    /// `(topic, rate)` for every telemetry topic.
    pub fn all(&self) -> [(&'static str, f64); 7] {
        [
            (topics::STATE.name(), self.state),
            (topics::REFERENCE.name(), self.reference),
            (topics::ATTITUDE_SETPOINT.name(), self.attitude_setpoint),
            (topics::ACTUATOR.name(), self.actuator),
            (topics::WIND.name(), self.wind),
            (topics::CONTROLLER_STATUS.name(), self.controller_status),
            (topics::HEALTH, self.health),
        ]
    }
}

/// The Zenoh gateway: where it listens, what it publishes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GatewayParams {
    /// Zenoh endpoints the gateway listens on. Default: loopback only.
    pub listen: Vec<String>,
    /// Zenoh endpoints the gateway connects to (e.g. a router), none by default.
    pub connect: Vec<String>,
    /// A listen endpoint off the loopback must be `tls/...` unless this is set.
    pub allow_insecure_remote: bool,
    pub rates_hz: TelemetryRates,
    /// Topics also published as JSON on `skyloop/<vehicle>/<topic>/json`.
    pub json: Vec<String>,
    /// More Zenoh configuration (TLS, authentication, access control, timeouts), merged over
    /// the gateway's own; same keys as Zenoh's JSON5 configuration. See launch/remote.toml.
    pub zenoh: toml::Table,
}

impl Default for GatewayParams {
    fn default() -> Self {
        Self {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: Vec::new(),
            allow_insecure_remote: false,
            rates_hz: TelemetryRates::default(),
            json: Vec::new(),
            zenoh: toml::Table::new(),
        }
    }
}

/// Zenoh's encrypted, authenticated transports: TLS over TCP, and QUIC (TLS 1.3 inside).
pub const SECURE_SCHEMES: [&str; 2] = ["quic/", "tls/"];

/// A Zenoh endpoint such as `tcp/127.0.0.1:7447#iface=lo` taken apart: its scheme (`tcp`),
/// its address without metadata or configuration (`127.0.0.1:7447`) and the host of that
/// address, brackets off (`127.0.0.1`).
pub fn endpoint_parts(endpoint: &str) -> (&str, &str, &str) {
    let (scheme, address) = endpoint.split_once('/').unwrap_or(("", endpoint));
    let address = address.split(['#', '?']).next().unwrap_or("");
    let host = address
        .rsplit_once(':')
        .map_or(address, |(h, _)| h)
        .trim_matches(['[', ']']);
    (scheme, address, host)
}

/// True if a Zenoh locator such as `tcp/127.0.0.1:7447#iface=lo` names a loopback host.
pub fn is_loopback_endpoint(endpoint: &str) -> bool {
    let (_, _, host) = endpoint_parts(endpoint);
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

impl Validate for GatewayParams {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (i, e) in self.listen.iter().enumerate() {
            let secure = SECURE_SCHEMES.iter().any(|s| e.starts_with(s)) || is_loopback_endpoint(e);
            if !secure && !self.allow_insecure_remote {
                return Err(ConfigError::OutOfRange {
                    field: format!("{path}.listen[{i}]"),
                    value: format!("{e:?}"),
                    limit: "a loopback address, or a quic/ or tls/ endpoint (set gateway.allow_insecure_remote = true to override)".into(),
                });
            }
        }
        for (topic, rate) in self.rates_hz.all() {
            check::in_range(&format!("{path}.rates_hz"), topic, rate, 0.0, 1e6)?;
        }
        let known = self.rates_hz.all().map(|(t, _)| t);
        for (i, t) in self.json.iter().enumerate() {
            if !known.contains(&t.as_str()) {
                return Err(ConfigError::OutOfRange {
                    field: format!("{path}.json[{i}]"),
                    value: format!("{t:?}"),
                    limit: format!("one of {}", known.join(", ")),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_come_apart_without_their_metadata() {
        assert_eq!(
            endpoint_parts("quic/[::1]:7448?x=1#iface=lo"),
            ("quic", "[::1]:7448", "::1")
        );
        assert_eq!(
            endpoint_parts("tls/localhost:7448"),
            ("tls", "localhost:7448", "localhost")
        );
    }

    #[test]
    fn loopback_endpoints_are_recognised() {
        for e in [
            "tcp/127.0.0.1:7447",
            "udp/localhost:1",
            "tcp/[::1]:7447#iface=lo",
            "tls/127.0.0.2:9",
        ] {
            assert!(is_loopback_endpoint(e), "{e}");
        }
        for e in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:7447",
            "tcp/192.168.1.2:7447",
            "tls/example.com:7447",
        ] {
            assert!(!is_loopback_endpoint(e), "{e}");
        }
    }

    #[test]
    fn remote_listening_needs_tls() {
        let mut g = GatewayParams {
            listen: vec!["tcp/0.0.0.0:7447".into()],
            ..Default::default()
        };
        let e = g.validate("gateway").unwrap_err().to_string();
        assert!(e.contains("gateway.listen[0]") && e.contains("tls/"), "{e}");
        for secure in ["tls/0.0.0.0:7447", "quic/0.0.0.0:7447"] {
            g.listen = vec![secure.into()];
            g.validate("gateway").unwrap();
        }
        g.json = vec!["nope".into()];
        assert!(
            g.validate("gateway")
                .unwrap_err()
                .to_string()
                .contains("gateway.json[0]")
        );
    }
}
