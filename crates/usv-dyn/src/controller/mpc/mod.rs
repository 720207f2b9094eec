//! Linear time-varying model predictive control (MPC) of eqs. (4)-(5), beside the BLF law: at
//! each sample (its own sample time `Ts`, the force held in between: zero-order hold) the plant
//! is linearised along a nominal trajectory over the horizon, and the QP of [`qp`] is solved by
//! `clarabel`, a pure-Rust interior-point solver. The first input is applied.
//!
//! - Prediction model ([`linearise`]): the same plant code as the simulator
//!   ([`crate::plant::rates`], its Jacobian [`crate::plant::rates_jacobian`]) integrated over `Ts`
//!   by the crate's RK4, with the exact sensitivities of that discrete map. Still water, `H = 0`:
//!   the law does not know the disturbance.
//! - Nominal trajectory ([`Linearise`]): by default the *prediction* (successive linearisation):
//!   the previous plan's predicted states and inputs shifted by one sample, the defects between
//!   them and the model's one-sample map kept as affine terms (multiple shooting: the paper's
//!   vessel is anti-damped in yaw, and an open-loop rollout of a shifted plan from a disturbed
//!   state can leave the reference within the horizon; an earlier single-shooting version did,
//!   under the random disturbance). At the first sample there is no plan: the first QP is
//!   linearised along the reference, then up to `first_iterations` QPs along the rollout of the
//!   last plan, each step accepted only if it lowers the nonlinear cost (the paper's start is
//!   far from the reference, `z2_3(0) = 2.7 rad/s`, where one linearisation along the reference
//!   is poor). The linearisation along the reference alone is the other option.
//! - Constraints: the input box (lower and upper limits per axis, so an asymmetric envelope is a
//!   change of two vectors), optional rate limits, and `|z1_i| <= b1_i` (optionally
//!   `|z2_i| <= b2_i`, `z2 = nu - nu_d`) as *soft* constraints: a slack, weighted by
//!   `rho1 s + rho2 s^2` (an exact penalty when `rho1` exceeds the multipliers), so the QP is always
//!   feasible; a slack above [`SLACK_TOL`] of its bound means the hard constraints were
//!   infeasible, and is reported ([`MpcReport`]) or stops the run ([`OnInfeasible`]).
//! - Terminal cost ([`Terminal`]): the DARE of the last linearisation (default), the stage
//!   weight, or none.
//! - Warm start: none. Clarabel is an interior-point method; it has no API for an initial point,
//!   and an interior-point method gains little from one (its iterates must stay central). The
//!   previous plan is reused where it helps: as the nominal trajectory; and the solver itself is
//!   kept from sample to sample, its data updated in place ([`workspace`], [`Reuse`]).
//! - A solve that does not end `Solved` (or `AlmostSolved`) is never silent: it is counted and
//!   recorded in [`MpcReport`], and either the previous plan's next input is applied
//!   ([`OnFailure::Fallback`]) or the run stops ([`OnFailure::Stop`]).

use std::cell::RefCell;
use std::time::Instant;

use nalgebra::{Matrix3, Matrix6, Matrix6x3, SVector, Vector3, Vector6};

use super::{ControlOutput, Controller};
use crate::error::{check, Result, Signal, UsvError};
use crate::guidance::wrap_angle;
use crate::reference::{RefSample, Reference};
use crate::saturation::Saturation;
use crate::vessel::Vessel;

pub mod clock;
pub mod linearise;
pub mod qp;
pub mod report;
pub mod terminal;
pub mod workspace;

pub use linearise::{discrete_step, DiscreteStep};
pub use qp::{Layout, Qp, QpSolution, QpTerms};
pub use report::{MpcEvent, MpcReport};
pub use workspace::{Reuse, SolverSettings, Workspace};

use clarabel::solver::SolverStatus;

/// A slack above this fraction of its bound means the hard constraint was infeasible.
pub const SLACK_TOL: f64 = 1e-6;

/// Largest horizon accepted.
pub const MAX_HORIZON: usize = 500;

/// Where the plant is linearised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Linearise {
    /// Along the prediction: the previous plan's states and inputs shifted by one sample
    /// ([`MpcController::linearise_along`]); at the first sample, sequential QP from the
    /// reference ([`MpcController::plan_iterated`]). Default.
    #[default]
    Prediction,
    /// Along the reference `(x_d, nu_d)` with its feed-forward force.
    Reference,
}

/// The terminal weight `P_N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Terminal {
    /// The DARE of the last stage's linearisation ([`terminal::dare`]); the stage weight `Q` if
    /// it fails (counted in [`MpcReport::terminal_fallbacks`]). Default.
    #[default]
    Dare,
    /// `P_N = Q`.
    Stage,
    /// `P_N = 0`.
    Zero,
}

/// What a failed solve does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum OnFailure {
    /// Apply the previous plan's next input (the reference's feed-forward, clipped to the box,
    /// at the first sample), count it and record the first in [`MpcReport`]. Default.
    #[default]
    Fallback,
    /// Stop the run with [`UsvError::External`] (`what = "controller (MPC solver)"`).
    Stop,
}

/// What infeasible hard state constraints do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum OnInfeasible {
    /// Use the soft solution, count the sample and record the first in [`MpcReport`]. Default.
    #[default]
    Report,
    /// Stop the run with [`UsvError::External`] (`what = "controller (MPC constraints)"`).
    Stop,
}

/// The options of [`MpcController`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcOptions {
    /// Horizon `N` (samples); `1..=MAX_HORIZON`.
    pub horizon: usize,
    /// Sample time `Ts` (s); > 0. The force is held between samples.
    pub sample_time: f64,
    /// RK4 steps per sample of the prediction model; >= 1.
    pub substeps: usize,
    /// QPs per sample with [`Linearise::Prediction`] (sequential QP: each re-linearises along the
    /// last QP's prediction); >= 1.
    pub iterations: usize,
    /// As `iterations`, at the first sample, whose nominal (the reference's feed-forward) can
    /// be far from the plan; >= 1.
    pub first_iterations: usize,
    /// Diagonal of `Q` on `eta - x_d` (1/m^2, 1/m^2, 1/rad^2); >= 0.
    pub q_eta: Vector3<f64>,
    /// Diagonal of `Q` on `nu - nu_d` (s^2/m^2, s^2/m^2, s^2/rad^2); >= 0.
    pub q_nu: Vector3<f64>,
    /// Diagonal of `R` on `tau - tau_ff` (1/N^2, 1/N^2, 1/(N m)^2); > 0.
    pub r: Vector3<f64>,
    /// The terminal weight.
    pub terminal: Terminal,
    /// Where the plant is linearised.
    pub linearise: Linearise,
    /// Bounds on `|z1| = |eta - x_d|` (m, m, rad), soft; > 0.
    pub b1: Vector3<f64>,
    /// Bounds on `|z2| = |nu - nu_d|` (m/s, m/s, rad/s): monitored always, constrained (soft) when
    /// `constrain_b2`; > 0.
    pub b2: Vector3<f64>,
    /// Constrain `|z2| <= b2` too.
    pub constrain_b2: bool,
    /// Linear slack weight `rho1`; >= 0.
    pub slack_l1: f64,
    /// Quadratic slack weight `rho2`; > 0.
    pub slack_l2: f64,
    /// Largest rate of change of `tau` (N/s, N/s, N m/s); > 0, `inf` = none.
    pub rate_max: Vector3<f64>,
    /// Solver tolerance (gap and feasibility); in `[1e-12, 1e-3]`.
    pub tol: f64,
    /// Solver iteration limit; >= 1.
    pub max_iter: u32,
    /// Iterative refinement of clarabel's KKT solves (clarabel's default; off here by default).
    /// Off: half the instructions per control step (15.6 M against 31.2 M, callgrind), the same
    /// closed loop to about 1e-9 on the paper run, and the KKT and LQ checks still pass at
    /// 1e-8 (BENCHMARKS.md, "MPC beside the BLF law").
    pub refine: bool,
    /// Clarabel's Ruiz equilibration of the QP data (clarabel's default; off here by default).
    /// A kept solver ([`Reuse::Update`]) scales every QP by the equilibration of the first one,
    /// whose start is far from the reference; off, the later QPs need fewer interior-point
    /// iterations (12.8 against 14.6 per QP on the paper run: 13.6 M instructions per control
    /// step against 15.1 M, callgrind), with the same closed loop to about 1e-8 and the KKT and
    /// LQ checks passing (BENCHMARKS.md, "MPC: where a solve's time goes").
    pub equilibrate: bool,
    /// What a failed solve does.
    pub on_failure: OnFailure,
    /// What infeasible hard state constraints do.
    pub on_infeasible: OnInfeasible,
    /// Whether one clarabel solver is kept and its data updated in place ([`workspace`]).
    pub reuse: Reuse,
}

impl MpcOptions {
    /// Horizon 20 at 20 Hz, the paper's bounds `b1`, `b2`, weights by Bryson's rule (errors of
    /// 0.05 m, 0.05 m, 0.02 rad; 0.5 m/s, 0.5 m/s, 0.5 rad/s; forces of 300 N, 350 N, 350 N m
    /// over the feed-forward), slack weights 1e4 (linear and quadratic), DARE terminal weight.
    pub fn paper() -> Self {
        MpcOptions {
            horizon: 20,
            sample_time: 0.05,
            substeps: 4,
            iterations: 1,
            first_iterations: 20,
            q_eta: Vector3::new(400.0, 400.0, 2500.0),
            q_nu: Vector3::new(4.0, 4.0, 4.0),
            r: Vector3::new(1.0 / 300.0f64.powi(2), 1.0 / 350.0f64.powi(2), 1.0 / 350.0f64.powi(2)),
            terminal: Terminal::Dare,
            linearise: Linearise::Prediction,
            b1: Vector3::new(4.6, 0.57, 0.14),
            b2: Vector3::new(5.8, 5.0, 8.0),
            constrain_b2: false,
            slack_l1: 1e4,
            slack_l2: 1e4,
            rate_max: Vector3::repeat(f64::INFINITY),
            tol: 1e-9,
            max_iter: 100,
            refine: false,
            equilibrate: false,
            on_failure: OnFailure::Fallback,
            on_infeasible: OnInfeasible::Report,
            reuse: Reuse::Update,
        }
    }

    /// Check every field (errors name `controller.<field>`).
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(UsvError::invalid(
                "controller.horizon",
                self.horizon,
                format!("must lie in 1..={MAX_HORIZON}"),
            ));
        }
        check::positive("controller.sample_time", self.sample_time)?;
        if !(1..=1000).contains(&self.substeps) {
            return Err(UsvError::invalid(
                "controller.substeps",
                self.substeps,
                "must lie in 1..=1000",
            ));
        }
        for (name, v) in [
            ("iterations", self.iterations),
            ("first_iterations", self.first_iterations),
        ] {
            if !(1..=100).contains(&v) {
                return Err(UsvError::invalid(
                    format!("controller.{name}"),
                    v,
                    "must lie in 1..=100",
                ));
            }
        }
        check::non_negative3("controller.q_eta", &self.q_eta)?;
        check::non_negative3("controller.q_nu", &self.q_nu)?;
        check::positive3("controller.r", &self.r)?;
        check::positive3("controller.b1", &self.b1)?;
        check::positive3("controller.b2", &self.b2)?;
        check::non_negative("controller.slack_l1", self.slack_l1)?;
        check::positive("controller.slack_l2", self.slack_l2)?;
        for i in 0..3 {
            let v = self.rate_max[i];
            if v.is_nan() || v <= 0.0 {
                return Err(UsvError::invalid(
                    format!("controller.rate_max[{i}]"),
                    v,
                    "must be > 0 (inf = no limit)",
                ));
            }
        }
        if !(1e-12..=1e-3).contains(&self.tol) {
            return Err(UsvError::invalid(
                "controller.tol",
                self.tol,
                "must lie in [1e-12, 1e-3]",
            ));
        }
        if self.max_iter == 0 {
            return Err(UsvError::invalid("controller.max_iter", 0, "must be >= 1"));
        }
        Ok(())
    }

    /// The clarabel settings of these options.
    pub fn solver_settings(&self) -> SolverSettings {
        SolverSettings {
            tol: self.tol,
            max_iter: self.max_iter,
            refine: self.refine,
            equilibrate: self.equilibrate,
        }
    }

    fn q(&self) -> Matrix6<f64> {
        Matrix6::from_diagonal(&Vector6::new(
            self.q_eta[0],
            self.q_eta[1],
            self.q_eta[2],
            self.q_nu[0],
            self.q_nu[1],
            self.q_nu[2],
        ))
    }
}

/// The linear time-varying model of one sample's QP, stage `k = 0..N` at `t_k = t + k Ts`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// `t_k`, `k = 0..N`.
    pub t: Vec<f64>,
    /// Nominal states `x_bar_k`, `k = 0..N`.
    pub x_nom: Vec<Vector6<f64>>,
    /// Nominal inputs `u_bar_k`, `k = 0..N-1`.
    pub u_nom: Vec<Vector3<f64>>,
    /// Reference states `r_k = [x_d, nu_d]`, `k = 0..N`, the heading moved by multiples of
    /// `2 pi` to the branch of `x_bar_k`.
    pub x_ref: Vec<Vector6<f64>>,
    /// The reference's feed-forward `M nu_d' + C(nu_d) nu_d + D(nu_d) nu_d`, `k = 0..N-1`.
    pub u_ref: Vec<Vector3<f64>>,
    /// `A_k = dF/dx` at `(x_bar_k, u_bar_k)`.
    pub a: Vec<Matrix6<f64>>,
    /// `B_k = dF/du`.
    pub b: Vec<Matrix6x3<f64>>,
    /// `d_k = F(x_bar_k, u_bar_k) - x_bar_{k+1}` (zero along the prediction).
    pub d: Vec<Vector6<f64>>,
    /// `dx_0 = x_0 - x_bar_0` (heading wrapped; zero along the prediction).
    pub dx0: Vector6<f64>,
}

/// One sample's plan: the model, the QP, clarabel's answer and what it means.
#[derive(Debug, Clone)]
pub struct MpcPlan {
    /// The linearisation.
    pub lin: Linearisation,
    /// Weights and limits.
    pub terms: QpTerms,
    /// The QP.
    pub qp: Qp,
    /// Clarabel's solution.
    pub solution: QpSolution,
    /// `Some(converged)` when the DARE gave `P_N`; `None` when it failed (then `P_N = Q`) or
    /// was not asked for.
    pub dare_converged: Option<bool>,
    /// Planned inputs `u_k = u_bar_k + du_k`, `k = 0..N-1` (empty unless solved).
    pub u: Vec<Vector3<f64>>,
    /// Predicted states `x_k = x_bar_k + dx_k`, `k = 0..N` (empty unless solved).
    pub x: Vec<Vector6<f64>>,
    /// Largest slack (units of its signal) and its signal.
    pub max_slack: (f64, Option<Signal>),
    /// A slack above [`SLACK_TOL`] of its bound: the hard constraints were infeasible.
    pub infeasible: bool,
}

impl MpcPlan {
    /// The solve ended `Solved` or `AlmostSolved`.
    pub fn solved(&self) -> bool {
        matches!(self.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
    }
}

fn check_finite(t: f64, lin: &Linearisation) -> Result<()> {
    let finite = lin.x_nom.iter().all(|v| v.iter().all(|x| x.is_finite()))
        && lin.a.iter().all(|m| m.iter().all(|x| x.is_finite()))
        && lin.b.iter().all(|m| m.iter().all(|x| x.is_finite()));
    if finite {
        Ok(())
    } else {
        Err(UsvError::NonFinite {
            t,
            what: "MPC prediction (the nominal trajectory diverged)".into(),
        })
    }
}

#[derive(Debug, Clone, Default)]
struct Memory {
    t_first: f64,
    samples: u64,
    held: Vector3<f64>,
    plan: Vec<Vector3<f64>>,
    plan_x: Vec<Vector6<f64>>,
    report: MpcReport,
}

/// The MPC law: a sampled [`Controller`] (evaluated once per simulator step, solving a QP every
/// `Ts`). `R` is the reference it previews over the horizon (a function of time).
#[derive(Debug, Clone)]
pub struct MpcController<R> {
    model: Vessel,
    reference: R,
    options: MpcOptions,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    memory: RefCell<Memory>,
    workspace: RefCell<Workspace>,
}

impl<R: Reference> MpcController<R> {
    /// The law on the vessel model `model`, previewing `reference`, with the input box of
    /// `saturation` (`-tau_max <= tau <= tau_max`).
    pub fn new(model: Vessel, reference: R, saturation: &Saturation, options: MpcOptions) -> Result<Self> {
        let hi = *saturation.limits();
        Self::with_box(model, reference, -hi, hi, options)
    }

    /// As [`MpcController::new`] with an input box `lo <= tau <= hi` of its own (asymmetric
    /// limits; `-inf`/`inf`: none). `lo < hi` per axis.
    pub fn with_box(
        model: Vessel,
        reference: R,
        lo: Vector3<f64>,
        hi: Vector3<f64>,
        options: MpcOptions,
    ) -> Result<Self> {
        options.validate()?;
        for i in 0..3 {
            if lo[i].is_nan()
                || hi[i].is_nan()
                || lo[i] >= hi[i]
                || lo[i] == f64::INFINITY
                || hi[i] == f64::NEG_INFINITY
            {
                return Err(UsvError::invalid(
                    format!("controller.tau_box[{i}]"),
                    format!("[{}, {}]", lo[i], hi[i]),
                    "the input box needs lo < hi",
                ));
            }
        }
        Ok(MpcController {
            model,
            reference,
            options,
            lo,
            hi,
            memory: RefCell::new(Memory::default()),
            workspace: RefCell::new(Workspace::default()),
        })
    }

    /// The options.
    pub fn options(&self) -> &MpcOptions {
        &self.options
    }

    /// The vessel model of the prediction.
    pub fn vessel(&self) -> &Vessel {
        &self.model
    }

    /// The report of the run so far.
    pub fn report(&self) -> MpcReport {
        let mut r = self.memory.borrow().report.clone();
        r.solver_builds = self.workspace.borrow().builds;
        r
    }

    /// `tau` clipped to the input box.
    pub fn clip(&self, tau: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| tau[i].clamp(self.lo[i], self.hi[i]))
    }

    /// The linearisation at time `t` from the measured state `x0 = [eta, nu]`; `nominal`: the
    /// inputs to roll out (length `N`; `None`: the reference's feed-forward clipped to the box).
    /// Only [`Linearise::Prediction`] reads `nominal`.
    pub fn linearise(&self, t: f64, x0: &Vector6<f64>, nominal: Option<&[Vector3<f64>]>) -> Result<Linearisation> {
        self.linearise_at(self.options.linearise, t, x0, nominal)
    }

    /// The reference over the horizon from `t`: the times `t_k`, `r_k = [x_d, nu_d]` (`k = 0..N`)
    /// and the feed-forward `u_ref_k` (`k = 0..N-1`).
    fn preview(&self, t: f64) -> (Vec<f64>, Vec<Vector6<f64>>, Vec<Vector3<f64>>) {
        let n = self.options.horizon;
        let ts = self.options.sample_time;
        let times: Vec<f64> = (0..=n).map(|k| t + k as f64 * ts).collect();
        let mut x_ref = Vec::with_capacity(n + 1);
        let mut u_ref = Vec::with_capacity(n);
        for (k, &tk) in times.iter().enumerate() {
            let rf: RefSample = self.reference.sample(tk);
            let (nu_d, nu_d_dot) = rf.body_motion(); // (22)
            x_ref.push(Vector6::new(rf.pos[0], rf.pos[1], rf.pos[2], nu_d[0], nu_d[1], nu_d[2]));
            if k < n {
                u_ref.push(self.model.mass() * nu_d_dot + self.model.forces(&nu_d));
            }
        }
        (times, x_ref, u_ref)
    }

    /// As [`MpcController::linearise`], along `point` whatever the options say.
    pub fn linearise_at(
        &self,
        point: Linearise,
        t: f64,
        x0: &Vector6<f64>,
        nominal: Option<&[Vector3<f64>]>,
    ) -> Result<Linearisation> {
        let o = &self.options;
        let n = o.horizon;
        let ts = o.sample_time;
        let (times, mut x_ref, u_ref) = self.preview(t);
        let mut x_nom = Vec::with_capacity(n + 1);
        let mut a = Vec::with_capacity(n);
        let mut b = Vec::with_capacity(n);
        let mut d = Vec::with_capacity(n);
        let u_nom: Vec<Vector3<f64>>;
        let dx0;
        match point {
            Linearise::Prediction => {
                u_nom = match nominal {
                    Some(u) if u.len() == n => u.to_vec(),
                    _ => u_ref.iter().map(|u| self.clip(u)).collect(),
                };
                x_nom.push(*x0);
                for k in 0..n {
                    let s = discrete_step(&self.model, &x_nom[k], &u_nom[k], ts, o.substeps)?;
                    x_nom.push(s.next);
                    a.push(s.a);
                    b.push(s.b);
                    d.push(Vector6::zeros());
                }
                dx0 = Vector6::zeros();
            }
            Linearise::Reference => {
                u_nom = u_ref.clone();
                // The reference's heading on the branch of the measured one, then continuous.
                x_ref[0][2] = x0[2] - wrap_angle(x0[2] - x_ref[0][2]);
                for k in 1..=n {
                    x_ref[k][2] = x_ref[k - 1][2] - wrap_angle(x_ref[k - 1][2] - x_ref[k][2]);
                }
                x_nom.extend_from_slice(&x_ref);
                for k in 0..n {
                    let s = discrete_step(&self.model, &x_nom[k], &u_nom[k], ts, o.substeps)?;
                    a.push(s.a);
                    b.push(s.b);
                    d.push(s.next - x_nom[k + 1]);
                }
                let mut e = x0 - x_nom[0];
                e[2] = wrap_angle(e[2]);
                dx0 = e;
            }
        }
        for k in 0..=n {
            x_ref[k][2] = x_nom[k][2] - wrap_angle(x_nom[k][2] - x_ref[k][2]);
        }
        let lin = Linearisation {
            t: times,
            x_nom,
            u_nom,
            x_ref,
            u_ref,
            a,
            b,
            d,
            dx0,
        };
        check_finite(t, &lin)?;
        Ok(lin)
    }

    /// The linearisation along a given nominal trajectory: states `xs = [x_bar_0 .. x_bar_{N-1}]`
    /// and inputs `us = [u_bar_0 .. u_bar_{N-1}]` (e.g. the last plan's prediction shifted by one
    /// sample), `x_bar_N = F(x_bar_{N-1}, u_bar_{N-1})`; the defects `d_k = F(x_bar_k, u_bar_k) -
    /// x_bar_{k+1}` and `dx_0 = x_0 - x_bar_0` enter the QP (multiple shooting: an unstable plant,
    /// such as the paper's vessel, anti-damped in yaw, is never rolled out open loop).
    pub fn linearise_along(
        &self,
        t: f64,
        x0: &Vector6<f64>,
        xs: &[Vector6<f64>],
        us: &[Vector3<f64>],
    ) -> Result<Linearisation> {
        let n = self.options.horizon;
        if xs.len() != n || us.len() != n {
            return Err(UsvError::invalid(
                "nominal",
                format!("{} states, {} inputs", xs.len(), us.len()),
                format!("the horizon needs {n} of each"),
            ));
        }
        let ts = self.options.sample_time;
        let (times, x_ref, u_ref) = self.preview(t);
        let mut lin = Linearisation {
            t: times,
            x_nom: xs.to_vec(),
            u_nom: us.to_vec(),
            x_ref,
            u_ref,
            a: Vec::with_capacity(n),
            b: Vec::with_capacity(n),
            d: Vec::with_capacity(n),
            dx0: Vector6::zeros(),
        };
        for k in 0..n {
            let s = discrete_step(&self.model, &lin.x_nom[k], &lin.u_nom[k], ts, self.options.substeps)?;
            if k + 1 < n {
                lin.d.push(s.next - lin.x_nom[k + 1]);
            } else {
                lin.x_nom.push(s.next);
                lin.d.push(Vector6::zeros());
            }
            lin.a.push(s.a);
            lin.b.push(s.b);
        }
        let mut e = x0 - lin.x_nom[0];
        e[2] = wrap_angle(e[2]);
        lin.dx0 = e;
        for k in 0..=n {
            lin.x_ref[k][2] = lin.x_nom[k][2] - wrap_angle(lin.x_nom[k][2] - lin.x_ref[k][2]);
        }
        check_finite(t, &lin)?;
        Ok(lin)
    }

    /// [`MpcController::linearise_along`], then the QP of [`MpcController::plan`].
    pub fn plan_along(
        &self,
        t: f64,
        x0: &Vector6<f64>,
        xs: &[Vector6<f64>],
        us: &[Vector3<f64>],
        u_prev: Option<Vector3<f64>>,
    ) -> Result<MpcPlan> {
        let lin = self.linearise_along(t, x0, xs, us)?;
        Ok(self.solve_lin(lin, u_prev))
    }

    /// Weights and limits of the QP for `lin`; `u_prev` is the force held now (`None` at the
    /// first sample). Returns the DARE outcome as in [`MpcPlan::dare_converged`].
    pub fn terms(&self, lin: &Linearisation, u_prev: Option<Vector3<f64>>) -> (QpTerms, Option<bool>) {
        let o = &self.options;
        let q = o.q();
        let r = Matrix3::from_diagonal(&o.r);
        let n = lin.a.len();
        let (p_n, converged) = match o.terminal {
            Terminal::Zero => (Matrix6::zeros(), None),
            Terminal::Stage => (q, None),
            Terminal::Dare => match terminal::dare(&lin.a[n - 1], &lin.b[n - 1], &q, &r) {
                Some((p, ok)) => (p, Some(ok)),
                None => (q, None),
            },
        };
        let terms = QpTerms {
            q,
            p_n,
            r,
            lo: self.lo,
            hi: self.hi,
            du_max: o.rate_max * o.sample_time,
            u_prev,
            b1: o.b1,
            b2: o.constrain_b2.then_some(o.b2),
            rho1: o.slack_l1,
            rho2: o.slack_l2,
        };
        (terms, converged)
    }

    /// Up to `iterations` QPs ([`MpcController::plan`]), each about a nominal improved by the last
    /// (sequential QP, [`Linearise::Prediction`] only; one QP with [`Linearise::Reference`]).
    /// Between two QPs the nominal inputs move towards the QP's plan by the largest step
    /// `alpha` in `1, 1/2, ..., 1/256` whose nonlinear rollout has a lower cost
    /// ([`MpcController::rollout_cost`]); the rounds stop when no step lowers it, when the plan
    /// moves by less than `1e-6 (1 + |u|)`, or when a solve fails. Returns the last plan and the
    /// QPs solved.
    pub fn plan_iterated(
        &self,
        t: f64,
        x0: &Vector6<f64>,
        nominal: Option<&[Vector3<f64>]>,
        u_prev: Option<Vector3<f64>>,
        iterations: usize,
    ) -> Result<(MpcPlan, usize)> {
        let prediction = self.options.linearise == Linearise::Prediction;
        // Along the prediction when there is one to follow; along the reference at the first
        // sample and when the rolled-out nominal is not finite (the paper's vessel is
        // anti-damped in yaw: an open-loop rollout can escape in finite time).
        let mut plan = match nominal {
            Some(u) if prediction => match self.plan_at(Linearise::Prediction, t, x0, Some(u), u_prev) {
                Err(UsvError::NonFinite { .. }) => self.plan_at(Linearise::Reference, t, x0, None, u_prev)?,
                other => other?,
            },
            _ => self.plan_at(Linearise::Reference, t, x0, None, u_prev)?,
        };
        let mut qps = 1;
        let rounds = if prediction { iterations.max(1) } else { 1 };
        let mut cost = self.rollout_cost(t, x0, &plan.lin.u_nom).unwrap_or(f64::INFINITY);
        while qps < rounds && plan.solved() && !plan.u.is_empty() {
            let un = plan.lin.u_nom.clone();
            let moved = plan
                .u
                .iter()
                .zip(&un)
                .any(|(u, un)| (0..3).any(|i| (u[i] - un[i]).abs() > 1e-6 * (1.0 + un[i].abs())));
            if !moved {
                break;
            }
            let mut next = None;
            let mut alpha = 1.0;
            for _ in 0..9 {
                let trial: Vec<Vector3<f64>> = plan.u.iter().zip(&un).map(|(u, n)| n + alpha * (u - n)).collect();
                if let Some(c) = self.rollout_cost(t, x0, &trial) {
                    if c < cost {
                        next = Some((trial, c));
                        break;
                    }
                }
                alpha *= 0.5;
            }
            let Some((trial, c)) = next else { break };
            cost = c;
            plan = self.plan_at(Linearise::Prediction, t, x0, Some(&trial), u_prev)?;
            qps += 1;
        }
        Ok((plan, qps))
    }

    /// The QP's cost (without its constant-free form: the stage, terminal, input and slack
    /// terms) of the nonlinear rollout of `u` (length `N`) from `x0` at time `t`, the slacks
    /// being the constraint excesses; `None` if the rollout is not finite.
    pub fn rollout_cost(&self, t: f64, x0: &Vector6<f64>, u: &[Vector3<f64>]) -> Option<f64> {
        let lin = self.linearise_at(Linearise::Prediction, t, x0, Some(u)).ok()?;
        let (terms, _) = self.terms(&lin, None);
        let n = lin.a.len();
        let mut cost = 0.0;
        for k in 1..=n {
            let e = lin.x_nom[k] - lin.x_ref[k];
            let w = if k == n { &terms.p_n } else { &terms.q };
            cost += e.dot(&(w * e));
            for i in 0..3 {
                let s1 = (e[i].abs() - terms.b1[i]).max(0.0);
                cost += terms.rho1 * s1 + terms.rho2 * s1 * s1;
                if let Some(b2) = terms.b2 {
                    let s2 = (e[3 + i].abs() - b2[i]).max(0.0);
                    cost += terms.rho1 * s2 + terms.rho2 * s2 * s2;
                }
            }
        }
        for k in 0..n {
            let f = lin.u_nom[k] - lin.u_ref[k];
            cost += f.dot(&(terms.r * f));
        }
        cost.is_finite().then_some(cost)
    }

    /// Linearise, build and solve the QP of one sample (no memory is read or changed; the kept
    /// solver is reused as [`MpcOptions::reuse`] says).
    pub fn plan(
        &self,
        t: f64,
        x0: &Vector6<f64>,
        nominal: Option<&[Vector3<f64>]>,
        u_prev: Option<Vector3<f64>>,
    ) -> Result<MpcPlan> {
        self.plan_at(self.options.linearise, t, x0, nominal, u_prev)
    }

    /// As [`MpcController::plan`], linearised along `point`.
    pub fn plan_at(
        &self,
        point: Linearise,
        t: f64,
        x0: &Vector6<f64>,
        nominal: Option<&[Vector3<f64>]>,
        u_prev: Option<Vector3<f64>>,
    ) -> Result<MpcPlan> {
        let lin = self.linearise_at(point, t, x0, nominal)?;
        Ok(self.solve_lin(lin, u_prev))
    }

    /// The QP of `lin`, solved, and what its solution means.
    fn solve_lin(&self, lin: Linearisation, u_prev: Option<Vector3<f64>>) -> MpcPlan {
        let (terms, dare_converged) = self.terms(&lin, u_prev);
        let qp = qp::build(&lin, &terms);
        let o = &self.options;
        let solution = self.workspace.borrow_mut().solve(&qp, &o.solver_settings(), o.reuse);
        let mut plan = MpcPlan {
            lin,
            terms,
            qp,
            solution,
            dare_converged: if self.options.terminal == Terminal::Dare {
                dare_converged
            } else {
                None
            },
            u: Vec::new(),
            x: Vec::new(),
            max_slack: (0.0, None),
            infeasible: false,
        };
        if plan.solved() && plan.solution.x.len() == plan.qp.layout.len() {
            let l = plan.qp.layout;
            let z = &plan.solution.x;
            let n = l.horizon;
            plan.x.push(plan.lin.x_nom[0] + plan.lin.dx0);
            for k in 0..n {
                plan.u
                    .push(plan.lin.u_nom[k] + Vector3::from_column_slice(&z[l.du(k)..l.du(k) + 3]));
                plan.x
                    .push(plan.lin.x_nom[k + 1] + Vector6::from_column_slice(&z[l.dx(k + 1)..l.dx(k + 1) + 6]));
            }
            let mut worst = (0.0, 0.0, None);
            let sigma = plan.terms.slack_unit();
            for k in 1..=n {
                for i in 0..3 {
                    let s1 = sigma * z[l.s1(k) + i].max(0.0);
                    if s1 / self.options.b1[i] > worst.0 {
                        worst = (s1 / self.options.b1[i], s1, Some(Signal::Z1(i)));
                    }
                    if l.soft_b2 {
                        let s2 = sigma * z[l.s2(k) + i].max(0.0);
                        if s2 / self.options.b2[i] > worst.0 {
                            worst = (s2 / self.options.b2[i], s2, Some(Signal::Z2(i)));
                        }
                    }
                }
            }
            plan.max_slack = (worst.1, worst.2);
            plan.infeasible = worst.0 > SLACK_TOL;
        }
        plan
    }

    /// One sample of the law, with its memory: solve, update the held force and the report.
    // Out of line: a solve every `Ts` is the cold path of the loop, and inlined it made each
    // driver copy of the MPC law (reference x actuation x CPU path) one more copy of the whole QP
    // set-up for LLVM to optimise (issue 25).
    #[inline(never)]
    fn sample(&self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Result<()> {
        let start = Instant::now();
        let cpu_start = clock::thread_cpu_seconds();
        let mut m = self.memory.borrow_mut();
        let x0 = Vector6::new(eta[0], eta[1], eta[2], nu[0], nu[1], nu[2]);
        let n = self.options.horizon;
        // The previous plan shifted by one sample (its last input repeated).
        let shifted: Option<Vec<Vector3<f64>>> = (m.plan.len() == n).then(|| {
            let mut s = m.plan[1.min(n - 1)..].to_vec();
            s.resize(n, m.plan[n - 1]);
            s
        });
        let u_prev = (m.samples > 0).then_some(m.held);
        let rounds = if m.samples == 0 {
            self.options.first_iterations
        } else {
            self.options.iterations
        };
        let along = self.options.linearise == Linearise::Prediction && m.plan_x.len() == n + 1 && shifted.is_some();
        let (plan, qps) = if along {
            // The last plan's prediction shifted by one sample (its last state repeated: the
            // last stage is re-predicted from it).
            let xs: Vec<Vector6<f64>> = m.plan_x[1..].to_vec();
            let us = shifted.clone().unwrap_or_default();
            match self.plan_along(t, &x0, &xs, &us, u_prev) {
                Err(UsvError::NonFinite { .. }) => self.plan_iterated(t, &x0, None, u_prev, 1)?,
                Err(e) => return Err(e),
                Ok(mut plan) => {
                    let mut qps = 1;
                    while qps < rounds && plan.solved() && !plan.u.is_empty() {
                        let next = self.plan_along(t, &x0, &plan.x[..n], &plan.u, u_prev)?;
                        qps += 1;
                        plan = next;
                    }
                    (plan, qps)
                }
            }
        } else {
            self.plan_iterated(t, &x0, shifted.as_deref(), u_prev, rounds)?
        };
        m.report.qps += qps as u64;
        m.samples += 1;
        m.report.samples += 1;
        m.report.iterations += u64::from(plan.solution.iterations);
        if self.options.terminal == Terminal::Dare && plan.dare_converged != Some(true) {
            m.report.terminal_fallbacks += 1;
        }
        if plan.solved() && !plan.u.is_empty() {
            if plan.solution.status == SolverStatus::AlmostSolved {
                m.report.almost_solved += 1;
            }
            if plan.infeasible {
                let (s, sig) = plan.max_slack;
                let what = match sig {
                    Some(sig) => format!("hard constraints infeasible: slack {s:.3e} on |{sig}|"),
                    None => "hard constraints infeasible".to_string(),
                };
                m.report.infeasible += 1;
                if m.report.first_infeasible.is_none() {
                    m.report.first_infeasible = Some(MpcEvent { t, what: what.clone() });
                }
                if self.options.on_infeasible == OnInfeasible::Stop {
                    return Err(UsvError::External {
                        t,
                        what: "controller (MPC constraints)".into(),
                        message: what,
                    });
                }
            }
            if plan.max_slack.0 > m.report.max_slack {
                m.report.max_slack = plan.max_slack.0;
                m.report.max_slack_signal = plan.max_slack.1;
            }
            m.held = self.clip(&plan.u[0]);
            m.plan = plan.u;
            m.plan_x = plan.x;
        } else {
            let what = format!(
                "QP solve ended {:?} after {} iterations",
                plan.solution.status, plan.solution.iterations
            );
            m.report.failures += 1;
            if m.report.first_failure.is_none() {
                m.report.first_failure = Some(MpcEvent { t, what: what.clone() });
            }
            if self.options.on_failure == OnFailure::Stop {
                return Err(UsvError::External {
                    t,
                    what: "controller (MPC solver)".into(),
                    message: what,
                });
            }
            // Fallback: the nominal input of this sample (the previous plan's next one).
            m.held = self.clip(&plan.lin.u_nom[0]);
            m.plan = plan.lin.u_nom;
            m.plan_x = plan.lin.x_nom;
        }
        m.report.step_seconds.push(start.elapsed().as_secs_f64());
        if let (Some(t0), Some(t1)) = (cpu_start, clock::thread_cpu_seconds()) {
            m.report.step_cpu_seconds.push(t1 - t0);
        }
        Ok(())
    }
}

impl<R: Reference> Controller for MpcController<R> {
    type State = SVector<f64, 0>;

    fn initial_state(&self) -> Self::State {
        SVector::zeros()
    }

    fn control(
        &self,
        t: f64,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        _xc: &Self::State,
        reference: &RefSample,
    ) -> Result<ControlOutput<Self::State>> {
        let due = {
            let m = self.memory.borrow();
            let ts = self.options.sample_time;
            // The k-th sample at t_first + k Ts (no accumulated rounding), taken at the first step
            // at or after it.
            m.samples == 0 || t >= m.t_first + m.samples as f64 * ts - 1e-9 * ts
        };
        if due {
            if self.memory.borrow().samples == 0 {
                self.memory.borrow_mut().t_first = t;
            }
            self.sample(t, eta, nu)?;
        }
        let tau = self.memory.borrow().held;
        let (nu_d, _) = reference.body_motion(); // eq. (22)
        Ok(ControlOutput {
            tau,
            dxc: SVector::zeros(),
            z1: eta - reference.pos,
            z2: nu - nu_d,
            alpha: nu_d,
        })
    }

    fn reset(&mut self) {
        *self.memory.get_mut() = Memory::default();
        // A new solver too: the kept one's equilibration came from this run's first QP, and a
        // reset run must give the bits of a new law.
        *self.workspace.get_mut() = Workspace::default();
    }

    fn is_sampled(&self) -> bool {
        true
    }

    fn constraint_bounds(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        Some((self.options.b1, self.options.b2))
    }

    fn mpc_report(&self) -> Option<MpcReport> {
        Some(self.report())
    }
}
