//! Sensitivities by dual numbers (`usv_dyn::gradient`): the values are the plain run's bit for
//! bit; every derivative agrees with central finite differences on a smooth run; the dual
//! arithmetic through the crate's RK4 matches a closed-form sensitivity.

use usv_dyn::dual::Dual;
use usv_dyn::gradient::{sensitivity, Param, Sensitivity, CHANNELS, METRICS};
use usv_dyn::integrator::{OdeState, Rk4, System};
use usv_dyn::real::Real;
use usv_dyn::spec::{BarrierKind, ControllerSpec, DisturbanceSpec, ScenarioSpec};
use usv_dyn::vessel::VesselParams;
use usv_dyn::UsvError;

/// A smooth run: the published (damped) vessel, no saturation reached, the guard never
/// engaged, a sinusoidal body-frame disturbance.
fn smooth() -> ScenarioSpec {
    let mut s = ScenarioSpec::paper();
    s.duration = 6.0;
    s.dt = 0.01;
    s.record_every = 5;
    s.vessel.params = VesselParams::cybership2_skjetne2004();
    s.saturation.tau_max = [f64::INFINITY; 3];
    s.disturbance = DisturbanceSpec::Sinusoidal {
        amplitude: [0.5, 0.3, 0.1],
        omega: [0.3, 0.5, 0.7],
        phase: [0.0, 1.0, 2.0],
        frame: usv_dyn::disturbance::Frame::Body,
    };
    if let ControllerSpec::Blf(b) = &mut s.controller {
        b.kappa_hat0 = 0.2;
        b.mu_hat0 = 0.1;
        b.b1[2] = 0.6; // the paper's 0.14 engages the guard on the heading in the first second
        b.pseudo_inverse = usv_dyn::spec::PseudoInverseKind::Damped;
        b.rho = 0.1;
    }
    s
}

const WRT: [&str; 16] = [
    "controller.k1[0]",
    "controller.k1[2]",
    "controller.k2[1]",
    "controller.b1[1]",
    "controller.b2[0]",
    "controller.gamma0",
    "controller.beta0",
    "controller.eps",
    "controller.delta",
    "controller.kappa_hat0",
    "vessel.m",
    "vessel.x_u",
    "vessel.y_dr",
    "vessel.n_rr",
    "initial.eta[1]",
    "initial.nu[2]",
];

/// The scalar outputs compared: the final state and the metrics.
fn outputs(s: &Sensitivity) -> Vec<f64> {
    let c = CHANNELS.len();
    let last = s.t.len() - 1;
    let mut v: Vec<f64> = s.values[last * c..last * c + 6].to_vec();
    v.extend_from_slice(&s.values[last * c + 24..last * c + 26]);
    v.extend_from_slice(&s.metrics);
    v
}

fn output_grads(s: &Sensitivity, j: usize) -> Vec<f64> {
    let (c, np) = (CHANNELS.len(), s.params.len());
    let last = s.t.len() - 1;
    let ch: Vec<usize> = (0..6).chain(24..26).collect();
    let mut g: Vec<f64> = ch.iter().map(|&k| s.grads[(last * c + k) * np + j]).collect();
    g.extend((0..METRICS.len()).map(|m| s.metric_grads[m * np + j]));
    g
}

#[test]
fn values_are_the_plain_run_bit_for_bit() {
    for spec in [smooth(), {
        // The paper's scenario itself: saturation and the guard engaged.
        let mut s = ScenarioSpec::paper();
        s.duration = 4.0;
        s.record_every = 7;
        s
    }] {
        let run = spec.run(true, None).unwrap();
        let rec = run.recording.as_ref().unwrap();
        let sens = sensitivity(&spec, &WRT[..3]).unwrap();
        assert_eq!(sens.t.len(), rec.t.len());
        let c = CHANNELS.len();
        for k in 0..rec.t.len() {
            assert_eq!(sens.t[k].to_bits(), rec.t[k].to_bits());
            let row = &sens.values[k * c..(k + 1) * c];
            let cols = [
                &rec.eta,
                &rec.nu,
                &rec.eta_d,
                &rec.tau,
                &rec.tau_sat,
                &rec.z1,
                &rec.z2,
                &rec.alpha,
            ];
            for (q, col) in cols.iter().enumerate() {
                for i in 0..3 {
                    assert_eq!(
                        row[3 * q + i].to_bits(),
                        col[3 * k + i].to_bits(),
                        "{} at t = {}",
                        CHANNELS[3 * q + i],
                        rec.t[k]
                    );
                }
            }
            assert_eq!(row[24].to_bits(), rec.xc[2 * k].to_bits());
            assert_eq!(row[25].to_bits(), rec.xc[2 * k + 1].to_bits());
        }
        let m = &run.metrics;
        let plain: Vec<f64> = (0..3)
            .map(|i| m.rms_z1_second_half[i])
            .chain((0..3).map(|i| m.rms_z2_second_half[i]))
            .chain([m.thrust_integral])
            .chain((0..3).map(|i| m.max_abs_z1[i]))
            .chain((0..3).map(|i| m.max_abs_z2[i]))
            .chain((0..3).map(|i| m.max_abs_tau_sat[i]))
            .collect();
        for (k, p) in plain.iter().enumerate() {
            assert_eq!(sens.metrics[k].to_bits(), p.to_bits(), "{}", METRICS[k]);
        }
    }
}

/// Every derivative of the smooth run (final state, estimates and all 19 metrics; the 8 parameters
/// of [`WRT_MIX`] here, all 16 in the exhaustive variants below)
/// against central differences: to 1e-6 relative with the damped pseudo-inverse, to 1e-5 with
/// the exact one (the paper's), whose outputs carry ~1e-11 relative rounding noise (the law has
/// `|tau| ~ 1/|z2|` near `z2 = 0`): the quotients of `d rms_z2[1] / d b2[0]` (2.3e-7, beside
/// `rms_z2[1] / b2[0]` = 4e-4) scatter by 4e-6 relative over steps `5e-3..2e-3 |p|`, so 1e-6 is
/// below what any difference quotient resolves there (the dual agrees with the best to 2.4e-6).
///
/// The step matters. The computed outputs carry rounding noise of ~1e-13 relative (accumulated
/// over 600 steps), so a plain quotient at `h = 1e-5 |p|` is off by `noise |f| / h`: for a
/// derivative small beside `f / p` (`d rms_z2[1] / d b2[0]` = 2.2e-7 with `rms_z2[1]` = 2.2e-3;
/// `d max|tau_sat[0]| / d k1[2]` = -2.7e-4 with the value 1049) that is 1e-4..1e-3 relative, and
/// smaller steps make it worse (the earlier failures of this test; the dual was right). So the
/// quotient is Richardson-extrapolated (`(4 D(h) - D(2h)) / 3`, truncation `O(h^4)`) on a ladder
/// of steps `3e-2 .. 3e-4 |p|` (a largest value needs the small ones: over larger steps its
/// argmax sample moves; still smaller ones quantize, the output differences becoming a few ulps,
/// and two equal quotients would pass for convergence), and per output the step whose neighbour agrees best is taken.
/// A derivative that is exactly 0 (the law's model is the plant's vessel, so `x_u` and `n_rr`
/// cancel exactly in `tau - n(nu)`) must show a quotient below `1e-10 |f| / |p|`, the noise floor.
#[test]
fn derivatives_match_central_differences() {
    check_central_differences(false, &WRT_MIX, 150);
}

/// [`derivatives_match_central_differences`] over all 16 parameters (run by `.ci/run`).
#[test]
#[ignore = "exhaustive: run by .ci/run"]
fn derivatives_match_central_differences_every_parameter_exhaustive() {
    check_central_differences(false, &WRT, 300);
}

/// [`derivatives_match_central_differences`] over all 16 parameters with the paper's exact
/// pseudo-inverse (run by `.ci/run`).
#[test]
#[ignore = "exhaustive: run by .ci/run"]
fn derivatives_match_central_differences_exact_pinv_exhaustive() {
    check_central_differences(true, &WRT, 300);
}

/// The parameters of the quick check: one of each kind of [`WRT`] (gains, bounds, adaptation,
/// the law's tolerances, the initial estimate, vessel coefficients with `n_rr` an exact zero,
/// initial states), half the 16 central differences' cost (`cargo test`'s longest test).
const WRT_MIX: [&str; 8] = [
    "controller.k1[2]",
    "controller.k2[1]",
    "controller.b2[0]",
    "controller.beta0",
    "controller.eps",
    "vessel.m",
    "vessel.n_rr",
    "initial.nu[2]",
];

/// Every derivative along `wrt` (names of [`WRT`]) against Richardson-extrapolated central
/// differences; at least `min_nonzero` of the `27 wrt.len()` outputs' derivatives are nonzero.
fn check_central_differences(exact: bool, wrt: &[&str], min_nonzero: usize) {
    {
        let mut spec = smooth();
        if exact {
            if let ControllerSpec::Blf(b) = &mut spec.controller {
                b.pseudo_inverse = usv_dyn::spec::PseudoInverseKind::Exact;
            }
        }
        let sens = sensitivity(&spec, wrt).unwrap();
        assert!(!sens.kinks.any(), "the test run must be smooth: {:?}", sens.kinks);
        let f0 = outputs(&sensitivity(&spec, &[]).unwrap());
        let ladder = [3e-2, 1e-2, 3e-3, 1e-3, 3e-4];
        let (mut nonzero, mut worst) = (0, 0.0f64);
        for (j, name) in wrt.iter().enumerate() {
            let p = Param::parse("wrt", name).unwrap();
            let v0 = *p.slot(&mut spec.clone()).unwrap();
            let scale = v0.abs().max(1e-2);
            let at = |v: f64| {
                let mut s = spec.clone();
                p.set("wrt", &mut s, v).unwrap();
                outputs(&sensitivity(&s, &[]).unwrap())
            };
            let rich: Vec<Vec<f64>> = ladder
                .iter()
                .map(|e| {
                    let h = e * scale;
                    let (a, b, a2, b2) = (at(v0 + h), at(v0 - h), at(v0 + 2.0 * h), at(v0 - 2.0 * h));
                    (0..a.len())
                        .map(|k| (4.0 * (a[k] - b[k]) / (2.0 * h) - (a2[k] - b2[k]) / (4.0 * h)) / 3.0)
                        .collect()
                })
                .collect();
            let g = output_grads(&sens, j);
            for k in 0..g.len() {
                let best = (0..ladder.len() - 1)
                    .min_by(|&a, &b| {
                        let d = |i: usize| (rich[i][k] - rich[i + 1][k]).abs();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap();
                let fd = rich[best][k];
                let err = (fd - g[k]).abs();
                let floor = 1e-10 * f0[k].abs() / scale;
                let tol = if exact { 1e-5 } else { 1e-6 };
                assert!(
                    err <= tol * g[k].abs() + floor,
                    "exact {exact}: {name}: output {k}: dual {} vs central difference {fd} (step {:e} |p|)",
                    g[k],
                    ladder[best]
                );
                if g[k] != 0.0 {
                    nonzero += 1;
                    worst = worst.max(err / g[k].abs());
                }
            }
        }
        eprintln!("exact {exact}: {nonzero} nonzero derivatives, largest relative difference {worst:e}");
        // 432 in all over WRT (x_u and n_rr are 54 exact zeros, the rest mostly nonzero): 333
        // nonzero; 216 over WRT_MIX (n_rr 27 zeros): 164.
        assert!(
            nonzero >= min_nonzero,
            "only {nonzero} nonzero derivatives of {}",
            wrt.len() * 27
        );
    }
}

#[test]
fn kinks_are_counted_on_the_paper_run() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 2.0;
    let sens = sensitivity(&spec, &["controller.k1[0]", "saturation.tau_max[0]"]).unwrap();
    // Four law evaluations drive each of the 2000 steps (the last sample's drives nothing).
    assert_eq!(sens.kinks.evaluations, 4 * 2000);
    assert!(sens.kinks.saturated.iter().any(|&c| c > 0), "{:?}", sens.kinks);
    // Where the surge force is saturated, tau_sat[0] = +-tau_max[0]: derivative +-1 along tau_max[0].
    let (c, np) = (CHANNELS.len(), 2);
    let mut seen = false;
    for k in 0..sens.t.len() {
        let tau = sens.values[k * c + 9];
        if tau.abs() > 300.0 {
            let g = sens.grads[(k * c + 12) * np + 1];
            assert_eq!(g, tau.signum());
            assert_eq!(
                sens.grads[(k * c + 12) * np],
                0.0,
                "no derivative along the law where saturated"
            );
            seen = true;
        }
    }
    assert!(seen);
}

#[test]
fn bad_names_and_scenarios_are_refused_by_field() {
    let spec = smooth();
    let field = |e: UsvError| match e {
        UsvError::InvalidParameter { name, .. } => name,
        other => panic!("{other}"),
    };
    assert_eq!(
        field(sensitivity(&spec, &["controller.k1[0]", "controller.k9"]).unwrap_err()),
        "wrt[1]"
    );
    assert_eq!(
        field(sensitivity(&spec, &["vessel.x_u", "vessel.x_u"]).unwrap_err()),
        "wrt[1]"
    );
    assert_eq!(field(sensitivity(&spec, &["controller.k1[3]"]).unwrap_err()), "wrt[0]");
    assert_eq!(field(sensitivity(&spec, &["vessel.n_dv"]).unwrap_err()), "wrt[0]");
    // The law has no model of its own.
    assert_eq!(
        field(sensitivity(&spec, &["controller.model.x_u"]).unwrap_err()),
        "wrt[0]"
    );
    let many: Vec<String> = (0..33).map(|i| format!("p{i}")).collect();
    let many: Vec<&str> = many.iter().map(String::as_str).collect();
    assert_eq!(field(sensitivity(&spec, &many).unwrap_err()), "wrt");
    let mut earth = spec.clone();
    earth.disturbance = DisturbanceSpec::Constant {
        value: [1.0, 0.0, 0.0],
        frame: usv_dyn::disturbance::Frame::Earth,
    };
    assert_eq!(field(sensitivity(&earth, &["vessel.x_u"]).unwrap_err()), "disturbance");
    let mut zoh = spec.clone();
    zoh.timing = usv_dyn::sim::ControlTiming::ZeroOrderHold;
    assert_eq!(field(sensitivity(&zoh, &["vessel.x_u"]).unwrap_err()), "controller");
}

#[test]
fn strict_barrier_exit_is_the_plain_runs_error() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 5.0;
    if let ControllerSpec::Blf(b) = &mut spec.controller {
        b.barrier = BarrierKind::Strict;
        b.b1 = [0.2, 1.2, 0.2];
    }
    let plain = spec.run(false, None).map(drop).unwrap_err();
    let dual = sensitivity(&spec, &["controller.k1[0]"]).map(drop).unwrap_err();
    assert_eq!(plain, dual);
}

/// `x' = -a x`: `dx/da = -t x`, `dx/dx0 = e^{-a t}`, through the crate's RK4 over duals.
#[derive(Debug, Clone, Copy)]
struct Scalar(Dual<2>);

impl OdeState for Scalar {
    fn zero() -> Self {
        Scalar(Dual::constant(0.0))
    }
    fn axpy(&mut self, a: f64, x: &Self) {
        self.0 = self.0 + x.0 * a;
    }
    fn all_finite(&self) -> bool {
        self.0.v.is_finite()
    }
}

struct Decay(Dual<2>);

impl System for Decay {
    type State = Scalar;
    fn deriv(&mut self, _t: f64, x: &Scalar, dx: &mut Scalar) -> usv_dyn::Result<()> {
        dx.0 = -(self.0 * x.0);
        Ok(())
    }
}

#[test]
fn linear_decay_matches_its_closed_form_sensitivity() {
    let (a, x0, h, n) = (0.7, 1.3, 1e-3, 3000);
    let mut sys = Decay(Dual::seed(a, 0));
    let mut x = Scalar(Dual::seed(x0, 1));
    let mut rk4 = Rk4::new();
    for k in 0..n {
        rk4.step(&mut sys, k as f64 * h, h, &mut x).unwrap();
    }
    let t = n as f64 * h;
    let exact = x0 * (-a * t).exp();
    assert!((x.0.v - exact).abs() < 1e-12 * exact);
    assert!(
        (x.0.g[0] - (-t * exact)).abs() < 1e-11 * t * exact,
        "{} vs {}",
        x.0.g[0],
        -t * exact
    );
    assert!((x.0.g[1] - (-a * t).exp()).abs() < 1e-12);
}

#[test]
fn dual_operations_have_their_documented_derivatives() {
    let x = Dual::<1>::seed(0.3, 0);
    let y = Dual::<1>::seed(-1.7, 0);
    let close = |a: f64, b: f64| assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} vs {b}");
    close((x * y).g[0], 0.3 + -1.7);
    close((x / y).g[0], (-1.7 - 0.3) / (1.7 * 1.7));
    let (s, c) = x.sin_cos();
    close(s.g[0], 0.3f64.cos());
    close(c.g[0], -0.3f64.sin());
    close(x.atan().g[0], 1.0 / (1.0 + 0.09));
    close(x.sqrt().g[0], 0.5 / 0.3f64.sqrt());
    close(y.abs().g[0], -1.0);
    close(x.copysign(y).g[0], -1.0);
    close(y.copysign(x).g[0], -1.0);
    // Kinks: the documented one-sided choices.
    let zero = Dual::<1>::seed(0.0, 0);
    // d|x| = +dx at x = +-0 (the right-hand derivative): the derivative passes unchanged.
    assert_eq!(zero.abs().g[0], 1.0);
    assert_eq!((-zero).abs().g[0], -1.0);
    assert_eq!(zero.sqrt().g[0], 0.0);
    let lim = Dual::<1>::constant(0.3);
    assert_eq!(x.clamp_sym(lim).g[0], 1.0, "|x| = lim counts as inside");
    assert_eq!(y.clamp_sym(lim).g[0], 0.0);
    assert_eq!(y.clamp_sym(lim).v, -0.3);
    // Values are the f64 operations' bits.
    for (a, b) in [(0.1, 3.0), (-2.5, 1e-3), (7.0, -0.0)] {
        let (da, db) = (Dual::<2>::seed(a, 0), Dual::<2>::seed(b, 1));
        assert_eq!((da / db).v.to_bits(), (a / b).to_bits());
        assert_eq!((da * db + da).v.to_bits(), (a * b + a).to_bits());
        assert_eq!(da.sin_cos().0.v.to_bits(), Real::sin_cos(a).0.to_bits());
        assert_eq!(da.atan().v.to_bits(), Real::atan(a).to_bits());
    }
}
