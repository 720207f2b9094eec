//! Unit tests of `usv_dyn::guidance::los` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use usv_dyn::guidance::los::*;

#[test]
fn lookahead_shrinks_with_the_cross_track_error() {
    let l = Lookahead::CrossTrack {
        min: 1.0,
        max: 5.0,
        gamma: 0.5,
    };
    assert_eq!(l.delta(0.0), 5.0);
    assert!((l.delta(2.0) - (4.0 * (-2.0f64).exp() + 1.0)).abs() < 1e-15);
    assert!((l.delta(1e200) - 1.0).abs() < 1e-15);
}

#[test]
fn steering_points_back_at_the_path() {
    let los = LineOfSight::new(LosLaw::Los, Lookahead::Constant { delta: 2.0 }, "r.").unwrap();
    // On the normal's side of a path with gamma = 0 (e > 0): steer back (psi < 0), at 45 deg
    // when e = Delta.
    let (psi, _) = los.command(0.0, 2.0, 0.0);
    assert!((psi + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    let ilos = LineOfSight::new(LosLaw::Ilos { sigma: 0.5 }, Lookahead::Constant { delta: 2.0 }, "r.").unwrap();
    let (_, rate) = ilos.command(0.0, 1e300, 1e300);
    assert!(rate.is_finite() && rate.abs() <= 0.5);
}

#[test]
fn bad_lookaheads_name_their_field() {
    let e = |l: Lookahead| l.validated("reference.").unwrap_err().to_string();
    assert!(e(Lookahead::Constant { delta: 0.0 }).contains("reference.lookahead"));
    assert!(e(Lookahead::Constant { delta: f64::NAN }).contains("reference.lookahead"));
    let m = e(Lookahead::CrossTrack {
        min: 3.0,
        max: 2.0,
        gamma: 1.0,
    });
    assert!(m.contains("reference.lookahead_min"), "{m}");
}
