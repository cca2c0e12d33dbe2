//! Cost of one tick of every node core behind its samples: what a process shell calls between
//! reading and writing shared memory (the core's step plus the sample conversions). The laws
//! alone are in `skyloop-control`'s bench, the plant and the wind in their crates'.
//!
//! `cargo bench -p skyloop --bench nodes`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop::nodes::{MissionNode, PlantNode, WindNode, controller_nodes};
use skyloop_types::{ActuatorCommand, Config, ControllerKind, ControllerStatus};

fn nodes(c: &mut Criterion) {
    let cfg = Config::default();
    let mut g = c.benchmark_group("node_tick");
    // The plant hovering level at hover thrust, so that it stays in the air however long
    // criterion runs it (the scenario's tilted start would tip it over and onto the ground,
    // where the contact solver costs three times more; the plant crate's bench has both).
    let mut airborne = cfg.clone();
    airborne.scenario.initial_euler_deg = [0.0; 3];
    let mut plant = PlantNode::new(&airborne).expect("the default plant");
    let mut wind = WindNode::new(&cfg);
    let mission = MissionNode::new(&cfg);
    // One second of hover first.
    let hover = ActuatorCommand {
        thrust: cfg.vehicle.mass_kg * cfg.vehicle.gravity_mps2,
        ..Default::default()
    };
    let calm = wind.step();
    for _ in 0..1000 {
        plant.step(&hover, &calm);
    }
    let state = plant.state();
    g.bench_function("plant", |b| {
        b.iter(|| plant.step(black_box(&hover), black_box(&calm)))
    });
    g.bench_function("wind", |b| b.iter(|| wind.step()));
    let mut seq = 0;
    g.bench_function("mission", |b| {
        b.iter(|| {
            seq = (seq + 1) % cfg.scenario.steps();
            mission.reference(black_box(seq))
        })
    });
    let reference = mission.reference(state.header.seq);
    for kind in ControllerKind::ALL {
        let (mut position, mut attitude) = controller_nodes(&cfg, kind);
        g.bench_function(format!("position/{kind}"), |b| {
            b.iter(|| position.step(black_box(&state), black_box(&reference)))
        });
        let (setpoint, _) = position.step(&state, &reference);
        let mut status = ControllerStatus::default();
        g.bench_function(format!("attitude/{kind}"), |b| {
            b.iter(|| attitude.step(black_box(&state), black_box(&setpoint), &mut status))
        });
    }
    g.finish();
}

criterion_group!(benches, nodes);
criterion_main!(benches);
