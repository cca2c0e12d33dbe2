//! Cost of one tick of every node core behind its samples: what a process shell calls between
//! reading and writing shared memory (the core's step plus the sample conversions). The laws
//! alone are in `skyloop-control`'s bench, the plant and the wind in their crates'.
//!
//! `cargo bench -p skyloop-eval --bench nodes`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop_control::laws;
use skyloop_control::node::{AttitudeInput, PositionInput, controller_nodes};
use skyloop_mission::node::MissionNode;
use skyloop_plant::node::PlantNode;
use skyloop_runtime::node::{Clock, Node};
use skyloop_types::{ActuatorCommand, Config};
use skyloop_wind::node::WindNode;

fn nodes(c: &mut Criterion) {
    let cfg = Config::default();
    let dt = cfg.scenario.dt_s;
    let mut g = c.benchmark_group("node_tick");
    // The plant hovering level at hover thrust, so that it stays in the air however long
    // criterion runs it (the scenario's tilted start would tip it over and onto the ground,
    // where the contact solver costs three times more; the plant crate's bench has both).
    let mut airborne = cfg.clone();
    airborne.scenario.initial_euler_deg = [0.0; 3];
    let mut plant = PlantNode::new(&airborne).expect("the default plant");
    let mut wind = WindNode::new(&cfg);
    let mut mission = MissionNode::new(&cfg);
    // One second of hover first.
    let hover = ActuatorCommand {
        thrust: cfg.vehicle.mass_kg * cfg.vehicle.gravity_mps2,
        ..Default::default()
    };
    let calm = wind.step(&Clock::tick(0, dt), &());
    for _ in 0..1000 {
        plant.apply(&hover, &calm);
    }
    let state = plant.state();
    g.bench_function("plant", |b| {
        b.iter(|| plant.apply(black_box(&hover), black_box(&calm)))
    });
    let mut tick = 0;
    g.bench_function("wind", |b| {
        b.iter(|| {
            tick += 1;
            wind.step(&Clock::tick(tick, dt), &())
        })
    });
    let mut seq = 0;
    let none = Vec::new();
    g.bench_function("mission", |b| {
        b.iter(|| {
            seq = (seq + 1) % cfg.scenario.steps();
            mission.step(&Clock::tick(black_box(seq), dt), &none)
        })
    });
    let clock = Clock::tick(state.header.seq, dt);
    let reference = Some(mission.step(&clock, &none));
    for law in laws::ALL {
        let (mut position, mut attitude) = controller_nodes(&cfg, law);
        let input = PositionInput {
            state,
            measured: None,
            reference,
        };
        g.bench_function(format!("position/{law}"), |b| {
            b.iter(|| position.step(&clock, black_box(&input)))
        });
        let setpoint = Some(position.step(&clock, &input).0);
        let input = AttitudeInput {
            state,
            measured: None,
            setpoint,
        };
        g.bench_function(format!("attitude/{law}"), |b| {
            b.iter(|| attitude.step(&clock, black_box(&input)))
        });
    }
    g.finish();
}

criterion_group!(benches, nodes);
criterion_main!(benches);
