//! The aims a report holds its figures to: each measured worst case against its limit, and
//! whether it was met.

use skyloop_runtime::BATCH_TICKS;
use skyloop_runtime::stats::Distribution;

use super::{Aim, Ratio, Row, find, us};
use crate::Group;
use crate::chain::{LOOP_SERIES, Transport};
use crate::graph::{CLOSED_LOOP, Lockstep, SENSOR_TO_ACTUATOR};
use crate::remote::Floods;

/// `value` against the ceiling `limit` (µs).
fn at_most(aim: &str, measured: Option<(f64, String)>, limit: f64) -> Aim {
    bounded(aim, measured, limit, 0.0, |v| format!("{} µs", us(Some(v))))
}

/// `value` against the ceiling `limit`, both shown by `show`, to the `resolution` it shows
/// (a count of 3 per tick over 10,000 ticks is met by 30,001: the one is the start).
fn bounded(
    aim: &str,
    measured: Option<(f64, String)>,
    limit: f64,
    resolution: f64,
    show: impl Fn(f64) -> String,
) -> Aim {
    match measured {
        None => Aim {
            aim: aim.into(),
            measured: "not run".into(),
            met: None,
            verdict: "not run".into(),
        },
        Some((v, how)) => Aim {
            aim: aim.into(),
            measured: format!("{}{how}", show(v)),
            met: Some(v <= limit + resolution / 2.0),
            verdict: if v <= limit + resolution / 2.0 {
                "met".into()
            } else {
                format!("missed by {} ({:.2}× the aim)", show(v - limit), v / limit)
            },
        },
    }
}

/// Issue 18's aim for every flooded transport: every command answered, the gateway never restarted.
pub(super) fn flood_aims(floods: &[Floods]) -> Vec<Aim> {
    floods
        .iter()
        .map(|f| {
            let met = f.unanswered == 0 && f.gateway_restarts == 0;
            Aim {
                aim: format!(
                    "{}: 0 unanswered, 0 gateway restarts in {} floods of {}",
                    f.transport,
                    f.floods,
                    f.commands / f.floods.max(1)
                ),
                measured: format!(
                    "{} unanswered, {} restarts",
                    f.unanswered, f.gateway_restarts
                ),
                met: Some(met),
                verdict: if met { "met" } else { "missed" }.into(),
            }
        })
        .collect()
}

/// The lockstep tick against its aims: what the critical path costs per tick, what the nodes
/// off it cost per batch, and how far the tick is from three floor hops.
pub(super) fn lockstep_aims(l: Option<&Lockstep>, tick_over_hops: Option<f64>) -> Vec<Aim> {
    let per_tick = |v: f64| format!("{v:.2} per tick");
    let critical =
        |f: fn(&Lockstep) -> f64| l.map(|l| (f(l), " (plant, position, attitude)".into()));
    // Off the path, the busiest node: each is woken at most once per batch.
    let batch = BATCH_TICKS as f64;
    let off_path = l.and_then(|l| {
        l.nodes
            .iter()
            .filter(|n| !n.critical)
            .map(|n| (n.wakeups_per_tick * batch, format!(" ({})", n.node)))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    });
    vec![
        bounded(
            "lockstep: ≤ 3 notifications per tick on the critical path",
            critical(|l| l.critical_notified_per_tick),
            3.0,
            0.01,
            per_tick,
        ),
        bounded(
            "lockstep: ≤ 3 wake-ups per tick on the critical path",
            critical(|l| l.critical_wakeups_per_tick),
            3.0,
            0.01,
            per_tick,
        ),
        bounded(
            &format!(
                "lockstep: off the path, ≤ 1 wake-up per batch ({BATCH_TICKS} ticks) per node"
            ),
            off_path,
            1.0,
            0.01,
            |v| format!("{v:.2} per batch"),
        ),
        bounded(
            "lockstep tick p50 ≤ 1.3× three floor WaitSet hops",
            tick_over_hops.map(|r| (r, " (64 B, same run)".into())),
            1.3,
            0.0,
            |v| format!("{v:.2}×"),
        ),
    ]
}

/// The worst quantile of a floor group, idle, with the size it came from.
fn worst(rows: &[Row], group: Group, q: fn(&Distribution) -> Option<f64>) -> Option<(f64, String)> {
    let idle: Vec<&Row> = rows
        .iter()
        .filter(|r| r.group == group.title() && !r.under_load)
        .collect();
    let (v, name) = idle
        .iter()
        .filter_map(|r| q(&r.latency).map(|v| (v, &r.latency.name)))
        .max_by(|a, b| a.0.total_cmp(&b.0))?;
    Some((v, format!(" (worst of {} sizes: {name})", idle.len())))
}

pub(super) fn aims(rows: &[Row], ratios: &[Ratio], soak_s: Option<f64>) -> Vec<Aim> {
    let loop_group = if soak_s.is_some() {
        Group::Soak
    } else {
        Group::ControlLoop
    };
    let s2a = find(rows, loop_group, SENSOR_TO_ACTUATOR, false)
        .and_then(|d| d.p99_us)
        .map(|v| (v, String::new()));
    let zenoh = ratios
        .iter()
        .find(|r| {
            !r.under_load && r.series == LOOP_SERIES && r.transport == Transport::ZenohTcp.name()
        })
        .and_then(|r| r.p50);
    let speedup = match zenoh {
        None => Aim {
            aim: "iceoryx2 ≥ 5× faster than Zenoh TCP, same chain, p50".into(),
            measured: "not run".into(),
            met: None,
            verdict: "not run".into(),
        },
        Some(x) => Aim {
            aim: "iceoryx2 ≥ 5× faster than Zenoh TCP, same chain, p50".into(),
            measured: format!("{x:.1}× (loop p50)"),
            met: Some(x >= 5.0),
            verdict: if x >= 5.0 {
                "met".into()
            } else {
                format!("missed: {x:.1}× < 5×")
            },
        },
    };
    let soak = match (soak_s, find(rows, Group::Soak, CLOSED_LOOP, false)) {
        (Some(s), Some(d)) => {
            let long_enough = s >= 600.0;
            Aim {
                aim: "zero drops in a 10-minute soak at 1 kHz".into(),
                measured: format!(
                    "{} of {} ticks dropped in {s} s",
                    d.dropped,
                    d.count + d.dropped
                ),
                met: Some(d.dropped == 0 && long_enough),
                verdict: match (d.dropped, long_enough) {
                    (0, true) => "met".into(),
                    (0, false) => format!("no drops, but {s} s is shorter than the 600 s asked"),
                    (n, _) => format!("missed: {n} ticks whose command never reached the plant"),
                },
            }
        }
        _ => Aim {
            aim: "zero drops in a 10-minute soak at 1 kHz".into(),
            measured: "not run".into(),
            met: None,
            verdict: "run `skyloop bench --soak`".into(),
        },
    };
    vec![
        at_most(
            "busy-poll hop p50 ≤ 1 µs",
            worst(rows, Group::FloorBusyPoll, |d| d.p50_us),
            1.0,
        ),
        at_most(
            "event-driven hop p50 ≤ 20 µs",
            worst(rows, Group::FloorWaitSet, |d| d.p50_us),
            20.0,
        ),
        at_most(
            "event-driven hop p99 ≤ 60 µs",
            worst(rows, Group::FloorWaitSet, |d| d.p99_us),
            60.0,
        ),
        at_most("sensor-to-actuator p99 ≤ 150 µs", s2a, 150.0),
        speedup,
        soak,
    ]
}
