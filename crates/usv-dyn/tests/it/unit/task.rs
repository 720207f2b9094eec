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
fn wrap_skips_fmod_without_changing_a_bit() {
    // `wrap_angle` takes `pi - a` as it is on [0, 2 pi) instead of calling `rem_euclid` there:
    // the same bits as the plain formula everywhere, edges, signed zeros and NaN included.
    let pi = std::f64::consts::PI;
    let plain = |a: f64| pi - (pi - a).rem_euclid(2.0 * pi);
    let mut a = vec![
        0.0,
        -0.0,
        pi,
        -pi,
        2.0 * pi,
        -2.0 * pi,
        3.0 * pi,
        1e-300,
        -1e-300,
        1e9,
        -1e9,
    ];
    a.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    for k in [pi, -pi] {
        a.extend([k.next_up(), k.next_down()]);
    }
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    for _ in 0..100_000 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        a.push((state >> 11) as f64 / (1u64 << 53) as f64 * 40.0 - 20.0);
    }
    for v in a {
        assert_eq!(wrap_angle(v).to_bits(), plain(v).to_bits(), "a = {v:e}");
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
    let (r, outside) = task.reward(&z1, &[0.0; 3]);
    assert!(outside, "|y error| = 1 >= 0.57");
    // e = (0 + 1 + 0) / 3 (the y term saturates at 1), c_a = 0.
    assert!((r - 2.0 / 3.0).abs() < 1e-12, "{r}");
    assert_eq!(task.terminal_reward(), -10.0);
    assert!(TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 1.5, 0.0).is_err());
    assert!(task.force(&Vector3::new(2.0, -0.5, f64::NAN)).is_err());
    assert_eq!(
        task.force(&Vector3::new(2.0, -0.5, 0.0)).unwrap(),
        Vector3::new(300.0, -175.0, 0.0)
    );
}

#[test]
fn a_step_that_goes_on_never_earns_less_than_one_that_terminates() {
    // Over a grid of errors (inside and far outside b1), actions and costs: r in [0, 1] and the
    // terminal reward <= 0, so ending an episode early never pays.
    for c in [0.0, 0.3, 1.0] {
        for p in [0.0, 5.0] {
            let task = TrackingTask::new(Vector3::new(4.0, 4.0, 2.5), Vector3::new(1.0, 0.5, 0.3), c, p).unwrap();
            for z in [-100.0, -1.0, -0.2, 0.0, 0.4, 3.0] {
                for a in [-7.0, -1.0, 0.0, 0.5, 1.0] {
                    let (r, _) = task.reward(&Vector3::new(z, -z, 0.5 * z), &[a, -a, a]);
                    assert!((0.0..=1.0).contains(&r), "c={c} z={z} a={a}: {r}");
                    assert!(task.terminal_reward() <= 0.0 && task.terminal_reward() <= r);
                }
            }
        }
    }
}

#[test]
fn an_asymmetric_force_box_maps_each_side_of_zero_to_its_face() {
    let task = TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 0.1, 0.0)
        .unwrap()
        .with_force_box(Vector3::new(-4.0, -4.0, -2.5), Vector3::new(8.0, 4.0, 2.5))
        .unwrap();
    assert_eq!(
        task.force(&Vector3::new(1.0, -1.0, 0.0)).unwrap(),
        Vector3::new(8.0, -4.0, 0.0)
    );
    assert_eq!(
        task.force(&Vector3::new(-0.5, 0.25, -7.0)).unwrap(),
        Vector3::new(-2.0, 1.0, -2.5)
    );
    assert_eq!(task.force(&Vector3::zeros()).unwrap(), Vector3::zeros());
    let base = TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 0.1, 0.0).unwrap();
    for (lo, hi, field) in [
        (Vector3::new(0.0, -1.0, -1.0), Vector3::repeat(1.0), "force_box.lo[0]"),
        (Vector3::repeat(-1.0), Vector3::new(1.0, -1.0, 1.0), "force_box.hi[1]"),
        (
            Vector3::repeat(-1.0),
            Vector3::new(1.0, 1.0, f64::INFINITY),
            "force_box.hi[2]",
        ),
    ] {
        let e = base.with_force_box(lo, hi).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}
