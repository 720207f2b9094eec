//! Waypoint guidance in the full closed loop: a lawnmower survey flown by the BLF law, the QLF
//! and the PID; headings that turn through +-pi; the heading-error option on the paper scenario.

use usv_dyn::controller::AntiWindup;
use usv_dyn::guidance::HeadingError;
use usv_dyn::sim::ControlTiming;
use usv_dyn::spec::{
    BacksteppingSpec, BarrierKind, ControllerSpec, InitialSpec, LosKind, PidSpec, ReferenceSpec, ScenarioSpec, SpecRun,
    WaypointsSpec,
};
use usv_dyn::{Signal, UsvError};

/// A waypoint scenario with the vessel at rest on the first waypoint, heading along the first leg.
fn guided(controller: ControllerSpec, wp: WaypointsSpec, duration: f64) -> ScenarioSpec {
    let mut s = ScenarioSpec::paper();
    s.name = "waypoints".into();
    s.duration = duration;
    s.dt = 2e-3;
    s.record_every = 50;
    s.initial = InitialSpec {
        eta: [0.0, 0.0, 0.0],
        nu: [0.0, 0.0, 0.0],
    };
    s.reference = ReferenceSpec::Waypoints(wp);
    s.controller = controller;
    s
}

fn pid() -> PidSpec {
    // Critically damped per axis at omega_n = 2 rad/s on CyberShip II's inertia (m11, m22, m33).
    let (w, m) = (2.0, [25.8, 33.8, 2.76]);
    let kp = m.map(|mi| mi * w * w);
    PidSpec {
        kp,
        ki: kp.map(|k| k * w / 10.0),
        kd: m.map(|mi| 2.0 * mi * w),
        feedforward: true,
        anti_windup: AntiWindup::Clamping,
        b1: [4.6, 0.57, 0.14],
        b2: [5.8, 5.0, 8.0],
        model: None,
    }
}

/// Every waypoint reached, in order, and the survey finished; returns the cross-track RMS.
fn assert_survey_completed(name: &str, run: &SpecRun, n_points: usize) -> f64 {
    let w = run.waypoints.as_ref().expect("waypoint outcome");
    assert_eq!(w.reached.len(), n_points);
    assert!(
        w.reached.iter().all(|t| t.is_finite()),
        "{name}: missed a circle: {:?}",
        w.reached
    );
    assert!(
        w.reached.windows(2).all(|p| p[0] < p[1]),
        "{name}: out of order: {:?}",
        w.reached
    );
    assert_eq!(w.finished, Some(w.reached[n_points - 1]), "{name}");
    let m = run.metrics.cross_track.expect("cross-track metrics");
    let rec = run.recording.as_ref().unwrap();
    assert_eq!(rec.cross_track.len(), rec.len());
    let rec_max = rec.cross_track.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    assert!(
        rec_max <= m.max_abs_cross_track,
        "recorded samples are a subset of the steps"
    );
    eprintln!(
        "{name}: cross-track RMS {:.4} m, max {:.4} m; along-track RMS {:.3} m; max |z1| {:.4?}; waypoints reached at {:.2?} s",
        m.rms_cross_track, m.max_abs_cross_track, m.rms_along_track, run.metrics.max_abs_z1.as_slice(), w.reached
    );
    m.rms_cross_track
}

#[test]
fn lawnmower_survey_hits_every_acceptance_circle_with_every_law() {
    let cases = [
        ("BLF, LOS", ControllerSpec::Blf(BacksteppingSpec::paper()), LosKind::Los),
        (
            "BLF, ILOS",
            ControllerSpec::Blf(BacksteppingSpec::paper()),
            LosKind::Ilos,
        ),
        ("QLF, LOS", ControllerSpec::Qlf(BacksteppingSpec::paper()), LosKind::Los),
        ("PID, LOS", ControllerSpec::Pid(pid()), LosKind::Los),
    ];
    for (name, c, guidance) in cases {
        let wp = WaypointsSpec {
            guidance,
            ..WaypointsSpec::lawnmower()
        };
        let r = wp.acceptance_radius;
        let run = guided(c, wp, 120.0).run(true, None).unwrap();
        let rms = assert_survey_completed(name, &run, 6);
        // The legs are flown on the line; the error comes from the corners, where the model
        // cuts the corner and the new leg starts R away from the vessel.
        assert!(rms < 0.3 * r, "{name}: cross-track RMS {rms} m");
    }
}

#[test]
fn a_square_flown_twice_turns_the_heading_through_pi_without_leaving_the_barrier() {
    // Counter-clockwise twice round a 10 m square: psi_d runs 0 -> 4 pi continuously while the
    // LOS command (atan2) jumps by 2 pi at each pass of pi. Strict barrier mode: any |z1[2]|
    // >= b1[2] = 0.14 would stop the run with an error.
    let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    let mut points: Vec<[f64; 2]> = sq.iter().chain(sq.iter()).copied().collect();
    points.push([0.0, 0.0]);
    let wp = WaypointsSpec {
        points,
        model_omega: [1.0, 1.0, 2.0],
        ..WaypointsSpec::lawnmower()
    };
    let blf = BacksteppingSpec {
        barrier: BarrierKind::Strict,
        ..BacksteppingSpec::paper()
    };
    for heading_error in [HeadingError::Wrapped, HeadingError::Unwrapped] {
        let mut spec = guided(ControllerSpec::Blf(blf), wp.clone(), 230.0);
        spec.heading_error = heading_error;
        let run = spec.run(true, None).unwrap();
        assert_survey_completed(&format!("square x2, {heading_error:?}"), &run, 9);
        let rec = run.recording.unwrap();
        let psi_end = rec.eta[rec.eta.len() - 1];
        // Eight legs, a quarter turn each: the last leg (heading south) ends at 3 pi / 2 + 2 pi.
        assert!(
            (psi_end - 3.5 * std::f64::consts::PI).abs() < 0.05,
            "psi(end) = {psi_end}"
        );
        assert!(run.metrics.max_abs_z1[2] < 0.14);
        assert!(run.events.unwrap().iter().all(|e| !e.violated()));
    }
}

#[test]
fn zero_order_hold_still_integrates_the_guidance() {
    let mut spec = guided(ControllerSpec::Pid(pid()), WaypointsSpec::lawnmower(), 120.0);
    spec.timing = ControlTiming::ZeroOrderHold;
    let run = spec.run(true, None).unwrap();
    assert_survey_completed("PID, zero-order hold", &run, 6);
}

#[test]
fn paper_scenario_heading_error_is_wrapped_by_default() {
    // psi(0) = 2 pi - 0.012 is the paper's vessel (psi(0) = -0.012) turned by one full turn.
    let base = ScenarioSpec {
        duration: 3.0,
        ..ScenarioSpec::paper()
    };
    let mut turned = base.clone();
    turned.initial.eta[2] += std::f64::consts::TAU;
    let a = base.run(true, None).unwrap();
    let b = turned.run(true, None).unwrap();
    let (ra, rb) = (a.recording.as_ref().unwrap(), b.recording.as_ref().unwrap());
    for (za, zb) in ra.z1.iter().zip(&rb.z1) {
        assert!((za - zb).abs() < 1e-6, "z1 {za} vs {zb}");
    }
    let ev = |r: &SpecRun| r.events.unwrap()[2];
    assert!((ev(&a).max_abs - ev(&b).max_abs).abs() < 1e-6);
    assert!(ev(&b).max_abs < 1.0, "wrapped: max |z1[2]| = {}", ev(&b).max_abs);

    // Unwrapped, the same vessel is an error of 6.27 rad: refused up front in strict mode...
    let mut unwrapped = turned.clone();
    unwrapped.heading_error = HeadingError::Unwrapped;
    if let ControllerSpec::Blf(b) = &mut unwrapped.controller {
        b.barrier = BarrierKind::Strict;
    }
    match unwrapped.validate() {
        Err(UsvError::InvalidParameter { name, reason, .. }) => {
            assert_eq!(name, "initial.eta[2]");
            assert!(reason.contains("6.27"), "{reason}");
        }
        other => panic!("expected an initial-state error, got {other:?}"),
    }
    // ...and a 6.27 rad constraint exit in guarded mode.
    unwrapped.controller = base.controller;
    let run = unwrapped.run(false, None).unwrap();
    let e = run.events.unwrap()[2];
    assert_eq!(e.signal, Signal::Z1(2));
    assert!(e.violated() && e.max_abs > 6.2, "{e:?}");
}

#[test]
fn a_reference_model_too_fast_for_the_step_is_refused() {
    let wp = WaypointsSpec {
        model_omega: [1.0, 1.0, 1500.0],
        ..WaypointsSpec::lawnmower()
    };
    let e = guided(ControllerSpec::Pid(pid()), wp, 10.0)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(e.contains("reference.model_omega[2]"), "{e}");
    // Fastest pole omega (zeta + sqrt(zeta^2 - 1)) = 500 (3 + sqrt 8) = 2914 rad/s; x dt = 5.8.
    let wp = WaypointsSpec {
        model_omega: [1.0, 1.0, 500.0],
        model_zeta: [1.0, 1.0, 3.0],
        ..WaypointsSpec::lawnmower()
    };
    let e = guided(ControllerSpec::Pid(pid()), wp, 10.0)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(e.contains("reference.model_omega[2]") && e.contains("RK4"), "{e}");
}

#[test]
fn bad_waypoint_fields_name_their_path() {
    let bad = |f: fn(&mut WaypointsSpec)| {
        let mut wp = WaypointsSpec::lawnmower();
        f(&mut wp);
        guided(ControllerSpec::Pid(pid()), wp, 10.0)
            .validate()
            .unwrap_err()
            .to_string()
    };
    type Break = fn(&mut WaypointsSpec);
    let cases: [(Break, &str); 8] = [
        (|w| w.points.truncate(1), "reference.points"),
        (|w| w.points[3] = w.points[2], "reference.points[3]"),
        (|w| w.points[1][1] = f64::NAN, "reference.points[1][1]"),
        (|w| w.speed = 0.0, "reference.speed"),
        (|w| w.speed = -1.0, "reference.speed"),
        (|w| w.lookahead = 0.0, "reference.lookahead"),
        (|w| w.acceptance_radius = f64::INFINITY, "reference.acceptance_radius"),
        (|w| w.model_zeta[1] = 0.0, "reference.model_zeta[1]"),
    ];
    for (f, field) in cases {
        let e = bad(f);
        assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
    }
}

#[test]
fn on_a_straight_leg_the_vessel_lags_the_target_by_the_models_ramp_lag() {
    // The model x_d / r = omega^3 / ((s + omega)(s^2 + 2 zeta omega s + omega^2)) follows a ramp
    // r = U t with a steady lag of (2 zeta + 1) / omega seconds, U (2 zeta + 1) / omega metres; a
    // vessel that tracks x_d therefore sits that far behind the target point. First leg, 15-30 s.
    for (omega, zeta) in [(1.0, 1.0), (0.8, 0.7)] {
        let wp = WaypointsSpec {
            model_omega: [omega, omega, 1.0],
            model_zeta: [zeta, zeta, 1.0],
            ..WaypointsSpec::lawnmower()
        };
        let lag = wp.speed * (2.0 * zeta + 1.0) / omega;
        let mut spec = guided(ControllerSpec::Pid(pid()), wp, 30.0);
        spec.record_every = 100;
        let rec = spec.run(true, None).unwrap().recording.unwrap();
        for (t, a) in rec.t.iter().zip(&rec.along_track) {
            if *t >= 15.0 {
                assert!(
                    (a + lag).abs() < 1e-3 * lag,
                    "omega {omega} zeta {zeta} t {t}: along-track {a}, -lag {}",
                    -lag
                );
            }
        }
    }
}

#[test]
fn a_reference_model_in_front_of_the_paper_reference_starts_the_law_inside_its_set() {
    use usv_dyn::controller::{BarrierMode, BlfController, BlfGains, BlfOptions};
    use usv_dyn::guidance::{Guidance, ModelStart, ReferenceModel, Smoothed};
    use usv_dyn::nalgebra::Vector3;
    use usv_dyn::prelude::*;
    // The paper's reference through the model (omega = 2 rad/s, zeta = 1 per axis), the model
    // started at the vessel: z1(0) = 0 and z1'(0) = 0, so nothing has to be absorbed at t = 0.
    let vessel = Vessel::new(VesselParams::cybership2_paper()).unwrap();
    let model = ReferenceModel::new(Vector3::repeat(2.0), Vector3::repeat(1.0), "reference.model_").unwrap();
    let reference = Smoothed {
        inner: PaperReference::paper(),
        model,
        start: ModelStart::Vessel,
    };
    let initial = InitialState::paper();
    let xg0 = reference.initial_state(0.0, &initial.eta, &initial.nu);
    assert_eq!(xg0.fixed_rows::<3>(0).into_owned(), initial.eta);
    let options = BlfOptions {
        barrier: BarrierMode::Strict,
        ..Default::default()
    };
    let controller = BlfController::new(vessel, BlfGains::paper(), options).unwrap();
    let system = ClosedLoop::new(vessel, Saturation::paper(), controller, reference, NoDisturbance);
    let mut sim = Simulation::new(system, initial, SimConfig::new(1e-3, 20.0)).unwrap();
    let (rec, out) = sim.run_recorded().unwrap();
    assert_eq!(&rec.z1[..3], &[0.0, 0.0, 0.0]);
    let e = out.events.unwrap();
    eprintln!(
        "smoothed paper reference, strict BLF: max |z1| = {:?}",
        out.metrics.max_abs_z1.as_slice()
    );
    assert!(e.iter().all(|ev| !ev.violated()), "{e:?}");
}
