//! The Zenoh configurations of the gateway and of ground stations. Secure by default: the
//! gateway listens where `gateway.listen` says (loopback unless TLS), and neither side scouts
//! (no multicast, no gossip), so nothing is discovered or announced beyond the endpoints named.

use anyhow::Context;
use skyloop_types::GatewayParams;
use zenoh::Config;

/// Sets `key` (a `/`-separated path of Zenoh's configuration) to the JSON `value`.
pub(crate) fn set(config: &mut Config, key: &str, value: &serde_json::Value) -> anyhow::Result<()> {
    config
        .insert_json5(key, &value.to_string())
        .map_err(|e| anyhow::anyhow!("zenoh configuration `{key}` = {value}: {e}"))
}

/// Applies a table of Zenoh settings leaf by leaf (arrays as a whole), so that a table such
/// as `transport.link.tls` changes the fields it names and leaves the rest of `transport` alone.
pub fn merge(config: &mut Config, table: &toml::Table, origin: &str) -> anyhow::Result<()> {
    fn walk(config: &mut Config, path: &str, table: &toml::Table) -> anyhow::Result<()> {
        for (k, v) in table {
            let key = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}/{k}")
            };
            match v {
                toml::Value::Table(t) => walk(config, &key, t)?,
                other => set(config, &key, &serde_json::to_value(other)?)?,
            }
        }
        Ok(())
    }
    walk(config, "", table).with_context(|| format!("applying {origin}"))
}

/// The shared base: given mode, no scouting of any kind.
pub(crate) fn base(mode: &str) -> anyhow::Result<Config> {
    let mut c = Config::default();
    set(&mut c, "mode", &mode.into())?;
    set(&mut c, "scouting/multicast/enabled", &false.into())?;
    set(&mut c, "scouting/gossip/enabled", &false.into())?;
    Ok(c)
}

/// The gateway's session: a router (it routes between the stations connected to it) that listens on `params.listen`, connects to
/// `params.connect`, then takes `params.zenoh` over.
pub fn gateway(params: &GatewayParams) -> anyhow::Result<Config> {
    let mut c = base("router")?;
    set(
        &mut c,
        "listen/endpoints",
        &serde_json::to_value(&params.listen)?,
    )?;
    set(
        &mut c,
        "connect/endpoints",
        &serde_json::to_value(&params.connect)?,
    )?;
    merge(&mut c, &params.zenoh, "gateway.zenoh")?;
    Ok(c)
}

/// A ground station's session: a client of `endpoint`, with `extra` (TLS trust, user and
/// password) taken over.
pub fn station(endpoint: &str, extra: &toml::Table) -> anyhow::Result<Config> {
    let mut c = base("client")?;
    set(&mut c, "connect/endpoints", &serde_json::json!([endpoint]))?;
    // Fail fast on a wrong endpoint or refused credentials instead of retrying forever.
    set(&mut c, "connect/timeout_ms", &serde_json::json!(2000))?;
    set(&mut c, "connect/exit_on_failure", &true.into())?;
    merge(&mut c, extra, "the station's Zenoh settings")?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_listen_on_loopback_and_never_scout() {
        let c = gateway(&GatewayParams::default()).unwrap();
        assert_eq!(
            c.get_json("listen/endpoints").unwrap(),
            r#"["tcp/127.0.0.1:7447"]"#
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
    }

    #[test]
    fn tables_merge_leaf_by_leaf_and_errors_name_the_key() {
        let mut p = GatewayParams {
            zenoh: toml::from_str("[transport.unicast]\nopen_timeout = 1500\n").unwrap(),
            ..Default::default()
        };
        let c = gateway(&p).unwrap();
        assert_eq!(
            c.get_json("transport/unicast/open_timeout").unwrap(),
            "1500"
        );
        assert_eq!(
            c.get_json("transport/unicast/accept_timeout").unwrap(),
            "10000",
            "neighbours keep their defaults"
        );
        p.zenoh = toml::from_str("[transport.unicast]\nopen_timeut = 1\n").unwrap();
        let e = format!("{:#}", gateway(&p).unwrap_err());
        assert!(e.contains("transport/unicast/open_timeut"), "{e}");
    }
}
