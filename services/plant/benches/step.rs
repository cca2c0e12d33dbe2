//! Cost of one `Plant::step` at 1 kHz: in flight (the common case), in flight with the rotor
//! profile, and resting on the ground (the contact solver runs); and of one step of a fleet of
//! 8 in flight (`Plant::step_fleet`, as the suite flies the laws of a case), to set beside 8
//! single steps.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use skyloop_plant::{Command, Plant, PlantState};
use skyloop_types::Vehicle;

fn bench(c: &mut Criterion) {
    let mut with_rotors = Vehicle::default();
    with_rotors.rotors.enabled = true;
    let cases = [
        ("flight_hover", Vehicle::default(), 2.0, true),
        ("flight_hover_rotors", with_rotors, 2.0, true),
        ("ground_rest", Vehicle::default(), 0.05, false),
    ];
    for (name, veh, z, thrust_on) in cases {
        let mut plant =
            Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, z)), 1e-3).unwrap();
        let thrust = if thrust_on {
            veh.mass_kg * veh.gravity_mps2
        } else {
            0.0
        };
        let cmd = Command {
            thrust,
            torque: Vector3::zeros(),
        };
        let wind = Vector3::zeros();
        // Settle first (the grounded case reaches its resting contact).
        for _ in 0..1000 {
            plant.step(&cmd, &wind);
        }
        c.bench_function(name, |b| b.iter(|| plant.step(&cmd, &wind)));
    }
    let veh = Vehicle::default();
    let hover = Command {
        thrust: veh.mass_kg * veh.gravity_mps2,
        torque: Vector3::zeros(),
    };
    let at = PlantState::at_rest(Vector3::new(0.0, 0.0, 2.0));
    let mut fleet = Plant::fleet(&veh, &at, 1e-3, 8).unwrap();
    let wind = Vector3::zeros();
    c.bench_function("flight_hover_fleet_of_8", |b| {
        b.iter(|| fleet.step_fleet([hover; 8], &wind))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
