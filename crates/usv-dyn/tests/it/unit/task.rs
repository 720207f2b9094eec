//! Unit tests of `usv_dyn::task` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use nalgebra::{Vector3, Vector6};
use usv_dyn::reference::RefSample;
use usv_dyn::task::*;

#[test]
fn wrap_is_into_minus_pi_pi() {
    let pi = std::f64::consts::PI;
    for (a, w) in [
        (0.0, 0.0),
        (pi, pi),
        (-pi, pi),
        (3.0 * pi, pi),
        (2.0 * pi - 0.012, -0.012),
    ] {
        assert!((wrap_angle(a) - w).abs() < 1e-12, "{a} -> {}", wrap_angle(a));
    }
}

#[test]
fn observation_is_in_the_body_frame() {
    let task = TrackingTask::new(
        Vector3::new(300.0, 350.0, 350.0),
        Vector3::new(4.6, 0.57, 0.14),
        0.0,
        10.0,
    )
    .unwrap();
    // Heading along +y (psi = pi/2), 1 m further along y than the reference: dead ahead (+x body).
    let x = Vector6::new(0.0, 1.0, std::f64::consts::FRAC_PI_2, 0.5, 0.0, 0.0);
    let rf = RefSample {
        pos: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        vel: Vector3::new(0.0, 0.5, 0.0),
        acc: Vector3::zeros(),
    };
    let (obs, z1) = task.observe(&x, &rf);
    assert!((obs[0] - 1.0).abs() < 1e-12 && obs[1].abs() < 1e-12, "{obs:?}");
    assert!((obs[6] - 0.5).abs() < 1e-12 && obs[3].abs() < 1e-12, "{obs:?}");
    assert_eq!(z1, Vector3::new(0.0, 1.0, 0.0));
    let (r, outside) = task.reward(&z1, &Vector3::zeros());
    assert!(outside, "|y error| = 1 >= 0.57");
    assert!((r - (-(1.0 / 0.57f64).powi(2) / 3.0 - 10.0)).abs() < 1e-12);
    assert!(task.force(&Vector3::new(2.0, -0.5, f64::NAN)).is_err());
    assert_eq!(
        task.force(&Vector3::new(2.0, -0.5, 0.0)).unwrap(),
        Vector3::new(300.0, -175.0, 0.0)
    );
}
