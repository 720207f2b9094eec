//! Guidance against a kinematic vessel, and the reference model's step response.
//!
//! The kinematic vessel is a unicycle at constant surge speed `U` with a constant body-frame
//! sway (sideslip) velocity `v_c`, turning instantly to the LOS command:
//! `x' = U cos psi - v_c sin psi`, `y' = U sin psi + v_c cos psi`, `psi = psi_los`. On a straight
//! path with angle `gamma` the cross-track error then obeys
//! `e' = U sin(psi - gamma) + v_c cos(psi - gamma)`.

use nalgebra::{SVector, Vector3};
use usv_dyn::guidance::reference_model::ModelState;
use usv_dyn::guidance::waypoints::WaypointState;
use usv_dyn::guidance::{
    Guidance, LineOfSight, Lookahead, LosLaw, ModelStart, Path, ReferenceModel, Smoothed, SpeedProfile, Switching,
    WaypointGuidance,
};
use usv_dyn::integrator::{Rk4, System};
use usv_dyn::prelude::*;

/// `[x, y]` of the unicycle, then the guidance state.
type UniState = SVector<f64, 13>;

struct Unicycle {
    g: WaypointGuidance,
    u: f64,
    v_c: f64,
}

impl Unicycle {
    fn eta(&self, x: &UniState) -> Vector3<f64> {
        let xg = Self::xg(x);
        let (psi, _) = self.g.los_command(&Vector3::new(x[0], x[1], 0.0), xg[1]);
        Vector3::new(x[0], x[1], psi)
    }
    fn xg(x: &UniState) -> WaypointState {
        x.fixed_rows::<11>(2).into_owned()
    }
}

impl System for Unicycle {
    type State = UniState;
    fn deriv(&mut self, t: f64, x: &UniState, dx: &mut UniState) -> usv_dyn::Result<()> {
        let eta = self.eta(x);
        let (s, c) = eta[2].sin_cos();
        dx[0] = self.u * c - self.v_c * s;
        dx[1] = self.u * s + self.v_c * c;
        let mut dxg = WaypointState::zeros();
        self.g
            .guide(t, &eta, &Vector3::new(self.u, self.v_c, 0.0), &Self::xg(x), &mut dxg);
        dx.fixed_rows_mut::<11>(2).copy_from(&dxg);
        Ok(())
    }
}

const GAMMA: f64 = 0.7; // the path's angle: nothing below assumes an axis-aligned path

fn straight_guidance(law: LosLaw, lookahead: Lookahead) -> WaypointGuidance {
    let (s, c) = GAMMA.sin_cos();
    let path = Path::new("reference.points", &[[1.0, 2.0], [1.0 + 1e4 * c, 2.0 + 1e4 * s]]).unwrap();
    let model = ReferenceModel::new(Vector3::repeat(1.0), Vector3::repeat(1.0), "reference.").unwrap();
    WaypointGuidance::new(
        path,
        SpeedProfile::Constant { speed: 1.0 },
        LineOfSight::new(law, lookahead, "reference.").unwrap(),
        1.0,
        Switching::Circle,
        model,
        ModelStart::Vessel,
    )
    .unwrap()
}

/// Run the unicycle from cross-track error `e0`; returns `(t, e, e_i, psi)` every `every` steps.
fn run(mut sys: Unicycle, e0: f64, dt: f64, t_end: f64, every: usize) -> Vec<(f64, f64, f64, f64)> {
    let (s, c) = GAMMA.sin_cos();
    let mut x = UniState::zeros();
    // 5 m along the path, e0 to its left.
    x[0] = 1.0 + 5.0 * c - e0 * s;
    x[1] = 2.0 + 5.0 * s + e0 * c;
    let eta = sys.eta(&x);
    let xg0 = sys.g.initial_state(0.0, &eta, &Vector3::new(sys.u, sys.v_c, 0.0));
    x.fixed_rows_mut::<11>(2).copy_from(&xg0);
    sys.g.reset();
    let mut rk4 = Rk4::new();
    let n = (t_end / dt).round() as usize;
    let mut out = Vec::new();
    for i in 0..=n {
        let t = i as f64 * dt;
        let eta = sys.eta(&x);
        if i % every == 0 || i == n {
            let xg = Unicycle::xg(&x);
            let e = sys.g.path_errors(&eta, &xg).unwrap().cross_track;
            out.push((t, e, xg[1], eta[2]));
        }
        if i == n {
            break;
        }
        rk4.step(&mut sys, t, dt, &mut x).unwrap();
        let mut xg = Unicycle::xg(&x);
        sys.g.observe(t + dt, &sys.eta(&x), &mut xg);
        x.fixed_rows_mut::<11>(2).copy_from(&xg);
    }
    out
}

/// `F(e) = sqrt(Delta^2 + e^2) - Delta asinh(Delta / e)`, `e > 0`: `dF/de = sqrt(Delta^2 + e^2) / e`,
/// so along `e' = -U e / sqrt(Delta^2 + e^2)` it decreases at exactly `U`: `F(e(t)) = F(e0) - U t`.
fn f_los(e: f64, delta: f64) -> f64 {
    delta.hypot(e) - delta * (delta / e).asinh()
}

#[test]
fn los_cross_track_error_follows_its_ode() {
    let delta = 2.0;
    let u = 1.0;
    let g = straight_guidance(LosLaw::Los, Lookahead::Constant { delta });
    let e0 = 6.0;
    let traj = run(Unicycle { g, u, v_c: 0.0 }, e0, 0.01, 30.0, 10);
    let mut checked = 0;
    for &(t, e, _, _) in &traj {
        if e < 1e-4 {
            break;
        }
        let want = f_los(e0, delta) - u * t;
        assert!(
            (f_los(e, delta) - want).abs() < 1e-7,
            "t = {t}: F(e) = {}, F(e0) - U t = {want}",
            f_los(e, delta)
        );
        checked += 1;
    }
    assert!(checked > 100, "too few samples checked: {checked}");
    // Far away the approach is at nearly full speed (e' -> -U), near the path exponential
    // (e' -> -U e / Delta): e fell from 6 to below 1e-4 in under 30 s.
    let (_, e_end, _, _) = traj[traj.len() - 1];
    assert!(e_end.abs() < 1e-4, "e(30) = {e_end}");
}

#[test]
fn cross_track_dependent_lookahead_follows_its_ode() {
    // e' = -U e / sqrt(Delta(e)^2 + e^2), Delta(e) = (max - min) exp(-gamma e^2) + min,
    // against the scalar ODE integrated alone on a 10x finer grid.
    let l = Lookahead::CrossTrack {
        min: 0.5,
        max: 4.0,
        gamma: 0.3,
    };
    let u = 0.8;
    let g = straight_guidance(LosLaw::Los, l);
    let traj = run(Unicycle { g, u, v_c: 0.0 }, 5.0, 0.01, 20.0, 100);
    let rate = |e: f64| -u * e / l.delta(e).hypot(e);
    let (mut e, h) = (5.0, 0.001);
    for (i, &(t, e_sim, _, _)) in traj.iter().enumerate() {
        if i > 0 {
            for _ in 0..1000 {
                let k1 = rate(e);
                let k2 = rate(e + 0.5 * h * k1);
                let k3 = rate(e + 0.5 * h * k2);
                let k4 = rate(e + h * k3);
                e += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
        }
        assert!((e_sim - e).abs() < 1e-8, "t = {t}: e = {e_sim}, ODE {e}");
    }
}

#[test]
fn sideslip_leaves_los_offset_and_ilos_removes_it() {
    // LOS steers as if the vessel moved along its heading: at equilibrium
    // 0 = e' = (v_c Delta - U e) / sqrt(Delta^2 + e^2), so e_ss = Delta v_c / U.
    let (delta, u, v_c) = (2.0, 1.0, 0.2);
    let e_ss = delta * v_c / u;
    let g = straight_guidance(LosLaw::Los, Lookahead::Constant { delta });
    let traj = run(Unicycle { g, u, v_c }, 3.0, 0.01, 60.0, 100);
    let (_, e_end, _, _) = traj[traj.len() - 1];
    assert!((e_end - e_ss).abs() < 1e-6, "LOS: e(60) = {e_end}, theory {e_ss}");

    // ILOS: the only equilibrium has e = 0 and sigma e_i = Delta v_c / U, i.e. the vessel crabs
    // at psi - gamma = -atan(v_c / U) and its velocity points along the path.
    let sigma = 0.5;
    let g = straight_guidance(LosLaw::Ilos { sigma }, Lookahead::Constant { delta });
    let traj = run(Unicycle { g, u, v_c }, 3.0, 0.01, 120.0, 100);
    let (_, e_end, e_i, psi) = traj[traj.len() - 1];
    assert!(e_end.abs() < 1e-5, "ILOS: e(120) = {e_end}");
    assert!(
        (sigma * e_i - e_ss).abs() < 1e-5,
        "sigma e_i = {}, theory {e_ss}",
        sigma * e_i
    );
    assert!(
        (psi - GAMMA + (v_c / u).atan()).abs() < 1e-5,
        "crab angle {}",
        psi - GAMMA
    );
    // Whereas LOS kept its offset all the way.
    let lo = traj
        .iter()
        .filter(|r| r.0 > 60.0)
        .map(|r| r.1.abs())
        .fold(0.0, f64::max);
    assert!(lo < 0.05 * e_ss, "ILOS second half max |e| = {lo}");
}

// ---------------------------------------------------------------------------------------------
// Reference model.

/// Closed-form unit-step response of `omega^3 / ((s + omega)(s^2 + 2 zeta omega s + omega^2))`,
/// `0 < zeta < 1` (partial fractions; `y(0) = y'(0) = y''(0) = 0`):
/// `y = 1 + A e^{-omega t} + e^{-zeta omega t}(B cos w_d t + C sin w_d t)`,
/// `A = -1 / (2 (1 - zeta))`, `B = -1 - A`, `C = omega (A + zeta B) / w_d`, `w_d = omega sqrt(1 - zeta^2)`.
fn step_exact(omega: f64, zeta: f64, t: f64) -> f64 {
    let a = -1.0 / (2.0 * (1.0 - zeta));
    let b = -1.0 - a;
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let c = omega * (a + zeta * b) / wd;
    1.0 + a * (-omega * t).exp() + (-zeta * omega * t).exp() * (b * (wd * t).cos() + c * (wd * t).sin())
}

/// Overshoot and 2 % settling time of a sampled unit-step response.
fn overshoot_and_settling(y: &[(f64, f64)]) -> (f64, f64) {
    let peak = y.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    let settle = y.iter().rev().find(|p| (p.1 - 1.0).abs() > 0.02).map_or(0.0, |p| p.0);
    (peak - 1.0, settle)
}

/// The filter alone, through [`Smoothed`], from rest at 0 with a unit step on every axis.
fn filter_step(omega: f64, zeta: f64, dt: f64, t_end: f64) -> Vec<(f64, f64)> {
    struct Step;
    impl Reference for Step {
        fn sample(&self, _t: f64) -> RefSample {
            RefSample {
                pos: Vector3::repeat(1.0),
                ..Default::default()
            }
        }
    }
    struct Sys(Smoothed<Step>);
    impl System for Sys {
        type State = ModelState;
        fn deriv(&mut self, t: f64, m: &ModelState, dm: &mut ModelState) -> usv_dyn::Result<()> {
            self.0.guide(t, &Vector3::zeros(), &Vector3::zeros(), m, dm);
            Ok(())
        }
    }
    let model = ReferenceModel::new(Vector3::repeat(omega), Vector3::repeat(zeta), "m.").unwrap();
    let mut sys = Sys(Smoothed {
        inner: Step,
        model,
        start: ModelStart::Vessel,
    });
    sys.0.check_step(dt).unwrap();
    let mut m = sys.0.initial_state(0.0, &Vector3::zeros(), &Vector3::zeros());
    let mut rk4 = Rk4::new();
    let n = (t_end / dt).round() as usize;
    let mut out = vec![(0.0, m[0])];
    for i in 0..n {
        rk4.step(&mut sys, i as f64 * dt, dt, &mut m).unwrap();
        // All three axes see the same step and the same gains.
        assert_eq!(m[0], m[1]);
        out.push(((i + 1) as f64 * dt, m[0]));
    }
    out
}

#[test]
fn reference_model_step_has_the_overshoot_and_settling_of_its_zeta_omega() {
    for &(omega, zeta) in &[(1.0, 0.3), (0.5, 0.5), (2.0, 0.7), (1.5, 0.9)] {
        let dt = 1e-3;
        let t_end = 25.0 / (zeta * omega);
        let sim = filter_step(omega, zeta, dt, t_end);
        for &(t, y) in sim.iter().step_by(97) {
            assert!(
                (y - step_exact(omega, zeta, t)).abs() < 1e-9,
                "omega {omega} zeta {zeta} t {t}"
            );
        }
        let exact: Vec<(f64, f64)> = sim.iter().map(|&(t, _)| (t, step_exact(omega, zeta, t))).collect();
        let (os, ts) = overshoot_and_settling(&sim);
        let (os_x, ts_x) = overshoot_and_settling(&exact);
        assert!((os - os_x).abs() < 1e-9, "overshoot {os} vs {os_x}");
        assert!((ts - ts_x).abs() <= dt, "settling {ts} vs {ts_x}");
        // The first-order stage (impulse response >= 0, unit area) averages the second-order
        // response, so the overshoot is at most the mass-spring-damper's exp(-pi zeta / sqrt(1 - zeta^2)).
        let os2 = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(os > 0.0 && os < os2, "zeta {zeta}: overshoot {os}, second-order {os2}");
        eprintln!(
            "omega = {omega}, zeta = {zeta}: overshoot {:.4} (second-order bound {os2:.4}), 2% settling {ts:.3} s",
            os
        );
    }
}

#[test]
fn reference_model_time_scales_with_omega_and_is_monotone_for_zeta_at_least_one() {
    // y(t) depends on omega t only: settling time x omega is a function of zeta alone.
    let (_, ts1) = overshoot_and_settling(&filter_step(0.5, 0.6, 1e-3, 80.0));
    let (_, ts2) = overshoot_and_settling(&filter_step(2.0, 0.6, 1e-3, 20.0));
    assert!((0.5 * ts1 - 2.0 * ts2).abs() < 4e-3, "{} vs {}", 0.5 * ts1, 2.0 * ts2);
    // zeta >= 1: both stages have non-negative impulse responses, so y rises monotonically.
    for zeta in [1.0, 1.5, 3.0] {
        let y = filter_step(1.0, zeta, 1e-3, 40.0);
        assert!(
            y.windows(2).all(|w| w[1].1 >= w[0].1 - 1e-15),
            "zeta {zeta} not monotone"
        );
        assert!(y.iter().all(|p| p.1 <= 1.0 + 1e-12), "zeta {zeta} overshoots");
    }
}

#[test]
fn reference_model_refuses_an_unstable_step() {
    let model = ReferenceModel::new(Vector3::new(1.0, 1.0, 200.0), Vector3::repeat(1.0), "reference.").unwrap();
    let e = model.check_step(0.02, "reference.").unwrap_err().to_string();
    assert!(e.contains("reference.omega[2]") && e.contains("RK4"), "{e}");
    assert!(model.check_step(0.01, "reference.").is_ok());
}
