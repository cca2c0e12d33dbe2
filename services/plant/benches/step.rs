use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use skyloop_plant::{Command, Plant, PlantState};
use skyloop_types::Vehicle;

fn bench(c: &mut Criterion) {
    let veh = Vehicle::default();
    let mut plant = Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, 2.0)), 1e-3).unwrap();
    let cmd = Command { thrust: veh.mass_kg * veh.gravity_mps2, torque: Vector3::new(1e-4, -1e-4, 1e-5) };
    let wind = Vector3::new(2.0, 0.0, 0.0);
    c.bench_function("plant_step_hover", |b| b.iter(|| plant.step(&cmd, &wind)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
