//! One 40-s run of [`usv_bench::cs2_circle`] (metrics only), for instruction counts that hold on
//! a loaded machine (BENCHMARKS.md, "Actuators"):
//!
//! `valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/actuators_count qp`
//!
//! Argument: `direct`, `pseudo_inverse` or `qp`.

use usv_bench::cs2_circle;
use usv_dyn::actuator::AllocatorKind;

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "direct".into());
    let kind = match which.as_str() {
        "direct" => None,
        "pseudo_inverse" => Some(AllocatorKind::PseudoInverse),
        "qp" => Some(AllocatorKind::Qp),
        other => {
            eprintln!("unknown variant {other:?}: direct, pseudo_inverse or qp");
            std::process::exit(2);
        }
    };
    let run = cs2_circle(kind).run(false, None).expect("the benchmark scenario runs");
    println!("{which}: {} steps, final eta {:?}", run.steps, run.final_eta);
}
