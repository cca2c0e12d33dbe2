//! The sample layouts that `docs/nodes.md` gives to nodes written in other
//! languages, generated from the Rust types: the test fails when the document and the types
//! differ (`SKYLOOP_BLESS=1 cargo test -p skyloop-runtime --test layouts` rewrites it).

use std::fmt::Write;
use std::mem::{align_of, offset_of, size_of, size_of_val};

use skyloop_runtime::type_name;
use skyloop_types::topics;
use skyloop_types::*;

/// One field: name, type, offset, size.
type Field = (&'static str, String, usize, usize);

/// `[f64; 3]` from `[f64; 3]`, `Header` from `skyloop_types::samples::Header`.
fn short(t: &str) -> String {
    t.rsplit("::").next().unwrap_or(t).to_string()
}

macro_rules! fields {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let v = <$t>::default();
        let fields: Vec<Field> = vec![$((
            stringify!($f),
            short(std::any::type_name_of_val(&v.$f)),
            offset_of!($t, $f),
            size_of_val(&v.$f),
        )),*];
        fields
    }};
}

/// The fields must tile the type: each starts where the last ended (no hidden padding) and
/// the last ends at its size, so a field added to the type and not here fails.
fn check_tiles(name: &str, size: usize, fields: &[Field]) {
    let mut at = 0;
    for (f, _, offset, len) in fields {
        assert_eq!(
            *offset, at,
            "{name}.{f}: padding or a missing field before it"
        );
        at += len;
    }
    assert_eq!(at, size, "{name}: fields missing after the last listed");
}

fn table<T: skyloop_runtime::Message>(topics: &str, fields: Vec<Field>, out: &mut String) {
    let name = type_name::<T>();
    check_tiles(name, size_of::<T>(), &fields);
    writeln!(
        out,
        "### `{name}`: {} bytes, aligned to {}\n\nTopics: {topics}.\n\n| field | type | offset | bytes |\n|---|---|---|---|",
        size_of::<T>(),
        align_of::<T>()
    )
    .unwrap();
    for (f, t, offset, len) in fields {
        writeln!(out, "| `{f}` | `{t}` | {offset} | {len} |").unwrap();
    }
    out.push('\n');
}

fn generated() -> String {
    let header = fields!(Header {
        seq,
        t_sim_ns,
        t_pub_ns,
        source,
        flags
    });
    check_tiles("Header", size_of::<Header>(), &header);
    let mut out = String::new();
    writeln!(
        out,
        "Every sample starts with `skyloop::Header@v1` ({} bytes):\n\n| field | type | offset | bytes |\n|---|---|---|---|",
        size_of::<Header>()
    )
    .unwrap();
    for (f, t, offset, len) in header {
        writeln!(out, "| `{f}` | `{t}` | {offset} | {len} |").unwrap();
    }
    out.push('\n');
    let t = |ts: &[&str]| {
        ts.iter()
            .map(|t| format!("`{t}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    table::<VehicleState>(
        &t(&[&topics::STATE]),
        fields!(VehicleState {
            header,
            p,
            v,
            q,
            omega
        }),
        &mut out,
    );
    table::<Measurement>(
        &t(&[&topics::MEASUREMENT]),
        fields!(Measurement {
            header,
            p,
            v,
            q,
            omega,
            specific_force,
            fix_tick
        }),
        &mut out,
    );
    table::<Wind>(
        &t(&[&topics::WIND]),
        fields!(Wind {
            header,
            velocity,
            gust
        }),
        &mut out,
    );
    table::<Reference>(
        &t(&[&topics::REFERENCE]),
        fields!(Reference {
            header,
            p,
            v,
            a,
            yaw
        }),
        &mut out,
    );
    table::<AttitudeSetpoint>(
        &t(&[&topics::ATTITUDE_SETPOINT]),
        fields!(AttitudeSetpoint {
            header,
            q_d,
            thrust,
            omega_d
        }),
        &mut out,
    );
    table::<ActuatorCommand>(
        &t(&[&topics::ACTUATOR]),
        fields!(ActuatorCommand {
            header,
            thrust,
            torque,
            rotor_thrust
        }),
        &mut out,
    );
    table::<ControllerStatus>(
        &t(&[&topics::CONTROLLER_STATUS, &topics::ATTITUDE_STATUS]),
        fields!(ControllerStatus {
            header,
            delta_t_hat,
            delta_r_hat,
            sliding_surface,
            position_error,
            attitude_error
        }),
        &mut out,
    );
    table::<Heartbeat>(
        &t(&[&topics::HEARTBEAT, &topics::LOGGER_PROGRESS]),
        fields!(Heartbeat {
            header,
            pid,
            state,
            ticks
        }),
        &mut out,
    );
    table::<GuidanceCommand>(
        &t(&[&topics::COMMAND]),
        fields!(GuidanceCommand {
            header,
            kind,
            trajectory,
            p,
            yaw,
            armed,
            reserved,
            station_seq
        }),
        &mut out,
    );
    table::<LinkStatus>(
        &t(&[&topics::LINK_STATUS]),
        fields!(LinkStatus {
            header,
            state,
            boot,
            restarts,
            received,
            lost,
            duplicated,
            late,
            corrupt,
            sent,
            latency_p50_us,
            latency_p99_us,
            jitter_p50_us,
            jitter_p99_us
        }),
        &mut out,
    );
    let limits = skyloop_runtime::ServiceLimits::default();
    writeln!(
        out,
        "Service settings of every topic: `history_size` {}, `subscriber_max_buffer_size` {}, `max_subscribers` {}, `max_publishers` {}, `max_nodes` {}, safe overflow on. Its event service: `max_listeners` {}, `max_notifiers` {}, `max_nodes` {}.",
        limits.history_size,
        limits.subscriber_max_buffer_size,
        limits.max_subscribers,
        limits.max_publishers,
        limits.max_nodes,
        limits.max_subscribers,
        limits.max_publishers,
        limits.max_nodes,
    )
    .unwrap();
    out
}

const BEGIN: &str = "<!-- generated by services/runtime/tests/layouts.rs: begin -->\n";
const END: &str = "<!-- generated: end -->";

#[test]
fn other_languages_doc_has_the_layouts_of_the_rust_types() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/nodes.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let (head, rest) = doc.split_once(BEGIN).expect("the begin marker");
    let (_, tail) = rest.split_once(END).expect("the end marker");
    let fresh = format!("{head}{BEGIN}{}{END}{tail}", generated());
    if std::env::var_os("SKYLOOP_BLESS").is_some() {
        std::fs::write(&path, fresh).unwrap();
    } else {
        assert!(
            doc == fresh,
            "docs/nodes.md differs from the Rust types: SKYLOOP_BLESS=1 cargo test -p skyloop-runtime --test layouts"
        );
    }
}
