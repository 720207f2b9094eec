//! The third-order reference model (Fossen 2021, ch. 12): per axis `i` a low-pass filter
//! from a command `r_i` to a desired signal `x_d,i` that is `C^2` whatever `r_i` does,
//!
//! ```text
//! x_d''' + (2 zeta + 1) omega x_d'' + (2 zeta + 1) omega^2 x_d' + omega^3 x_d = omega^3 r
//! x_d / r = omega^3 / ((s + omega)(s^2 + 2 zeta omega s + omega^2))
//! ```
//!
//! (a first-order filter in cascade with a mass-spring-damper of natural frequency `omega` and
//! damping `zeta`). Its state `[x_d, x_d', x_d'']` is integrated with the plant, so `x_d, x_d',
//! x_d''` are exactly the signals the virtual control (9) and its derivative need, with no
//! numerical differentiation. Unit steady-state gain; on a ramp the output lags by
//! `(2 zeta + 1) / omega` seconds.
//!
//! The heading channel filters the wrapped difference: its input is
//! `psi_m + wrap(r_psi - psi_m)`, `wrap` into `(-pi, pi]`, so the filtered heading follows the
//! nearest branch of the command and never unwinds a full turn (a command that crosses `+-pi`
//! is a small step, not a `2 pi` one).
//!
//! [`Smoothed`] puts the model in front of any time-only [`Reference`].

use nalgebra::{SVector, Vector3};

use super::{wrap_angle, Guidance};
use crate::error::{check, Result, UsvError};
use crate::reference::{RefSample, Reference};
use crate::vessel::rotation;

/// `[x_d (3), x_d' (3), x_d'' (3)]`.
pub type ModelState = SVector<f64, 9>;

/// Largest natural frequency (rad/s) accepted (`omega^3` stays far from overflow).
pub const MAX_OMEGA: f64 = 1.0e3;
/// Largest relative damping accepted.
pub const MAX_ZETA: f64 = 1.0e3;
/// RK4 is stable on the negative real axis up to `|lambda| h = 2.785`; refuse a filter whose
/// fastest pole comes within 10 % of it.
pub const MAX_POLE_STEP: f64 = 2.5;

/// Per-axis natural frequency `omega_i` (rad/s) and relative damping `zeta_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceModel {
    /// Natural frequency `omega_i` per axis (x, y, psi; rad/s); [`ReferenceModel::new`] requires
    /// `0 < omega_i <=` [`MAX_OMEGA`].
    pub omega: Vector3<f64>,
    /// Relative damping `zeta_i` per axis; [`ReferenceModel::new`] requires `0 < zeta_i <=`
    /// [`MAX_ZETA`].
    pub zeta: Vector3<f64>,
}

impl ReferenceModel {
    /// Validate; errors name `{prefix}omega[i]`, `{prefix}zeta[i]`.
    pub fn new(omega: Vector3<f64>, zeta: Vector3<f64>, prefix: &str) -> Result<Self> {
        for i in 0..3 {
            let (fo, fz) = (format!("{prefix}omega[{i}]"), format!("{prefix}zeta[{i}]"));
            check::positive(&fo, omega[i])?;
            check::positive(&fz, zeta[i])?;
            if omega[i] > MAX_OMEGA {
                return Err(UsvError::invalid(
                    fo,
                    omega[i],
                    format!("must not exceed {MAX_OMEGA} rad/s"),
                ));
            }
            if zeta[i] > MAX_ZETA {
                return Err(UsvError::invalid(fz, zeta[i], format!("must not exceed {MAX_ZETA}")));
            }
        }
        Ok(ReferenceModel { omega, zeta })
    }

    /// `|lambda|` of the fastest pole of axis `i`: `omega max(1, zeta + sqrt(zeta^2 - 1))`.
    pub fn fastest_pole(&self, i: usize) -> f64 {
        let z = self.zeta[i];
        let k = if z > 1.0 { z + (z * z - 1.0).sqrt() } else { 1.0 };
        self.omega[i] * k
    }

    /// Refuse a step `dt` at which RK4 would be unstable on this filter (`|lambda| dt` above
    /// [`MAX_POLE_STEP`]), naming `{prefix}omega[i]`.
    pub fn check_step(&self, dt: f64, prefix: &str) -> Result<()> {
        for i in 0..3 {
            let l = self.fastest_pole(i);
            if l * dt > MAX_POLE_STEP {
                return Err(UsvError::invalid(
                    format!("{prefix}omega[{i}]"),
                    self.omega[i],
                    format!(
                        "the filter's fastest pole {l:.4} rad/s times dt = {dt} is {:.3}, above the RK4 stability margin {MAX_POLE_STEP}; lower omega or zeta, or dt",
                        l * dt
                    ),
                ));
            }
        }
        Ok(())
    }

    /// State with the output at `pos`, moving at `vel`, no acceleration.
    pub fn state_at(pos: &Vector3<f64>, vel: &Vector3<f64>) -> ModelState {
        let mut m = ModelState::zeros();
        m.fixed_rows_mut::<3>(0).copy_from(pos);
        m.fixed_rows_mut::<3>(3).copy_from(vel);
        m
    }

    /// The output sample `x_d, x_d', x_d''` of state `m`.
    #[inline]
    pub fn output(m: &ModelState) -> RefSample {
        RefSample {
            pos: m.fixed_rows::<3>(0).into_owned(),
            vel: m.fixed_rows::<3>(3).into_owned(),
            acc: m.fixed_rows::<3>(6).into_owned(),
        }
    }

    /// The model input on the heading axis: the command moved to the branch nearest the state.
    #[inline]
    pub fn heading_input(m: &ModelState, r_psi: f64) -> f64 {
        m[2] + wrap_angle(r_psi - m[2])
    }

    /// `m'` for command `r`, written into `dm`.
    #[inline]
    pub fn deriv(&self, r: &Vector3<f64>, m: &ModelState, dm: &mut [f64]) {
        for i in 0..3 {
            let (w, z) = (self.omega[i], self.zeta[i]);
            let a = (2.0 * z + 1.0) * w;
            let (x, v, acc) = (m[i], m[3 + i], m[6 + i]);
            dm[i] = v;
            dm[3 + i] = acc;
            // x_d''' = omega^3 (r - x_d) - (2 zeta + 1) omega x_d'' - (2 zeta + 1) omega^2 x_d'
            dm[6 + i] = w * w * w * (r[i] - x) - a * acc - a * w * v;
        }
    }
}

/// Where a reference model starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ModelStart {
    /// At the vessel: `x_d(0) = eta(0)`, `x_d'(0) = J(psi(0)) nu(0)`, `x_d''(0) = 0`. Then
    /// `z1(0) = 0` and `z1'(0) = 0`: every law starts inside its constraint set. Default.
    #[default]
    Vessel,
    /// At the command: the wrapped reference's own `x_d(t0), x_d'(t0), x_d''(t0)` ([`Smoothed`]),
    /// or the first waypoint at rest, heading along the first leg (waypoints).
    Command,
}

/// A time-only reference seen through a [`ReferenceModel`]: the filter's input is the
/// reference's position and heading; its output replaces the reference's derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothed<R> {
    /// The reference whose position and heading drive the filter.
    pub inner: R,
    /// The filter.
    pub model: ReferenceModel,
    /// Where the filter starts.
    pub start: ModelStart,
}

impl<R: Reference> Guidance for Smoothed<R> {
    type State = ModelState;

    fn initial_state(&self, t0: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> ModelState {
        match self.start {
            ModelStart::Vessel => ReferenceModel::state_at(eta, &(rotation(eta[2]) * nu)),
            ModelStart::Command => {
                let r = self.inner.sample(t0);
                let mut m = ReferenceModel::state_at(&r.pos, &r.vel);
                m.fixed_rows_mut::<3>(6).copy_from(&r.acc);
                m
            }
        }
    }

    #[inline]
    fn guide(&self, t: f64, _eta: &Vector3<f64>, _nu: &Vector3<f64>, m: &ModelState, dm: &mut ModelState) -> RefSample {
        let mut r = self.inner.sample(t).pos;
        r[2] = ReferenceModel::heading_input(m, r[2]);
        self.model.deriv(&r, m, dm.as_mut_slice());
        ReferenceModel::output(m)
    }

    fn check_step(&self, dt: f64) -> Result<()> {
        self.model.check_step(dt, "reference.model_")
    }
}
