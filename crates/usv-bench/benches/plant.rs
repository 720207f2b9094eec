//! Criterion benchmarks of the steppable plant (never run by CI; figures in BENCHMARKS.md).
//!
//! `cargo bench -p usv-bench --bench plant`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use usv_dyn::disturbance::AnyDisturbance;
use usv_dyn::nalgebra::Vector3;
use usv_dyn::prelude::*;

fn plant() -> Plant<AnyDisturbance> {
    let vessel = Vessel::new(VesselParams::cybership2_skjetne2004()).unwrap();
    let model = PlantModel::new(vessel, Saturation::paper(), AnyDisturbance::None(NoDisturbance));
    Plant::new(model, Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), 0.0).unwrap()
}

fn plant_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_step");
    g.throughput(Throughput::Elements(1));
    let mut p = plant();
    let tau = Vector3::new(10.0, 1.0, 0.5);
    g.bench_function("one_vessel", |b| {
        b.iter(|| {
            if p.steps() >= 100_000 {
                p.reset(Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), 0.0).unwrap();
            }
            p.step(black_box(&tau), 1e-3).unwrap();
        })
    });
    g.finish();
}

fn batch_step(c: &mut Criterion) {
    for n in [1024, 4096, 16384] {
        batch_n(c, n);
    }
}

fn batch_n(c: &mut Criterion, n: usize) {
    let taus: Vec<Vector3<f64>> = (0..n)
        .map(|i| Vector3::new(10.0 + (i % 7) as f64, 1.0, 0.1 * (i % 5) as f64))
        .collect();
    let mut g = c.benchmark_group(format!("plant_batch_{n}"));
    g.throughput(Throughput::Elements(n as u64));
    let mut batch = PlantBatch::new(vec![plant(); n]).unwrap();
    g.bench_function("sequential", |b| b.iter(|| batch.step(black_box(&taus), 1e-3).unwrap()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let mut batch = PlantBatch::new(vec![plant(); n]).unwrap();
    g.bench_function("threads_2", |b| {
        b.iter(|| batch.par_step(black_box(&taus), 1e-3, &pool, 64).unwrap())
    });
    g.finish();
}

criterion_group!(benches, plant_step, batch_step);
criterion_main!(benches);
