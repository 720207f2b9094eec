use usv_dyn::batch::{run_batch_with, LanePolicy};
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::trig::CpuPath;
fn main() {
    let p: String = std::env::args().nth(1).unwrap();
    let pol = match p.as_str() {
        "off" => LanePolicy::Off,
        "base" => LanePolicy::Path(CpuPath::Baseline),
        "avx2" => LanePolicy::Path(CpuPath::Avx2),
        _ => LanePolicy::Path(CpuPath::Avx512),
    };
    let specs: Vec<ScenarioSpec> = (0..64)
        .map(|k| {
            let mut s = ScenarioSpec::paper();
            s.duration = 20.0;
            s.initial.eta[0] += 0.001 * k as f64;
            s
        })
        .collect();
    for _ in 0..3 {
        run_batch_with(&specs, 1, false, None, None, pol).unwrap();
    }
}
