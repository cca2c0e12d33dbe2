//! Topic names. One name serves both worlds: the iceoryx2 service `skyloop/<vehicle>/<topic>`
//! is also the Zenoh key expression of the same topic.

pub const STATE: &str = "state";
pub const WIND: &str = "wind";
pub const REFERENCE: &str = "reference";
pub const ATTITUDE_SETPOINT: &str = "attitude_setpoint";
pub const ACTUATOR: &str = "actuator";
pub const CONTROLLER_STATUS: &str = "controller_status";
pub const HEARTBEAT: &str = "heartbeat";
/// The attitude controller's half of the controller status (Δ̂_R, q̃_v).
pub const ATTITUDE_STATUS: &str = "attitude_status";
/// The logger's progress (a [`crate::Heartbeat`] whose `ticks` is the last tick written): in
/// lockstep the plant waits for it so that the logger never falls a buffer behind.
pub const LOGGER_PROGRESS: &str = "logger_progress";

/// Checked ground-station commands, from the gateway to the mission node.
pub const COMMAND: &str = "command";
/// Zenoh only: the gateway's summary of node and link health.
pub const HEALTH: &str = "health";
/// Zenoh only: the prefix of the command queryables, `skyloop/<vehicle>/cmd/<command>`.
pub const CMD: &str = "cmd";
/// Zenoh only: where ground stations declare their liveliness tokens, `skyloop/<vehicle>/station/<name>`.
pub const STATION: &str = "station";

/// Zenoh only: the vehicle link's samples, `skyloop/<vehicle>/link/<sample>` (docs/hil.md).
pub const LINK: &str = "link";
/// The HIL bridge's link status (state, counts, timing), for the logger and the gateway.
pub const LINK_STATUS: &str = "link_status";

/// The service or key name of `topic` for `vehicle`.
pub fn service_name(vehicle: &str, topic: &str) -> String {
    format!("skyloop/{vehicle}/{topic}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_follow_the_design() {
        assert_eq!(
            super::service_name("uav1", super::STATE),
            "skyloop/uav1/state"
        );
    }
}
