//! The closed loop (plant + controller + reference) as one ODE system, and its state.
//!
//! The plant's equations (4)-(5) are [`PlantModel::rates`]; this file only adds the control law
//! (evaluated at every RK4 stage, or held with [`ControlTiming::ZeroOrderHold`]) and the
//! controller's own state.

use nalgebra::{Matrix3, Vector3, Vector6};

use super::config::ControlTiming;
use crate::controller::{ControlOutput, Controller};
use crate::disturbance::Disturbance;
use crate::error::{Result, UsvError};
use crate::integrator::{OdeState, System};
use crate::plant::PlantModel;
use crate::reference::{RefSample, Reference};
use crate::saturation::Saturation;
use crate::vessel::{rotation, Vessel};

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

/// The closed loop as an ODE system.
#[derive(Debug, Clone)]
pub struct ClosedLoop<C: Controller, R, D> {
    /// Vessel, saturation and environment: eqs. (4)-(5).
    pub plant: PlantModel<D>,
    pub controller: C,
    pub reference: R,
    pub(crate) timing: ControlTiming,
    pub(crate) held: Option<ControlOutput<C::State>>,
    /// The last reference sample and its time: RK4 asks twice at `t + h/2`, and the next step
    /// starts at the previous `t + h`, so this halves the reference evaluations.
    pub(crate) ref_cache: (f64, RefSample),
}

impl<C: Controller, R: Reference, D: Disturbance> ClosedLoop<C, R, D> {
    pub fn new(vessel: Vessel, saturation: Saturation, controller: C, reference: R, disturbance: D) -> Self {
        Self::from_plant(PlantModel::new(vessel, saturation, disturbance), controller, reference)
    }

    /// The loop around a given plant model.
    pub fn from_plant(plant: PlantModel<D>, controller: C, reference: R) -> Self {
        ClosedLoop {
            plant,
            controller,
            reference,
            timing: ControlTiming::Continuous,
            held: None,
            ref_cache: (f64::NAN, RefSample::default()),
        }
    }

    /// `x_d(t), x_d'(t), x_d''(t)`, from the one-entry cache when `t` repeats exactly.
    #[inline]
    pub(crate) fn reference_at(&mut self, t: f64) -> RefSample {
        if self.ref_cache.0.to_bits() != t.to_bits() {
            self.ref_cache = (t, self.reference.sample(t));
        }
        self.ref_cache.1
    }

    /// The plant and adaptive-state derivative for a given control output; `j = J(psi)`.
    #[inline]
    pub(crate) fn deriv_with(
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
        let tau_sat = self.plant.saturation.apply(&out.tau);
        let h = self.plant.force(t, &x.plant);
        if !h.iter().all(|v| v.is_finite()) {
            return Err(UsvError::NonFinite {
                t,
                what: "disturbance force H".into(),
            });
        }
        dx.plant = self.plant.rates_with_force(t, &x.plant, j, &tau_sat, &h); // eqs. (4)-(5)
                                                                              // Caught here, the stage that overflowed is named (a NaN would otherwise reach the next
                                                                              // stage's control law and surface as an unrelated failure, e.g. a singular solve).
        if let Some(i) = dx.plant.iter().skip(3).position(|v| !v.is_finite()) {
            return Err(UsvError::NonFinite {
                t,
                what: format!("nu'[{i}] (acceleration)"),
            });
        }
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
