//! Helpers shared by the integration tests.
#![allow(dead_code)]

use nalgebra::{Vector1, Vector3};
use usv_dyn::controller::{ControlOutput, Controller};
use usv_dyn::prelude::*;
use usv_dyn::Result;

/// `tau = tau0` (constant), no controller state, `z1 = eta - x_d`, `z2 = nu`, `alpha = 0`.
#[derive(Debug, Clone, Copy)]
pub struct ConstantController {
    pub tau0: Vector3<f64>,
}

impl ConstantController {
    pub fn zero() -> Self {
        ConstantController { tau0: Vector3::zeros() }
    }
}

impl Controller for ConstantController {
    type State = Vector1<f64>;

    fn initial_state(&self) -> Vector1<f64> {
        Vector1::zeros()
    }

    fn control(
        &self,
        _t: f64,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        _xc: &Vector1<f64>,
        reference: &RefSample,
    ) -> Result<ControlOutput<Vector1<f64>>> {
        Ok(ControlOutput {
            tau: self.tau0,
            dxc: Vector1::zeros(),
            z1: eta - reference.pos,
            z2: *nu,
            alpha: Vector3::zeros(),
        })
    }
}
