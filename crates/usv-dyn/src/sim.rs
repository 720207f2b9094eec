//! The closed loop (plant + saturation + controller + reference + disturbance), its fixed-step
//! RK4 driver, recording, constraint events and run metrics.
//!
//! A step allocates nothing: the integrator owns its stage buffers, and the recording buffer is
//! sized once before the run ([`Recording::for_config`]) or owned by the caller (any
//! [`Observer`]).

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Matrix3, Vector2, Vector3, Vector6};

use crate::controller::{ControlOutput, Controller};
use crate::disturbance::Disturbance;
use crate::error::{check, Result, Signal, UsvError};
use crate::integrator::{ControllerState, OdeState, Rk4, System};
use crate::reference::{RefSample, Reference};
use crate::saturation::Saturation;
use crate::vessel::{rotation, Vessel};

/// Largest number of integration steps in one run.
pub const MAX_STEPS: u64 = 1_000_000_000;
/// Default limit on the memory a [`Recording`] may reserve (1 GiB).
pub const DEFAULT_MAX_RECORD_BYTES: u64 = 1 << 30;
/// Largest `|t0|` (s): beyond it `t + dt` loses the step size to rounding.
pub const MAX_T0: f64 = 1.0e9;
/// How many steps run between two checks of the cancel flag.
const CANCEL_CHECK_EVERY: u64 = 4096;

/// When the control law is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ControlTiming {
    /// At every RK4 stage: the continuous-time law of the paper. Default.
    #[default]
    Continuous,
    /// Once per step at its start, `tau` and the adaptive-law rates held over the step (a
    /// digital controller with sample time `dt`).
    ZeroOrderHold,
}

/// Time grid and recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Step size `h` (s).
    pub dt: f64,
    /// Duration (s). The run takes `round(duration / dt)` steps.
    pub duration: f64,
    /// Record every `record_every`-th step (and always the last).
    pub record_every: u64,
    pub timing: ControlTiming,
    /// Start time (s).
    pub t0: f64,
    /// Refuse recordings larger than this many bytes.
    pub max_record_bytes: u64,
}

impl SimConfig {
    pub fn new(dt: f64, duration: f64) -> Self {
        SimConfig {
            dt,
            duration,
            record_every: 1,
            timing: ControlTiming::Continuous,
            t0: 0.0,
            max_record_bytes: DEFAULT_MAX_RECORD_BYTES,
        }
    }

    pub fn record_every(mut self, k: u64) -> Self {
        self.record_every = k;
        self
    }

    pub fn timing(mut self, timing: ControlTiming) -> Self {
        self.timing = timing;
        self
    }

    /// Validate and return the number of steps.
    pub fn steps(&self) -> Result<u64> {
        check::positive("dt", self.dt)?;
        check::positive("duration", self.duration)?;
        check::finite("t0", self.t0)?;
        if self.t0.abs() > MAX_T0 {
            return Err(UsvError::invalid(
                "t0",
                self.t0,
                format!("|t0| must not exceed {MAX_T0:e} s"),
            ));
        }
        if self.dt > self.duration {
            return Err(UsvError::invalid(
                "dt",
                self.dt,
                format!("must not exceed duration = {}", self.duration),
            ));
        }
        if self.record_every == 0 {
            return Err(UsvError::invalid("record_every", 0, "must be >= 1"));
        }
        let n = (self.duration / self.dt).round();
        if n > MAX_STEPS as f64 {
            return Err(UsvError::ResourceLimit {
                what: format!("steps (duration / dt = {} / {})", self.duration, self.dt),
                needed: n as u64,
                limit: MAX_STEPS,
            });
        }
        Ok((n as u64).max(1))
    }

    /// Number of recorded samples: steps `0, k, 2k, ...` and always the last.
    pub fn samples(&self) -> Result<u64> {
        let n = self.steps()?;
        let k = self.record_every;
        Ok(n / k + 1 + u64::from(n % k != 0))
    }
}

/// Initial plant state `eta(0), nu(0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    pub eta: Vector3<f64>,
    pub nu: Vector3<f64>,
}

impl InitialState {
    /// The paper's: `eta(0) = [0.01, 1, -0.012]`, `nu(0) = [0.08, 0.08, -0.1]`.
    pub fn paper() -> Self {
        InitialState {
            eta: Vector3::new(0.01, 1.0, -0.012),
            nu: Vector3::new(0.08, 0.08, -0.1),
        }
    }
}

/// The whole closed-loop state integrated by RK4: `[eta, nu]` and the controller state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoopState<S> {
    /// `[x, y, psi, u, v, r]`.
    pub plant: Vector6<f64>,
    pub xc: S,
}

impl<S> ClosedLoopState<S> {
    #[inline]
    pub fn eta(&self) -> Vector3<f64> {
        self.plant.fixed_rows::<3>(0).into_owned()
    }
    #[inline]
    pub fn nu(&self) -> Vector3<f64> {
        self.plant.fixed_rows::<3>(3).into_owned()
    }
}

impl<S: OdeState> OdeState for ClosedLoopState<S> {
    #[inline]
    fn zero() -> Self {
        ClosedLoopState {
            plant: Vector6::zeros(),
            xc: S::zero(),
        }
    }
    #[inline]
    fn axpy(&mut self, a: f64, x: &Self) {
        OdeState::axpy(&mut self.plant, a, &x.plant);
        self.xc.axpy(a, &x.xc);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.plant.iter().all(|v| v.is_finite()) && self.xc.all_finite()
    }
}

/// Everything known at one recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a, S> {
    pub t: f64,
    pub eta: Vector3<f64>,
    pub nu: Vector3<f64>,
    pub reference: &'a RefSample,
    /// `nu_d = J(psi_d)^T x_d'`: the body velocity of a vessel exactly on the reference, eq. (22).
    pub nu_d: Vector3<f64>,
    pub control: &'a ControlOutput<S>,
    pub tau_sat: Vector3<f64>,
    pub xc: &'a S,
}

/// Receives the recorded samples.
pub trait Observer<S> {
    fn observe(&mut self, sample: &Sample<'_, S>);
}

/// Discards everything (for metrics-only runs).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoRecording;

impl<S> Observer<S> for NoRecording {
    #[inline]
    fn observe(&mut self, _sample: &Sample<'_, S>) {}
}

/// Column store of recorded signals. Vectors are flat, row-major `(n, 3)`; `xc` is
/// `(n, dim(controller state))`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    pub t: Vec<f64>,
    pub eta: Vec<f64>,
    pub nu: Vec<f64>,
    pub eta_d: Vec<f64>,
    pub nu_d: Vec<f64>,
    pub z1: Vec<f64>,
    pub z2: Vec<f64>,
    pub alpha: Vec<f64>,
    pub tau: Vec<f64>,
    pub tau_sat: Vec<f64>,
    pub xc: Vec<f64>,
    pub xc_dim: usize,
}

impl Recording {
    /// Bytes per recorded sample for a controller state of dimension `xc_dim`.
    pub fn bytes_per_sample(xc_dim: usize) -> u64 {
        ((1 + 9 * 3 + xc_dim) * std::mem::size_of::<f64>()) as u64
    }

    /// A recording with room for every sample of `config` (refused, before allocating, when it
    /// would exceed `config.max_record_bytes`).
    pub fn for_config(config: &SimConfig, xc_dim: usize) -> Result<Self> {
        let n = config.samples()?;
        let needed = n.saturating_mul(Self::bytes_per_sample(xc_dim));
        if needed > config.max_record_bytes {
            return Err(UsvError::ResourceLimit {
                what: format!("recording memory in bytes ({n} samples; raise record_every or shorten the run)"),
                needed,
                limit: config.max_record_bytes,
            });
        }
        let n = n as usize;
        let v3 = || Vec::with_capacity(3 * n);
        Ok(Recording {
            t: Vec::with_capacity(n),
            eta: v3(),
            nu: v3(),
            eta_d: v3(),
            nu_d: v3(),
            z1: v3(),
            z2: v3(),
            alpha: v3(),
            tau: v3(),
            tau_sat: v3(),
            xc: Vec::with_capacity(xc_dim * n),
            xc_dim,
        })
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

impl<S: ControllerState> Observer<S> for Recording {
    fn observe(&mut self, s: &Sample<'_, S>) {
        self.t.push(s.t);
        self.eta.extend_from_slice(s.eta.as_slice());
        self.nu.extend_from_slice(s.nu.as_slice());
        self.eta_d.extend_from_slice(s.reference.pos.as_slice());
        self.nu_d.extend_from_slice(s.nu_d.as_slice());
        self.z1.extend_from_slice(s.control.z1.as_slice());
        self.z2.extend_from_slice(s.control.z2.as_slice());
        self.alpha.extend_from_slice(s.control.alpha.as_slice());
        self.tau.extend_from_slice(s.control.tau.as_slice());
        self.tau_sat.extend_from_slice(s.tau_sat.as_slice());
        self.xc.extend_from_slice(s.xc.components());
    }
}

/// How one constrained signal behaved over a run (checked at every step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstraintEvent {
    pub signal: Signal,
    pub bound: f64,
    /// First and last step time with `|z| >= bound` (`None` if never).
    pub first_t: Option<f64>,
    pub last_t: Option<f64>,
    /// Time spent on or outside the bound (steps outside times `dt`).
    pub time_outside: f64,
    /// Time the law's guard was engaged (`|z|` beyond [`Controller::guard_bounds`], e.g. the
    /// guarded barrier's clamp at `(1 - margin) b`); 0 if the law has no guard.
    pub time_guarded: f64,
    /// Largest `|z|` over the run.
    pub max_abs: f64,
}

impl ConstraintEvent {
    pub fn violated(&self) -> bool {
        self.first_t.is_some()
    }
}

/// Summary statistics over every integration step (not only the recorded ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    pub max_abs_z1: Vector3<f64>,
    pub max_abs_z2: Vector3<f64>,
    /// RMS over the steps with `t >= t0 + duration / 2`.
    pub rms_z1_second_half: Vector3<f64>,
    pub rms_z2_second_half: Vector3<f64>,
    /// Fraction of steps with `|tau_i| > tau_i_max`.
    pub saturation_fraction: Vector3<f64>,
    /// `integral |sat(tau)| dt` (left rectangles on the step grid).
    pub thrust_integral: f64,
    /// Largest `|sat(tau_i)|`.
    pub max_abs_tau_sat: Vector3<f64>,
}

/// What a completed run returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome<S> {
    pub t_end: f64,
    pub steps: u64,
    pub final_state: ClosedLoopState<S>,
    pub metrics: Metrics,
    /// `z1[0..3]` then `z2[0..3]`; empty (`None`) if the controller has no bounds.
    pub events: Option<[ConstraintEvent; 6]>,
}

#[derive(Debug, Clone, Copy)]
struct Accumulator {
    n: u64,
    n_half: u64,
    sum_sq_z1: [SumSq; 3],
    sum_sq_z2: [SumSq; 3],
    sat_count: [u64; 3],
    thrust: f64,
    max_z1: Vector3<f64>,
    max_z2: Vector3<f64>,
    max_tau: Vector3<f64>,
    events: Option<[ConstraintEvent; 6]>,
    guard: [f64; 6],
}

impl Accumulator {
    fn new(bounds: Option<(Vector3<f64>, Vector3<f64>)>, guard: Option<(Vector3<f64>, Vector3<f64>)>) -> Self {
        let events = bounds.map(|(b1, b2)| {
            std::array::from_fn(|k| {
                let (signal, bound) = if k < 3 {
                    (Signal::Z1(k), b1[k])
                } else {
                    (Signal::Z2(k - 3), b2[k - 3])
                };
                ConstraintEvent {
                    signal,
                    bound,
                    first_t: None,
                    last_t: None,
                    time_outside: 0.0,
                    time_guarded: 0.0,
                    max_abs: 0.0,
                }
            })
        });
        let guard = guard.map_or([f64::INFINITY; 6], |(g1, g2)| {
            std::array::from_fn(|k| if k < 3 { g1[k] } else { g2[k - 3] })
        });
        Accumulator {
            n: 0,
            n_half: 0,
            sum_sq_z1: [SumSq::ZERO; 3],
            sum_sq_z2: [SumSq::ZERO; 3],
            sat_count: [0; 3],
            thrust: 0.0,
            max_z1: Vector3::zeros(),
            max_z2: Vector3::zeros(),
            max_tau: Vector3::zeros(),
            events,
            guard,
        }
    }

    /// `weight` is the step length this sample stands for (0 for the final sample).
    #[inline]
    fn add<S>(
        &mut self,
        t: f64,
        second_half: bool,
        out: &ControlOutput<S>,
        tau_sat: &Vector3<f64>,
        sat_active: [bool; 3],
        weight: f64,
    ) {
        self.n += 1;
        for i in 0..3 {
            self.max_z1[i] = self.max_z1[i].max(out.z1[i].abs());
            self.max_z2[i] = self.max_z2[i].max(out.z2[i].abs());
            self.max_tau[i] = self.max_tau[i].max(tau_sat[i].abs());
            self.sat_count[i] += u64::from(sat_active[i]);
        }
        if second_half {
            self.n_half += 1;
            for i in 0..3 {
                self.sum_sq_z1[i].add(out.z1[i]);
                self.sum_sq_z2[i].add(out.z2[i]);
            }
        }
        if weight > 0.0 {
            self.thrust += scaled_norm(tau_sat) * weight;
        }
        if let Some(events) = self.events.as_mut() {
            for (k, e) in events.iter_mut().enumerate() {
                let z = if k < 3 { out.z1[k] } else { out.z2[k - 3] };
                let a = z.abs();
                e.max_abs = e.max_abs.max(a);
                if a >= e.bound {
                    e.first_t.get_or_insert(t);
                    e.last_t = Some(t);
                    e.time_outside += weight;
                }
                if a > self.guard[k] {
                    e.time_guarded += weight;
                }
            }
        }
    }

    fn finish(&self) -> (Metrics, Option<[ConstraintEvent; 6]>) {
        let nh = self.n_half.max(1) as f64;
        let n = self.n.max(1) as f64;
        (
            Metrics {
                max_abs_z1: self.max_z1,
                max_abs_z2: self.max_z2,
                rms_z1_second_half: Vector3::from_fn(|i, _| self.sum_sq_z1[i].rms(nh)),
                rms_z2_second_half: Vector3::from_fn(|i, _| self.sum_sq_z2[i].rms(nh)),
                saturation_fraction: Vector3::from_fn(|i, _| self.sat_count[i] as f64 / n),
                thrust_integral: self.thrust,
                max_abs_tau_sat: self.max_tau,
            },
            self.events,
        )
    }
}

/// The closed loop as an ODE system.
#[derive(Debug, Clone)]
pub struct ClosedLoop<C: Controller, R, D> {
    pub vessel: Vessel,
    pub saturation: Saturation,
    pub controller: C,
    pub reference: R,
    pub disturbance: D,
    timing: ControlTiming,
    held: Option<ControlOutput<C::State>>,
    /// The last reference sample and its time: RK4 asks twice at `t + h/2`, and the next step
    /// starts at the previous `t + h`, so this halves the reference evaluations.
    ref_cache: (f64, RefSample),
}

impl<C: Controller, R: Reference, D: Disturbance> ClosedLoop<C, R, D> {
    pub fn new(vessel: Vessel, saturation: Saturation, controller: C, reference: R, disturbance: D) -> Self {
        ClosedLoop {
            vessel,
            saturation,
            controller,
            reference,
            disturbance,
            timing: ControlTiming::Continuous,
            held: None,
            ref_cache: (f64::NAN, RefSample::default()),
        }
    }

    /// `x_d(t), x_d'(t), x_d''(t)`, from the one-entry cache when `t` repeats exactly.
    #[inline]
    fn reference_at(&mut self, t: f64) -> RefSample {
        if self.ref_cache.0.to_bits() != t.to_bits() {
            self.ref_cache = (t, self.reference.sample(t));
        }
        self.ref_cache.1
    }

    /// The plant and adaptive-state derivative for a given control output; `j = J(psi)`.
    #[inline]
    fn deriv_with(
        &mut self,
        t: f64,
        x: &ClosedLoopState<C::State>,
        j: &Matrix3<f64>,
        out: &ControlOutput<C::State>,
        dx: &mut ClosedLoopState<C::State>,
    ) -> Result<()> {
        if !out.tau.iter().all(|v| v.is_finite()) {
            return Err(UsvError::NonFinite { t, what: "tau".into() });
        }
        let eta = x.eta();
        let nu = x.nu();
        let tau_sat = self.saturation.apply(&out.tau);
        let h = self.disturbance.force(t, &eta, &nu);
        // eq. (4), kinematics.
        let eta_dot = j * nu;
        // Current (crate::sea): the kinetics act on nu_r = nu - nu_c, nu_c = J^T V_c.
        let vc = self.disturbance.current(t);
        let nu_dot = if vc.vel == Vector2::zeros() && vc.acc == Vector2::zeros() {
            // eq. (5).
            self.vessel.acceleration(&nu, &tau_sat, &h)
        } else {
            let jt = j.transpose();
            let nu_c = jt * Vector3::new(vc.vel[0], vc.vel[1], 0.0);
            // eq. (5), in nu_r.
            let nu_r_dot = self.vessel.acceleration(&(nu - nu_c), &tau_sat, &h);
            // nu_c' = r S^T nu_c + J^T V_c',  S^T w = [w_1, -w_0, 0].
            nu_r_dot + Vector3::new(nu_c[1], -nu_c[0], 0.0) * nu[2] + jt * Vector3::new(vc.acc[0], vc.acc[1], 0.0)
        };
        dx.plant.fixed_rows_mut::<3>(0).copy_from(&eta_dot);
        dx.plant.fixed_rows_mut::<3>(3).copy_from(&nu_dot);
        dx.xc = out.dxc;
        Ok(())
    }
}

impl<C: Controller, R: Reference, D: Disturbance> System for ClosedLoop<C, R, D> {
    type State = ClosedLoopState<C::State>;

    #[inline]
    fn deriv(&mut self, t: f64, x: &Self::State, dx: &mut Self::State) -> Result<()> {
        let j = rotation(x.plant[2]);
        let out = match (self.timing, self.held) {
            (ControlTiming::ZeroOrderHold, Some(held)) => held,
            _ => {
                let rf = self.reference_at(t);
                self.controller.control_rotated(t, &x.eta(), &x.nu(), &j, &x.xc, &rf)?
            }
        };
        self.deriv_with(t, x, &j, &out, dx)
    }
}

/// A complete simulation: the closed loop, its initial state and its time grid.
#[derive(Debug, Clone)]
pub struct Simulation<C: Controller, R, D> {
    pub system: ClosedLoop<C, R, D>,
    pub initial: InitialState,
    pub config: SimConfig,
    steps: u64,
}

impl<C: Controller, R: Reference, D: Disturbance> Simulation<C, R, D> {
    /// Validates the time grid and the initial state (finite; in strict barrier mode, initial
    /// errors strictly inside the constraint set).
    pub fn new(system: ClosedLoop<C, R, D>, initial: InitialState, config: SimConfig) -> Result<Self> {
        let steps = config.steps()?;
        system
            .disturbance
            .check_horizon(config.t0, config.t0 + steps as f64 * config.dt)?;
        check::finite3("initial.eta", &initial.eta)?;
        check::finite3("initial.nu", &initial.nu)?;
        let rf = system.reference.sample(config.t0);
        let xc0 = system.controller.initial_state();
        if !xc0.all_finite() {
            return Err(UsvError::invalid(
                "controller.initial_state",
                format!("{xc0:?}"),
                "must be finite",
            ));
        }
        match system
            .controller
            .control(config.t0, &initial.eta, &initial.nu, &xc0, &rf)
        {
            Ok(out) => check_output(config.t0, &out)?,
            Err(UsvError::ConstraintViolated {
                signal, value, bound, ..
            }) => {
                let field = match signal {
                    Signal::Z1(_) => "initial.eta",
                    Signal::Z2(_) => "initial.nu",
                };
                return Err(UsvError::invalid(
                    field,
                    format!("{value}"),
                    format!(
                        "initial error |{signal}| = {:.6} is not strictly inside its bound {bound} (strict barrier mode)",
                        value.abs()
                    ),
                ));
            }
            Err(e) => return Err(e),
        }
        Ok(Simulation {
            system,
            initial,
            config,
            steps,
        })
    }

    /// Number of integration steps.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Run and record into a buffer sized once up front.
    pub fn run_recorded(&mut self) -> Result<(Recording, Outcome<C::State>)> {
        let dim = self.system.controller.initial_state().components().len();
        let mut rec = Recording::for_config(&self.config, dim)?;
        let out = self.run(&mut rec, None)?;
        Ok((rec, out))
    }

    /// Run from the initial state. Samples go to `observer`; the run stops with
    /// [`UsvError::Cancelled`] soon after `cancel` becomes true.
    pub fn run<O: Observer<C::State>>(
        &mut self,
        observer: &mut O,
        cancel: Option<&AtomicBool>,
    ) -> Result<Outcome<C::State>> {
        let cfg = self.config;
        let sys = &mut self.system;
        sys.timing = cfg.timing;
        sys.held = None;
        sys.ref_cache.0 = f64::NAN;
        sys.controller.reset();
        sys.disturbance.reset(cfg.t0);
        let mut x = ClosedLoopState {
            plant: Vector6::new(
                self.initial.eta[0],
                self.initial.eta[1],
                self.initial.eta[2],
                self.initial.nu[0],
                self.initial.nu[1],
                self.initial.nu[2],
            ),
            xc: sys.controller.initial_state(),
        };
        sys.controller
            .observe(cfg.t0, &self.initial.eta, &self.initial.nu, &Vector3::zeros());
        let mut acc = Accumulator::new(sys.controller.constraint_bounds(), sys.controller.guard_bounds());
        let mut rk4 = Rk4::new();
        let mut k1 = ClosedLoopState::zero();
        let n = self.steps;
        let t_half = cfg.t0 + 0.5 * (n as f64) * cfg.dt;
        let k = cfg.record_every;
        let mut step: u64 = 0;
        loop {
            let t = cfg.t0 + (step as f64) * cfg.dt;
            let eta = x.eta();
            let nu = x.nu();
            let rf = sys.reference_at(t);
            let j = rotation(eta[2]);
            let out = sys.controller.control_rotated(t, &eta, &nu, &j, &x.xc, &rf)?;
            check_output(t, &out)?; // every step, the last one included
            let tau_sat = sys.saturation.apply(&out.tau);
            let last = step == n;
            acc.add(
                t,
                t >= t_half,
                &out,
                &tau_sat,
                sys.saturation.active(&out.tau),
                if last { 0.0 } else { cfg.dt },
            );
            if last || step % k == 0 {
                let nu_d = rotation(rf.pos[2]).transpose() * rf.vel;
                observer.observe(&Sample {
                    t,
                    eta,
                    nu,
                    reference: &rf,
                    nu_d,
                    control: &out,
                    tau_sat,
                    xc: &x.xc,
                });
            }
            if last {
                break;
            }
            if step % CANCEL_CHECK_EVERY == 0 {
                if let Some(flag) = cancel {
                    if flag.load(Ordering::Relaxed) {
                        return Err(UsvError::Cancelled { t });
                    }
                }
            }
            // One RK4 step; k1 reuses the controller evaluation above.
            sys.held = Some(out);
            sys.deriv_with(t, &x, &j, &out, &mut k1)?;
            rk4.set_k1(k1);
            let t_next = cfg.t0 + ((step + 1) as f64) * cfg.dt;
            rk4.step_with_k1(sys, t, cfg.dt, t_next, &mut x)?;
            step += 1;
            if !x.plant.iter().all(|v| v.is_finite()) {
                return Err(UsvError::NonFinite {
                    t: t_next,
                    what: non_finite_name(&x.plant).into(),
                });
            }
            if !x.xc.all_finite() {
                return Err(UsvError::NonFinite {
                    t: t_next,
                    what: "controller state".into(),
                });
            }
            sys.controller.observe(t_next, &x.eta(), &x.nu(), &tau_sat);
        }
        sys.held = None;
        let (metrics, events) = acc.finish();
        Ok(Outcome {
            t_end: cfg.t0 + (n as f64) * cfg.dt,
            steps: n,
            final_state: x,
            metrics,
            events,
        })
    }
}

/// The recorded control output must be finite (a NaN here would otherwise reach the recording
/// and the metrics at the last step, which no RK4 stage evaluates).
#[inline]
fn check_output<S: ControllerState>(t: f64, out: &ControlOutput<S>) -> Result<()> {
    let fields: [(&str, &Vector3<f64>); 4] = [
        ("tau", &out.tau),
        ("z1", &out.z1),
        ("z2", &out.z2),
        ("alpha", &out.alpha),
    ];
    for (what, v) in fields {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(UsvError::NonFinite { t, what: what.into() });
        }
    }
    if !out.dxc.all_finite() {
        return Err(UsvError::NonFinite {
            t,
            what: "controller state derivative".into(),
        });
    }
    Ok(())
}

/// Sum of squares without overflow: moderate values (|x| <= 1e100, the usual case) are summed
/// plainly; larger ones go to a scaled sum (as LAPACK's dnrm2), `scale^2 * ssq`.
#[derive(Debug, Clone, Copy)]
struct SumSq {
    plain: f64,
    scale: f64,
    ssq: f64,
}

impl SumSq {
    const ZERO: SumSq = SumSq {
        plain: 0.0,
        scale: 0.0,
        ssq: 0.0,
    };
    const PLAIN_MAX: f64 = 1e100;

    #[inline]
    fn add(&mut self, x: f64) {
        let a = x.abs();
        if a <= Self::PLAIN_MAX {
            self.plain += a * a;
        } else if a > self.scale {
            self.ssq = 1.0 + self.ssq * (self.scale / a).powi(2);
            self.scale = a;
        } else {
            self.ssq += (a / self.scale).powi(2);
        }
    }

    /// `sqrt(sum x_i^2 / n)`.
    fn rms(&self, n: f64) -> f64 {
        if self.scale == 0.0 {
            (self.plain / n).sqrt()
        } else {
            self.scale * ((self.plain / self.scale / self.scale + self.ssq) / n).sqrt()
        }
    }
}

/// `|v|` without overflow or underflow.
#[inline]
fn scaled_norm(v: &Vector3<f64>) -> f64 {
    let m = v.amax();
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * (v / m).norm()
}

fn non_finite_name(plant: &Vector6<f64>) -> &'static str {
    const NAMES: [&str; 6] = [
        "eta[0] (x)",
        "eta[1] (y)",
        "eta[2] (psi)",
        "nu[0] (u)",
        "nu[1] (v)",
        "nu[2] (r)",
    ];
    for (i, name) in NAMES.iter().enumerate() {
        if !plant[i].is_finite() {
            return name;
        }
    }
    "plant state"
}
