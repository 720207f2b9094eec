//! The disturbance interface: a body-frame force `H` of eq. (4), bounded as in Assumption 3
//! (`|H| <= h_m`), and the ocean current that enters the plant through the relative velocity.
//! The controller never sees either.

use nalgebra::{Vector2, Vector3};

use crate::error::Result;
use crate::vessel::rotation;

/// Earth-frame current velocity and its time derivative at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CurrentSample {
    /// Current velocity `V_c = [V_x, V_y]` (m/s, earth frame).
    pub vel: Vector2<f64>,
    /// Its time derivative `V_c'` (m/s^2, earth frame).
    pub acc: Vector2<f64>,
}

/// A disturbance force `H(t, eta, nu)` in the body frame.
///
/// `force` takes `&mut self` so that a seeded random process can advance an internal cache
/// without allocating; its value must nevertheless be a deterministic function of `t` (and of
/// the state), whatever order the integrator asks in, so that RK4 stages agree and runs are
/// reproducible bit for bit.
pub trait Disturbance {
    /// The force `H = [X, Y, N]` (N, N, N m; body frame) at time `t` (s) on a vessel at `eta` moving
    /// with `nu`.
    fn force(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64>;
    /// A bound `h_m` with `|H| <= h_m` for all t (Assumption 3).
    fn bound(&self) -> f64;
    /// Forget any cached state; the run starts at `t0` (called by the simulator before a run).
    fn reset(&mut self, _t0: f64) {}
    /// Refuse a run over `[t0, t_end]` that would cost this disturbance too much (e.g. too many
    /// random knots), before it starts. Default: accept.
    fn check_horizon(&self, _t0: f64, _t_end: f64) -> Result<()> {
        Ok(())
    }
    /// The ocean current at `t` (earth frame), which enters the plant through the relative
    /// velocity (see [`crate::sea`]). Default: none.
    fn current(&mut self, _t: f64) -> CurrentSample {
        CurrentSample::default()
    }
    /// Whether [`Disturbance::current`] can be non-zero. `false` lets a simulator use the
    /// still-water form of eq. (5) without asking (the lane kernel, [`crate::sim::lanes`]).
    fn has_current(&self) -> bool {
        false
    }
    /// Whether [`Disturbance::force`] is zero at every time and state (then a simulator may
    /// skip asking).
    fn is_zero(&self) -> bool {
        false
    }
}

/// Which frame a force vector is given in. Earth-frame forces are rotated into the body frame
/// with `J(psi)^T` (the moment is unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Frame {
    /// Given in the body frame, applied as is. Default.
    #[default]
    Body,
    /// Given in the earth frame, rotated into the body frame by `J(psi)^T`.
    Earth,
}

#[inline]
pub(crate) fn to_body(frame: Frame, psi: f64, f: Vector3<f64>) -> Vector3<f64> {
    match frame {
        Frame::Body => f,
        Frame::Earth => rotation(psi).transpose() * f,
    }
}
