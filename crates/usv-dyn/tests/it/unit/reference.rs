//! Unit tests of `usv_dyn::reference` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use usv_dyn::reference::*;

fn bits(s: &RefSample) -> Vec<u64> {
    s.pos.iter().chain(&s.vel).chain(&s.acc).map(|v| v.to_bits()).collect()
}

/// The two lanes of `sample_pair` are bit for bit two calls of `sample`, for every built-in
/// reference, at times from the step grid, across the paper's `0/0` point `t = pi` and far
/// out (where `sin_cos` leaves its polynomial range).
#[test]
fn sample_pair_is_two_samples() {
    let refs = [
        AnyReference::Paper(PaperReference::paper()),
        AnyReference::Paper(PaperReference::new(3.0, -0.7, 1.3).unwrap()),
        AnyReference::Circle(Circle::new([1.0, -2.0], 4.0, -0.2, 0.3).unwrap()),
        AnyReference::Line(StraightLine::new([0.0, 1.0], 0.4, 1.5).unwrap()),
    ];
    let mut times: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-3 * 7.3).collect();
    times.extend([std::f64::consts::PI, -std::f64::consts::PI, 1e9, 3e15, -0.0]);
    for r in &refs {
        for w in times.windows(2) {
            let pair = r.sample_pair([w[0], w[1]]);
            assert_eq!(bits(&pair[0]), bits(&r.sample(w[0])), "{r:?} at {}", w[0]);
            assert_eq!(bits(&pair[1]), bits(&r.sample(w[1])), "{r:?} at {}", w[1]);
        }
    }
}
