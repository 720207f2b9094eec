//! The trajectory-tracking task as a learning agent sees it: how an action becomes a force, what
//! is observed, the reward and when an episode ends. Pure functions of the plant state and the
//! reference sample (the plant itself is [`crate::plant`]); the Gymnasium environments of the
//! Python package are built on it.
//!
//! ```text
//! tau = clip(a, -1, 1) * tau_max                                   action a in [-1, 1]^3
//! z1  = [x - x_d, y - y_d, wrap(psi - psi_d)]                      wrap into (-pi, pi]
//! obs = [ (J^T z1)[0..2], z1[2],  nu - J^T x_d',  J^T x_d' ]       9 numbers, body frame, J = J(psi)
//! reward = -mean((z1 / b1)^2) - c_a mean(a^2) - penalty [outside]
//! outside = any |z1_i| >= b1_i                                      (terminates when asked)
//! ```

use nalgebra::{Vector3, Vector6};

use crate::error::{check, Result, UsvError};
use crate::reference::RefSample;

/// Length of the observation vector.
pub const OBS_DIM: usize = 9;

/// `a` into `(-pi, pi]`.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    pi - (pi - a).rem_euclid(2.0 * pi)
}

/// The task's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingTask {
    tau_max: Vector3<f64>,
    b1: Vector3<f64>,
    action_cost: f64,
    penalty: f64,
}

/// What one step of the task gives back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskStep {
    /// The observation, body frame (`J = J(psi)`): `(J^T z1)[0..2]` (m), `z1[2]` (rad),
    /// `nu - J^T x_d'` (m/s, m/s, rad/s), `J^T x_d'` (m/s, m/s, rad/s).
    pub obs: [f64; OBS_DIM],
    /// `z1 = [x - x_d, y - y_d, wrap(psi - psi_d)]` (m, m, rad), earth frame.
    pub z1: Vector3<f64>,
    /// `-mean((z1 / b1)^2) - c_a mean(a^2)`, the action clipped to `[-1, 1]`, minus the penalty
    /// when `outside`.
    pub reward: f64,
    /// Some `|z1_i| >= b1_i`.
    pub outside: bool,
}

impl TrackingTask {
    /// `tau_max` must be finite and positive (actions are scaled by it), `b1` positive.
    pub fn new(tau_max: Vector3<f64>, b1: Vector3<f64>, action_cost: f64, penalty: f64) -> Result<Self> {
        check::positive3("saturation.tau_max", &tau_max)?;
        check::positive3("controller.b1", &b1)?;
        check::non_negative("action_cost", action_cost)?;
        check::non_negative("constraint_penalty", penalty)?;
        Ok(TrackingTask {
            tau_max,
            b1,
            action_cost,
            penalty,
        })
    }

    /// `tau = clip(a, -1, 1) tau_max`; a non-finite action is refused, naming its component.
    #[inline]
    pub fn force(&self, a: &Vector3<f64>) -> Result<Vector3<f64>> {
        if let Some(i) = a.iter().position(|v| !v.is_finite()) {
            return Err(UsvError::invalid(format!("action[{i}]"), a[i], "must be finite"));
        }
        Ok(a.map(|v| v.clamp(-1.0, 1.0)).component_mul(&self.tau_max))
    }

    /// Observation and `z1` at the plant state `x = [eta, nu]` against the reference `rf`.
    #[inline]
    pub fn observe(&self, x: &Vector6<f64>, rf: &RefSample) -> ([f64; OBS_DIM], Vector3<f64>) {
        let (s, c) = x[2].sin_cos();
        let z1 = Vector3::new(x[0] - rf.pos[0], x[1] - rf.pos[1], wrap_angle(x[2] - rf.pos[2]));
        // J^T v for the planar part: [c v0 + s v1, -s v0 + c v1].
        let (ex, ey) = (c * z1[0] + s * z1[1], -s * z1[0] + c * z1[1]);
        let (ur, vr) = (c * rf.vel[0] + s * rf.vel[1], -s * rf.vel[0] + c * rf.vel[1]);
        let obs = [ex, ey, z1[2], x[3] - ur, x[4] - vr, x[5] - rf.vel[2], ur, vr, rf.vel[2]];
        (obs, z1)
    }

    /// Reward for the action `a` (as given, before clipping) that led to the error `z1`.
    #[inline]
    pub fn reward(&self, z1: &Vector3<f64>, a: &Vector3<f64>) -> (f64, bool) {
        let a = a.map(|v| v.clamp(-1.0, 1.0));
        let e = z1.component_div(&self.b1);
        let outside = (0..3).any(|i| z1[i].abs() >= self.b1[i]);
        let r = -(e.norm_squared() / 3.0) - self.action_cost * (a.norm_squared() / 3.0);
        (r - if outside { self.penalty } else { 0.0 }, outside)
    }

    /// Observation, error, reward and the constraint flag after a step.
    #[inline]
    pub fn evaluate(&self, x: &Vector6<f64>, rf: &RefSample, a: &Vector3<f64>) -> TaskStep {
        let (obs, z1) = self.observe(x, rf);
        let (reward, outside) = self.reward(&z1, a);
        TaskStep {
            obs,
            z1,
            reward,
            outside,
        }
    }
}
