//! The topics of a graph, each declared with its sample type and the event service that wakes
//! its readers, so that a name can be paired with neither a wrong type nor a wrong event.
//!
//! One name serves both worlds: the iceoryx2 service `skyloop/<vehicle>/<topic>` is also the
//! Zenoh key expression of the same topic. A [`Topic`] dereferences to its name.

use std::marker::PhantomData;

use crate::samples::{
    ActuatorCommand, AttitudeSetpoint, ControllerStatus, GuidanceCommand, Heartbeat, LinkStatus,
    Measurement, Reference, VehicleState, Wind,
};

/// A shared-memory topic carrying samples of `T`.
pub struct Topic<T> {
    name: &'static str,
    event: &'static str,
    batch: &'static str,
    sample: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    /// A topic whose readers are woken through the event service `event` after every sample,
    /// or through `batch` after every batch of them.
    pub const fn new(name: &'static str, event: &'static str, batch: &'static str) -> Self {
        Self {
            name,
            event,
            batch,
            sample: PhantomData,
        }
    }

    /// A topic named at run time (benches, tests), woken through `<name>/event` and
    /// `<name>/batch`. Its names live
    /// as long as the process.
    pub fn named(name: &str) -> Self {
        let name: &'static str = Box::leak(name.to_owned().into_boxed_str());
        let leak = |suffix: &str| -> &'static str {
            Box::leak(format!("{name}/{suffix}").into_boxed_str())
        };
        Self::new(name, leak("event"), leak("batch"))
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The event service that wakes the topic's readers, relative to the vehicle like the name.
    pub const fn event(&self) -> &'static str {
        self.event
    }

    /// The event service notified once per batch of samples (lockstep), for readers off the
    /// critical path: they drain a batch per wake-up instead of waking at every sample.
    pub const fn batch(&self) -> &'static str {
        self.batch
    }
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Topic<T> {}

impl<T> std::fmt::Debug for Topic<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

impl<T> std::ops::Deref for Topic<T> {
    type Target = str;
    fn deref(&self) -> &str {
        self.name
    }
}

/// Declares a topic whose event services are `<name>/event` and `<name>/batch`.
macro_rules! topic {
    ($(#[$doc:meta])* $id:ident: $t:ty = $name:literal) => {
        $(#[$doc])*
        pub const $id: Topic<$t> =
            Topic::new($name, concat!($name, "/event"), concat!($name, "/batch"));
    };
}

topic!(STATE: VehicleState = "state");
topic!(
    /// The sensor stage's output, which the controllers fly on when it is on; `state` stays
    /// the truth.
    MEASUREMENT: Measurement = "measurement"
);
topic!(WIND: Wind = "wind");
topic!(REFERENCE: Reference = "reference");
topic!(ATTITUDE_SETPOINT: AttitudeSetpoint = "attitude_setpoint");
topic!(ACTUATOR: ActuatorCommand = "actuator");
topic!(CONTROLLER_STATUS: ControllerStatus = "controller_status");
topic!(HEARTBEAT: Heartbeat = "heartbeat");
topic!(
    /// The attitude controller's half of the controller status (Δ̂_R, q̃_v).
    ATTITUDE_STATUS: ControllerStatus = "attitude_status"
);
topic!(
    /// The logger's progress (a [`Heartbeat`] whose `ticks` is the last tick written): in
    /// lockstep the plant waits for it so that the logger never falls a buffer behind.
    LOGGER_PROGRESS: Heartbeat = "logger_progress"
);
topic!(
    /// Checked ground-station commands, from the gateway to the mission node.
    COMMAND: GuidanceCommand = "command"
);
topic!(
    /// The HIL bridge's link status (state, counts, timing), for the logger and the gateway.
    LINK_STATUS: LinkStatus = "link_status"
);

/// The deepest queue a subscriber of any topic may ask for. Every topic's service is created
/// allowing it (iceoryx2 fixes the limit at creation, so every process must agree), and the
/// logger's queues ([`LogParams::queue_depth`](crate::LogParams::queue_depth)) must fit in it:
/// 2 s of a topic at 1 kHz.
pub const MAX_QUEUE_DEPTH: usize = 2048;

/// Every topic of a graph's shared memory, by name.
pub const SHARED_MEMORY: [&str; 11] = [
    STATE.name(),
    WIND.name(),
    REFERENCE.name(),
    ATTITUDE_SETPOINT.name(),
    ACTUATOR.name(),
    CONTROLLER_STATUS.name(),
    HEARTBEAT.name(),
    ATTITUDE_STATUS.name(),
    LOGGER_PROGRESS.name(),
    COMMAND.name(),
    LINK_STATUS.name(),
];

/// Zenoh only: the gateway's summary of node and link health.
pub const HEALTH: &str = "health";
/// Zenoh only: the prefix of the command queryables, `skyloop/<vehicle>/cmd/<command>`.
pub const CMD: &str = "cmd";
/// Zenoh only: where ground stations declare their liveliness tokens, `skyloop/<vehicle>/station/<name>`.
pub const STATION: &str = "station";
/// Zenoh only: the vehicle link's samples, `skyloop/<vehicle>/link/<sample>` (docs/hil.md).
pub const LINK: &str = "link";

/// The service or key name of `topic` for `vehicle`.
pub fn service_name(vehicle: &str, topic: &str) -> String {
    format!("skyloop/{vehicle}/{topic}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_design() {
        assert_eq!(service_name("uav1", &STATE), "skyloop/uav1/state");
        assert_eq!(STATE.event(), "state/event");
        assert_eq!(STATE.batch(), "state/batch");
        assert_eq!(Topic::<Wind>::named("probe").event(), "probe/event");
    }
}
