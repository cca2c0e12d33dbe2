//! The in-process run: every core composed in one loop at the physics rate, in the order a
//! lockstep tick of the process graph takes (state → reference, wind → position → attitude → plant).

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;

use skyloop_logger::{Metrics, Summary, Trace, TraceRow};
use skyloop_types::convert::{euler_zyx, quat};
use skyloop_types::{Config, ControllerStatus, Measurement, VehicleState, tick_time};

use skyloop_control::Law;
use skyloop_control::node::{
    AttitudeInput, AttitudeNode, PositionInput, PositionNode, controller_nodes,
};
use skyloop_logger::reading;
use skyloop_mission::node::MissionNode;
use skyloop_plant::node::PlantNode;
use skyloop_runtime::node::{Clock, Node};
use skyloop_wind::node::WindNode;

/// Time series are kept at this rate (Hz) for figures and CSV; metrics use every tick.
pub const TRACE_RATE_HZ: f64 = 100.0;

pub struct SimResult {
    pub summary: Summary,
    pub trace: Trace,
}

impl SimResult {
    /// Writes `<controller>.csv`, `<controller>.summary.json` and `config.toml` into `dir`.
    pub fn write(&self, dir: &Path, cfg: &Config) -> anyhow::Result<()> {
        let write = |name: &str, text: String| {
            std::fs::write(dir.join(name), text)
                .with_context(|| format!("writing {}", dir.join(name).display()))
        };
        write(
            &format!("{}.csv", self.summary.controller),
            self.trace.to_csv(),
        )?;
        write(
            &format!("{}.summary.json", self.summary.controller),
            serde_json::to_string_pretty(&self.summary)?,
        )?;
        write("config.toml", cfg.to_toml())
    }
}

/// Runs `law` on the scenario of `cfg`. `progress` is called with the fraction done now and then.
pub fn run(
    cfg: &Config,
    law: &'static Law,
    progress: impl FnMut(f64),
) -> anyhow::Result<SimResult> {
    let mut results = run_fleet(cfg, &[law], progress)?;
    Ok(results.pop().expect("one result per law"))
}

/// One law's flight in a fleet: its controllers, what it has measured, and its latest plant output.
struct Flight {
    law: &'static Law,
    position: PositionNode,
    attitude: AttitudeNode,
    metrics: Metrics,
    trace: Trace,
    out: (VehicleState, Option<Measurement>),
}

/// Runs every law of `laws` on the scenario of `cfg` at once, in the order of `laws`: each
/// flies its own copy of the vehicle in one plant world ([`PlantNode::fleet`]), in the same wind
/// and on the same mission, and gets bit for bit the result [`run`] gives it alone. A fleet
/// shares the physics engine's per-step cost, which for one vehicle is most of a run. Each
/// summary's `wall_s` is the fleet's wall time over its size, a law's share of the cost.
pub fn run_fleet(
    cfg: &Config,
    laws: &[&'static Law],
    mut progress: impl FnMut(f64),
) -> anyhow::Result<Vec<SimResult>> {
    let started = Instant::now();
    let dt = cfg.scenario.dt_s;
    let steps = cfg.scenario.steps();
    let trace_every = ((1.0 / (TRACE_RATE_HZ * dt)).round() as u64).max(1);
    let progress_every = (steps / 100).max(1);

    let mut plant = PlantNode::fleet(cfg, laws.len())?;
    let mut wind = WindNode::new(cfg);
    let mut mission = MissionNode::new(cfg);
    let mut flights: Vec<Flight> = laws
        .iter()
        .enumerate()
        .map(|(i, &law)| {
            let (position, attitude) = controller_nodes(cfg, law);
            Flight {
                law,
                position,
                attitude,
                metrics: Metrics::new(cfg.scenario.rms_window_start_s),
                trace: Trace {
                    controller: law.name.to_string(),
                    rows: Vec::with_capacity((steps / trace_every + 1) as usize),
                },
                out: plant.output_of(i),
            }
        })
        .collect();

    let mut cmds = Vec::with_capacity(laws.len());
    for seq in 0..steps {
        let clock = Clock::tick(seq, dt);
        let w = wind.step(&clock, &());
        let reference = mission.step(&clock, &Vec::new());
        let t = clock.t_s();
        cmds.clear();
        for f in &mut flights {
            let (state, measured) = f.out;
            let (setpoint, mut status) = f.position.step(
                &clock,
                &PositionInput {
                    state,
                    measured,
                    reference: Some(reference),
                },
            );
            let (cmd, attitude_status) = f.attitude.step(
                &clock,
                &AttitudeInput {
                    state,
                    measured,
                    setpoint: Some(setpoint),
                },
            );
            status.delta_r_hat = attitude_status.delta_r_hat;
            status.attitude_error = attitude_status.attitude_error;
            f.metrics
                .add(t, state.p, reference.p, Some((cmd.thrust, cmd.torque)));
            if seq % trace_every == 0 {
                f.trace.rows.push(trace_row(
                    t, &state, &reference, &setpoint, &cmd, &status, &w,
                ));
            }
            cmds.push(cmd);
        }
        if seq % progress_every == 0 {
            progress(seq as f64 / steps as f64);
        }
        plant.apply_fleet(&cmds, &w);
        for (i, f) in flights.iter_mut().enumerate() {
            f.out = plant.output_of(i);
        }
    }
    progress(1.0);
    let wall_s = started.elapsed().as_secs_f64() / laws.len() as f64;
    let reading = reading(cfg);
    Ok(flights
        .into_iter()
        .map(|f| SimResult {
            summary: f.metrics.summary(
                f.law.name,
                cfg.seed,
                tick_time(steps, dt),
                wall_s,
                &f.out.0,
                reading.clone(),
            ),
            trace: f.trace,
        })
        .collect())
}

fn trace_row(
    t: f64,
    s: &skyloop_types::VehicleState,
    r: &skyloop_types::Reference,
    sp: &skyloop_types::AttitudeSetpoint,
    cmd: &skyloop_types::ActuatorCommand,
    st: &ControllerStatus,
    w: &skyloop_types::Wind,
) -> TraceRow {
    TraceRow {
        t,
        p: s.p,
        p_ref: r.p,
        v: s.v,
        v_ref: r.v,
        euler: euler_zyx(&quat(s.q)),
        euler_ref: euler_zyx(&quat(sp.q_d)),
        thrust: cmd.thrust,
        torque: cmd.torque,
        delta_t_hat: st.delta_t_hat,
        delta_r_hat: st.delta_r_hat,
        wind: w.velocity,
    }
}

/// One run of a batch.
pub struct Job {
    pub label: String,
    pub cfg: Config,
    pub law: &'static Law,
}

/// The fleets `cfgs` fly as: the indices of each distinct configuration, in first-seen order.
/// Configurations are told apart by their JSON, as a sweep task's hash tells them apart, so
/// grouping stays linear in a sweep's 10⁵ tasks.
pub fn fleets<'c>(cfgs: impl IntoIterator<Item = &'c Config>) -> Vec<Vec<usize>> {
    let mut seen: HashMap<Vec<u8>, usize> = HashMap::new();
    let mut fleets: Vec<Vec<usize>> = Vec::new();
    for (i, cfg) in cfgs.into_iter().enumerate() {
        let key = serde_json::to_vec(cfg).expect("a config is JSON");
        let k = *seen.entry(key).or_insert_with(|| {
            fleets.push(Vec::new());
            fleets.len() - 1
        });
        fleets[k].push(i);
    }
    fleets
}

/// Runs the jobs on all cores, those on the same configuration as one fleet ([`run_fleet`]),
/// with one progress bar a fleet, and returns results in job order.
pub fn run_batch(jobs: Vec<Job>, quiet: bool) -> anyhow::Result<Vec<SimResult>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let bars = indicatif::MultiProgress::new();
    if quiet {
        bars.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let fleets = fleets(jobs.iter().map(|j| &j.cfg));
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(fleets.len().max(1));
    let next = AtomicUsize::new(0);
    let flown: Mutex<Vec<Option<anyhow::Result<Vec<SimResult>>>>> =
        Mutex::new((0..fleets.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(fleet) = fleets.get(k) else { break };
                    let labels: Vec<&str> = fleet.iter().map(|&i| jobs[i].label.as_str()).collect();
                    let bar = bars.add(crate::output::progress_bar(&labels.join(", "), quiet));
                    let laws: Vec<&Law> = fleet.iter().map(|&i| jobs[i].law).collect();
                    let r = run_fleet(&jobs[fleet[0]].cfg, &laws, |f| {
                        bar.set_position((f * 1000.0) as u64)
                    });
                    bar.finish_and_clear();
                    flown.lock().expect("no panics while locked")[k] = Some(r);
                }
            });
        }
    });
    let mut results: Vec<Option<SimResult>> = (0..jobs.len()).map(|_| None).collect();
    let flown = flown.into_inner().expect("no panics while locked");
    for (fleet, r) in fleets.iter().zip(flown) {
        for (&i, r) in fleet.iter().zip(r.expect("every fleet flew")?) {
            results[i] = Some(r);
        }
    }
    Ok(results
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyloop_control::laws;

    #[test]
    fn a_fleet_gives_each_law_its_solo_result() {
        // Sensors on and the rotor profile: each vehicle's noise and motors are its own.
        let mut cfg = Config::default();
        cfg.scenario.duration_s = 20.0;
        cfg.sensors.preset = "gnss-imu".parse().unwrap();
        cfg.vehicle.rotors.enabled = true;
        let laws = ["indi", "iibsmc", "pid"].map(|n| laws::named(n).unwrap());
        let fleet = run_fleet(&cfg, &laws, |_| {}).unwrap();
        assert_eq!(fleet.len(), laws.len());
        let hashes: Vec<&str> = fleet
            .iter()
            .map(|r| r.summary.final_state_hash.as_str())
            .collect();
        for (r, &law) in fleet.iter().zip(&laws) {
            let alone = run(&cfg, law, |_| {}).unwrap();
            assert_eq!(r.summary.controller, law.name);
            let mut a = alone.summary.clone();
            a.wall_s = r.summary.wall_s;
            assert_eq!(r.summary, a, "{law}");
            assert_eq!(r.trace.to_csv(), alone.trace.to_csv(), "{law}");
        }
        // The laws flew differently: the fleet did not hand one flight to all.
        assert!(
            hashes[0] != hashes[1] && hashes[1] != hashes[2],
            "{hashes:?}"
        );
    }

    #[test]
    fn fleets_group_equal_configurations_in_first_seen_order() {
        let a = Config::default();
        let mut b = Config::default();
        b.seed += 1;
        assert_eq!(
            fleets([&a, &b, &a, &b, &b]),
            vec![vec![0, 2], vec![1, 3, 4]]
        );
    }
}
