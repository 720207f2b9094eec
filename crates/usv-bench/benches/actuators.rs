//! Actuators and allocation against the direct force, side by side (BENCHMARKS.md, "Actuators").
//!
//! `cargo bench -p usv-bench --bench actuators`
//!
//! The same 40-s run (dt = 1e-3, 40 000 steps, metrics only): PID on a 2-m circle at 0.2 m/s,
//! the Skjetne (2004) CyberShip II, with the law's force applied directly (the paper's path) or
//! made by CyberShip II's propellers, rudders and bow thruster, allocated at 20 Hz by the
//! pseudo-inverse or by the QP.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use usv_bench::cs2_circle;
use usv_dyn::actuator::AllocatorKind;

fn runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("cs2_circle_40s");
    g.throughput(Throughput::Elements(40_000));
    g.sample_size(20);
    for (name, a) in [
        ("direct", None),
        ("pseudo_inverse_20hz", Some(AllocatorKind::PseudoInverse)),
        ("qp_20hz", Some(AllocatorKind::Qp)),
    ] {
        let spec = cs2_circle(a);
        spec.validate().unwrap();
        g.bench_function(name, |b| b.iter(|| black_box(spec.run(false, None).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, runs);
criterion_main!(benches);
