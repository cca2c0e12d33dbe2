//! The in-process run: every core composed in one loop at the physics rate, in the order a
//! lockstep tick of the process graph takes (state → reference, wind → position → attitude → plant).

use std::time::Instant;

use skyloop_logger::{Metrics, Summary, Trace, TraceRow};
use skyloop_types::convert::{euler_zyx, quat};
use skyloop_types::{AlphaTerm, Config, ControllerKind, ControllerStatus, PositionLaw};

use crate::nodes::{MissionNode, PlantNode, WindNode, controller_nodes, tick_time};

/// Time series are kept at this rate (Hz) for figures and CSV; metrics use every tick.
pub const TRACE_RATE_HZ: f64 = 100.0;

pub struct SimResult {
    pub summary: Summary,
    pub trace: Trace,
}

/// Which readings of docs/paper-notes.md a configuration flies, for every reported number.
pub fn reading(cfg: &Config) -> String {
    let p = &cfg.controllers.iibsmc.position;
    let law = match p.law {
        PositionLaw::Printed => "eq25-27 printed",
        PositionLaw::Corrected => "eq25-27 corrected",
    };
    let alpha = match cfg.controllers.iibsmc.attitude.alpha_term {
        AlphaTerm::WithInertia => "eq47 alpha*J",
        AlphaTerm::Printed => "eq47 alpha printed",
    };
    let e = &cfg.scenario.model_error;
    format!(
        "{law}; {alpha}; tanh width {}; model error m*{} J*{} from {} s; wind W20 {} kt, mean {:?} m/s from {} s",
        p.boundary_layer,
        e.mass_factor,
        e.inertia_factor,
        e.at_s,
        cfg.wind.w20_kt,
        cfg.wind.mean_mps,
        cfg.wind.on_at_s
    )
}

/// Runs `kind` on the scenario of `cfg`. `progress` is called with the fraction done now and then.
pub fn run(
    cfg: &Config,
    kind: ControllerKind,
    mut progress: impl FnMut(f64),
) -> anyhow::Result<SimResult> {
    let started = Instant::now();
    let dt = cfg.scenario.dt_s;
    let steps = cfg.scenario.steps();
    let trace_every = ((1.0 / (TRACE_RATE_HZ * dt)).round() as u64).max(1);
    let progress_every = (steps / 100).max(1);

    let mut plant = PlantNode::new(cfg)?;
    let mut wind = WindNode::new(cfg);
    let mission = MissionNode::new(cfg);
    let (mut position, mut attitude) = controller_nodes(cfg, kind);
    let mut metrics = Metrics::new(cfg.scenario.rms_window_start_s);
    let mut trace = Trace {
        controller: kind.name().to_string(),
        rows: Vec::with_capacity((steps / trace_every + 1) as usize),
    };

    for seq in 0..steps {
        let state = plant.state();
        let w = wind.step();
        let reference = mission.reference(seq);
        let (setpoint, mut status) = position.step(&state, &reference);
        let cmd = attitude.step(&state, &setpoint, &mut status);
        let t = tick_time(seq, dt);
        metrics.add(t, state.p, reference.p, cmd.thrust, cmd.torque);
        if seq % trace_every == 0 {
            trace.rows.push(trace_row(
                t, &state, &reference, &setpoint, &cmd, &status, &w,
            ));
        }
        if seq % progress_every == 0 {
            progress(seq as f64 / steps as f64);
        }
        plant.step(&cmd, &w);
    }
    progress(1.0);
    let final_state = plant.state();
    let summary = metrics.summary(
        kind.name(),
        cfg.seed,
        tick_time(steps, dt),
        started.elapsed().as_secs_f64(),
        &final_state,
        reading(cfg),
    );
    Ok(SimResult { summary, trace })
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
    pub kind: ControllerKind,
}

/// Runs the jobs on all cores, with one progress bar each, and returns results in job order.
pub fn run_batch(jobs: Vec<Job>, quiet: bool) -> anyhow::Result<Vec<SimResult>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let bars = indicatif::MultiProgress::new();
    if quiet {
        bars.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<anyhow::Result<SimResult>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let bar = bars.add(crate::output::progress_bar(&job.label, quiet));
                    let r = run(&job.cfg, job.kind, |f| {
                        bar.set_position((f * 1000.0) as u64)
                    });
                    bar.finish_and_clear();
                    results.lock().expect("no panics while locked")[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no panics while locked")
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}
