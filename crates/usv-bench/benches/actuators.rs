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
use usv_dyn::actuator::AllocatorKind;
use usv_dyn::controller::AntiWindup;
use usv_dyn::spec::{ActuatorsSpec, ControllerSpec, PidSpec, ReferenceSpec, ScenarioSpec};
use usv_dyn::vessel::VesselParams;

fn circle(actuators: Option<AllocatorKind>) -> ScenarioSpec {
    let mut s = ScenarioSpec::paper();
    s.vessel.params = VesselParams::cybership2_skjetne2004();
    s.initial.eta = [2.0, 0.0, std::f64::consts::FRAC_PI_2];
    s.initial.nu = [0.0; 3];
    s.reference = ReferenceSpec::Circle {
        center: [0.0, 0.0],
        radius: 2.0,
        omega: 0.1,
        phase: 0.0,
    };
    // PidController.tuned(0.5) of the Python package.
    let (m, w) = ([25.8, 33.8, 2.76], 0.5);
    s.controller = ControllerSpec::Pid(PidSpec {
        kp: m.map(|m| m * w * w),
        ki: m.map(|m| m * w * w * w / 10.0),
        kd: m.map(|m| 2.0 * m * w),
        feedforward: true,
        anti_windup: AntiWindup::Clamping,
        b1: [4.6, 0.57, 0.14],
        b2: [5.8, 5.0, 8.0],
        model: None,
    });
    s.actuators = actuators.map(|kind| ActuatorsSpec {
        allocator: kind,
        ..ActuatorsSpec::cs2()
    });
    s
}

fn runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("cs2_circle_40s");
    g.throughput(Throughput::Elements(40_000));
    g.sample_size(20);
    for (name, a) in [
        ("direct", None),
        ("pseudo_inverse_20hz", Some(AllocatorKind::PseudoInverse)),
        ("qp_20hz", Some(AllocatorKind::Qp)),
    ] {
        let spec = circle(a);
        spec.validate().unwrap();
        g.bench_function(name, |b| b.iter(|| black_box(spec.run(false, None).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, runs);
criterion_main!(benches);
