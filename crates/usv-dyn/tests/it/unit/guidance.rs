//! Unit tests of `usv_dyn::guidance` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use std::f64::consts::{PI, TAU};
use usv_dyn::guidance::*;
use usv_dyn::reference::RefSample;

#[test]
fn wrap_angle_lands_in_half_open_interval() {
    for &(a, w) in &[
        (0.0, 0.0),
        (PI, PI),
        (-PI, PI),
        (TAU - 0.012, -0.012),
        (-3.0 * PI, PI),
        (7.0, 7.0 - TAU),
    ] {
        assert!((wrap_angle(a) - w).abs() < 1e-12, "{a} -> {} (want {w})", wrap_angle(a));
    }
}

#[test]
fn heading_error_option() {
    let mut rf = RefSample::default();
    let psi = TAU - 0.012;
    HeadingError::Wrapped.apply(psi, &mut rf);
    assert!((psi - rf.pos[2] - (-0.012)).abs() < 1e-12, "z13 = {}", psi - rf.pos[2]);
    let mut rf = RefSample::default();
    HeadingError::Unwrapped.apply(TAU - 0.012, &mut rf);
    assert_eq!(rf.pos[2], 0.0);
}
