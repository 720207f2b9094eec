//! The paper scenario under the MPC law (`MpcSpec::paper()`, horizon 20 at 20 Hz): wall time of
//! the whole run (best of the repeats), the tracking metrics, the constraint events and the
//! solve statistics (mean and p99 per control step, wall and thread CPU time). The speed figures
//! of BENCHMARKS.md, "MPC".
//!
//! `cargo run --release --example mpc -- [duration_s] [repeats] [horizon] [sample_time_s] [paper|skjetne2004] [refine|norefine] [update|fresh] [equilibrate|noequilibrate] [tol] [paper|waypoints]`
//! (`waypoints`: the lawnmower survey, `WaypointsSpec::lawnmower()`, as the reference).
use std::time::Instant;

use usv_dyn::controller::mpc::Reuse;
use usv_dyn::spec::{ControllerSpec, MpcSpec, ReferenceSpec, ScenarioSpec, WaypointsSpec};
use usv_dyn::vessel::VesselParams;

fn main() -> usv_dyn::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).map(String::as_str);
    let mut spec = ScenarioSpec::paper();
    spec.duration = arg(1).map_or(40.0, |s| s.parse().expect("duration_s"));
    let repeats: usize = arg(2).map_or(3, |s| s.parse().expect("repeats"));
    let mut m = MpcSpec::paper();
    m.horizon = arg(3).map_or(m.horizon, |s| s.parse().expect("horizon"));
    m.sample_time = arg(4).map_or(m.sample_time, |s| s.parse().expect("sample_time_s"));
    if arg(5) == Some("skjetne2004") {
        spec.vessel.params = VesselParams::cybership2_skjetne2004();
    }
    m.refine = arg(6) != Some("norefine");
    if arg(7) == Some("fresh") {
        m.reuse = Reuse::Fresh;
    }
    m.equilibrate = arg(8) == Some("equilibrate");
    m.tol = arg(9).map_or(m.tol, |s| s.parse().expect("tol"));
    if arg(10) == Some("waypoints") {
        spec.reference = ReferenceSpec::Waypoints(WaypointsSpec::lawnmower());
    }
    spec.controller = ControllerSpec::Mpc(m);
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        let run = spec.run(false, None)?;
        best = best.min(t0.elapsed().as_secs_f64());
        last = Some(run);
    }
    let run = last.expect("at least one repeat");
    let r = run.mpc.as_ref().expect("an MPC run has a report");
    println!(
        "MPC N = {}, Ts = {} s, refine {}, reuse {:?}, equilibrate {}, {} s simulated: run {best:.3} s (best of {repeats})",
        m.horizon, m.sample_time, m.refine, m.reuse, m.equilibrate, spec.duration
    );
    println!(
        "control steps {}: mean {:.1} us, p99 {:.1} us, max {:.1} us; {:.1} iterations/solve",
        r.samples,
        1e6 * r.mean_seconds(),
        1e6 * r.quantile_seconds(0.99),
        1e6 * r.quantile_seconds(1.0),
        r.iterations as f64 / r.samples.max(1) as f64
    );
    println!(
        "thread CPU time per control step: mean {:.1} us, p99 {:.1} us, max {:.1} us",
        1e6 * r.mean_cpu_seconds(),
        1e6 * r.quantile_cpu_seconds(0.99),
        1e6 * r.quantile_cpu_seconds(1.0),
    );
    println!(
        "failures {} (first {:?}), almost solved {}, infeasible samples {} (first {:?}), max slack {:.3e} on {:?}, terminal fallbacks {}",
        r.failures, r.first_failure, r.almost_solved, r.infeasible, r.first_infeasible, r.max_slack, r.max_slack_signal, r.terminal_fallbacks
    );
    let mt = &run.metrics;
    println!("max|z1| = {:?}", mt.max_abs_z1.as_slice());
    println!("rms z1 (second half) = {:?}", mt.rms_z1_second_half.as_slice());
    println!(
        "saturation fraction = {:?}, thrust integral {:.1} N s",
        mt.saturation_fraction.as_slice(),
        mt.thrust_integral
    );
    if let Some(ev) = &run.events {
        for e in ev.iter().take(3) {
            println!(
                "{}: bound {}, max {:.4}, time outside {:.3} s, first {:?}",
                e.signal, e.bound, e.max_abs, e.time_outside, e.first_t
            );
        }
    }
    Ok(())
}
