//! Criterion benchmarks of one flight step: `cargo bench -p echelon`.
//! The swarm is `generate::bench_swarm` (a grid in shape at z* in a lattice of columns), so the
//! step measured is a flight step with obstacles; `echelon bench` covers more sizes.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use echelon::Mission;
use echelon::generate::bench_swarm;
use echelon::mission::Phase;
use echelon::scenario::DEFAULT_SUBSWARM;

fn in_flight(n: usize) -> Mission {
    let mut m = Mission::new(bench_swarm(n, DEFAULT_SUBSWARM).unwrap())
        .unwrap()
        .without_frames();
    while m.phase() == Phase::Gathering {
        assert!(m.step(), "the benchmark swarm ended in gathering");
    }
    m
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("flight step");
    for n in [6, 100, 10_000] {
        group.throughput(Throughput::Elements(n as u64));
        // One mission stepped on and on: its target is a million units away, far beyond what
        // the samples fly.
        let mut mission = in_flight(n);
        group.bench_function(format!("{n} UAVs"), |b| {
            b.iter(|| assert!(mission.step(), "the benchmark mission ended"))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = step
}
criterion_main!(benches);
