//! The vehicle link: the samples, keys and Zenoh sessions of both ends, and
//! the bookkeeping of what arrives (sequence, timing). docs/hil.md is the contract a vehicle's
//! firmware implements.

pub mod samples;
pub mod sequence;
pub mod stats;
pub mod watch;

use skyloop_types::{HilParams, Scenario};

use zenoh::Config;

pub use samples::{Corrupt, LinkActuator, LinkCommand, LinkSample, LinkSetpoint, LinkState};

use crate::zenoh_config::{base, merge, set};

/// Key of a link sample: `skyloop/<vehicle>/link/<sample>`.
pub fn key(vehicle: &str, sample: &str) -> String {
    format!(
        "{}/{sample}",
        skyloop_types::topics::service_name(vehicle, skyloop_types::topics::LINK)
    )
}

/// Physics ticks between two states the vehicle sends.
pub fn state_stride(hil: &HilParams, scenario: &Scenario) -> u64 {
    scenario.ticks_per_update(hil.state_rate_hz)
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
}
