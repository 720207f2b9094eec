use std::time::Instant;
use usv_dyn::batch::{run_batch_with, LanePolicy};
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::trig::CpuPath;
fn main() {
    let n: usize = std::env::args().nth(1).map_or(64, |a| a.parse().unwrap());
    let mut specs = Vec::new();
    for k in 0..n {
        let mut s = ScenarioSpec::paper();
        s.duration = 20.0;
        s.initial.eta[0] += 0.001 * k as f64;
        specs.push(s);
    }
    let steps = (n as f64) * 20000.0;
    for (name, pol) in [
        ("off", LanePolicy::Off),
        ("base2", LanePolicy::Path(CpuPath::Baseline)),
        ("avx2", LanePolicy::Path(CpuPath::Avx2)),
        ("avx512", LanePolicy::Path(CpuPath::Avx512)),
    ] {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            let r = run_batch_with(&specs, 1, false, None, None, pol).unwrap();
            assert!(r.iter().all(|x| x.is_ok()));
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!("{name:8} {:.1} ns/step", best / steps * 1e9);
    }
}
