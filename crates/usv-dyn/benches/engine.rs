//! Criterion benchmarks of the engine (never run by CI; see BENCHMARKS.md for the figures).
//!
//! `cargo bench -p usv-dyn --bench engine`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use usv_dyn::batch::run_batch;
use usv_dyn::prelude::*;
use usv_dyn::spec::ScenarioSpec;

fn paper_system() -> ClosedLoop<BlfController, PaperReference, NoDisturbance> {
    let vessel = Vessel::new(VesselParams::cybership2_paper()).unwrap();
    let options = BlfOptions {
        barrier: BarrierMode::Guarded { margin: 0.01 },
        ..Default::default()
    };
    let controller = BlfController::new(vessel, BlfGains::paper(), options).unwrap();
    ClosedLoop::new(
        vessel,
        Saturation::paper(),
        controller,
        PaperReference::paper(),
        NoDisturbance,
    )
}

/// One closed-loop RK4 step (four evaluations of the control law and the plant), from a state
/// of the paper run at t = 10 s.
fn one_step(c: &mut Criterion) {
    let mut sim = Simulation::new(paper_system(), InitialState::paper(), SimConfig::new(1e-3, 10.0)).unwrap();
    let out = sim.run(&mut NoRecording, None).unwrap();
    let x0 = out.final_state;
    let mut system = paper_system();
    let mut rk4 = Rk4::new();
    let mut g = c.benchmark_group("rk4_step");
    g.throughput(Throughput::Elements(1));
    g.bench_function("paper_closed_loop", |b| {
        let mut x = x0;
        let mut t = 10.0;
        b.iter(|| {
            rk4.step(&mut system, t, 1e-3, &mut x).unwrap();
            t += 1e-3;
            if t > 10.5 {
                x = x0;
                t = 10.0;
            }
            black_box(&x);
        })
    });
    g.finish();
}

/// The whole 40-s paper run (40 000 steps), with and without recording.
fn paper_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_run_40s");
    g.throughput(Throughput::Elements(40_000));
    g.sample_size(30);
    let cfg = SimConfig::new(1e-3, 40.0).record_every(10);
    g.bench_function("metrics_only", |b| {
        b.iter_batched(
            || Simulation::new(paper_system(), InitialState::paper(), cfg).unwrap(),
            |mut sim| black_box(sim.run(&mut NoRecording, None).unwrap()),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("recorded_every_10", |b| {
        b.iter_batched(
            || Simulation::new(paper_system(), InitialState::paper(), cfg).unwrap(),
            |mut sim| black_box(sim.run_recorded().unwrap()),
            BatchSize::SmallInput,
        )
    });
    g.bench_function("spec_metrics_only", |b| {
        let spec = ScenarioSpec::paper();
        b.iter(|| black_box(spec.run(false, None).unwrap()))
    });
    g.finish();
}

/// 200 paper runs (metrics only) on 1 and on 2 threads.
fn batch(c: &mut Criterion) {
    let specs = vec![ScenarioSpec::paper(); 200];
    let mut g = c.benchmark_group("batch_200_paper_runs");
    g.throughput(Throughput::Elements(200 * 40_000));
    g.sample_size(10);
    for threads in [1, 2] {
        g.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| black_box(run_batch(&specs, threads, false, None, None).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, one_step, paper_run, batch);
criterion_main!(benches);
