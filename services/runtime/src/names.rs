//! Names: the service `skyloop/<vehicle>/<topic>` (shared with Zenoh) and the iceoryx2 prefix
//! that isolates one run (or one test) from every other on the host. A topic's event service is
//! part of its declaration ([`skyloop_types::topics::Topic`]).

use std::sync::atomic::{AtomicU32, Ordering};

use skyloop_types::topics;

use crate::error::{Result, RuntimeError};

/// Longest prefix accepted. iceoryx2 builds names such as
/// `<prefix><40 hex>_<30 digits>_<30 digits>.connection`, and a file name has 255 bytes.
pub const MAX_PREFIX_LEN: usize = 64;

/// The pub-sub service name of `topic` for `vehicle`.
pub fn service_name(vehicle: &str, topic: &str) -> String {
    topics::service_name(vehicle, topic)
}

fn invalid(what: &'static str, value: &str, reason: &str) -> RuntimeError {
    RuntimeError::InvalidName {
        what,
        value: value.to_owned(),
        reason: reason.to_owned(),
    }
}

/// A vehicle is one path segment of the service name.
pub fn validate_vehicle(vehicle: &str) -> Result<()> {
    word("vehicle", vehicle)
}

/// A node's name in the graph (its iceoryx2 node's), one word as a vehicle's.
pub fn validate_node(id: &str) -> Result<()> {
    word("node id", id)
}

fn word(what: &'static str, value: &str) -> Result<()> {
    if value.is_empty() {
        return Err(invalid(what, value, "must not be empty"));
    }
    if !value
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(invalid(what, value, "only [A-Za-z0-9_-] is allowed"));
    }
    Ok(())
}

/// A topic may have several segments (`cmd/setpoint`) but no empty one.
pub fn validate_topic(topic: &str) -> Result<()> {
    if topic.is_empty() || topic.split('/').any(str::is_empty) {
        return Err(invalid(
            "topic",
            topic,
            "needs non-empty '/'-separated segments",
        ));
    }
    if !topic
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'/')
    {
        return Err(invalid("topic", topic, "only [A-Za-z0-9_/-] is allowed"));
    }
    Ok(())
}

/// A prefix is `[A-Za-z0-9-]+_`: one underscore, at the end.
///
/// Why so strict: cleanup deletes every file whose name *starts with* the prefix. If prefixes
/// could extend one another (`run1` and `run10`), cleaning one run would delete another's
/// files. With a single `_` that only ends the prefix, no valid prefix starts with another.
pub fn validate_prefix(prefix: &str) -> Result<()> {
    let Some(body) = prefix.strip_suffix('_') else {
        return Err(invalid("prefix", prefix, "must end with '_'"));
    };
    if body.is_empty() || prefix.len() > MAX_PREFIX_LEN {
        return Err(invalid(
            "prefix",
            prefix,
            &format!("needs 2..={MAX_PREFIX_LEN} characters"),
        ));
    }
    if !body.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return Err(invalid(
            "prefix",
            prefix,
            "only [A-Za-z0-9-] before the final '_' (no other '_' so no prefix extends another)",
        ));
    }
    Ok(())
}

/// A prefix unique to this process and call: `sl-<tag>-<pid>-<n>-<clock>_`.
/// `tag` is sanitised (anything outside `[A-Za-z0-9-]` becomes `-`, at most 24 characters),
/// so a test name makes a readable tag. The clock part keeps a recycled pid from reusing
/// the prefix of an earlier, crashed run.
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let clock = (crate::clock::monotonic_ns() / 1_000) as u32;
    format!(
        "{}-{:x}-{n:x}-{clock:x}_",
        prefix_head(tag),
        std::process::id()
    )
}

/// `sl-<sanitised tag>`: what every [`unique_prefix`] of `tag` starts with.
fn prefix_head(tag: &str) -> String {
    let tag: String = tag
        .chars()
        .take(24)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect();
    format!("sl-{tag}")
}

/// Whether `prefix` is one that [`unique_prefix`]`(tag)` makes: `sl-<tag>-<hex>-<hex>-<hex>_`.
/// Exact, so that the runs of vehicle `a` are never taken for those of `a-b`.
pub fn is_unique_prefix_of(prefix: &str, tag: &str) -> bool {
    let Some(body) = prefix.strip_suffix('_') else {
        return false;
    };
    let mut parts = body.rsplitn(4, '-');
    let hex = |p: Option<&str>| {
        p.is_some_and(|p| !p.is_empty() && p.bytes().all(|b| b.is_ascii_hexdigit()))
    };
    hex(parts.next())
        && hex(parts.next())
        && hex(parts.next())
        && parts.next() == Some(prefix_head(tag).as_str())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_prefix_free() {
        assert!(validate_prefix("run1_").is_ok());
        assert!(validate_prefix("run1").is_err());
        assert!(validate_prefix("run_1_").is_err());
        assert!(validate_prefix("_").is_err());
        assert!(validate_prefix("a.b_").is_err());
        let p = unique_prefix("my_test::name");
        validate_prefix(&p).unwrap();
        assert_ne!(p, unique_prefix("my_test::name"));
    }

    #[test]
    fn a_unique_prefix_is_recognised_by_its_tag_alone() {
        assert!(is_unique_prefix_of(&unique_prefix("a"), "a"));
        assert!(is_unique_prefix_of(
            &unique_prefix("my_test::name"),
            "my_test::name"
        ));
        assert!(!is_unique_prefix_of(&unique_prefix("a-b"), "a"));
        assert!(!is_unique_prefix_of(&unique_prefix("a"), "a-b"));
        assert!(!is_unique_prefix_of("sl-a-1-2_", "a"));
        assert!(!is_unique_prefix_of("sl-a-1-2-xyz_", "a"));
    }

    #[test]
    fn names_follow_the_design() {
        assert_eq!(service_name("uav1", "state"), "skyloop/uav1/state");
        assert!(validate_topic("cmd/setpoint").is_ok());
        assert!(validate_topic("cmd//setpoint").is_err());
        assert!(validate_vehicle("uav-1").is_ok());
        assert!(validate_vehicle("uav/1").is_err());
    }
}
