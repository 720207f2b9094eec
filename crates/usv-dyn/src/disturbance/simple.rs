//! Deterministic disturbances: none, constant, sinusoidal.

use nalgebra::Vector3;

use super::force::{to_body, Disturbance, Frame};
use crate::error::{check, Result};

/// `H = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoDisturbance;

impl Disturbance for NoDisturbance {
    fn is_zero(&self) -> bool {
        true
    }
    #[inline]
    fn force(&mut self, _t: f64, _eta: &Vector3<f64>, _nu: &Vector3<f64>) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn bound(&self) -> f64 {
        0.0
    }
}

/// A constant force, in the body or the earth frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantDisturbance {
    value: Vector3<f64>,
    frame: Frame,
}

impl ConstantDisturbance {
    /// `value = [X, Y, N]` (N, N, N m) in `frame`; every component must be finite.
    pub fn new(value: Vector3<f64>, frame: Frame) -> Result<Self> {
        check::finite3("disturbance.value", &value)?;
        Ok(ConstantDisturbance { value, frame })
    }
}

impl Disturbance for ConstantDisturbance {
    #[inline]
    fn force(&mut self, _t: f64, eta: &Vector3<f64>, _nu: &Vector3<f64>) -> Vector3<f64> {
        to_body(self.frame, eta[2], self.value)
    }
    fn bound(&self) -> f64 {
        self.value.norm()
    }
}

/// `H_i = A_i sin(omega_i t + phi_i)`, in the body or the earth frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinusoidalDisturbance {
    amplitude: Vector3<f64>,
    omega: Vector3<f64>,
    phase: Vector3<f64>,
    frame: Frame,
}

impl SinusoidalDisturbance {
    /// `amplitude` `A` (N, N, N m), `omega` (rad/s), `phase` `phi` (rad), per axis, in `frame`;
    /// every component must be finite.
    pub fn new(amplitude: Vector3<f64>, omega: Vector3<f64>, phase: Vector3<f64>, frame: Frame) -> Result<Self> {
        check::finite3("disturbance.amplitude", &amplitude)?;
        check::finite3("disturbance.omega", &omega)?;
        check::finite3("disturbance.phase", &phase)?;
        Ok(SinusoidalDisturbance {
            amplitude,
            omega,
            phase,
            frame,
        })
    }
}

impl Disturbance for SinusoidalDisturbance {
    #[inline]
    fn force(&mut self, t: f64, eta: &Vector3<f64>, _nu: &Vector3<f64>) -> Vector3<f64> {
        let f = Vector3::from_fn(|i, _| self.amplitude[i] * (self.omega[i] * t + self.phase[i]).sin());
        to_body(self.frame, eta[2], f)
    }
    fn bound(&self) -> f64 {
        self.amplitude.norm()
    }
}
