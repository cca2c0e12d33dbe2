//! The vehicle link's transport, chosen by `hil.link`: skyloop's samples over Zenoh or MAVLink to
//! an autopilot. Each lives in its protocol's crate, the link itself in `skyloop-vehicle-link`;
//! this is the one place that knows both.

use skyloop_bridge::Setup;
use skyloop_mavlink_bridge::vehicle as mavlink;
use skyloop_types::{ConfigError, Cut, HilParams, LinkProtocol, Scenario};
use skyloop_vehicle_link::capacity::Budget;
use skyloop_vehicle_link::{LinkActuator, LinkSetpoint};
use skyloop_zenoh_bridge::link as zenoh;

/// What the link needs of its line at `hil`'s rates.
pub fn budget(hil: &HilParams) -> Budget {
    match hil.link {
        LinkProtocol::Mavlink => mavlink::budget(hil),
        LinkProtocol::Zenoh => zenoh::budget(hil),
    }
}

/// Checks the link's configuration against the scenario and the line; the error names the
/// field and the limit.
pub fn check(hil: &HilParams, scenario: &Scenario) -> Result<(), ConfigError> {
    match hil.link {
        LinkProtocol::Mavlink => mavlink::check(hil, scenario),
        LinkProtocol::Zenoh => zenoh::check(hil, scenario),
    }
}

/// Runs the bridge in the plant's place until the vehicle's last state (END) or shutdown.
pub fn run(setup: &Setup) -> anyhow::Result<()> {
    let hil = &setup.config.hil;
    check(hil, &setup.config.scenario)?;
    match (hil.link, hil.cut) {
        (LinkProtocol::Mavlink, _) => skyloop_vehicle_link::run::<LinkSetpoint, _>(
            setup,
            mavlink::companion::Companion::open(&setup.config)?,
        ),
        (LinkProtocol::Zenoh, Cut::AttitudeSetpoint) => {
            skyloop_vehicle_link::run::<LinkSetpoint, _>(setup, zenoh::OverZenoh::open(setup)?)
        }
        (LinkProtocol::Zenoh, Cut::Actuator) => {
            skyloop_vehicle_link::run::<LinkActuator, _>(setup, zenoh::OverZenoh::open(setup)?)
        }
    }
}
