//! The in-process real-time factor of the paper's 110 s mission, per controller.
//! RTF = 110 s / the measured time per run (criterion prints the time; the RTF is printed too).

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop_control::laws;
use skyloop_eval::sim;
use skyloop_types::Config;

fn mission(c: &mut Criterion) {
    let cfg = Config::default();
    let mut group = c.benchmark_group("mission_110s");
    group.sample_size(10);
    for law in laws::ALL {
        group.bench_function(law.name, |b| {
            b.iter(|| sim::run(&cfg, law, |_| {}).expect("runs"))
        });
        let r = sim::run(&cfg, law, |_| {}).expect("runs");
        println!(
            "{law}: real-time factor {:.0}x ({:.3} s wall for {} s)",
            r.summary.sim_s / r.summary.wall_s,
            r.summary.wall_s,
            r.summary.sim_s
        );
    }
    group.finish();
}

criterion_group!(benches, mission);
criterion_main!(benches);
