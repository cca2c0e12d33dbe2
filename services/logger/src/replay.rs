//! The run summary and the time series, recomputed from a log alone.
//!
//! A lockstep tick k is state(k), reference(k) and actuator(k), joined by `header.seq`; the
//! ticks are fed to the same [`Metrics`] in the same order as the in-process runner does, and
//! the log holds the runner's floats bit for bit (serde_json writes the shortest exact digits
//! and, with `float_roundtrip`, parses them back exactly), so the RMS agree to the last bit.
//! A real-time tick is joined as the logger joined it ([`NewestBefore`]), so the summary of a
//! real-time run and the report on its log agree too, on what the log holds.

use std::collections::HashMap;

use skyloop_types::convert::{euler_zyx, quat};
use skyloop_types::{ActuatorCommand, Header, Reference, Scenario, VehicleState};

use crate::join::NewestBefore;
use crate::metrics::{Metrics, Summary};
use crate::run_log::RunLog;
use crate::trace::{Trace, TraceRow};

/// Rate of the time series (Hz), as the in-process runner keeps it; metrics use every tick.
pub const TRACE_RATE_HZ: f64 = 100.0;

/// Recomputes the summary and the 100 Hz trace of the run in `log`.
///
/// Ticks missing their reference or actuator sample (a torn tail) are left out; `steps` says
/// how many were used. `sim_s` is the end of the last joined tick; `wall_s` is the span of the
/// states' publication stamps (0 when the publisher left them 0); the final state hash is that
/// of the state with the highest seq.
pub fn replay(log: &RunLog, window_start_s: f64, controller: &str, seed: u64) -> (Summary, Trace) {
    let dt = tick_dt(log);
    let trace_every = ((1.0 / (TRACE_RATE_HZ * dt)).round() as u64).max(1);

    // Stable sort by seq; on a repeated seq the last sample wins, as in the maps below.
    let mut states: Vec<&VehicleState> = log.states.iter().collect();
    states.sort_by_key(|s| s.header.seq);
    states.dedup_by(|later, earlier| {
        let same = later.header.seq == earlier.header.seq;
        if same {
            *earlier = *later;
        }
        same
    });
    let ticks = if log.meta.mode == "realtime" {
        newest_before(&states, log)
    } else {
        let references = by_seq(&log.references, |s| &s.header);
        let actuators = by_seq(&log.actuators, |s| &s.header);
        (states.iter())
            .filter_map(|s| {
                let k = s.header.seq;
                Some((**s, **references.get(&k)?, Some(**actuators.get(&k)?)))
            })
            .collect()
    };
    let setpoints = by_seq(&log.setpoints, |s| &s.header);
    let position_status = by_seq(&log.position_status, |s| &s.header);
    let attitude_status = by_seq(&log.attitude_status, |s| &s.header);
    let winds = by_seq(&log.winds, |s| &s.header);

    let mut metrics = Metrics::new(window_start_s);
    let mut trace = Trace {
        controller: controller.to_string(),
        rows: Vec::new(),
    };
    let mut last_tick = None;
    for (s, r, cmd) in &ticks {
        let k = s.header.seq;
        let t = k as f64 * dt; // the runner's tick_time
        metrics.add(t, s.p, r.p, cmd.map(|c| (c.thrust, c.torque)));
        let cmd = cmd.unwrap_or_default();
        last_tick = Some(k);
        if k % trace_every != 0 {
            continue;
        }
        let position = position_status
            .get(&k)
            .copied()
            .copied()
            .unwrap_or_default();
        // In the graph the attitude node publishes its half of the status on its own topic.
        let delta_r_hat = attitude_status
            .get(&k)
            .map_or(position.delta_r_hat, |a| a.delta_r_hat);
        let q_d = setpoints.get(&k).map_or([1.0, 0.0, 0.0, 0.0], |sp| sp.q_d);
        trace.rows.push(TraceRow {
            t,
            p: s.p,
            p_ref: r.p,
            v: s.v,
            v_ref: r.v,
            euler: euler_zyx(&quat(s.q)),
            euler_ref: euler_zyx(&quat(q_d)),
            thrust: cmd.thrust,
            torque: cmd.torque,
            delta_t_hat: position.delta_t_hat,
            delta_r_hat,
            wind: winds.get(&k).map_or([0.0; 3], |w| w.velocity),
        });
    }

    let final_state = states.last().copied().copied().unwrap_or_default();
    let sim_s = last_tick.map_or(0.0, |k| (k + 1) as f64 * dt);
    let stamps = || {
        log.states
            .iter()
            .map(|s| s.header.t_pub_ns)
            .filter(|&t| t != 0)
    };
    let wall_s = match (stamps().min(), stamps().max()) {
        (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
        _ => 0.0,
    };
    let mut summary = metrics.summary(
        controller,
        seed,
        sim_s,
        wall_s,
        &final_state,
        log.meta.reading.clone(),
    );
    summary.log_lost = log.lost();
    (summary, trace)
}

/// The ticks of a real-time log, joined as its logger joined them.
fn newest_before(
    states: &[&VehicleState],
    log: &RunLog,
) -> Vec<(VehicleState, Reference, Option<ActuatorCommand>)> {
    let mut references: Vec<&Reference> = log.references.iter().collect();
    let mut actuators: Vec<&ActuatorCommand> = log.actuators.iter().collect();
    references.sort_by_key(|r| r.header.seq);
    actuators.sort_by_key(|a| a.header.seq);
    // A log with no actuator command is a graph without one on the ground (its logger scored
    // on the reference alone).
    let mut join = NewestBefore::new(usize::MAX, !actuators.is_empty());
    states.iter().for_each(|s| join.state(s));
    references.iter().for_each(|r| join.reference(r));
    actuators.iter().for_each(|a| join.actuator(a));
    let mut ticks = Vec::with_capacity(states.len());
    join.settle(true, |s, r, a| ticks.push((*s, *r, a.copied())));
    ticks
}

/// The physics step: the scenario's `dt_s` when the log carries a configuration that parses;
/// else read off the states' simulated times; else the default scenario's.
pub fn tick_dt(log: &RunLog) -> f64 {
    if let Some(cfg) = log.config() {
        return cfg.scenario.dt_s;
    }
    let first = log.states.iter().min_by_key(|s| s.header.seq);
    let last = log.states.iter().max_by_key(|s| s.header.seq);
    match (first, last) {
        (Some(a), Some(b))
            if b.header.seq > a.header.seq && b.header.t_sim_ns > a.header.t_sim_ns =>
        {
            (b.header.t_sim_ns - a.header.t_sim_ns) as f64
                / (b.header.seq - a.header.seq) as f64
                / 1e9
        }
        _ => Scenario::default().dt_s,
    }
}

fn by_seq<T>(samples: &[T], header: impl Fn(&T) -> &Header) -> HashMap<u64, &T> {
    samples.iter().map(|s| (header(s).seq, s)).collect()
}
