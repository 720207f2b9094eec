//! ns per trajectory-step of a batch of paper runs on one thread, for each lane policy:
//! `cargo run --release --example lanes_speed -- [RUNS]` (default 64 runs of 20 s, best of 3).
//! The runs differ in their initial x (1 mm apart), so no two lanes compute the same trajectory.

use std::time::Instant;

use usv_dyn::batch::{run_batch_with, LanePolicy};
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::trig::CpuPath;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(64, |a| a.parse().expect("RUNS: a number"));
    let specs: Vec<ScenarioSpec> = (0..n)
        .map(|k| {
            let mut s = ScenarioSpec::paper();
            s.duration = 20.0;
            s.initial.eta[0] += 1e-3 * k as f64;
            s
        })
        .collect();
    let steps = n as f64 * 20_000.0;
    let mut policies = vec![("off (scalar driver)", LanePolicy::Off), ("auto", LanePolicy::Auto)];
    for p in CpuPath::available() {
        policies.push((
            match p {
                CpuPath::Baseline => "baseline (no lanes)",
                CpuPath::Avx2 => "avx2 (4 lanes)",
                CpuPath::Avx512 => "avx512 (8 lanes)",
            },
            LanePolicy::Path(p),
        ));
    }
    for (name, policy) in policies {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            let r = run_batch_with(&specs, 1, false, None, None, policy).expect("a valid batch");
            assert!(r.iter().all(|x| x.is_ok()));
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!("{name:<20} {:6.1} ns per trajectory-step", best / steps * 1e9);
    }
}
