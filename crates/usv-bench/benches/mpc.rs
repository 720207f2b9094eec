//! Criterion benchmarks of the MPC law beside the BLF law (never run by CI; figures in
//! BENCHMARKS.md, "MPC").
//!
//! `cargo bench -p usv-bench --bench mpc`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use usv_dyn::controller::mpc::{MpcController, MpcOptions};
use usv_dyn::nalgebra::Vector6;
use usv_dyn::reference::{AnyReference, PaperReference};
use usv_dyn::saturation::Saturation;
use usv_dyn::spec::{ControllerSpec, MpcSpec, ScenarioSpec};
use usv_dyn::vessel::{Vessel, VesselParams};

fn mpc_spec() -> ScenarioSpec {
    let mut spec = ScenarioSpec::paper();
    spec.controller = ControllerSpec::Mpc(MpcSpec::paper());
    spec
}

/// One control step of the law at horizon 20, 20 Hz (linearise along the shifted plan, build,
/// solve), from the state of the paper run at t = 10 s.
fn control_step(c: &mut Criterion) {
    let mut spec = mpc_spec();
    spec.duration = 10.0;
    let run = spec.run(false, None).unwrap();
    let x = Vector6::new(
        run.final_eta[0],
        run.final_eta[1],
        run.final_eta[2],
        run.final_nu[0],
        run.final_nu[1],
        run.final_nu[2],
    );
    let vessel = Vessel::new(VesselParams::cybership2_paper()).unwrap();
    let law = MpcController::new(
        vessel,
        AnyReference::Paper(PaperReference::paper()),
        &Saturation::paper(),
        MpcOptions::paper(),
    )
    .unwrap();
    let (plan, _) = law.plan_iterated(10.0, &x, None, None, 20).unwrap();
    let mut shifted = plan.u[1..].to_vec();
    shifted.push(plan.u[19]);
    let u_prev = Some(plan.u[0]);
    let mut g = c.benchmark_group("mpc_control_step_h20");
    g.throughput(Throughput::Elements(1));
    g.bench_function("linearise", |b| {
        b.iter(|| black_box(law.linearise(10.05, &x, Some(&shifted)).unwrap()))
    });
    g.bench_function("linearise_build_solve", |b| {
        b.iter(|| black_box(law.plan(10.05, &x, Some(&shifted), u_prev).unwrap()))
    });
    g.finish();
}

/// The 40-s paper run (40 000 RK4 steps, metrics only) under the BLF law and under MPC.
fn paper_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_run_40s_laws");
    g.sample_size(10);
    g.throughput(Throughput::Elements(40_000));
    let blf = ScenarioSpec::paper();
    g.bench_function("blf", |b| b.iter(|| black_box(blf.run(false, None).unwrap())));
    let mpc = mpc_spec();
    g.bench_function("mpc_h20_20hz", |b| b.iter(|| black_box(mpc.run(false, None).unwrap())));
    g.finish();
}

criterion_group!(benches, control_step, paper_run);
criterion_main!(benches);
