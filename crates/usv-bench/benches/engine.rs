//! Criterion benchmarks of the engine (never run by CI; see BENCHMARKS.md for the figures).
//!
//! `cargo bench -p usv-bench --bench engine`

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

/// The polynomial sin/cos and atan of `usv_dyn::trig` on 4096 angles, per CPU path this machine
/// has (scalar baseline, AVX2 4 lanes, AVX-512 8 lanes), and libm for comparison.
fn trig(c: &mut Criterion) {
    use usv_dyn::trig::{atan_slice_on, sin_cos_slice_on, CpuPath};
    let n = 4096;
    let x: Vec<f64> = (0..n).map(|i| -20.0 + 40.0 * (i as f64) / (n as f64)).collect();
    let mut s = vec![0.0; n];
    let mut co = vec![0.0; n];
    let mut g = c.benchmark_group("trig_4096");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("sin_cos/libm", |b| {
        b.iter(|| {
            for i in 0..n {
                (s[i], co[i]) = black_box(x[i]).sin_cos();
            }
            black_box(&s);
        })
    });
    g.bench_function("atan/libm", |b| {
        b.iter(|| {
            for i in 0..n {
                s[i] = black_box(x[i]).atan();
            }
            black_box(&s);
        })
    });
    for path in CpuPath::available() {
        g.bench_function(format!("sin_cos/{path:?}"), |b| {
            b.iter(|| sin_cos_slice_on(path, black_box(&x), &mut s, &mut co))
        });
        g.bench_function(format!("atan/{path:?}"), |b| {
            b.iter(|| atan_slice_on(path, black_box(&x), &mut s))
        });
    }
    g.finish();
}

criterion_group!(benches, one_step, paper_run, batch, trig);
criterion_main!(benches);
