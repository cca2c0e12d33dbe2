//! Where the gateway's payloads go on Zenoh: the keys of telemetry, commands and stations
//! (docs/zenoh.md), and the encoding that names a payload's type and format version.

use skyloop_bridge::wire::WIRE_VERSION;
use zenoh::bytes::Encoding;

/// The Zenoh encoding of a binary payload of type `type_name` (e.g. `skyloop::VehicleState@v1`).
pub fn postcard_encoding(type_name: &str) -> Encoding {
    Encoding::APPLICATION_OCTET_STREAM
        .with_schema(format!("skyloop-postcard/v{WIRE_VERSION};{type_name}"))
}

/// The Zenoh encoding of a JSON payload of type `type_name`.
pub fn json_encoding(type_name: &str) -> Encoding {
    Encoding::APPLICATION_JSON.with_schema(type_name.to_string())
}

/// Key of a telemetry topic: `skyloop/<vehicle>/<topic>`.
pub fn telemetry_key(vehicle: &str, topic: &str) -> String {
    skyloop_types::topics::service_name(vehicle, topic)
}

/// Key of a topic's JSON mirror: `skyloop/<vehicle>/<topic>/json`.
pub fn json_key(vehicle: &str, topic: &str) -> String {
    format!("{}/json", telemetry_key(vehicle, topic))
}

/// Key of a command queryable: `skyloop/<vehicle>/cmd/<command>`.
pub fn command_key(vehicle: &str, command: &str) -> String {
    format!(
        "{}/{command}",
        telemetry_key(vehicle, skyloop_types::topics::CMD)
    )
}

/// Key of a ground station's liveliness token: `skyloop/<vehicle>/station/<name>`.
pub fn station_key(vehicle: &str, station: &str) -> String {
    format!(
        "{}/{station}",
        telemetry_key(vehicle, skyloop_types::topics::STATION)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_design() {
        assert_eq!(telemetry_key("uav1", "state"), "skyloop/uav1/state");
        assert_eq!(json_key("uav1", "state"), "skyloop/uav1/state/json");
        assert_eq!(command_key("uav1", "mode"), "skyloop/uav1/cmd/mode");
        assert_eq!(station_key("uav1", "gcs"), "skyloop/uav1/station/gcs");
    }
}
