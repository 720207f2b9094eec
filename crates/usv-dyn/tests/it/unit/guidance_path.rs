//! Unit tests of `usv_dyn::guidance::path` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use usv_dyn::error::Result;
use usv_dyn::guidance::path::*;

#[test]
fn arc_length_frame_and_point_at_agree() {
    let p = Path::new("p", &[[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]]).unwrap();
    assert_eq!(p.length(), 11.0);
    assert_eq!(p.segment_at(0.0), 0);
    assert_eq!(p.segment_at(4.999), 0);
    assert_eq!(p.segment_at(5.0), 1);
    assert_eq!(p.segment_at(1e9), 1);
    assert_eq!(p.segment_at(-1.0), 0);
    let q = p.point_at(8.0);
    assert!((q[0] - 3.0).abs() < 1e-15 && (q[1] - 7.0).abs() < 1e-15);
    // A point 1 m along n_0 from segment 0 at mid-length: (s_e, e) = (2.5, 1).
    let mid = [1.5 - 0.8, 2.0 + 0.6];
    let (s_e, e) = p.frame(0, mid);
    assert!((s_e - 2.5).abs() < 1e-14 && (e - 1.0).abs() < 1e-14);
}

#[test]
fn bad_paths_are_refused_with_the_field() {
    let msg = |r: Result<Path>| r.unwrap_err().to_string();
    assert!(msg(Path::new("reference.points", &[[0.0, 0.0]])).contains("at least two"));
    assert!(msg(Path::new("reference.points", &[[0.0, 0.0], [1.0, f64::NAN]])).contains("points[1][1]"));
    let e = msg(Path::new("reference.points", &[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]]));
    assert!(e.contains("points[2]") && e.contains("repeats waypoint 1"), "{e}");
    assert!(msg(Path::new("reference.points", &[[0.0, 0.0], [2e9, 0.0]])).contains("points[1][0]"));
}
