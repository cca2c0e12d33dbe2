//! Step cost of every controller's position and attitude law.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use skyloop_control::{Model, Reference, State, laws};
use skyloop_types::{Controllers, Vehicle};

fn step(c: &mut Criterion) {
    let gains = Controllers::default();
    let vehicle = Vehicle::default();
    let model = Model {
        mass: 0.65,
        inertia: Vector3::new(0.0075, 0.0075, 0.013),
        gravity: 9.81,
    };
    let state = State {
        p: Vector3::new(1.1, -0.9, 2.05),
        v: Vector3::new(0.1, 0.0, -0.05),
        q: UnitQuaternion::from_euler_angles(0.03, -0.02, 0.1),
        omega: Vector3::new(0.1, -0.2, 0.05),
        acceleration: None,
    };
    let reference = Reference {
        p: Vector3::new(1.0, -1.0, 2.0),
        v: Vector3::zeros(),
        a: Vector3::zeros(),
        yaw: 0.0,
    };
    let mut group = c.benchmark_group("controller_step");
    for law in laws::ALL {
        let mut ctl = law.build(&gains, &vehicle);
        group.bench_function(format!("{law}/position"), |b| {
            b.iter(|| ctl.position.step(&state, &reference, &model, 1e-3))
        });
        let q_d = UnitQuaternion::from_euler_angles(0.05, 0.0, 0.0);
        group.bench_function(format!("{law}/attitude"), |b| {
            b.iter(|| {
                ctl.attitude
                    .step(&state, &q_d, &Vector3::zeros(), 6.4, &model, 1e-3)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
