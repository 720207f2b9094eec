//! Fuzzing of `ScenarioSpec`: random, including absurd, configurations (0, negative, huge, tiny,
//! NaN, ±inf in any field; every kind of reference, disturbance and controller; every option)
//! never make `validate`, `run` or `batch::run_batch` panic or hang; a run that returns `Ok`
//! holds only finite numbers (recording, metrics, events, final state); an `Err` is one of the
//! documented variants with data consistent with the spec; `validate` refuses exactly what `run`
//! refuses before running; the `record` flag and the thread count change nothing computed; and a
//! pre-set cancel flag stops a valid run at its first check.
//!
//! Every case runs on a helper thread under a watchdog, so a hang fails the test (after
//! `WATCHDOG`) instead of blocking it; accepted cases take at most `MAX_CASE_STEPS` RK4 steps.
//!
//! Known bugs are pinned by the `#[ignore = "bug: ..."]` tests at the end of the file (run them
//! with `-- --ignored`). The properties step around exactly their signatures, so that they keep
//! guarding everything else: `TOLERATE_KNOWN_BUGS` (set it to `false` once the sim.rs bugs are
//! fixed) and the `gauss_markov_knots` bound (drop it once the disturbance.rs bug is fixed).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use usv_dyn::controller::{AlgebraicLoop, AntiWindup, EpsDeltaSign, PidGains};
use usv_dyn::disturbance::Frame;
use usv_dyn::guidance::{ModelStart, Switching};
use usv_dyn::sim::{ControlTiming, Recording, SimConfig};
use usv_dyn::spec::{
    BacksteppingSpec, BarrierKind, ControllerSpec, CurrentSpec, DisturbanceSpec, GaussMarkovSpec, LookaheadKind,
    LosKind, MpcSpec, PidSpec, PseudoInverseKind, ReferenceSpec, ScenarioSpec, SpecRun, SpectrumKind, SpeedProfileKind,
    WavesSpec, WaypointsSpec, WindSpec,
};
use usv_dyn::vessel::{CoriolisForm, VesselParams};
use usv_dyn::{Signal, UsvError};

/// Proptest cases of the main property (about 10 s in a debug build on a 2-core machine).
/// Raise it locally for a long fuzzing session (e.g. 40000 cases in a release build: 30 s).
const CASES: u32 = 384;
/// Cases with more steps than this are skipped (`prop_assume`), so that each case is fast.
const MAX_CASE_STEPS: u64 = 20_000;
/// A case that takes longer than this is reported as a hang.
const WATCHDOG: Duration = Duration::from_secs(30);
/// Number of `f64` slots a case can mutate (more than the largest spec has).
const SLOTS: usize = 160;

// ---------------------------------------------------------------------------------------------
// Strategies.

/// Values that break naive code: zeros, signs, extremes, non-finite, subnormal, plus ordinary ones.
fn weird() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        Just(-1e-300),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(1.0),
        Just(-1.0),
        -10.0f64..10.0,
        -1e6f64..1e6,
        any::<f64>(),
    ]
}

/// How one slot of the spec changes.
#[derive(Debug, Clone, Copy)]
enum Mutation {
    Set(f64),
    /// Multiply by `10^e`.
    Scale(f64),
    Negate,
}

impl Mutation {
    fn apply(self, x: &mut f64) {
        match self {
            Mutation::Set(v) => *x = v,
            Mutation::Scale(e) => *x *= 10f64.powf(e),
            Mutation::Negate => *x = -*x,
        }
    }
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => weird().prop_map(Mutation::Set),
        2 => (-8.0f64..8.0).prop_map(Mutation::Scale),
        1 => Just(Mutation::Negate),
    ]
}

/// Per-slot mutation probability: most cases change few fields, so that some of them run.
fn rate() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(0.01), Just(0.03), Just(0.1), Just(0.3), Just(1.0)]
}

#[derive(Debug, Clone)]
struct Knobs {
    preset: u8,
    coriolis: CoriolisForm,
    timing: ControlTiming,
    reference: u8,
    disturbance: u8,
    frame: Frame,
    seed: u64,
    /// Sea: which parts are present, the spectrum, the number of wave components.
    sea_current: bool,
    sea_waves: Option<SpectrumKind>,
    sea_random: bool,
    components: usize,
    /// 0 = BLF, 1 = QLF, 2 = PID.
    controller: u8,
    feedforward: bool,
    anti_windup: AntiWindup,
    barrier: BarrierKind,
    pseudo_inverse: PseudoInverseKind,
    algebraic_loop: AlgebraicLoop,
    eps_delta_sign: EpsDeltaSign,
    /// `None`: the controller uses the plant's parameters; `Some(preset)`: its own model.
    model: Option<u8>,
    record_every: u64,
    record: bool,
}

fn knobs() -> impl Strategy<Value = Knobs> {
    (
        (
            0u8..2,
            prop_oneof![Just(CoriolisForm::SkewSymmetric), Just(CoriolisForm::Printed)],
            prop_oneof![Just(ControlTiming::Continuous), Just(ControlTiming::ZeroOrderHold)],
            0u8..4,
            0u8..5,
            prop_oneof![Just(Frame::Body), Just(Frame::Earth)],
            any::<u64>(),
        ),
        (
            any::<bool>(),
            prop_oneof![
                1 => Just(None),
                2 => Just(Some(SpectrumKind::Jonswap)),
                2 => Just(Some(SpectrumKind::PiersonMoskowitz)),
            ],
            any::<bool>(),
            prop_oneof![8 => 1usize..=64, 1 => Just(0usize), 1 => Just(256usize), 1 => Just(257usize), 1 => any::<usize>()],
        ),
        (
            0u8..3,
            any::<bool>(),
            prop_oneof![Just(AntiWindup::Clamping), Just(AntiWindup::None)],
            prop_oneof![Just(BarrierKind::Strict), Just(BarrierKind::Guarded)],
            prop_oneof![Just(PseudoInverseKind::Exact), Just(PseudoInverseKind::Damped)],
            prop_oneof![Just(AlgebraicLoop::ImplicitNominal), Just(AlgebraicLoop::PreviousStep)],
            prop_oneof![Just(EpsDeltaSign::Printed), Just(EpsDeltaSign::Corrected)],
            prop_oneof![3 => Just(None), 1 => (0u8..2).prop_map(Some)],
            prop_oneof![8 => 1u64..50, 1 => Just(0u64), 1 => Just(u64::MAX), 1 => any::<u64>()],
            any::<bool>(),
        ),
    )
        .prop_map(
            |(
                (preset, coriolis, timing, reference, disturbance, frame, seed),
                (sea_current, sea_waves, sea_random, components),
                (
                    controller,
                    feedforward,
                    anti_windup,
                    barrier,
                    pseudo_inverse,
                    algebraic_loop,
                    eps_delta_sign,
                    model,
                    record_every,
                    record,
                ),
            )| Knobs {
                preset,
                coriolis,
                timing,
                reference,
                disturbance,
                frame,
                seed,
                sea_current,
                sea_waves,
                sea_random,
                components,
                controller,
                feedforward,
                anti_windup,
                barrier,
                pseudo_inverse,
                algebraic_loop,
                eps_delta_sign,
                model,
                record_every,
                record,
            },
        )
}

/// `(duration, dt)`: mostly a short run of a few hundred steps, sometimes absurd.
fn grid() -> impl Strategy<Value = (f64, f64)> {
    let duration = prop_oneof![8 => 0.01f64..3.0, 1 => weird()];
    let steps = prop_oneof![8 => 1u64..300, 1 => 300u64..MAX_CASE_STEPS];
    let dt = prop_oneof![8 => Just(None), 1 => weird().prop_map(Some)];
    (duration, steps, dt).prop_map(|(d, n, dt)| (d, dt.unwrap_or(d / n as f64)))
}

fn gauss_markov(seed: u64) -> GaussMarkovSpec {
    GaussMarkovSpec {
        seed,
        h_m: 5.0,
        sigma: [3.0, 3.0, 0.5],
        t_corr: 2.0,
        dt_knot: 0.05,
    }
}

fn gauss_markov_slots(g: &mut GaussMarkovSpec) -> Vec<&mut f64> {
    let GaussMarkovSpec {
        h_m,
        sigma,
        t_corr,
        dt_knot,
        ..
    } = g;
    let mut v = vec![h_m];
    v.extend(sigma.iter_mut());
    v.extend([t_corr, dt_knot]);
    v
}

fn preset(i: u8) -> VesselParams {
    if i == 0 {
        VesselParams::cybership2_paper()
    } else {
        VesselParams::cybership2_skjetne2004()
    }
}

/// A spec from the knobs (before mutation of its numbers).
fn base_spec(k: &Knobs, (duration, dt): (f64, f64)) -> ScenarioSpec {
    let mut s = ScenarioSpec::paper();
    s.name = "fuzz".into();
    s.duration = duration;
    s.dt = dt;
    s.record_every = k.record_every;
    s.timing = k.timing;
    s.vessel.params = preset(k.preset);
    s.vessel.coriolis = k.coriolis;
    s.reference = match k.reference {
        0 => ReferenceSpec::Paper {
            ax: 4.0,
            ay: 1.4,
            w: 0.5,
        },
        1 => ReferenceSpec::Circle {
            center: [0.0, 0.0],
            radius: 2.0,
            omega: 0.2,
            phase: 0.0,
        },
        2 => ReferenceSpec::Line {
            start: [0.0, 1.0],
            heading: 0.1,
            speed: 0.5,
        },
        // Waypoints, with the options picked by bits of the seed.
        _ => ReferenceSpec::Waypoints(WaypointsSpec {
            guidance: if k.seed & 1 == 0 { LosKind::Los } else { LosKind::Ilos },
            lookahead_kind: if k.seed & 2 == 0 {
                LookaheadKind::Constant
            } else {
                LookaheadKind::CrossTrack
            },
            speed_profile: if k.seed & 4 == 0 {
                SpeedProfileKind::Constant
            } else {
                SpeedProfileKind::SlowDown
            },
            switching: if k.seed & 8 == 0 {
                Switching::Circle
            } else {
                Switching::AlongTrack
            },
            model_start: if k.seed & 16 == 0 {
                ModelStart::Vessel
            } else {
                ModelStart::Command
            },
            ..WaypointsSpec::lawnmower()
        }),
    };
    s.disturbance = match k.disturbance {
        0 => DisturbanceSpec::None,
        1 => DisturbanceSpec::Constant {
            value: [1.0, 1.0, 0.1],
            frame: k.frame,
        },
        2 => DisturbanceSpec::Sinusoidal {
            amplitude: [1.0, 1.0, 0.1],
            omega: [0.5, 0.5, 0.5],
            phase: [0.0, 0.0, 0.0],
            frame: k.frame,
        },
        3 => DisturbanceSpec::GaussMarkov(gauss_markov(k.seed)),
        _ => DisturbanceSpec::Sea {
            current: k.sea_current.then_some(CurrentSpec {
                velocity: [0.1, 0.05],
                amplitude: 0.2,
                period: 60.0,
            }),
            waves: k.sea_waves.map(|spectrum| WavesSpec {
                spectrum,
                gamma: 3.3,
                hs: 0.05,
                tp: 1.2,
                direction: 0.3,
                gain: [200.0, 400.0, 40.0],
                components: k.components,
                omega_range: [2.0, 16.0],
                seed: k.seed,
            }),
            random: k.sea_random.then_some(gauss_markov(k.seed ^ 1)),
            // Wind rides on the sea-current flag (one more optional part).
            wind: k.sea_current.then_some(WindSpec {
                mean: 2.0,
                direction: 0.5,
                gust_sigma: 0.5,
                gust_t_corr: 3.0,
                seed: k.seed ^ 2,
                rho_a: 1.226,
                areas: [0.03, 0.12],
                length: 1.255,
                coefficients: [0.6, 0.9, 0.1],
            }),
        },
    };
    let mut b = BacksteppingSpec::paper();
    b.barrier = k.barrier;
    b.pseudo_inverse = k.pseudo_inverse;
    b.algebraic_loop = k.algebraic_loop;
    b.eps_delta_sign = k.eps_delta_sign;
    b.model = k.model.map(preset);
    let g = PidGains::cybership2(5.0);
    s.controller = match k.controller {
        0 => ControllerSpec::Blf(b),
        1 => ControllerSpec::Qlf(b),
        _ => ControllerSpec::Pid(PidSpec {
            kp: g.kp.into(),
            ki: g.ki.into(),
            kd: g.kd.into(),
            feedforward: k.feedforward,
            anti_windup: k.anti_windup,
            b1: b.b1,
            b2: b.b2,
            model: b.model,
        }),
    };
    s
}

fn vessel_slots(p: &mut VesselParams) -> [&mut f64; 23] {
    let VesselParams {
        m,
        iz,
        xg,
        x_du,
        y_dv,
        y_dr,
        n_dv,
        n_dr,
        x_u,
        x_uu,
        x_uuu,
        y_v,
        y_vv,
        y_rv,
        y_r,
        y_vr,
        y_rr,
        n_v,
        n_vv,
        n_rv,
        n_r,
        n_vr,
        n_rr,
    } = p;
    [
        m, iz, xg, x_du, y_dv, y_dr, n_dv, n_dr, x_u, x_uu, x_uuu, y_v, y_vv, y_rv, y_r, y_vr, y_rr, n_v, n_vv, n_rv,
        n_r, n_vr, n_rr,
    ]
}

/// Every number of the spec except the time grid, in a fixed order.
fn slots(s: &mut ScenarioSpec) -> Vec<&mut f64> {
    let mut v: Vec<&mut f64> = Vec::with_capacity(SLOTS);
    v.extend(vessel_slots(&mut s.vessel.params));
    v.extend(s.initial.eta.iter_mut());
    v.extend(s.initial.nu.iter_mut());
    v.extend(s.saturation.tau_max.iter_mut());
    match &mut s.reference {
        ReferenceSpec::Paper { ax, ay, w } => v.extend([ax, ay, w]),
        ReferenceSpec::Circle {
            center,
            radius,
            omega,
            phase,
        } => {
            v.extend(center.iter_mut());
            v.extend([radius, omega, phase]);
        }
        ReferenceSpec::Line { start, heading, speed } => {
            v.extend(start.iter_mut());
            v.extend([heading, speed]);
        }
        ReferenceSpec::Waypoints(w) => {
            let WaypointsSpec {
                points,
                speed,
                slow_down_distance,
                ilos_gain,
                lookahead,
                lookahead_min,
                lookahead_gamma,
                acceptance_radius,
                model_omega,
                model_zeta,
                ..
            } = w;
            v.extend(points.iter_mut().flat_map(|p| p.iter_mut()));
            v.extend([
                speed,
                slow_down_distance,
                ilos_gain,
                lookahead,
                lookahead_min,
                lookahead_gamma,
            ]);
            v.push(acceptance_radius);
            v.extend(model_omega.iter_mut());
            v.extend(model_zeta.iter_mut());
        }
    }
    match &mut s.disturbance {
        DisturbanceSpec::None => {}
        DisturbanceSpec::Constant { value, .. } => v.extend(value.iter_mut()),
        DisturbanceSpec::Sinusoidal {
            amplitude,
            omega,
            phase,
            ..
        } => {
            v.extend(amplitude.iter_mut());
            v.extend(omega.iter_mut());
            v.extend(phase.iter_mut());
        }
        DisturbanceSpec::GaussMarkov(g) => v.extend(gauss_markov_slots(g)),
        DisturbanceSpec::Sea {
            current,
            waves,
            random,
            wind,
        } => {
            if let Some(WindSpec {
                mean,
                direction,
                gust_sigma,
                gust_t_corr,
                rho_a,
                areas,
                length,
                coefficients,
                ..
            }) = wind
            {
                v.extend([mean, direction, gust_sigma, gust_t_corr, rho_a, length]);
                v.extend(areas.iter_mut());
                v.extend(coefficients.iter_mut());
            }
            if let Some(CurrentSpec {
                velocity,
                amplitude,
                period,
            }) = current
            {
                v.extend(velocity.iter_mut());
                v.extend([amplitude, period]);
            }
            if let Some(WavesSpec {
                gamma,
                hs,
                tp,
                direction,
                gain,
                omega_range,
                ..
            }) = waves
            {
                v.extend([gamma, hs, tp, direction]);
                v.extend(gain.iter_mut());
                v.extend(omega_range.iter_mut());
            }
            if let Some(g) = random {
                v.extend(gauss_markov_slots(g));
            }
        }
    }
    let model = match &mut s.controller {
        ControllerSpec::Blf(b) | ControllerSpec::Qlf(b) => {
            let BacksteppingSpec {
                k1,
                k2,
                b1,
                b2,
                gamma0,
                beta0,
                eps,
                delta,
                kappa_hat0,
                mu_hat0,
                rho,
                margin,
                leakage,
                model,
                ..
            } = b;
            for a in [k1, k2, b1, b2] {
                v.extend(a.iter_mut());
            }
            v.extend([gamma0, beta0, eps, delta, kappa_hat0, mu_hat0, rho, margin, leakage]);
            model
        }
        ControllerSpec::Pid(p) => {
            let PidSpec {
                kp,
                ki,
                kd,
                b1,
                b2,
                model,
                ..
            } = p;
            for a in [kp, ki, kd, b1, b2] {
                v.extend(a.iter_mut());
            }
            model
        }
        ControllerSpec::Mpc(m) => {
            let MpcSpec {
                sample_time,
                q_eta,
                q_nu,
                r,
                b1,
                b2,
                slack_l1,
                slack_l2,
                rate_max,
                tol,
                model,
                ..
            } = m;
            for a in [q_eta, q_nu, r, b1, b2, rate_max] {
                v.extend(a.iter_mut());
            }
            v.extend([sample_time, slack_l1, slack_l2, tol]);
            model
        }
    };
    if let Some(p) = model {
        v.extend(vessel_slots(p));
    }
    assert!(v.len() <= SLOTS, "{} slots", v.len());
    v
}

fn mutate(s: &mut ScenarioSpec, rate: f64, muts: &[(f64, Mutation)]) {
    for (x, (u, m)) in slots(s).into_iter().zip(muts) {
        if *u < rate {
            m.apply(x);
        }
    }
}

fn spec() -> impl Strategy<Value = (ScenarioSpec, bool)> {
    (
        knobs(),
        grid(),
        rate(),
        proptest::collection::vec((0.0f64..1.0, mutation()), SLOTS),
    )
        .prop_map(|(k, g, r, muts)| {
            let mut s = base_spec(&k, g);
            mutate(&mut s, r, &muts);
            (s, k.record)
        })
}

// ---------------------------------------------------------------------------------------------
// Running a case.

/// Steps a run of this grid takes, if the grid is valid (the engine's own rule).
fn planned_steps(s: &ScenarioSpec) -> Option<u64> {
    let mut cfg = SimConfig::new(s.dt, s.duration);
    cfg.record_every = s.record_every.max(1);
    cfg.steps().ok()
}

/// Largest knot index a Gauss–Markov disturbance reaches in this run (`0` for other kinds).
/// The process is advanced knot by knot, so the work is proportional to it (see the ignored
/// `gauss_markov_with_tiny_dt_knot_returns_promptly`).
fn gauss_markov_knots(s: &ScenarioSpec) -> f64 {
    let g = match &s.disturbance {
        DisturbanceSpec::GaussMarkov(g) => g,
        DisturbanceSpec::Sea { random: Some(g), .. } => g,
        _ => return 0.0,
    };
    if g.dt_knot.is_finite() && g.dt_knot > 0.0 {
        (s.duration.abs() + s.dt.abs()) / g.dt_knot
    } else {
        0.0
    }
}

#[derive(Debug)]
struct Case {
    validate: Result<(), UsvError>,
    run: Result<SpecRun, UsvError>,
    /// The same run with the other `record` flag: for successful runs of at most 2000 steps, and
    /// for every successful metrics-only run (so that a recording is always at hand).
    twin: Option<Result<SpecRun, UsvError>>,
    /// The run with its cancel flag already set.
    cancelled: Result<SpecRun, UsvError>,
}

/// Run `f` on a helper thread; a panic or a run longer than `WATCHDOG` fails the case.
fn guarded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let out = catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
            p.downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "non-string panic".into())
        });
        let _ = tx.send(out);
    });
    match rx.recv_timeout(WATCHDOG) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(msg)) => Err(TestCaseError::fail(format!("panicked: {msg}"))),
        Err(_) => Err(TestCaseError::fail(format!("no answer within {WATCHDOG:?} (hang)"))),
    }
}

fn run_case(spec: ScenarioSpec, record: bool) -> Result<Case, TestCaseError> {
    guarded(move || {
        let validate = spec.validate();
        let run = spec.run(record, None);
        let twin = match (&run, planned_steps(&spec)) {
            (Ok(_), Some(n)) if n <= 2000 || !record => Some(spec.run(!record, None)),
            _ => None,
        };
        let cancelled = spec.run(false, Some(&AtomicBool::new(true)));
        Case {
            validate,
            run,
            twin,
            cancelled,
        }
    })
}

fn all_finite(xs: &[f64]) -> bool {
    xs.iter().all(|v| v.is_finite())
}

/// Field paths the engine may name in an `InvalidParameter`.
const FIELD_PREFIXES: [&str; 10] = [
    "duration",
    "dt",
    "record_every",
    "t0",
    "vessel.",
    "initial.",
    "saturation.",
    "reference", // also `reference` itself (a reference not finite at t0)
    "disturbance.",
    "controller.",
];

/// The error is a documented variant whose data is consistent with the spec.
fn check_error(spec: &ScenarioSpec, e: &UsvError) -> Result<(), TestCaseError> {
    let message = e.to_string();
    prop_assert!(!message.is_empty());
    // The backstepping spec and whether its barrier terms are on (BLF); `None` for PID.
    let (bs, blf) = match &spec.controller {
        ControllerSpec::Blf(b) => (Some(b), true),
        ControllerSpec::Qlf(b) => (Some(b), false),
        ControllerSpec::Pid(_) | ControllerSpec::Mpc(_) => (None, false),
    };
    let t_max = spec.duration + spec.dt;
    match e {
        UsvError::InvalidParameter { name, reason, .. } => {
            prop_assert!(
                FIELD_PREFIXES.iter().any(|p| name.starts_with(p)),
                "unexpected field path `{}` ({})",
                name,
                message
            );
            prop_assert!(!reason.is_empty(), "{}", message);
        }
        UsvError::ConstraintViolated {
            t,
            signal,
            value,
            bound,
        } => {
            let b = match bs {
                Some(b) if blf && b.barrier == BarrierKind::Strict => b,
                _ => {
                    return Err(TestCaseError::fail(format!(
                        "constraint exit outside strict BLF mode: {message}"
                    )))
                }
            };
            prop_assert!(value.is_finite() && value.abs() >= *bound, "{}", message);
            let expected = match signal {
                Signal::Z1(i) => b.b1[*i],
                Signal::Z2(i) => b.b2[*i],
            };
            prop_assert_eq!(bound.to_bits(), expected.to_bits(), "{}", message);
            prop_assert!(*t >= 0.0 && *t <= t_max, "{}", message);
        }
        UsvError::NonFinite { t, what } => {
            prop_assert!(!what.is_empty(), "{}", message);
            prop_assert!(*t >= 0.0 && *t <= t_max, "{}", message);
        }
        UsvError::Singular { t, .. } => {
            prop_assert!(
                bs.is_some_and(|b| b.algebraic_loop == AlgebraicLoop::ImplicitNominal),
                "singular solve outside the implicit-nominal backstepping law: {}",
                message
            );
            prop_assert!(*t >= 0.0 && *t <= t_max, "{}", message);
        }
        UsvError::ResourceLimit { needed, limit, .. } => {
            prop_assert!(needed > limit, "{}", message);
        }
        UsvError::Cancelled { .. } => {
            prop_assert!(false, "cancelled without a cancel flag: {}", message);
        }
        UsvError::External { .. } => {
            prop_assert!(false, "a built-in scenario has no user-supplied law: {}", message);
        }
    }
    Ok(())
}

fn metric_values(r: &SpecRun) -> Vec<(&'static str, f64)> {
    let m = &r.metrics;
    let mut v = Vec::new();
    for (name, x) in [
        ("max_abs_z1", &m.max_abs_z1),
        ("max_abs_z2", &m.max_abs_z2),
        ("rms_z1_second_half", &m.rms_z1_second_half),
        ("rms_z2_second_half", &m.rms_z2_second_half),
        ("saturation_fraction", &m.saturation_fraction),
        ("max_abs_tau_sat", &m.max_abs_tau_sat),
    ] {
        v.extend(x.iter().map(|&x| (name, x)));
    }
    v.push(("thrust_integral", m.thrust_integral));
    if let Some(p) = &m.cross_track {
        v.push(("rms_cross_track", p.rms_cross_track));
        v.push(("max_abs_cross_track", p.max_abs_cross_track));
        v.push(("rms_along_track", p.rms_along_track));
    }
    v
}

/// While the bugs pinned below are open, the main properties tolerate their exact signatures
/// (and only those). Set to `false` once they are fixed.
const TOLERATE_KNOWN_BUGS: bool = false;

/// Known bug 1 (see `rms_metrics_do_not_overflow_on_a_finite_run`): `rms_*` sums squares and
/// `thrust_integral` sums `|tau_sat|` without scaling, so finite but huge (> ~1e150) errors or
/// forces overflow to `inf` (and `inf * 0 = NaN` for the zero-weight last sample). True iff every
/// non-finite metric is explained so.
fn known_metrics_overflow(r: &SpecRun) -> bool {
    let m = &r.metrics;
    let huge = 1e150;
    let ok = |rms: f64, max: f64| rms.is_finite() || (max.is_finite() && max > huge);
    (0..3).all(|i| ok(m.rms_z1_second_half[i], m.max_abs_z1[i]) && ok(m.rms_z2_second_half[i], m.max_abs_z2[i]))
        && (m.thrust_integral.is_finite() || m.max_abs_tau_sat.iter().any(|&x| x.is_finite() && x > huge))
}

/// The recorded arrays, with their names and row widths.
fn recorded(rec: &Recording) -> [(&'static str, &Vec<f64>, usize); 11] {
    [
        ("t", &rec.t, 1),
        ("eta", &rec.eta, 3),
        ("nu", &rec.nu, 3),
        ("eta_d", &rec.eta_d, 3),
        ("nu_d", &rec.nu_d, 3),
        ("z1", &rec.z1, 3),
        ("z2", &rec.z2, 3),
        ("alpha", &rec.alpha, 3),
        ("tau", &rec.tau, 3),
        ("tau_sat", &rec.tau_sat, 3),
        ("xc", &rec.xc, rec.xc_dim),
    ]
}

/// The first non-finite recorded value: `(array, row, value)`.
fn first_non_finite(rec: &Recording) -> Option<(&'static str, usize, f64)> {
    recorded(rec).into_iter().find_map(|(name, a, w)| {
        a.iter()
            .position(|v| !v.is_finite())
            .map(|k| (name, k / w.max(1), a[k]))
    })
}

/// Known bug 2 (see `the_last_sample_is_checked_for_finiteness`): the control output at the
/// final time is recorded and accumulated but never checked. True iff the only non-finite
/// recorded values are control outputs (`z1, z2, alpha, tau, tau_sat`) of the last sample.
fn known_last_sample_unchecked(rec: &Recording) -> bool {
    let last = rec.len().saturating_sub(1);
    let outputs = ["z1", "z2", "alpha", "tau", "tau_sat"];
    recorded(rec).into_iter().all(|(name, a, w)| {
        a.iter()
            .enumerate()
            .all(|(k, v)| v.is_finite() || (outputs.contains(&name) && k / w.max(1) == last))
    })
}

/// A successful run holds only finite numbers and has the shape its config says. `rec` is a
/// recording of the same run (its own, or its twin's).
fn check_ok(spec: &ScenarioSpec, record: bool, r: &SpecRun, rec: Option<&Recording>) -> Result<(), TestCaseError> {
    let n = planned_steps(spec).expect("a run that succeeded has a valid grid");
    prop_assert_eq!(r.steps, n);
    prop_assert!(r.t_end.is_finite());
    prop_assert!(all_finite(r.final_eta.as_slice()), "final eta {:?}", r.final_eta);
    prop_assert!(all_finite(r.final_nu.as_slice()), "final nu {:?}", r.final_nu);
    prop_assert!(all_finite(&r.final_xc), "final xc {:?}", r.final_xc);
    prop_assert_eq!(r.recording.is_some(), record);
    let mut last_sample_bug = false;
    if let Some(rec) = rec {
        let mut cfg = SimConfig::new(spec.dt, spec.duration);
        cfg.record_every = spec.record_every;
        let samples = cfg.samples().expect("valid grid") as usize;
        prop_assert_eq!(rec.len(), samples);
        for (name, a, w) in recorded(rec) {
            prop_assert_eq!(a.len(), samples * w, "length of {}", name);
        }
        // Path errors: one finite value per sample for waypoint guidance, none otherwise.
        let guided = matches!(spec.reference, ReferenceSpec::Waypoints(_));
        for a in [&rec.cross_track, &rec.along_track] {
            prop_assert_eq!(a.len(), if guided { samples } else { 0 });
            prop_assert!(all_finite(a), "path errors {:?}", a);
        }
        prop_assert_eq!(r.metrics.cross_track.is_some(), guided);
        prop_assert_eq!(r.waypoints.is_some(), guided);
        if let Some((name, row, v)) = first_non_finite(rec) {
            last_sample_bug = TOLERATE_KNOWN_BUGS && known_last_sample_unchecked(rec);
            prop_assert!(
                last_sample_bug,
                "recorded {}[{}] = {} (of {} samples) without an error",
                name,
                row,
                v,
                samples
            );
        }
    }
    let bad: Vec<_> = metric_values(r).into_iter().filter(|(_, x)| !x.is_finite()).collect();
    if !bad.is_empty() {
        prop_assert!(
            TOLERATE_KNOWN_BUGS && (last_sample_bug || known_metrics_overflow(r)),
            "non-finite metrics without an error: {:?}",
            bad
        );
    }
    if let Some(events) = &r.events {
        for e in events {
            prop_assert!(e.max_abs.is_finite() || last_sample_bug, "{:?}", e);
            prop_assert!(e.time_outside.is_finite() && e.time_guarded.is_finite(), "{:?}", e);
            prop_assert!(e.time_guarded >= 0.0 && e.time_guarded <= r.t_end + spec.dt, "{:?}", e);
            prop_assert!(e.time_outside >= 0.0 && e.time_outside <= r.t_end + spec.dt, "{:?}", e);
            prop_assert_eq!(e.first_t.is_some(), e.last_t.is_some());
            if let (Some(a), Some(b)) = (e.first_t, e.last_t) {
                prop_assert!(a <= b && a.is_finite() && b.is_finite(), "{:?}", e);
            }
        }
    }
    Ok(())
}

/// Errors compare by their debug text (a NaN in them is then equal to itself).
fn same_error(a: &UsvError, b: &UsvError) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn check_case(spec: &ScenarioSpec, record: bool, case: &Case) -> Result<(), TestCaseError> {
    // A run cancelled before it starts stops at its first check (t0 = 0), after the same input
    // checks as any run.
    match (&case.validate, &case.cancelled) {
        (Ok(()), Err(UsvError::Cancelled { t })) => prop_assert_eq!(*t, 0.0),
        (Err(e), Err(c)) => prop_assert!(same_error(e, c), "validate: {:?}, cancelled run: {:?}", e, c),
        (v, c) => prop_assert!(false, "validate: {:?}, pre-cancelled run: {:?}", v, c),
    }
    if let Err(e) = &case.validate {
        check_error(spec, e)?;
        // validate() is run() without the run: the same inputs are refused with the same error.
        match &case.run {
            Err(r) => prop_assert!(same_error(e, r), "validate: {:?}, run: {:?}", e, r),
            Ok(_) => prop_assert!(false, "validate failed ({}) but run succeeded", e),
        }
    }
    match &case.run {
        Ok(r) => {
            let twin = case.twin.as_ref();
            let rec = r
                .recording
                .as_ref()
                .or_else(|| twin.and_then(|t| t.as_ref().ok()).and_then(|t| t.recording.as_ref()));
            check_ok(spec, record, r, rec)?;
            if let Some(twin) = twin {
                // Recording or not changes what is kept, not what is computed.
                match twin {
                    Ok(t) => {
                        prop_assert_eq!(format!("{:?}", t.metrics), format!("{:?}", r.metrics));
                        prop_assert_eq!(format!("{:?}", t.events), format!("{:?}", r.events));
                        prop_assert_eq!(t.final_eta, r.final_eta);
                        prop_assert_eq!(&t.final_xc, &r.final_xc);
                    }
                    Err(e) => {
                        // Only the recording itself may be refused.
                        prop_assert!(matches!(e, UsvError::ResourceLimit { .. }), "twin failed: {}", e);
                    }
                }
            }
        }
        Err(e) => {
            check_error(spec, e)?;
            if case.validate.is_ok() {
                // Everything validate checks passed, so the failure happened in the run (or
                // sizing the recording), never an input check.
                prop_assert!(
                    !matches!(e, UsvError::InvalidParameter { .. }),
                    "run refused an input validate accepted: {}",
                    e
                );
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The properties.

proptest! {
    #![proptest_config(ProptestConfig {
        cases: CASES,
        max_global_rejects: 4 * CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// `validate` and `run` never panic or hang; `Ok` means finite; `Err` is documented.
    #[test]
    fn any_spec_runs_or_fails_cleanly((spec, record) in spec()) {
        if let Some(n) = planned_steps(&spec) {
            prop_assume!(n <= MAX_CASE_STEPS);
        }
        // Known bug: a Gauss-Markov disturbance costs one step per knot (ignored test below).
        prop_assume!(gauss_markov_knots(&spec) <= 1e5);
        let case = run_case(spec.clone(), record)?;
        check_case(&spec, record, &case)?;
    }

    /// Scenarios near the paper's (every number within a factor 10 of its value, signs kept):
    /// these must mostly run, so the property above is not only exercising input checks.
    #[test]
    fn near_paper_specs_run_or_fail_cleanly(
        k in knobs(),
        factors in proptest::collection::vec(-1.0f64..1.0, SLOTS),
        steps in 1u64..200,
    ) {
        let mut spec = base_spec(&k, (0.5, 0.5 / steps as f64));
        spec.record_every = spec.record_every.max(1);
        for (x, f) in slots(&mut spec).into_iter().zip(&factors) {
            *x *= 10f64.powf(*f);
        }
        let case = run_case(spec.clone(), k.record)?;
        check_case(&spec, k.record, &case)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// `run_batch` over random specs: no panic, results in input order and identical to single
    /// runs whatever the thread count; a pre-set cancel flag cancels every run that would start.
    #[test]
    fn batches_of_random_specs_match_single_runs(
        cases in proptest::collection::vec(spec(), 1..6),
        threads in 1usize..4,
        record in any::<bool>(),
    ) {
        let specs: Vec<ScenarioSpec> = cases
            .into_iter()
            .map(|(s, _)| s)
            .filter(|s| !matches!(planned_steps(s), Some(n) if n > 2000) && gauss_markov_knots(s) <= 1e5)
            .collect();
        let (batch, single, cancelled) = guarded(move || {
            let batch = usv_dyn::batch::run_batch(&specs, threads, record, None, None);
            let single: Vec<_> = specs.iter().map(|s| s.run(record, None)).collect();
            let cancelled = usv_dyn::batch::run_batch(&specs, threads, false, Some(&AtomicBool::new(true)), None);
            (batch, single, cancelled)
        })?;
        match batch {
            Ok(results) => {
                prop_assert_eq!(results.len(), single.len());
                for (b, s) in results.iter().zip(&single) {
                    prop_assert_eq!(format!("{b:?}"), format!("{s:?}"));
                }
            }
            Err(e) => prop_assert!(matches!(e, UsvError::ResourceLimit { .. }), "batch refused: {}", e),
        }
        let cancelled = cancelled.expect("a metrics-only batch is never refused");
        for r in &cancelled {
            prop_assert!(matches!(r, Err(UsvError::Cancelled { .. })), "{:?}", r.as_ref().map(|_| ()));
        }
    }
}

/// The generators are not degenerate: a fixed-seed sample of cases reaches every outcome.
#[test]
fn the_fuzzer_reaches_every_outcome() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(Config::default().rng_algorithm),
    );
    let strategy = spec();
    let (mut ok, mut invalid, mut numeric, mut resource) = (0, 0, 0, 0);
    // Bounded by a case count, not by wall-clock time, so a loaded machine gives the same answer.
    const MAX_CASES: u32 = 5_000; // 522 are needed with the deterministic RNG
    let mut cases = 0;
    while cases < MAX_CASES && (ok < 5 || invalid < 5 || numeric < 1 || resource < 1) {
        cases += 1;
        let (spec, _) = strategy.new_tree(&mut runner).unwrap().current();
        match planned_steps(&spec) {
            Some(n) if n > 2000 => continue,
            _ => {}
        }
        if gauss_markov_knots(&spec) > 1e5 {
            continue;
        }
        match spec.run(false, None) {
            Ok(_) => ok += 1,
            Err(UsvError::InvalidParameter { .. }) => invalid += 1,
            Err(UsvError::ResourceLimit { .. }) => resource += 1,
            Err(_) => numeric += 1,
        }
    }
    assert!(
        ok >= 5 && invalid >= 5 && numeric >= 1 && resource >= 1,
        "ok {ok}, invalid {invalid}, numerical {numeric}, resource {resource} after {cases} cases"
    );
    eprintln!("every outcome reached after {cases} cases");
}

// ---------------------------------------------------------------------------------------------
// Regressions: bugs this fuzzer found (all fixed; each test failed before its fix).

/// The paper's scenario at a coarse step (4 RK4 steps of 0.25 s): the state stays finite (|u| ~
/// 1.7e136 at t = 1 s), `run` returns `Ok`, but the control output of the final sample is NaN:
/// the recording's last `tau` row is `[NaN, NaN, NaN]` and `thrust_integral` is NaN. The loop in
/// `Simulation::run` (sim.rs) evaluates the law at the last step, records and accumulates it, and
/// breaks before `deriv_with`, the only place `tau` is checked.
#[test]
fn the_last_sample_is_checked_for_finiteness() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 1.0;
    spec.dt = 0.25;
    spec.record_every = 1;
    match spec.run(true, None) {
        Err(e) => assert!(matches!(e, UsvError::NonFinite { .. }), "{e}"),
        Ok(r) => {
            let rec = r.recording.as_ref().unwrap();
            assert_eq!(first_non_finite(rec), None, "Ok, but a recorded value is not finite");
            let bad: Vec<_> = metric_values(&r).into_iter().filter(|(_, x)| !x.is_finite()).collect();
            assert!(bad.is_empty(), "Ok, but metrics are not finite: {bad:?}");
        }
    }
}

/// A guarded-barrier run that starts far from the reference: every state stays finite and the
/// run returns `Ok`, but `rms_z1_second_half[0]` is `inf` (the mean of squares of ~1e200).
#[test]
fn rms_metrics_do_not_overflow_on_a_finite_run() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 0.5;
    spec.initial.eta = [1e200, 1.0, 0.0];
    let r = spec.run(true, None).expect("the guarded run completes");
    assert_eq!(
        first_non_finite(r.recording.as_ref().unwrap()),
        None,
        "the recording is finite"
    );
    assert!(r.metrics.max_abs_z1[0] >= 1e200);
    let bad: Vec<_> = metric_values(&r).into_iter().filter(|(_, x)| !x.is_finite()).collect();
    assert!(bad.is_empty(), "non-finite metrics of a finite run: {bad:?}");
}

/// The same overflow in the thrust integral: `|sat(tau)|` is computed with `Vector3::norm`
/// (unscaled), which overflows for components above ~1e154. One step of 1e-300 s, with a
/// saturation limit of 1e160 and `K2 = 1e200`: every recorded value is finite (`tau` ~ 1e200,
/// `sat(tau)` = 1e160), yet `thrust_integral` = inf * 1e-300 + inf * 0 = NaN.
#[test]
fn thrust_integral_does_not_overflow_on_a_finite_run() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 1e-300;
    spec.dt = 1e-300;
    spec.saturation.tau_max = [1e160; 3];
    let ControllerSpec::Blf(b) = &mut spec.controller else {
        unreachable!()
    };
    b.k2 = [1e200; 3];
    let r = spec.run(true, None).expect("one finite step");
    assert_eq!(
        first_non_finite(r.recording.as_ref().unwrap()),
        None,
        "the recording is finite"
    );
    assert_eq!(r.metrics.max_abs_tau_sat.max(), 1e160);
    assert!(
        r.metrics.thrust_integral.is_finite(),
        "thrust_integral = {} with max |tau_sat| = {:?}",
        r.metrics.thrust_integral,
        r.metrics.max_abs_tau_sat
    );
}

/// A Gauss–Markov disturbance with a tiny (valid: > 0) knot spacing: the first RK4 stage asks
/// for `t = dt/2`, i.e. knot `5e-4 / 1e-300`, clamped to 1e15, and `force` advances the process
/// one knot at a time: about 1e15 iterations (months), not bounded by `MAX_STEPS` and not
/// cancellable (the cancel flag is only read between steps).
#[test]
fn gauss_markov_with_tiny_dt_knot_returns_promptly() {
    let mut spec = ScenarioSpec::paper();
    spec.duration = 0.01;
    spec.disturbance = DisturbanceSpec::GaussMarkov(GaussMarkovSpec {
        dt_knot: 1e-300,
        ..gauss_markov(1)
    });
    // Fixed by refusing the run up front: duration / dt_knot knots exceed the per-run limit.
    let out = guarded(move || spec.run(false, None).map(|_| ()));
    assert!(matches!(out, Ok(Err(UsvError::ResourceLimit { .. }))), "{out:?}");
}

/// The same hang with an ordinary knot spacing (0.05 s) and a run of only 100 steps (1e9 s in
/// steps of 1e7 s; vessel at rest on a line reference, `H = 0`, so the run itself is trivial:
/// 9 ms in a debug build without the disturbance). The process is advanced through all
/// `duration / dt_knot` = 2e10 knots, ~100 ns each in release: about half an hour, hours in
/// debug, uncancellable. Measured: 1e7 s (2e8 knots) takes 22 s in release. A run's work should
/// be bounded by its number of steps (`MAX_STEPS`), whatever `dt_knot` is.
#[test]
fn gauss_markov_long_run_with_few_steps_returns_promptly() {
    let mut spec = ScenarioSpec::paper();
    spec.vessel.params = VesselParams::cybership2_skjetne2004();
    spec.reference = ReferenceSpec::Line {
        start: [0.01, 1.0],
        heading: -0.012,
        speed: 0.0,
    };
    spec.initial.nu = [0.0; 3];
    spec.duration = 1e9;
    spec.dt = 1e7;
    spec.disturbance = DisturbanceSpec::GaussMarkov(GaussMarkovSpec {
        h_m: 0.0,
        sigma: [0.0; 3],
        ..gauss_markov(1)
    });
    // 2e10 knots for 100 steps: refused before it starts (ResourceLimit naming the knots).
    let out = guarded(move || spec.run(false, None).map(|_| ()));
    assert!(
        matches!(&out, Ok(Err(UsvError::ResourceLimit { what, .. })) if what.contains("knots")),
        "{out:?}"
    );
}
