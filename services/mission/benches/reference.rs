//! Cost of one reference evaluation per trajectory (the mission node computes one per tick).

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop_mission::Mission;
use skyloop_types::{MissionParams, Trajectory};
use std::hint::black_box;

fn reference(c: &mut Criterion) {
    let mut group = c.benchmark_group("mission_reference");
    for (name, trajectory) in [
        ("hover", Trajectory::Hover),
        ("square", Trajectory::Square),
        ("circle", Trajectory::Circle),
        ("figure_eight", Trajectory::FigureEight),
    ] {
        let mission = Mission::new(&MissionParams {
            trajectory,
            ..MissionParams::default()
        });
        let mut t = 0.0;
        group.bench_function(name, |b| {
            b.iter(|| {
                // Walk through the run at the 1 kHz tick so every branch is visited.
                t = if t > 200.0 { 0.0 } else { t + 1e-3 };
                black_box(mission.reference(black_box(t)))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, reference);
criterion_main!(benches);
