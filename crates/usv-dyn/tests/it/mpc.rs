//! The MPC law (`controller::mpc`): its linearisation against central differences of the plant,
//! its QP against an independent Riccati recursion and against the KKT conditions, its reports,
//! and the closed loop against its own prediction.

use clarabel::solver::SolverStatus;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Matrix6x3, Vector3, Vector6};
use usv_dyn::controller::mpc::linearise::a_structural;
use usv_dyn::controller::mpc::{discrete_step, Linearise, MpcController, MpcOptions, OnInfeasible, Reuse, Terminal};
use usv_dyn::guidance::{Guidance, PathPreview};
use usv_dyn::plant::{rates, rates_jacobian};
use usv_dyn::reference::{AnyReference, PaperReference, Reference};
use usv_dyn::saturation::Saturation;
use usv_dyn::spec::{ControllerSpec, MpcSpec, ReferenceSpec, ScenarioSpec, WaypointPreview, WaypointsSpec};
use usv_dyn::vessel::{CoriolisForm, Vessel, VesselParams};
use usv_dyn::UsvError;

fn paper_vessel() -> Vessel {
    Vessel::new(VesselParams::cybership2_paper()).unwrap()
}

fn paper_law(options: MpcOptions, saturation: &Saturation) -> MpcController<AnyReference> {
    MpcController::new(
        paper_vessel(),
        AnyReference::Paper(PaperReference::paper()),
        saturation,
        options,
    )
    .unwrap()
}

fn paper_x0() -> Vector6<f64> {
    Vector6::new(0.01, 1.0, -0.012, 0.08, 0.08, -0.1)
}

fn mpc_scenario(m: MpcSpec) -> ScenarioSpec {
    let mut spec = ScenarioSpec::paper();
    spec.controller = ControllerSpec::Mpc(m);
    spec
}

/// Away from the kinks of `|u|`, `|v|`, `|r|` (no component near 0).
const STATES: [[f64; 6]; 4] = [
    [0.01, 1.0, -0.012, 0.08, 0.08, -0.1],
    [1.5, -0.3, 2.0, 1.2, -0.4, 0.7],
    [-3.0, 0.2, -2.5, -0.6, 0.9, -2.1],
    [0.4, 0.4, 0.9, 2.5, 0.05, 1.4],
];

#[test]
fn rates_jacobian_matches_central_differences() {
    let tau = Vector3::new(40.0, -25.0, 7.0);
    for form in [CoriolisForm::SkewSymmetric, CoriolisForm::Printed] {
        for params in [VesselParams::cybership2_paper(), VesselParams::cybership2_skjetne2004()] {
            let vessel = Vessel::with_coriolis(params, form).unwrap();
            for s in STATES {
                let x = Vector6::from_row_slice(&s);
                let (a, b) = rates_jacobian(&vessel, &x);
                let h = 1e-6;
                for j in 0..6 {
                    let mut xp = x;
                    let mut xm = x;
                    xp[j] += h;
                    xm[j] -= h;
                    let col = (rates(&vessel, &xp, &tau) - rates(&vessel, &xm, &tau)) / (2.0 * h);
                    for i in 0..6 {
                        assert!(
                            (col[i] - a[(i, j)]).abs() <= 1e-6 * (1.0 + a[(i, j)].abs()),
                            "{form:?} dA[{i},{j}] at {s:?}: analytic {} vs central {}",
                            a[(i, j)],
                            col[i]
                        );
                    }
                }
                for j in 0..3 {
                    let mut tp = tau;
                    let mut tm = tau;
                    tp[j] += h;
                    tm[j] -= h;
                    let col = (rates(&vessel, &x, &tp) - rates(&vessel, &x, &tm)) / (2.0 * h);
                    for i in 0..6 {
                        assert!((col[i] - b[(i, j)]).abs() <= 1e-6 * (1.0 + b[(i, j)].abs()));
                    }
                }
            }
        }
    }
}

#[test]
fn discrete_jacobians_match_central_differences() {
    let vessel = paper_vessel();
    let u = Vector3::new(120.0, -60.0, 15.0);
    for s in STATES {
        let x = Vector6::from_row_slice(&s);
        let step = discrete_step(&vessel, &x, &u, 0.05, 4).unwrap();
        let h = 1e-6;
        for j in 0..9 {
            let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
            if j < 6 {
                xp[j] += h;
                xm[j] -= h;
            } else {
                up[j - 6] += h;
                um[j - 6] -= h;
            }
            let fp = discrete_step(&vessel, &xp, &up, 0.05, 4).unwrap().next;
            let fm = discrete_step(&vessel, &xm, &um, 0.05, 4).unwrap().next;
            let col = (fp - fm) / (2.0 * h);
            for i in 0..6 {
                let an = if j < 6 { step.a[(i, j)] } else { step.b[(i, j - 6)] };
                assert!(
                    (col[i] - an).abs() <= 1e-6 * (1.0 + an.abs()),
                    "d F[{i}] / d z[{j}] at {s:?}: {an} vs {}",
                    col[i]
                );
            }
        }
    }
}

#[test]
fn discrete_jacobians_have_the_structural_zeros() {
    // The QP omits the entries of A_k outside `a_structural` (qp::build): they must be 0.0
    // bitwise for every state and input (zero components, the kinks of |u|, included), both
    // parameter sets and both Coriolis forms.
    let mut seed = 7u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for params in [VesselParams::cybership2_paper(), VesselParams::cybership2_skjetne2004()] {
        for form in [CoriolisForm::SkewSymmetric, CoriolisForm::Printed] {
            let vessel = Vessel::with_coriolis(params, form).unwrap();
            for trial in 0..200 {
                let mut x = Vector6::new(10.0 * rnd(), 10.0 * rnd(), 4.0 * rnd(), 2.0 * rnd(), rnd(), rnd());
                if trial % 4 == 0 {
                    x[3 + trial / 4 % 3] = 0.0;
                }
                let u = Vector3::new(300.0 * rnd(), 300.0 * rnd(), 300.0 * rnd());
                let step = discrete_step(&vessel, &x, &u, 0.05, 1 + trial % 4).unwrap();
                for i in 0..6 {
                    for j in 0..6 {
                        if !a_structural(i, j) {
                            assert_eq!(step.a[(i, j)], 0.0, "A[{i}][{j}] at {x:?}, {u:?}");
                        }
                    }
                }
            }
        }
    }
}

/// Finite-horizon LQ by the backward Riccati recursion, written independently of the QP: the
/// first input `du_0` of `min sum_{k=1..N} |dx_k + e_k|^2_{W_k} + sum_{k<N} |du_k + f_k|^2_R`,
/// `dx_{k+1} = A_k dx_k + B_k du_k + d_k`.
#[allow(clippy::too_many_arguments)]
fn riccati_first_input(
    a: &[Matrix6<f64>],
    b: &[Matrix6x3<f64>],
    d: &[Vector6<f64>],
    e: &[Vector6<f64>],
    f: &[Vector3<f64>],
    q: &Matrix6<f64>,
    p_n: &Matrix6<f64>,
    r: &Matrix3<f64>,
    dx0: &Vector6<f64>,
) -> Vector3<f64> {
    let n = a.len();
    let mut p = *p_n;
    let mut pv = p_n * e[n];
    let mut first = Vector3::zeros();
    for k in (0..n).rev() {
        let h = r + b[k].transpose() * p * b[k];
        let h_inv = h.try_inverse().unwrap();
        let gain = h_inv * b[k].transpose() * p * a[k];
        let kff = h_inv * (r * f[k] + b[k].transpose() * (p * d[k] + pv));
        let acl = a[k] - b[k] * gain;
        let p_new = gain.transpose() * r * gain + acl.transpose() * p * acl;
        let pv_new = -gain.transpose() * r * (f[k] - kff) + acl.transpose() * (p * (d[k] - b[k] * kff) + pv);
        if k == 0 {
            first = -gain * dx0 - kff;
        } else {
            p = p_new + q;
            pv = pv_new + q * e[k];
        }
    }
    first
}

fn unconstrained_options(linearise: Linearise, terminal: Terminal) -> MpcOptions {
    MpcOptions {
        b1: Vector3::repeat(1e3),
        b2: Vector3::repeat(1e3),
        linearise,
        terminal,
        tol: 1e-11,
        ..MpcOptions::paper()
    }
}

#[test]
fn unconstrained_first_input_is_the_lq_solution() {
    // Near the reference at t = 2 s, no limits: no constraint is active.
    let reference = PaperReference::paper();
    let t = 2.0;
    let rf = reference.sample(t);
    let (nu_d, _) = rf.body_motion();
    let x0 = Vector6::new(
        rf.pos[0] + 0.05,
        rf.pos[1] - 0.03,
        rf.pos[2] + 0.02,
        nu_d[0],
        nu_d[1] + 0.05,
        nu_d[2],
    );
    let mut checked = 0;
    for (linearise, terminal, equilibrate) in [
        (Linearise::Reference, Terminal::Dare, false),
        (Linearise::Prediction, Terminal::Stage, false),
        (Linearise::Prediction, Terminal::Dare, false),
        (Linearise::Prediction, Terminal::Dare, true),
    ] {
        let options = MpcOptions {
            equilibrate,
            ..unconstrained_options(linearise, terminal)
        };
        let law = paper_law(options, &Saturation::unlimited());
        let plan = law.plan(t, &x0, None, None).unwrap();
        assert_eq!(plan.solution.status, SolverStatus::Solved);
        assert!(
            plan.max_slack.0 < 1e-9,
            "a soft constraint is active: {:?}",
            plan.max_slack
        );
        let lin = &plan.lin;
        let e: Vec<Vector6<f64>> = (0..lin.x_nom.len()).map(|k| lin.x_nom[k] - lin.x_ref[k]).collect();
        let f: Vec<Vector3<f64>> = (0..lin.u_nom.len()).map(|k| lin.u_nom[k] - lin.u_ref[k]).collect();
        let du0 = riccati_first_input(
            &lin.a,
            &lin.b,
            &lin.d,
            &e,
            &f,
            &plan.terms.q,
            &plan.terms.p_n,
            &plan.terms.r,
            &lin.dx0,
        );
        let u_lq = lin.u_nom[0] + du0;
        let err = (plan.u[0] - u_lq).amax();
        assert!(
            err <= 1e-8,
            "{linearise:?}/{terminal:?}/equilibrate {equilibrate}: MPC {:?} vs LQ {:?} (|diff| {err:e})",
            plan.u[0],
            u_lq
        );
        checked += 1;
    }
    assert_eq!(checked, 4);
}

/// `P x + q + A^T z`, `A x + s - b`, the cone conditions and `s^T z`, from the QP data and
/// clarabel's solution.
fn kkt_residuals(plan: &usv_dyn::controller::mpc::MpcPlan) -> (f64, f64, f64, f64) {
    let qp = &plan.qp;
    let sol = &plan.solution;
    let nv = qp.q.len();
    let m = qp.b.len();
    let mut p = DMatrix::<f64>::zeros(nv, nv);
    for j in 0..nv {
        for idx in qp.p.colptr[j]..qp.p.colptr[j + 1] {
            let i = qp.p.rowval[idx];
            p[(i, j)] += qp.p.nzval[idx];
            if i != j {
                p[(j, i)] += qp.p.nzval[idx];
            }
        }
    }
    let mut a = DMatrix::<f64>::zeros(m, nv);
    for j in 0..nv {
        for idx in qp.a.colptr[j]..qp.a.colptr[j + 1] {
            a[(qp.a.rowval[idx], j)] += qp.a.nzval[idx];
        }
    }
    let x = DVector::from_column_slice(&sol.x);
    let z = DVector::from_column_slice(&sol.z);
    let s = DVector::from_column_slice(&sol.s);
    let b = DVector::from_column_slice(&qp.b);
    let q = DVector::from_column_slice(&qp.q);
    let dual = (&p * &x + q + a.transpose() * &z).amax();
    let primal = (&a * &x + &s - b).amax();
    let n_eq = match qp.cones[0] {
        clarabel::solver::SupportedConeT::ZeroConeT(n) => n,
        _ => panic!("the dynamics come first"),
    };
    let mut cone: f64 = 0.0;
    let mut comp: f64 = 0.0;
    for i in 0..m {
        if i < n_eq {
            cone = cone.max(s[i].abs());
        } else {
            cone = cone.max((-s[i]).max(0.0)).max((-z[i]).max(0.0));
            comp = comp.max((s[i] * z[i]).abs());
        }
    }
    (dual, primal, cone, comp)
}

#[test]
fn constrained_solution_satisfies_kkt() {
    // The paper's start: the yaw and sway limits bind over the first samples. With and without
    // clarabel's equilibration (MpcOptions::equilibrate).
    for equilibrate in [false, true] {
        let law = paper_law(
            MpcOptions {
                tol: 1e-10,
                equilibrate,
                ..MpcOptions::paper()
            },
            &Saturation::paper(),
        );
        let (plan, _) = law.plan_iterated(0.0, &paper_x0(), None, None, 20).unwrap();
        assert_eq!(plan.solution.status, SolverStatus::Solved);
        let at_limit = plan.u.iter().filter(|u| (u[0].abs() - 300.0).abs() < 1e-6).count();
        assert!(at_limit >= 3, "the surge limit should bind: {:?}", plan.u);
        let (dual, primal, cone, comp) = kkt_residuals(&plan);
        for (what, v) in [
            ("stationarity", dual),
            ("primal", primal),
            ("cone", cone),
            ("complementarity", comp),
        ] {
            assert!(v <= 1e-8, "equilibrate {equilibrate}: KKT {what} residual {v:e}");
        }
    }
}

#[test]
fn infeasible_start_is_reported() {
    // A heading error of 0.5 rad cannot be brought inside b1_3 = 0.14 within one sample.
    let mut spec = mpc_scenario(MpcSpec::paper());
    spec.duration = 0.5;
    spec.initial.eta[2] = 0.5;
    let run = spec.run(false, None).unwrap();
    let r = run.mpc.expect("an MPC run reports");
    assert!(r.infeasible >= 1, "{r:?}");
    let first = r.first_infeasible.as_ref().unwrap();
    assert_eq!(first.t, 0.0);
    assert!(first.what.contains("z1[2]"), "{}", first.what);
    assert!(r.max_slack > 0.1, "{r:?}");
    assert_eq!(r.failures, 0);
    // Asked to stop, it stops at t = 0 naming the constraint.
    let mut m = MpcSpec::paper();
    m.on_infeasible = OnInfeasible::Stop;
    spec.controller = ControllerSpec::Mpc(m);
    match spec.run(false, None) {
        Err(UsvError::External { t, what, message }) => {
            assert_eq!(t, 0.0);
            assert!(what.contains("MPC"), "{what}");
            assert!(message.contains("z1[2]"), "{message}");
        }
        other => panic!("expected a stop at t = 0, got {other:?}"),
    }
}

#[test]
fn closed_loop_reproduces_its_own_prediction_over_one_sample() {
    let m = MpcSpec::paper();
    let law = paper_law(m.options(), &Saturation::paper());
    let x0 = paper_x0();
    let (plan, _) = law.plan_iterated(0.0, &x0, None, None, m.first_iterations).unwrap();
    let u0 = law.clip(&plan.u[0]);
    // The simulator over one sample (dt = 1e-3, the force held).
    let mut spec = mpc_scenario(m);
    spec.duration = m.sample_time;
    let run = spec.run(false, None).unwrap();
    let x_sim = Vector6::new(
        run.final_eta[0],
        run.final_eta[1],
        run.final_eta[2],
        run.final_nu[0],
        run.final_nu[1],
        run.final_nu[2],
    );
    // The law's own model at the simulator's step: the same RK4, the same numbers (to rounding).
    let steps = (m.sample_time / spec.dt).round() as usize;
    let fine = discrete_step(law.vessel(), &x0, &u0, m.sample_time, steps)
        .unwrap()
        .next;
    assert!(
        (fine - x_sim).amax() < 1e-12,
        "{:?} vs {:?}",
        fine.as_slice(),
        x_sim.as_slice()
    );
    // The prediction of the plan (4 RK4 steps per sample): within its integrator error, which
    // doubling the steps estimates (RK4: error ~ h^4, so the 4-step error is about 16/15 of the
    // difference between 4 and 8 steps).
    let coarse = discrete_step(law.vessel(), &x0, &u0, m.sample_time, m.substeps)
        .unwrap()
        .next;
    let finer = discrete_step(law.vessel(), &x0, &u0, m.sample_time, 2 * m.substeps)
        .unwrap()
        .next;
    let integrator = (coarse - finer).amax() * 16.0 / 15.0;
    let predicted = plan.x[1];
    let err = (predicted - x_sim).amax();
    assert!(integrator > 0.0);
    assert!(
        err <= 2.0 * integrator + 1e-9,
        "prediction {:?} vs closed loop {:?}: {err:e} (RK4 error estimate {integrator:e})",
        predicted.as_slice(),
        x_sim.as_slice()
    );
}

#[test]
fn paper_run_holds_the_heading_bound() {
    let mut spec = mpc_scenario(MpcSpec::paper());
    spec.duration = 4.0;
    let run = spec.run(false, None).unwrap();
    let r = run.mpc.unwrap();
    assert_eq!(r.samples, 81);
    assert_eq!(r.failures, 0);
    assert_eq!(r.step_seconds.len(), 81);
    // The thread CPU clock (Unix): one figure per sample, finite and not negative.
    if cfg!(unix) {
        assert_eq!(r.step_cpu_seconds.len(), 81);
        assert!(r.step_cpu_seconds.iter().all(|c| c.is_finite() && *c >= 0.0));
        assert!(r.mean_cpu_seconds() > 0.0 && r.quantile_cpu_seconds(0.99) >= r.mean_cpu_seconds());
    }
    let ev = run.events.unwrap();
    assert!(!ev[2].violated(), "z1[2] left b1_3: {:?}", ev[2]);
    assert!(ev[2].max_abs < 0.14);
    // The force never leaves the box: the law plans within it.
    for i in 0..3 {
        assert!(run.metrics.max_abs_tau_sat[i] <= [300.0, 350.0, 350.0][i]);
    }
}

#[test]
fn options_are_validated_by_name() {
    type Change = fn(&mut MpcSpec);
    let cases: [(Change, &str); 6] = [
        (|m| m.horizon = 0, "controller.horizon"),
        (|m| m.sample_time = 0.0125, "controller.sample_time"),
        (|m| m.r[1] = 0.0, "controller.r"),
        (|m| m.q_eta[2] = f64::NAN, "controller.q_eta"),
        (|m| m.rate_max[0] = -1.0, "controller.rate_max[0]"),
        (|m| m.tol = 1.0, "controller.tol"),
    ];
    for (change, field) in cases {
        let mut m = MpcSpec::paper();
        change(&mut m);
        match mpc_scenario(m).validate() {
            Err(UsvError::InvalidParameter { name, .. }) => assert!(name.starts_with(field), "{name} vs {field}"),
            other => panic!("{field}: expected an error, got {other:?}"),
        }
    }
    let mut spec = mpc_scenario(MpcSpec {
        waypoint_preview: WaypointPreview::Refuse,
        ..MpcSpec::paper()
    });
    spec.reference = ReferenceSpec::Waypoints(WaypointsSpec::lawnmower());
    match spec.validate() {
        Err(UsvError::InvalidParameter { name, .. }) => assert_eq!(name, "controller.kind"),
        other => panic!("waypoints: expected an error, got {other:?}"),
    }
}

#[test]
fn rate_limits_hold() {
    let mut m = MpcSpec::paper();
    m.rate_max = [2000.0, 2000.0, 2000.0];
    let mut spec = mpc_scenario(m);
    spec.duration = 1.0;
    spec.record_every = 1;
    let (rec, _) = {
        let run = spec.run(true, None).unwrap();
        (run.recording.unwrap(), run.mpc)
    };
    let taus: Vec<Vector3<f64>> = rec.tau.chunks(3).map(Vector3::from_column_slice).collect();
    for w in taus.windows(2) {
        let d = (w[1] - w[0]).amax();
        assert!(d <= 2000.0 * 0.05 * (1.0 + 1e-6), "a step of {d} N over one sample");
    }
}

#[test]
fn kept_solver_agrees_with_a_fresh_one() {
    // One solver, its data updated in place, against a new solver per QP: the same QPs, so the
    // closed loops agree to the solver's tolerance (the kept one reuses the first equilibration).
    let run = |reuse| {
        let mut spec = mpc_scenario(MpcSpec {
            reuse,
            ..MpcSpec::paper()
        });
        spec.duration = 2.0;
        spec.run(true, None).unwrap()
    };
    let (kept, fresh) = (run(Reuse::Update), run(Reuse::Fresh));
    let (rk, rf) = (kept.mpc.as_ref().unwrap(), fresh.mpc.as_ref().unwrap());
    assert_eq!(rk.solver_builds, 1, "{rk:?}");
    assert_eq!(rf.solver_builds, rf.qps, "{rf:?}");
    assert_eq!(rk.failures + rf.failures, 0);
    let (a, b) = (kept.recording.unwrap(), fresh.recording.unwrap());
    let worst = a.tau.iter().zip(&b.tau).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(worst <= 1e-5, "largest force difference {worst:e} N");
    let worst = a.eta.iter().zip(&b.eta).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(worst <= 1e-8, "largest pose difference {worst:e}");
}

#[test]
fn equilibration_changes_the_closed_loop_within_tolerance() {
    // With and without clarabel's equilibration (tolerance 1e-9, the default) against a tight
    // solve (1e-12): the QPs are the same, only the iterates differ. A force error `dtau` costs
    // about `r dtau^2` = (dtau / 300 N)^2 in the objective, so a gap of 1e-9 leaves forces free
    // to ~1e-2 N (asserted: 2e-3 N); the poses they give agree far closer. Measured on the 2-s
    // run: off 1.7e-4 N and 1.8e-8, on 4.9e-4 N and 8.3e-8.
    let run = |equilibrate, tol| {
        let mut spec = mpc_scenario(MpcSpec {
            equilibrate,
            tol,
            ..MpcSpec::paper()
        });
        spec.duration = 2.0;
        spec.run(true, None).unwrap()
    };
    let tight = run(true, 1e-12);
    let t = tight.recording.as_ref().unwrap();
    let mut iterations = Vec::new();
    for equilibrate in [false, true] {
        let r = run(equilibrate, 1e-9);
        let m = r.mpc.as_ref().unwrap();
        assert_eq!(m.failures, 0);
        iterations.push(m.iterations);
        let a = r.recording.as_ref().unwrap();
        let dtau = a.tau.iter().zip(&t.tau).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let deta = a.eta.iter().zip(&t.eta).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(
            dtau <= 2e-3,
            "equilibrate {equilibrate}: largest force difference {dtau:e} N"
        );
        assert!(
            deta <= 5e-7,
            "equilibrate {equilibrate}: largest pose difference {deta:e}"
        );
    }
    assert!(iterations[0] < iterations[1], "iterations off/on {iterations:?}");
}

#[test]
fn waypoint_preview_has_the_guidance_position_reference() {
    // A BLF run on the lawnmower survey records the guidance's x_d; the nominal preview flies
    // the same guidance with the vessel on its reference: the same position reference.
    let mut spec = ScenarioSpec::paper();
    spec.reference = ReferenceSpec::Waypoints(WaypointsSpec::lawnmower());
    spec.duration = 20.0;
    spec.record_every = 50;
    let run = spec.run(true, None).unwrap();
    let rec = run.recording.unwrap();
    let ReferenceSpec::Waypoints(w) = &spec.reference else {
        unreachable!()
    };
    let guidance = w.build().unwrap();
    let (eta0, nu0) = (Vector3::from(spec.initial.eta), Vector3::from(spec.initial.nu));
    let preview = PathPreview::new(&guidance, 0.0, &eta0, &nu0, spec.dt, 50, spec.duration).unwrap();
    assert!((preview.spacing() - 0.05).abs() < 1e-15 && preview.end() >= 20.0);
    let mut worst: f64 = 0.0;
    for (i, &t) in rec.t.iter().enumerate() {
        let p = preview.sample(t).pos;
        worst = worst
            .max((p[0] - rec.eta_d[3 * i]).abs())
            .max((p[1] - rec.eta_d[3 * i + 1]).abs());
    }
    assert!(worst <= 1e-9, "position reference differs by {worst:e} m");
    // Its initial state is the guidance's.
    let x = guidance.initial_state(0.0, &eta0, &nu0);
    assert_eq!(preview.sample(0.0).pos, Vector3::new(x[2], x[3], x[4]));
}

#[test]
fn waypoint_preview_interpolates_between_its_points() {
    let guidance = WaypointsSpec::lawnmower().build().unwrap();
    let (eta0, nu0) = (Vector3::zeros(), Vector3::zeros());
    let fine = PathPreview::new(&guidance, 0.0, &eta0, &nu0, 1e-3, 1, 40.0).unwrap();
    let coarse = PathPreview::new(&guidance, 0.0, &eta0, &nu0, 1e-3, 50, 40.0).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..4000 {
        let t = 0.0107 + k as f64 * 0.00997;
        let (a, b) = (fine.sample(t), coarse.sample(t));
        worst = worst.max((a.pos - b.pos).amax()).max((a.vel - b.vel).amax());
    }
    // Cubic Hermite over 0.05 s; the model's jerk jumps at a waypoint switch.
    assert!(worst > 0.0 && worst <= 1e-4, "interpolation error {worst:e}");
    // Beyond its end: the last point.
    assert_eq!(coarse.sample(1e3), coarse.sample(coarse.end()));
}

#[test]
fn mpc_flies_the_waypoint_survey_on_its_nominal_preview() {
    let mut spec = mpc_scenario(MpcSpec::paper());
    spec.reference = ReferenceSpec::Waypoints(WaypointsSpec::lawnmower());
    spec.duration = 6.0;
    spec.record_every = 10;
    let run = spec.run(true, None).unwrap();
    let r = run.mpc.unwrap();
    assert_eq!((r.failures, r.infeasible), (0, 0), "{r:?}");
    let e = run.recording.unwrap().cross_track;
    // The paper's start is 1 m off the first leg (the reference model starts at the vessel);
    // the vessel is brought onto the path: 1 m -> 0.07 m in 6 s.
    let last = e[e.len() - 1].abs();
    assert!(
        (e[0].abs() - 1.0).abs() < 0.02 && last < 0.1,
        "cross-track error {} m at the start, {last} m at the end",
        e[0]
    );
}
