//! Your own law in the loop: a [`StateFeedback`] maps the measured state and the reference to a
//! commanded force; [`Sampled`] makes it a [`Controller`] evaluated once at the start of every
//! step and held over it (a digital controller with sample time `dt`, zero-order hold).
//!
//! Such a law has no virtual control, so the tracking errors the simulator records are
//! `z1 = eta - x_d` and `z2 = nu - nu_d` with `nu_d = J(psi_d)^T x_d'` (the body velocity of a
//! vessel exactly on the reference, eq. (22)); `alpha` is recorded as `nu_d`.

use std::cell::RefCell;

use nalgebra::{SVector, Vector3};

use super::{ControlOutput, Controller};
use crate::error::Result;
use crate::reference::RefSample;
use crate::vessel::rotation;

/// A control law written elsewhere: `tau = f(t, eta, nu, x_d)`. It may keep its own memory
/// (it is called exactly once per step, in time order).
pub trait StateFeedback {
    /// The commanded (unsaturated) force at the start of the step at time `t`. An error stops
    /// the run and is returned by it.
    fn tau(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>, reference: &RefSample) -> Result<Vector3<f64>>;

    /// Forget memory (called before a run). Default: nothing.
    fn reset(&mut self) {}
}

impl<F> StateFeedback for F
where
    F: FnMut(f64, &Vector3<f64>, &Vector3<f64>, &RefSample) -> Result<Vector3<f64>>,
{
    fn tau(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>, reference: &RefSample) -> Result<Vector3<f64>> {
        self(t, eta, nu, reference)
    }
}

/// A [`StateFeedback`] as a sampled [`Controller`] with no state integrated with the plant.
#[derive(Debug)]
pub struct Sampled<F> {
    law: RefCell<F>,
    bounds: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl<F: StateFeedback> Sampled<F> {
    /// Wrap `law`; no constraint monitoring until [`Sampled::with_monitor_bounds`].
    pub fn new(law: F) -> Self {
        Sampled {
            law: RefCell::new(law),
            bounds: None,
        }
    }

    /// Report constraint events for `|z1| >= b1` and `|z2| >= b2` (e.g. the BLF law's bounds, to
    /// compare a law with it on the same terms). The law itself is not told.
    pub fn with_monitor_bounds(mut self, b1: Vector3<f64>, b2: Vector3<f64>) -> Self {
        self.bounds = Some((b1, b2));
        self
    }

    /// The law back.
    pub fn into_inner(self) -> F {
        self.law.into_inner()
    }
}

impl<F: StateFeedback> Controller for Sampled<F> {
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
        let tau = self.law.borrow_mut().tau(t, eta, nu, reference)?;
        let nu_d = rotation(reference.pos[2]).transpose() * reference.vel; // eq. (22)
        Ok(ControlOutput {
            tau,
            dxc: SVector::zeros(),
            z1: eta - reference.pos,
            z2: nu - nu_d,
            alpha: nu_d,
        })
    }

    fn reset(&mut self) {
        self.law.get_mut().reset();
    }

    fn is_sampled(&self) -> bool {
        true
    }

    fn constraint_bounds(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.bounds
    }
}
