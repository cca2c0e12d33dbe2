//! A synthetic lockstep run: every topic at every tick, with floats that use all their bits,
//! so that any loss in the JSON path shows.

#![allow(dead_code)]

use std::path::PathBuf;

use skyloop_logger::{McapWriter, Metrics, RunMetadata, Summary, Trace, TraceRow, WriterOptions};
use skyloop_types::convert::{euler_zyx, quat};
use skyloop_types::topics::*;
use skyloop_types::*;

pub const DT: f64 = 0.001;

/// One lockstep tick as the graph publishes it.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    pub state: VehicleState,
    pub wind: Wind,
    pub reference: Reference,
    pub setpoint: AttitudeSetpoint,
    pub position: ControllerStatus,
    pub attitude: ControllerStatus,
    pub actuator: ActuatorCommand,
}

/// splitmix64: deterministic, no dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1) with a full 53-bit mantissa.
    pub fn f(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    pub fn v3(&mut self, scale: f64) -> [f64; 3] {
        [self.f() * scale, self.f() * scale, self.f() * scale]
    }
}

pub fn header(seq: u64, source: u32) -> Header {
    Header {
        seq,
        t_sim_ns: (seq as f64 * DT * 1e9).round() as u64,
        // A graph at ~30× real time: 33 µs of wall clock per tick.
        t_pub_ns: 5_000_000_000 + seq * 33_000 + source as u64,
        source,
        flags: flags::VALID,
    }
}

pub fn state(rng: &mut Rng, seq: u64) -> VehicleState {
    let t = seq as f64 * DT;
    let q = quat([1.0, rng.f() * 0.1, rng.f() * 0.1, rng.f() * 0.3]);
    VehicleState {
        header: header(seq, source::PLANT),
        p: [
            t.sin() + rng.f() * 1e-3,
            (0.7 * t).cos() + rng.f() * 1e-3,
            1.0 + 0.1 * t + rng.f() * 1e-3,
        ],
        v: rng.v3(2.0),
        q: [q.w, q.i, q.j, q.k],
        omega: rng.v3(0.5),
    }
}

pub fn tick(rng: &mut Rng, seq: u64) -> Tick {
    let t = seq as f64 * DT;
    let qd = quat([1.0, rng.f() * 0.1, rng.f() * 0.1, rng.f() * 0.3]);
    Tick {
        state: state(rng, seq),
        wind: Wind {
            header: header(seq, source::WIND),
            velocity: rng.v3(3.0),
            gust: rng.v3(1.0),
        },
        reference: Reference {
            header: header(seq, source::MISSION),
            p: [t.sin(), (0.7 * t).cos(), 1.0 + 0.1 * t],
            v: rng.v3(1.0),
            a: rng.v3(1.0),
            yaw: rng.f(),
        },
        setpoint: AttitudeSetpoint {
            header: header(seq, source::POSITION),
            q_d: [qd.w, qd.i, qd.j, qd.k],
            thrust: 6.4 + rng.f(),
            omega_d: [0.0; 3],
        },
        position: ControllerStatus {
            header: header(seq, source::POSITION),
            delta_t_hat: rng.v3(0.3),
            sliding_surface: rng.v3(0.1),
            position_error: rng.v3(0.1),
            ..Default::default()
        },
        attitude: ControllerStatus {
            header: header(seq, source::ATTITUDE),
            delta_r_hat: rng.v3(0.01),
            attitude_error: rng.v3(0.05),
            ..Default::default()
        },
        actuator: ActuatorCommand {
            header: header(seq, source::ATTITUDE),
            thrust: 6.4 + rng.f(),
            torque: rng.v3(0.02),
            rotor_thrust: [0.0; 4],
        },
    }
}

/// `n` ticks, then the plant's state after the last step (seq `n`), as the runner ends.
pub fn run(n: u64, seed: u64) -> (Vec<Tick>, VehicleState) {
    let mut rng = Rng::new(seed);
    let ticks = (0..n).map(|k| tick(&mut rng, k)).collect();
    (ticks, state(&mut rng, n))
}

pub fn metadata(scenario_toml: String) -> RunMetadata {
    RunMetadata {
        vehicle: "uav1".into(),
        controller: "ii-bsmc".into(),
        seed: 7,
        mode: "lockstep".into(),
        scenario_toml,
        launch_toml: "[graph]\nnodes = [\"plant\", \"logger\"]\n".into(),
        reading: "eq25-27 corrected; synthetic".into(),
        extra: [("host".to_string(), "test".to_string())].into(),
    }
}

/// Writes the run in the graph's order; returns the writer unfinished.
pub fn write_ticks(w: &mut McapWriter, ticks: &[Tick]) {
    for k in ticks {
        w.write(STATE.name(), &k.state.header, &k.state).unwrap();
        w.write(WIND.name(), &k.wind.header, &k.wind).unwrap();
        w.write(REFERENCE.name(), &k.reference.header, &k.reference)
            .unwrap();
        w.write(ATTITUDE_SETPOINT.name(), &k.setpoint.header, &k.setpoint)
            .unwrap();
        w.write(CONTROLLER_STATUS.name(), &k.position.header, &k.position)
            .unwrap();
        w.write(ATTITUDE_STATUS.name(), &k.attitude.header, &k.attitude)
            .unwrap();
        w.write(ACTUATOR.name(), &k.actuator.header, &k.actuator)
            .unwrap();
        if k.state.header.seq % 100 == 0 {
            // As the runtime publishes them: no simulated time, no publication stamp.
            let h = Header {
                seq: k.state.header.seq / 100,
                source: source::LOGGER,
                flags: flags::VALID,
                ..Header::default()
            };
            let hb = Heartbeat {
                header: h,
                pid: 42,
                state: 1,
                ticks: k.state.header.seq,
            };
            w.write(HEARTBEAT.name(), &hb.header, &hb).unwrap();
        }
    }
}

pub fn write_run(
    path: &PathBuf,
    meta: &RunMetadata,
    opts: WriterOptions,
    ticks: &[Tick],
    last: &VehicleState,
) {
    let mut w = McapWriter::create_with(path, meta, opts).unwrap();
    write_ticks(&mut w, ticks);
    w.write(STATE.name(), &last.header, last).unwrap();
    w.finish().unwrap();
}

/// What the in-process runner computes for these samples (eval/src/sim.rs).
pub fn runner_result(
    ticks: &[Tick],
    last: &VehicleState,
    window_start_s: f64,
    reading: &str,
) -> (Summary, Trace) {
    let trace_every = ((1.0 / (100.0 * DT)).round() as u64).max(1);
    let mut metrics = Metrics::new(window_start_s);
    let mut trace = Trace {
        controller: "ii-bsmc".into(),
        rows: vec![],
    };
    for (seq, k) in ticks.iter().enumerate() {
        let seq = seq as u64;
        let t = seq as f64 * DT;
        metrics.add(
            t,
            k.state.p,
            k.reference.p,
            Some((k.actuator.thrust, k.actuator.torque)),
        );
        if seq.is_multiple_of(trace_every) {
            trace.rows.push(TraceRow {
                t,
                p: k.state.p,
                p_ref: k.reference.p,
                v: k.state.v,
                v_ref: k.reference.v,
                euler: euler_zyx(&quat(k.state.q)),
                euler_ref: euler_zyx(&quat(k.setpoint.q_d)),
                thrust: k.actuator.thrust,
                torque: k.actuator.torque,
                delta_t_hat: k.position.delta_t_hat,
                delta_r_hat: k.attitude.delta_r_hat,
                wind: k.wind.velocity,
            });
        }
    }
    let summary = metrics.summary(
        "ii-bsmc",
        7,
        ticks.len() as f64 * DT,
        0.0,
        last,
        reading.to_string(),
    );
    (summary, trace)
}

/// A path in the system temp dir, unique per process and name (each test removes its files).
pub fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "skyloop-logger-test-{}-{name}.mcap",
        std::process::id()
    ))
}
