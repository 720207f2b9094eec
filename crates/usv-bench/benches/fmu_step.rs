//! One communication step of the vessel FMU (10 internal RK4 steps), through the FMI 2.0 C
//! functions as a master calls them (`fmi2SetReal` of the inputs, `fmi2DoStep`, `fmi2GetReal`
//! of the outputs), against the same ten `Plant::step` calls in Rust. Figures in BENCHMARKS.md.
//!
//! `cargo bench -p usv-bench --bench fmu_step`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use usv_dyn::nalgebra::Vector3;
use usv_dyn::prelude::*;
use usv_fmu::fmi2::*;
use usv_fmu::model::{guid, Model};
use usv_fmu::vessel::{VesselFmu, DT as DT_VR, ETA, ETA0, TAU};

const DT: f64 = 1e-3;
const STEP: f64 = 10.0 * DT;
const TAU_IN: [f64; 6] = [120.0, 10.0, 5.0, 0.0, 0.0, 0.0];
/// Both paths start again from rest every 100 communication steps (1 s): the paper's vessel is
/// anti-damped in yaw and leaves the finite numbers by t = 2 s under this command.
const RESET_EVERY: u64 = 100;

fn plant() -> Plant<NoDisturbance> {
    let p = VesselParams::cybership2_paper();
    let model = PlantModel::new(Vessel::new(p).unwrap(), Saturation::paper(), NoDisturbance);
    Plant::new(model, Vector3::zeros(), Vector3::zeros(), 0.0).unwrap()
}

fn fmu() -> *mut std::ffi::c_void {
    let g = std::ffi::CString::new(guid::<VesselFmu>()).unwrap();
    let (null, name) = (std::ptr::null(), c"bench".as_ptr());
    let no_callbacks = std::ptr::null();
    let c = unsafe { fmi2Instantiate(name, CO_SIMULATION, g.as_ptr(), null, no_callbacks, 0, 0) };
    assert!(!c.is_null());
    initialize(c);
    c
}

/// `dt` and the initial state (at rest at the origin, as [`plant`]), then initialization.
fn initialize(c: *mut std::ffi::c_void) {
    let vr: Vec<u32> = std::iter::once(DT_VR as u32)
        .chain(ETA0 as u32..ETA0 as u32 + 6)
        .collect();
    let v = [DT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    unsafe {
        assert_eq!(fmi2SetReal(c, vr.as_ptr(), vr.len(), v.as_ptr()), 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
    }
}

fn communication_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("vessel_communication_step_10_rk4");
    let mut p = plant();
    let tau = Vector3::new(TAU_IN[0], TAU_IN[1], TAU_IN[2]);
    g.bench_function("plant_step_x10_rust", |b| {
        b.iter(|| {
            if p.steps() >= 10 * RESET_EVERY {
                p.reset(Vector3::zeros(), Vector3::zeros(), 0.0).unwrap();
            }
            for _ in 0..10 {
                p.step(black_box(&tau), DT).unwrap();
            }
            black_box(p.state());
        })
    });
    let inst = fmu();
    let in_vr: Vec<u32> = (TAU as u32..TAU as u32 + 6).collect();
    let out_vr: Vec<u32> = (ETA as u32..ETA as u32 + 9).collect();
    let mut out = [0.0; 9];
    let mut t = 0.0;
    let mut n = 0u64;
    g.bench_function("fmi2_set_dostep_get", |b| {
        b.iter(|| unsafe {
            if n >= RESET_EVERY {
                assert_eq!(fmi2Reset(inst), 0);
                initialize(inst);
                (t, n) = (0.0, 0);
            }
            fmi2SetReal(inst, in_vr.as_ptr(), 6, black_box(TAU_IN.as_ptr()));
            assert_eq!(fmi2DoStep(inst, t, STEP, 1), 0);
            fmi2GetReal(inst, out_vr.as_ptr(), 9, out.as_mut_ptr());
            black_box(&out);
            n += 1;
            t = n as f64 * STEP;
        })
    });
    g.bench_function("fmi2_set_get_only", |b| {
        b.iter(|| unsafe {
            fmi2SetReal(inst, in_vr.as_ptr(), 6, black_box(TAU_IN.as_ptr()));
            fmi2GetReal(inst, out_vr.as_ptr(), 9, out.as_mut_ptr());
            black_box(&out);
        })
    });
    g.finish();
    unsafe { fmi2FreeInstance(inst) };
    let _ = VesselFmu::INFO;
}

criterion_group!(benches, communication_step);
criterion_main!(benches);
