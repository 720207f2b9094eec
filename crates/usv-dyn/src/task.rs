//! The trajectory-tracking task as a learning agent sees it: how an action becomes a force, what
//! is observed, the reward and when an episode ends. Pure functions of the plant state and the
//! reference sample (the plant itself is [`crate::plant`]); the Gymnasium environments of the
//! Python package are built on it.
//!
//! ```text
//! tau_i = clip(a_i, -1, 1) * (hi_i if a_i >= 0 else -lo_i)         action a in [-1, 1]^3, box [lo, hi]
//! z1  = [x - x_d, y - y_d, wrap(psi - psi_d)]                      wrap into (-pi, pi]
//! obs = [ (J^T z1)[0..2], z1[2],  nu - J^T x_d',  J^T x_d' ]       9 numbers, body frame, J = J(psi)
//! e   = mean(min((z1 / b1)^2, 1))                                tracking error, in [0, 1]
//! reward = 1 - (1 - c_a) e - c_a mean(clip(a)^2)                    in [0, 1], 0 <= c_a <= 1
//! reward = -penalty                                                 on a step that terminates
//! outside = any |z1_i| >= b1_i                                      (terminates when asked)
//! ```
//!
//! The force box `[lo, hi]` (`lo_i < 0 < hi_i`) may be asymmetric, as a real vessel's envelope is
//! (CyberShip II pushes harder ahead than astern); the map is linear on each side of `a_i = 0`,
//! so the zero action is the zero force and `a_i = -1, 1` are the box's faces. A symmetric box
//! is `lo = -tau_max`, `hi = tau_max` ([`TrackingTask::new`]).
//!
//! Every step that does not end the episode earns at least 0 and a terminating step at most 0,
//! so no episode that ends early returns more than staying on (however badly) would: the
//! reward cannot teach an agent to end its episode.

use nalgebra::{Vector3, Vector6};

use crate::error::{check, Result, UsvError};
use crate::reference::RefSample;

/// Length of the observation vector.
pub const OBS_DIM: usize = 9;

/// `a` into `(-pi, pi]`.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let x = pi - a;
    // `rem_euclid` is `x` itself on [0, 2 pi) (exactly): skip its `fmod` call there.
    let r = if (0.0..2.0 * pi).contains(&x) {
        x
    } else {
        x.rem_euclid(2.0 * pi)
    };
    pi - r
}

/// `clip(a, -1, 1) (hi if a >= 0 else -lo)`: an action value on the range `[lo, hi]`
/// (`lo < 0 < hi`), linear on each side of 0 (a force of the box; a device's command,
/// [`crate::task_plant`]).
#[inline]
pub fn scale_action(a: f64, lo: f64, hi: f64) -> f64 {
    let v = a.clamp(-1.0, 1.0);
    // The side's scale by an index, not a branch: random actions would mispredict it half the
    // time (the same value either way).
    v * [-lo, hi][usize::from(v >= 0.0)]
}

/// The task's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingTask {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    b1: Vector3<f64>,
    action_cost: f64,
    penalty: f64,
}

impl TrackingTask {
    /// `tau_max` must be finite and positive (actions are scaled by it), `b1` positive and
    /// finite, `0 <= action_cost <= 1`, `termination_penalty >= 0` (finite).
    pub fn new(tau_max: Vector3<f64>, b1: Vector3<f64>, action_cost: f64, penalty: f64) -> Result<Self> {
        check::positive3("saturation.tau_max", &tau_max)?;
        check::positive3("controller.b1", &b1)?;
        check::non_negative("action_cost", action_cost)?;
        if action_cost > 1.0 {
            return Err(UsvError::invalid("action_cost", action_cost, "must be in [0, 1]"));
        }
        check::non_negative("termination_penalty", penalty)?;
        Ok(TrackingTask {
            lo: -tau_max,
            hi: tau_max,
            b1,
            action_cost,
            penalty,
        })
    }

    /// The same task with the force box `[lo, hi]` (module docs): finite, `lo_i < 0 < hi_i`.
    /// Errors name `force_box.lo[i]` / `force_box.hi[i]`.
    pub fn with_force_box(self, lo: Vector3<f64>, hi: Vector3<f64>) -> Result<Self> {
        for i in 0..3 {
            check::finite(&format!("force_box.lo[{i}]"), lo[i])?;
            check::finite(&format!("force_box.hi[{i}]"), hi[i])?;
            if lo[i] >= 0.0 {
                return Err(UsvError::invalid(format!("force_box.lo[{i}]"), lo[i], "must be < 0"));
            }
            if hi[i] <= 0.0 {
                return Err(UsvError::invalid(format!("force_box.hi[{i}]"), hi[i], "must be > 0"));
            }
        }
        Ok(TrackingTask { lo, hi, ..self })
    }

    /// The force box `(lo, hi)`.
    pub fn force_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.lo, self.hi)
    }

    /// `tau_i = clip(a_i, -1, 1) (hi_i if a_i >= 0 else -lo_i)`; a non-finite action is refused,
    /// naming its component.
    #[inline]
    pub fn force(&self, a: &Vector3<f64>) -> Result<Vector3<f64>> {
        if let Some(i) = a.iter().position(|v| !v.is_finite()) {
            return Err(UsvError::invalid(format!("action[{i}]"), a[i], "must be finite"));
        }
        Ok(Vector3::from_fn(|i, _| scale_action(a[i], self.lo[i], self.hi[i])))
    }

    /// Observation and `z1` at the plant state `x = [eta, nu]` against the reference `rf`.
    #[inline]
    pub fn observe(&self, x: &Vector6<f64>, rf: &RefSample) -> ([f64; OBS_DIM], Vector3<f64>) {
        self.observe_turned(x, rf, crate::trig::sin_cos(x[2]))
    }

    /// [`TrackingTask::observe`] with `(sin psi, cos psi)` of `x` given ([`crate::trig::sin_cos`]'s
    /// bits: the task batch computes them for all its vessels at once, in lanes).
    #[inline]
    pub fn observe_turned(
        &self,
        x: &Vector6<f64>,
        rf: &RefSample,
        (s, c): (f64, f64),
    ) -> ([f64; OBS_DIM], Vector3<f64>) {
        let z1 = Vector3::new(x[0] - rf.pos[0], x[1] - rf.pos[1], wrap_angle(x[2] - rf.pos[2]));
        // J^T v for the planar part: [c v0 + s v1, -s v0 + c v1].
        let (ex, ey) = (c * z1[0] + s * z1[1], -s * z1[0] + c * z1[1]);
        let (ur, vr) = (c * rf.vel[0] + s * rf.vel[1], -s * rf.vel[0] + c * rf.vel[1]);
        let obs = [ex, ey, z1[2], x[3] - ur, x[4] - vr, x[5] - rf.vel[2], ur, vr, rf.vel[2]];
        (obs, z1)
    }

    /// Reward in `[0, 1]` for the action `a` (as given, before clipping; 3 forces or one value
    /// per device) that led to the error `z1`, and whether `z1` is outside the set `|z1_i| < b1_i`.
    #[inline]
    pub fn reward(&self, z1: &Vector3<f64>, a: &[f64]) -> (f64, bool) {
        let q = z1.component_div(&self.b1);
        let outside = (0..3).any(|i| z1[i].abs() >= self.b1[i]);
        (self.shaped(q.as_slice(), a), outside)
    }

    /// `1 - (1 - c_a) mean(min(q^2, 1)) - c_a mean(clip(a)^2)`, in `[0, 1]`, for errors `q`
    /// already divided by their bounds (the reward of every task of [`crate::task_batch`]).
    #[inline]
    pub fn shaped(&self, q: &[f64], a: &[f64]) -> f64 {
        let e = q.iter().map(|v| (v * v).min(1.0)).sum::<f64>() / q.len() as f64;
        let effort = a.iter().map(|v| v.clamp(-1.0, 1.0).powi(2)).sum::<f64>() / a.len() as f64;
        1.0 - (1.0 - self.action_cost) * e - self.action_cost * effort
    }

    /// The reward of a step that ends the episode by termination: `-termination_penalty` (<= 0).
    #[inline]
    pub fn terminal_reward(&self) -> f64 {
        -self.penalty
    }
}
