//! Criterion benchmarks of `usv-dyn`, in `benches/` (`cargo bench -p usv-bench --bench engine`,
//! `--bench plant`, `--bench actuators`; figures in BENCHMARKS.md). A crate of their own so that
//! criterion and its dependencies are not built by `cargo test`, which builds every
//! dev-dependency of the crate it tests. This library holds the scenarios the benchmarks and the
//! instruction-count example share.

use usv_dyn::actuator::AllocatorKind;
use usv_dyn::controller::AntiWindup;
use usv_dyn::spec::{ActuatorsSpec, ControllerSpec, PidSpec, ReferenceSpec, ScenarioSpec};
use usv_dyn::vessel::VesselParams;

/// 40 s at dt = 1e-3: PID (`PidController.tuned(0.5)` of the Python package) on a 2-m circle at
/// 0.2 m/s, the Skjetne (2004) CyberShip II; the law's force applied directly (`None`), or made
/// by CyberShip II's actuators allocated at 20 Hz by `kind`.
pub fn cs2_circle(actuators: Option<AllocatorKind>) -> ScenarioSpec {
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
