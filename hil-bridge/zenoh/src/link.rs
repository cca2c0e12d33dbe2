//! The vehicle link over Zenoh: skyloop's link samples on `skyloop/<vehicle>/link/...`, the
//! sessions of both ends, what the samples need of a serial line, and the bridge's end as a
//! [`Transport`]. docs/hil.md is the contract a vehicle's firmware implements.

use std::time::Duration;

use skyloop_bridge::Setup;
use skyloop_types::{ConfigError, Cut, HilParams, LINK_OVERHEAD_BYTES, Scenario};
use skyloop_vehicle_link::capacity::{self, Budget};
use skyloop_vehicle_link::samples::{LINK_FLAGS, max_encoded_len};
use skyloop_vehicle_link::{
    Heard, LinkActuator, LinkCommand, LinkSample, LinkSetpoint, LinkState, Transport,
};
use zenoh::{Config, Wait};

use crate::zenoh_config::{base, merge, set};

/// Key of a link sample: `skyloop/<vehicle>/link/<sample>`.
pub fn key(vehicle: &str, sample: &str) -> String {
    format!(
        "{}/{sample}",
        skyloop_types::topics::service_name(vehicle, skyloop_types::topics::LINK)
    )
}

/// A publisher of link samples on `key`: express (never held back for batching), dropped
/// rather than queued when the line is full (a late sample is worth less than the next one),
/// at real-time priority. No encoding is attached: the key names the sample, and an encoding
/// string would cost its length on every sample, on a line where every byte counts.
pub fn publisher(
    session: &zenoh::Session,
    key: String,
) -> anyhow::Result<zenoh::pubsub::Publisher<'static>> {
    use zenoh::Wait;
    use zenoh::qos::{CongestionControl, Priority};
    // A declared key expression travels once; each sample then names it by a small number
    // instead of its 20–40 characters.
    let declared = session
        .declare_keyexpr(key.clone())
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the key {key}: {e}"))?;
    session
        .declare_publisher(declared)
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the link publisher {key}: {e}"))
}

/// Lease, keep-alive and open timeouts of either end: Zenoh's defaults (10 s) would take that
/// long to notice a dead link and to set up a new one.
fn timeouts(c: &mut Config, hil: &HilParams) -> anyhow::Result<()> {
    set(c, "transport/link/tx/lease", &hil.lease_ms.into())?;
    set(
        c,
        "transport/unicast/open_timeout",
        &hil.open_timeout_ms.into(),
    )?;
    set(
        c,
        "transport/unicast/accept_timeout",
        &hil.open_timeout_ms.into(),
    )?;
    Ok(())
}

/// The bridge's end: listens on `hil.listen` (exactly one end listens).
pub fn bridge_config(hil: &HilParams) -> anyhow::Result<Config> {
    let mut c = base("router")?;
    set(&mut c, "listen/endpoints", &serde_json::json!([hil.listen]))?;
    // A router stamps every sample with its clock and id (26 bytes), more than half a setpoint;
    // the link's samples carry the times they need.
    set(&mut c, "timestamping/enabled", &false.into())?;
    timeouts(&mut c, hil)?;
    merge(&mut c, &hil.zenoh, "hil.zenoh")?;
    Ok(c)
}

/// The vehicle's end: connects to `hil.connect` and keeps retrying, so that it comes back by
/// itself when the line returns or the bridge restarts.
pub fn vehicle_config(hil: &HilParams) -> anyhow::Result<Config> {
    let mut c = base("peer")?;
    // A peer listens on every interface by default: the vehicle end listens nowhere.
    set(&mut c, "listen/endpoints", &serde_json::json!([]))?;
    set(
        &mut c,
        "connect/endpoints",
        &serde_json::json!([hil.connect]),
    )?;
    set(&mut c, "connect/timeout_ms", &serde_json::json!(-1))?;
    set(&mut c, "connect/exit_on_failure", &false.into())?;
    set(
        &mut c,
        "connect/retry",
        &serde_json::json!({ "period_init_ms": hil.retry_ms, "period_max_ms": hil.retry_ms, "period_increase_factor": 1 }),
    )?;
    timeouts(&mut c, hil)?;
    merge(&mut c, &hil.zenoh, "hil.zenoh")?;
    Ok(c)
}

/// What the link samples need of the line at `hil`'s rates, with their widest encodings and
/// Zenoh's framing.
pub fn budget(hil: &HilParams) -> Budget {
    let state = LinkState {
        boot: u32::MAX,
        seq: u32::MAX,
        flags: LINK_FLAGS,
        echo_us: u32::MAX,
        held_us: u32::MAX,
        ..Default::default()
    };
    let command = match hil.cut {
        Cut::AttitudeSetpoint => max_encoded_len(LinkSetpoint {
            seq: u32::MAX,
            sent_us: u32::MAX,
            flags: LINK_FLAGS,
            ..Default::default()
        }),
        Cut::Actuator => max_encoded_len(LinkActuator {
            seq: u32::MAX,
            sent_us: u32::MAX,
            flags: LINK_FLAGS,
            ..Default::default()
        }),
    };
    let per_s = |bytes: usize| (bytes as f64 + LINK_OVERHEAD_BYTES) * hil.state_rate_hz;
    Budget {
        down: per_s(max_encoded_len(state)),
        up: per_s(command),
        capacity: hil.line_bytes_per_s(),
    }
}

/// Checks `hil` for a link over Zenoh, against the scenario and the line.
pub fn check(hil: &HilParams, scenario: &Scenario) -> Result<(), ConfigError> {
    capacity::check(hil, scenario, budget(hil))
}

/// The bridge's end of the link: it listens on `hil.listen`, takes the vehicle's states and
/// sends the commands at the cut.
pub struct OverZenoh {
    session: zenoh::Session,
    states: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    commands: zenoh::pubsub::Publisher<'static>,
}
impl OverZenoh {
    pub fn open(setup: &Setup) -> anyhow::Result<Self> {
        let hil = &setup.config.hil;
        let session = zenoh::open(bridge_config(hil)?)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the vehicle link on {}: {e}", hil.listen))?;
        tracing::info!(listen = %hil.listen, cut = ?hil.cut, zid = %session.zid(), "vehicle link listening");
        let states = session
            .declare_subscriber(key(&setup.vehicle, LinkState::KEY))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the vehicle's states: {e}"))?;
        let command = match hil.cut {
            Cut::AttitudeSetpoint => LinkSetpoint::KEY,
            Cut::Actuator => LinkActuator::KEY,
        };
        let commands = publisher(&session, key(&setup.vehicle, command))?;
        Ok(Self {
            session,
            states,
            commands,
        })
    }
}

impl<C: LinkCommand> Transport<C> for OverZenoh {
    fn receive(&self, timeout: Duration) -> anyhow::Result<Option<Heard>> {
        let received = self
            .states
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("the link's state subscription closed: {e}"))?;
        Ok(received.map(
            |sample| match LinkState::decode(&sample.payload().to_bytes()) {
                Ok(s) => Heard::State(s),
                Err(why) => Heard::Corrupt(why),
            },
        ))
    }

    fn send(&self, c: &C) -> anyhow::Result<()> {
        self.commands
            .put(c.encode())
            .wait()
            .map_err(|e| anyhow::anyhow!("sending a command to the vehicle: {e}"))
    }

    fn close(self) -> anyhow::Result<()> {
        self.session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("closing the vehicle link: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_ends_time_out_fast_and_only_the_bridge_listens() {
        let hil = HilParams {
            listen: "tcp/127.0.0.1:7450".into(),
            connect: "tcp/127.0.0.1:7450".into(),
            ..HilParams::default()
        };
        let b = bridge_config(&hil).unwrap();
        assert_eq!(b.get_json("transport/link/tx/lease").unwrap(), "500");
        assert_eq!(
            b.get_json("listen/endpoints").unwrap(),
            r#"["tcp/127.0.0.1:7450"]"#
        );
        let v = vehicle_config(&hil).unwrap();
        assert_eq!(v.get_json("listen/endpoints").unwrap(), "[]");
        assert_eq!(
            v.get_json("connect/endpoints").unwrap(),
            r#"["tcp/127.0.0.1:7450"]"#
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
}
