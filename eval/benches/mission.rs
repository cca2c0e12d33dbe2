//! The in-process real-time factor of the paper's 110 s mission, per controller.
//! RTF = 110 s / the measured time per run (criterion prints the time; the RTF is printed too).

use criterion::{Criterion, criterion_group, criterion_main};
use skyloop_eval::sim;
use skyloop_types::{Config, ControllerKind};

fn mission(c: &mut Criterion) {
    let cfg = Config::default();
    let mut group = c.benchmark_group("mission_110s");
    group.sample_size(10);
    for kind in ControllerKind::ALL {
        group.bench_function(kind.name(), |b| {
            b.iter(|| sim::run(&cfg, kind, |_| {}).expect("runs"))
        });
        let r = sim::run(&cfg, kind, |_| {}).expect("runs");
        println!(
            "{kind}: real-time factor {:.0}x ({:.3} s wall for {} s)",
            r.summary.sim_s / r.summary.wall_s,
            r.summary.wall_s,
            r.summary.sim_s
        );
    }
    group.finish();
}

criterion_group!(benches, mission);
criterion_main!(benches);
