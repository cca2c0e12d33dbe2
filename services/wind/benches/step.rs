//! Cost of one wind tick. The wind is on the lockstep graph's side path, so it only has to be
//! well under a 1 kHz tick; this keeps an eye on it.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop_types::WindParams;
use skyloop_wind::Dryden;

fn step(c: &mut Criterion) {
    let params = WindParams {
        on_at_s: 0.0,
        ..WindParams::default()
    };
    let mut wind = Dryden::new(&params, 0.001, 2.0, 1);
    c.bench_function("Dryden::step", |b| b.iter(|| black_box(wind.step())));

    // Before switch-on the tick is a compare and a return.
    let mut off = Dryden::new(
        &WindParams {
            on_at_s: f64::MAX,
            ..WindParams::default()
        },
        0.001,
        2.0,
        1,
    );
    c.bench_function("Dryden::step (before on_at_s)", |b| {
        b.iter(|| black_box(off.step()))
    });

    c.bench_function("Dryden::new", |b| {
        b.iter(|| black_box(Dryden::new(black_box(&params), 0.001, 2.0, 1)))
    });
}

criterion_group!(benches, step);
criterion_main!(benches);
