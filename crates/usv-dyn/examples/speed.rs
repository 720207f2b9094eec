//! Time the paper scenario as the Python layer runs it (`ScenarioSpec::run`, metrics only) and
//! print ns per RK4 step (best of the repeats) and the final state, to check that an
//! optimisation leaves the answer alone. Also the target of the callgrind profile in
//! BENCHMARKS.md.
//!
//! `cargo run --release --example speed -- [duration_s] [repeats] [blf|qlf|pid]`
//! (`qlf`: the same gains without barrier terms; `pid`: the Python package's default PID gains).
use std::time::Instant;

use usv_dyn::controller::AntiWindup;
use usv_dyn::spec::{ControllerSpec, PidSpec, ScenarioSpec};

fn main() -> usv_dyn::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let duration: f64 = args.get(1).map_or(400.0, |s| s.parse().expect("duration_s"));
    let repeats: usize = args.get(2).map_or(5, |s| s.parse().expect("repeats"));
    let mut spec = ScenarioSpec::paper();
    spec.duration = duration;
    let law = args.get(3).map_or("blf", String::as_str);
    if let ControllerSpec::Blf(b) = spec.controller {
        spec.controller = match law {
            "blf" => ControllerSpec::Blf(b),
            "qlf" => ControllerSpec::Qlf(b),
            "pid" => ControllerSpec::Pid(PidSpec {
                kp: [645.0, 845.0, 69.0],
                ki: [322.5, 422.5, 34.5],
                kd: [258.0, 338.0, 27.6],
                feedforward: true,
                anti_windup: AntiWindup::Clamping,
                b1: b.b1,
                b2: b.b2,
                model: None,
            }),
            other => panic!("unknown law {other:?} (blf, qlf, pid)"),
        };
    }
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeats {
        let t0 = Instant::now();
        let run = spec.run(false, None)?;
        best = best.min(t0.elapsed().as_secs_f64() / run.steps as f64);
        last = Some(run);
    }
    let run = last.expect("at least one repeat");
    println!("{:.1} ns/step (best of {repeats}, {} steps)", best * 1e9, run.steps);
    println!(
        "final eta {:?} nu {:?} xc {:?}",
        run.final_eta.as_slice(),
        run.final_nu.as_slice(),
        run.final_xc
    );
    println!(
        "max|z1| {:?} rms z2 {:?}",
        run.metrics.max_abs_z1.as_slice(),
        run.metrics.rms_z2_second_half.as_slice()
    );
    Ok(())
}
