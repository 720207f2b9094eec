//! The time grid, the initial state and the run limits.

use nalgebra::Vector3;

use crate::error::{check, Result, UsvError};
use crate::guidance::HeadingError;

/// Largest number of integration steps in one run.
pub const MAX_STEPS: u64 = 1_000_000_000;
/// Default limit on the memory a [`super::Recording`] may reserve (1 GiB).
pub const DEFAULT_MAX_RECORD_BYTES: u64 = 1 << 30;
/// Largest `|t0|` (s): beyond it `t + dt` loses the step size to rounding.
pub const MAX_T0: f64 = crate::plant::MAX_T;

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
    /// When the law is evaluated (every RK4 stage by default; a sampled law is always held).
    pub timing: ControlTiming,
    /// How `z1[2] = psi - psi_d` is formed (wrapped into `(-pi, pi]` by default).
    pub heading_error: HeadingError,
    /// Start time (s).
    pub t0: f64,
    /// Refuse recordings larger than this many bytes.
    pub max_record_bytes: u64,
}

impl SimConfig {
    /// Step `dt` (s) over `duration` (s), with the defaults: every step recorded, continuous-time
    /// law, wrapped heading error, `t0 = 0`, recordings up to [`DEFAULT_MAX_RECORD_BYTES`]. Not
    /// validated here: [`SimConfig::steps`] does it (called by
    /// [`Simulation::new`](super::Simulation::new)).
    pub fn new(dt: f64, duration: f64) -> Self {
        SimConfig {
            dt,
            duration,
            record_every: 1,
            timing: ControlTiming::Continuous,
            heading_error: HeadingError::Wrapped,
            t0: 0.0,
            max_record_bytes: DEFAULT_MAX_RECORD_BYTES,
        }
    }

    /// Record every `k`-th step (and always the last); `k >= 1`.
    pub fn record_every(mut self, k: u64) -> Self {
        self.record_every = k;
        self
    }

    /// Set the `timing` field: when the law is evaluated.
    pub fn timing(mut self, timing: ControlTiming) -> Self {
        self.timing = timing;
        self
    }

    /// How `z1[2] = psi - psi_d` is formed.
    pub fn heading_error(mut self, heading_error: HeadingError) -> Self {
        self.heading_error = heading_error;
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
                what: format!("steps (duration / dt = {:e} / {:e} = {n:e})", self.duration, self.dt),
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
    /// `eta(0) = [x (m), y (m), psi (rad)]`, earth frame.
    pub eta: Vector3<f64>,
    /// `nu(0) = [u (m/s), v (m/s), r (rad/s)]`, body frame.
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
