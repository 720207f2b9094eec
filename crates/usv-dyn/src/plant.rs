//! The plant of eqs. (4)-(5), knowing nothing of tracking: the vessel, its thrust saturation (1)
//! and the environment (disturbance force `H`, ocean current).
//!
//! ```text
//! eta' = J(psi) nu                                             (4)
//! M nu' + C(nu) nu + D(nu) nu + g(eta) = sat(tau) + H          (5), g = 0
//! ```
//!
//! With a current (see [`crate::sea`]) the kinetics act on the relative velocity
//! `nu_r = nu - J^T V_c`. [`PlantModel::rates`] is the one implementation of these equations:
//! the closed loop ([`crate::sim::ClosedLoop`]) and the steppable [`Plant`] both call it.
//!
//! [`Plant`] is what a user with their own controller, planner or learning agent steps:
//! `reset(eta, nu, t0)`, then `step(tau, dt)` (classical RK4, `tau` held over the step, as a
//! digital controller with a zero-order hold applies it). A step allocates nothing; a refused
//! step (non-finite `tau`, bad `dt`, a state that would stop being finite) leaves the state as it
//! was.

use nalgebra::{Matrix3, Matrix6, Matrix6x3, SVector, Vector2, Vector3, Vector6};

use crate::disturbance::Disturbance;
use crate::error::{check, Result, UsvError};
use crate::integrator::{OdeState, Rk4, System};
use crate::real::{Real, V3};
use crate::saturation::Saturation;
use crate::vessel::{CoriolisForm, Rot, Vessel, VesselCoeffs};

/// Largest `|t|` (s) of a plant or a run: beyond it `t + dt` loses the step size to rounding.
pub const MAX_T: f64 = 1.0e9;

/// The physics of eqs. (4)-(5): vessel, saturation and environment.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantModel<D> {
    /// The vessel: `M`, `C(nu)`, `D(nu)` of eq. (5).
    pub vessel: Vessel,
    /// The thrust limits of eq. (1).
    pub saturation: Saturation,
    /// The environment: the force `H` and the ocean current.
    pub disturbance: D,
}

impl<D: Disturbance> PlantModel<D> {
    /// The model of these three parts (each validated when it was built).
    pub fn new(vessel: Vessel, saturation: Saturation, disturbance: D) -> Self {
        PlantModel {
            vessel,
            saturation,
            disturbance,
        }
    }

    /// `[eta', nu']` at time `t` for the state `x = [x, y, psi, u, v, r]` under the applied
    /// (already saturated) force `tau_sat`; `j = J(psi)` is passed in so that a caller that
    /// needs it too (the control law) computes it once.
    #[inline(always)]
    pub fn rates(&mut self, t: f64, x: &Vector6<f64>, j: &Matrix3<f64>, tau_sat: &Vector3<f64>) -> Vector6<f64> {
        let h = self.force(t, x);
        self.rates_with_force(t, x, j, tau_sat, &h)
    }

    /// The disturbance force `H(t, eta, nu)` at the state `x`.
    #[inline(always)]
    pub fn force(&mut self, t: f64, x: &Vector6<f64>) -> Vector3<f64> {
        if self.disturbance.is_zero() {
            return Vector3::zeros(); // what it would answer, without the call
        }
        let eta = x.fixed_rows::<3>(0).into_owned();
        let nu = x.fixed_rows::<3>(3).into_owned();
        self.disturbance.force(t, &eta, &nu)
    }

    /// As [`PlantModel::rates`], with `H = h` already evaluated at `(t, x)`.
    #[inline(always)]
    pub fn rates_with_force(
        &mut self,
        t: f64,
        x: &Vector6<f64>,
        j: &Matrix3<f64>,
        tau_sat: &Vector3<f64>,
        h: &Vector3<f64>,
    ) -> Vector6<f64> {
        self.rates_with_forces_hint(t, x, j, tau_sat, h, None)
    }

    /// As [`PlantModel::rates_with_force`]; `n_hint`, if given, must be this vessel's
    /// `n(nu) = C(nu) nu + D(nu) nu` at the state's `nu` (e.g. computed by a control law that
    /// uses the same vessel as its model): it is used instead of computing `n` again when no
    /// current acts (with a current the kinetics need `n(nu_r)`, computed here).
    #[inline(always)]
    pub fn rates_with_forces_hint(
        &mut self,
        t: f64,
        x: &Vector6<f64>,
        j: &Matrix3<f64>,
        tau_sat: &Vector3<f64>,
        h: &Vector3<f64>,
        n_hint: Option<&Vector3<f64>>,
    ) -> Vector6<f64> {
        let nu = x.fixed_rows::<3>(3).into_owned();
        // Current (crate::sea): the kinetics act on nu_r = nu - nu_c, nu_c = J^T V_c.
        let vc = self.disturbance.current(t);
        let (eta_dot, nu_dot) = if vc.vel == Vector2::zeros() && vc.acc == Vector2::zeros() {
            let (eta_dot, nu_dot) = rates_still_water(
                self.vessel.coeffs(),
                self.vessel.coriolis_form(),
                &Rot::of(j),
                V3::of(&nu),
                V3::of(tau_sat),
                V3::of(h),
                n_hint.map(V3::of),
            );
            (eta_dot.to_vector(), nu_dot.to_vector())
        } else {
            // eq. (4), kinematics (J nu on the structure of J).
            let eta_dot = Rot::of(j).apply(&nu);
            let jt = j.transpose();
            let nu_c = jt * Vector3::new(vc.vel[0], vc.vel[1], 0.0);
            // eq. (5), in nu_r.
            let nu_r_dot = self.vessel.acceleration(&(nu - nu_c), tau_sat, h);
            // nu_c' = r S^T nu_c + J^T V_c',  S^T w = [w_1, -w_0, 0].
            let nu_dot =
                nu_r_dot + Vector3::new(nu_c[1], -nu_c[0], 0.0) * nu[2] + jt * Vector3::new(vc.acc[0], vc.acc[1], 0.0);
            (eta_dot, nu_dot)
        };
        Vector6::new(eta_dot[0], eta_dot[1], eta_dot[2], nu_dot[0], nu_dot[1], nu_dot[2])
    }
}

/// Eqs. (4)-(5) in still water (no current), over any [`Real`]: `(eta', nu')` for the body
/// velocity `nu`, `rot = J(psi)`, the applied force `tau_sat` and the disturbance `h`; `n`, if
/// given, is `C(nu) nu + D(nu) nu` already computed (by a law whose model is this vessel). The
/// one implementation of these equations for a single plant ([`PlantModel::rates`]) and for a
/// lane of plants ([`crate::sim::lanes`]).
#[inline(always)]
pub fn rates_still_water<T: Real>(
    k: &VesselCoeffs<T>,
    form: CoriolisForm,
    rot: &Rot<T>,
    nu: V3<T>,
    tau_sat: V3<T>,
    h: V3<T>,
    n: Option<V3<T>>,
) -> (V3<T>, V3<T>) {
    // eq. (4), kinematics (J nu on the structure of J).
    let eta_dot = rot.rotate(nu);
    // eq. (5).
    let n = match n {
        Some(n) => n,
        None => k.forces(form, nu),
    };
    (eta_dot, k.acceleration_with_forces(n, tau_sat, h))
}

/// The right-hand side `f(x, tau) = [J(psi) nu; M^-1 (tau - C(nu) nu - D(nu) nu)]` of eqs.
/// (4)-(5) in still water with `H = 0`, for `x = [x, y, psi, u, v, r]` and the applied force
/// `tau`: [`rates_still_water`] for one vessel. The model a user's own MPC or observer
/// linearises ([`rates_jacobian`] is its Jacobian).
pub fn rates(vessel: &Vessel, x: &Vector6<f64>, tau: &Vector3<f64>) -> Vector6<f64> {
    let nu = Vector3::new(x[3], x[4], x[5]);
    let (eta_dot, nu_dot) = rates_still_water(
        vessel.coeffs(),
        vessel.coriolis_form(),
        &Rot::new(x[2]),
        V3::of(&nu),
        V3::of(tau),
        V3::of(&Vector3::zeros()),
        None,
    );
    Vector6::new(eta_dot[0], eta_dot[1], eta_dot[2], nu_dot[0], nu_dot[1], nu_dot[2])
}

/// The Jacobians `(A, B) = (df/dx, df/dtau)` of [`rates`] at `x` (they do not depend on `tau`:
/// `tau` enters eq. (5) linearly):
///
/// ```text
/// A = [[0, dJ/dpsi nu, J(psi)], [0, 0, -M^-1 dn/dnu]],   B = [[0], [M^-1]]
/// ```
///
/// with `n(nu) = C(nu) nu + D(nu) nu` and `dn/dnu` from [`Vessel::forces_jacobian`].
pub fn rates_jacobian(vessel: &Vessel, x: &Vector6<f64>) -> (Matrix6<f64>, Matrix6x3<f64>) {
    let Rot { c, s } = Rot::new(x[2]);
    let (u, v) = (x[3], x[4]);
    let nu = Vector3::new(x[3], x[4], x[5]);
    let mut a = Matrix6::zeros();
    // eq. (4): d(J nu)/dpsi = [-s u - c v, c u - s v, 0]; d(J nu)/dnu = J.
    a[(0, 2)] = -s * u - c * v;
    a[(1, 2)] = c * u - s * v;
    a.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0));
    // eq. (5): d nu'/d nu = -M^-1 dn/dnu.
    let m_inv = vessel.mass_inv();
    a.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(-(m_inv * vessel.forces_jacobian(&nu))));
    let mut b = Matrix6x3::zeros();
    b.fixed_view_mut::<3, 3>(3, 0).copy_from(m_inv);
    (a, b)
}

/// What drives the plant over one step, besides its own state: a force held over the step
/// ([`Plant::step`]), or actuator commands held over it, with the actuators' states integrated
/// with the vessel ([`crate::plant_actuated`]).
pub(crate) trait StepInput {
    /// The input's own state (empty for a held force).
    type State: OdeState;
    /// The force on the hull (already saturated) at the input state `xa` and velocity `nu`.
    fn force(&self, xa: &Self::State, nu: &Vector3<f64>) -> Vector3<f64>;
    /// The input state's rate.
    fn rates(&self, xa: &Self::State) -> Self::State;
}

/// A force held over the step.
struct HeldForce(Vector3<f64>);

impl StepInput for HeldForce {
    type State = SVector<f64, 0>;
    #[inline(always)]
    fn force(&self, _: &SVector<f64, 0>, _: &Vector3<f64>) -> Vector3<f64> {
        self.0
    }
    #[inline(always)]
    fn rates(&self, _: &SVector<f64, 0>) -> SVector<f64, 0> {
        SVector::zeros()
    }
}

/// The vessel's state and the input's, integrated together by one RK4.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WithInput<X> {
    /// `[x, y, psi, u, v, r]`.
    pub x: Vector6<f64>,
    /// The input's state.
    pub xa: X,
}

impl<X: OdeState> OdeState for WithInput<X> {
    #[inline]
    fn zero() -> Self {
        WithInput {
            x: Vector6::zeros(),
            xa: X::zero(),
        }
    }
    #[inline]
    fn axpy(&mut self, a: f64, x: &Self) {
        OdeState::axpy(&mut self.x, a, &x.x);
        self.xa.axpy(a, &x.xa);
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite()) && self.xa.all_finite()
    }
}

/// The plant under an input held over a step (the ODE that [`Plant::step`] integrates).
struct Held<'a, D, I> {
    model: &'a mut PlantModel<D>,
    input: &'a I,
    /// `psi` and `J` at the step's start: the later stages get `J` by angle addition
    /// ([`Rot::near`]), as in the closed loop, so both integrate the same numbers.
    base: (f64, Rot),
}

impl<D: Disturbance, I: StepInput> System for Held<'_, D, I> {
    type State = WithInput<I::State>;

    #[inline]
    fn deriv(&mut self, t: f64, s: &Self::State, ds: &mut Self::State) -> Result<()> {
        let j = Rot::near(s.x[2], self.base.0, &self.base.1).matrix();
        let tau = self.input.force(&s.xa, &Vector3::new(s.x[3], s.x[4], s.x[5]));
        ds.x = self.model.rates(t, &s.x, &j, &tau);
        ds.xa = self.input.rates(&s.xa);
        Ok(())
    }
}

/// One step computed, not yet taken: the new states, the time grid point
/// ([`Plant::next_time`]), the force at the step's start and `H` there.
pub(crate) struct Stepped<X> {
    pub s: WithInput<X>,
    pub grid: (f64, u64, f64),
    pub tau: Vector3<f64>,
    pub h: Vector3<f64>,
}

/// The grid point of the next step of `dt` from `clock = (t, t_grid, n_grid, dt_grid)`
/// ([`Plant::clock`]): `(t_grid, n_grid + 1, t_grid + (n_grid + 1) dt)` while `dt` is the grid's
/// step (bit for bit), `(t, 1, t + dt)` for a new one, so that the time does not drift by summed
/// rounding; `None` when the new time would pass [`MAX_T`] or equal `t` (lost to rounding).
pub(crate) fn next_grid((t, t_grid, n_grid, dt_grid): (f64, f64, u64, f64), dt: f64) -> Option<(f64, u64, f64)> {
    let (t_grid, n_grid) = if dt.to_bits() == dt_grid.to_bits() {
        (t_grid, n_grid + 1)
    } else {
        (t, 1)
    };
    let t_next = t_grid + n_grid as f64 * dt;
    (!(t_next.abs() > MAX_T || t_next == t)).then_some((t_grid, n_grid, t_next))
}

/// A vessel you step yourself: state `[eta, nu]`, time, the force applied over the last step and
/// the disturbance at its start.
#[derive(Debug, Clone)]
pub struct Plant<D> {
    model: PlantModel<D>,
    x: Vector6<f64>,
    t: f64,
    tau_sat: Vector3<f64>,
    h: Vector3<f64>,
    steps: u64,
    // Time grid `t = t_grid + n_grid dt_grid`, restarted whenever `dt` changes, so that fixed
    // steps accumulate no rounding in `t` (the closed loop's grid `t0 + k dt`, bit for bit).
    t_grid: f64,
    n_grid: u64,
    dt_grid: f64,
}

impl<D: Disturbance> Plant<D> {
    /// A plant at `eta`, `nu` at time `t0` (the disturbance is reset to start at `t0`).
    pub fn new(model: PlantModel<D>, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<Self> {
        let mut p = Plant {
            model,
            x: Vector6::zeros(),
            t: 0.0,
            tau_sat: Vector3::zeros(),
            h: Vector3::zeros(),
            steps: 0,
            t_grid: 0.0,
            n_grid: 0,
            dt_grid: f64::NAN,
        };
        p.reset(eta, nu, t0)?;
        Ok(p)
    }

    /// Put the vessel at `eta`, `nu` at time `t0` and restart the disturbance there. Refused
    /// (state unchanged) if a value is not finite or `|t0|` exceeds [`MAX_T`].
    pub fn reset(&mut self, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<()> {
        check::finite3("eta", &eta)?;
        check::finite3("nu", &nu)?;
        check::finite("t0", t0)?;
        if t0.abs() > MAX_T {
            return Err(UsvError::invalid("t0", t0, format!("|t0| must not exceed {MAX_T:e} s")));
        }
        self.x = Vector6::new(eta[0], eta[1], eta[2], nu[0], nu[1], nu[2]);
        self.t = t0;
        self.t_grid = t0;
        self.n_grid = 0;
        self.dt_grid = f64::NAN;
        self.tau_sat = Vector3::zeros();
        self.steps = 0;
        self.model.disturbance.reset(t0);
        self.h = self.model.force(t0, &self.x);
        Ok(())
    }

    /// Advance by one RK4 step of length `dt` with the commanded force `tau` (saturated by (1),
    /// then held over the step). While `dt` stays the same, time follows `t_s + k dt` from the
    /// step where it was last changed (no rounding accumulates). Refused, with the state unchanged, when `tau` is not finite,
    /// `dt` is not a positive finite number, the step would pass `|t| = MAX_T`, or the new state
    /// would not be finite.
    pub fn step(&mut self, tau: &Vector3<f64>, dt: f64) -> Result<()> {
        check::finite3("tau", tau)?;
        check::positive("dt", dt)?;
        let tau_sat = self.model.saturation.apply(tau);
        let st = self.integrate(&HeldForce(tau_sat), SVector::zeros(), dt)?;
        self.commit_steps(st.s.x, st.grid, dt, st.tau, st.h, 1);
        Ok(())
    }

    /// One RK4 step of length `dt` of the vessel and `input` (its state starting at `xa`),
    /// computed but not taken; refused when the step leaves the time grid's range or the
    /// vessel's new state is not finite (the input's state is the caller's to check).
    pub(crate) fn integrate<I: StepInput>(&mut self, input: &I, xa: I::State, dt: f64) -> Result<Stepped<I::State>> {
        let grid = self.next_time(dt)?;
        let mut s = WithInput { x: self.x, xa };
        // k1 with H at the step's start, kept as "the disturbance of the last step".
        let h = self.model.force(self.t, &s.x);
        let rot = Rot::new(s.x[2]);
        let tau = input.force(&s.xa, &Vector3::new(s.x[3], s.x[4], s.x[5]));
        let k1 = WithInput {
            x: self.model.rates_with_force(self.t, &s.x, &rot.matrix(), &tau, &h),
            xa: input.rates(&s.xa),
        };
        // Stage buffers on the stack: a plant stays small (a batch of many fits in cache).
        let mut rk4 = Rk4::new();
        rk4.set_k1(k1);
        let mut held = Held {
            model: &mut self.model,
            input,
            base: (s.x[2], rot),
        };
        rk4.step_with_k1(&mut held, self.t, dt, grid.2, &mut s)?;
        if let Some(i) = s.x.iter().position(|v| !v.is_finite()) {
            return Err(UsvError::NonFinite {
                t: grid.2,
                what: STATE_NAMES[i].into(),
            });
        }
        Ok(Stepped { s, grid, tau, h })
    }

    /// The time grid after a step of `dt`: `(t_grid, n_grid, t_next)` (see [`Plant::step`]).
    pub(crate) fn next_time(&self, dt: f64) -> Result<(f64, u64, f64)> {
        next_grid(self.clock(), dt).ok_or_else(|| {
            UsvError::invalid(
                "dt",
                dt,
                format!(
                    "the step from t = {} would pass |t| = {MAX_T:e} s or be lost to rounding",
                    self.t
                ),
            )
        })
    }

    /// `(t, t_grid, n_grid, dt_grid)`: the time and the grid it lies on ([`next_grid`]).
    pub(crate) fn clock(&self) -> (f64, f64, u64, f64) {
        (self.t, self.t_grid, self.n_grid, self.dt_grid)
    }

    /// Take `steps` computed steps of `dt` (one, or a run of them taken together in the lanes of
    /// [`crate::plant_lanes`]): the new state `x` at the grid point `grid` ([`Plant::next_time`])
    /// of the last, the force `tau_sat` held over them and `H` at the last one's start.
    pub(crate) fn commit_steps(
        &mut self,
        x: Vector6<f64>,
        grid: (f64, u64, f64),
        dt: f64,
        tau_sat: Vector3<f64>,
        h: Vector3<f64>,
        steps: u64,
    ) {
        self.x = x;
        self.t = grid.2;
        (self.t_grid, self.n_grid, self.dt_grid) = (grid.0, grid.1, dt);
        self.tau_sat = tau_sat;
        self.h = h;
        self.steps += steps;
    }

    /// The model, for the lane step of a batch ([`crate::plant_lanes`]).
    pub(crate) fn model_mut(&mut self) -> &mut PlantModel<D> {
        &mut self.model
    }

    /// `[x, y, psi, u, v, r]`.
    pub fn state(&self) -> &Vector6<f64> {
        &self.x
    }
    /// `eta = [x, y, psi]` (earth frame).
    pub fn eta(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(0).into_owned()
    }
    /// `nu = [u, v, r]` (body frame).
    pub fn nu(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(3).into_owned()
    }
    /// Time (s).
    pub fn t(&self) -> f64 {
        self.t
    }
    /// Steps taken since the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// `sat(tau)` applied over the last step (zero before the first).
    pub fn tau_sat(&self) -> &Vector3<f64> {
        &self.tau_sat
    }
    /// The disturbance force `H` at the start of the last step (at the reset state before the
    /// first step).
    pub fn disturbance_force(&self) -> &Vector3<f64> {
        &self.h
    }
    /// The physics the plant steps.
    pub fn model(&self) -> &PlantModel<D> {
        &self.model
    }

    /// Everything that a step changes (not the disturbance, whose value is a function of time).
    pub fn snapshot(&self) -> PlantSnapshot {
        PlantSnapshot {
            x: self.x,
            t: self.t,
            tau_sat: self.tau_sat,
            h: self.h,
            steps: self.steps,
            grid: (self.t_grid, self.n_grid, self.dt_grid),
        }
    }

    /// Go back to a [`Plant::snapshot`] of this plant.
    pub fn restore(&mut self, s: &PlantSnapshot) {
        self.x = s.x;
        self.t = s.t;
        self.tau_sat = s.tau_sat;
        self.h = s.h;
        self.steps = s.steps;
        (self.t_grid, self.n_grid, self.dt_grid) = s.grid;
    }
}

/// The state of a [`Plant`] at one instant (plain data, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSnapshot {
    x: Vector6<f64>,
    t: f64,
    tau_sat: Vector3<f64>,
    h: Vector3<f64>,
    steps: u64,
    grid: (f64, u64, f64),
}

/// Names of the plant state's components, for messages.
pub const STATE_NAMES: [&str; 6] = [
    "eta[0] (x)",
    "eta[1] (y)",
    "eta[2] (psi)",
    "nu[0] (u)",
    "nu[1] (v)",
    "nu[2] (r)",
];
