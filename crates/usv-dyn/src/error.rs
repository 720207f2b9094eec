//! Typed errors. Every fallible constructor and the simulation loop return [`UsvError`];
//! no input is meant to make the crate panic (a panic is a bug).

use std::fmt;

/// A signal that carries a constraint: `z1[i]` or `z2[i]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Signal {
    /// Position/heading tracking error `z1 = eta - x_d`, component `i` (0 = x, 1 = y, 2 = psi).
    Z1(usize),
    /// Velocity error `z2 = nu - alpha`, component `i` (0 = u, 1 = v, 2 = r).
    Z2(usize),
}

impl fmt::Display for Signal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Signal::Z1(i) => write!(f, "z1[{i}]"),
            Signal::Z2(i) => write!(f, "z2[{i}]"),
        }
    }
}

/// Errors of the crate. Each variant carries the data a user needs to act on it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UsvError {
    /// A parameter failed validation. `name` is the full field path (e.g. `controller.k1[2]`).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The full field path, e.g. `controller.k1[2]`.
        name: String,
        /// The refused value as text (in `e` notation when its decimal form is long).
        value: String,
        /// What the value must satisfy, e.g. `must be > 0`.
        reason: String,
    },
    /// Strict barrier mode: a constrained error reached or left its bound.
    #[error("constraint violated: |{signal}| = {value:.6e} >= bound {bound} at t = {} s", Time(*.t))]
    ConstraintViolated {
        /// Time (s) of the evaluation that found it.
        t: f64,
        /// The constrained error component, `z1[i]` or `z2[i]`.
        signal: Signal,
        /// Its value (signed, in the units of the signal: m, rad, m/s or rad/s).
        value: f64,
        /// Its bound `b1_i` or `b2_i` (same units).
        bound: f64,
    },
    /// A state or signal became NaN or infinite.
    #[error("non-finite value in `{what}` at t = {} s", Time(*.t))]
    NonFinite {
        /// Time (s) at which it was found.
        t: f64,
        /// Which state or signal (e.g. `tau`, `z1[2]`).
        what: String,
    },
    /// A linear solve inside a control law was singular (e.g. the algebraic-loop solve).
    #[error("singular {what} at t = {} s (denominator {denominator:.3e})", Time(*.t))]
    Singular {
        /// Time (s) of the evaluation.
        t: f64,
        /// Which solve.
        what: &'static str,
        /// The (relative) denominator that was too small or not finite.
        denominator: f64,
    },
    /// The caller's output buffer is too small or the run would exceed a documented limit.
    #[error("resource limit: {what}: needs {}, limit {limit}", needed_text(*.needed))]
    ResourceLimit {
        /// What was counted (steps, recording bytes, random knots, ...) and how to reduce it.
        what: String,
        /// How many the run would need (`u64::MAX`: more than can be counted).
        needed: u64,
        /// The limit, in the same unit.
        limit: u64,
    },
    /// A law, planner or model supplied by the user (e.g. a [`crate::controller::StateFeedback`])
    /// failed at time `t`; `message` is its own account.
    #[error("the user-supplied {what} failed at t = {t:.6} s: {message}")]
    External {
        /// Time (s) of the failed call.
        t: f64,
        /// What failed (e.g. `controller`).
        what: String,
        /// The user code's own account of the failure.
        message: String,
    },
    /// The run was cancelled by the caller (e.g. Ctrl-C forwarded from Python).
    #[error("cancelled at t = {} s", Time(*.t))]
    Cancelled {
        /// Simulated time (s) reached when the run stopped (`0.0` for a batch run cancelled before it
        /// started).
        t: f64,
    },
}

impl UsvError {
    /// Shorthand for [`UsvError::InvalidParameter`].
    /// A number whose plain decimal form is long (`1e200` is 201 digits) is shown in `e` notation.
    pub fn invalid(name: impl Into<String>, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        let mut value = value.to_string();
        if value.len() > 24 {
            if let Ok(x) = value.parse::<f64>() {
                value = format!("{x:e}");
            }
        }
        UsvError::InvalidParameter {
            name: name.into(),
            value,
            reason: reason.into(),
        }
    }
}

/// A time in messages: microseconds for ordinary times, `e` notation beyond 1e9 s.
struct Time(f64);

impl fmt::Display for Time {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.abs() < 1e9 {
            write!(f, "{:.6}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// `needed` as shown in messages: a count that saturated at `u64::MAX` is shown as "more than".
fn needed_text(needed: u64) -> String {
    if needed == u64::MAX {
        format!("more than {:.1e}", u64::MAX as f64)
    } else {
        needed.to_string()
    }
}

/// The crate's result type: `std::result::Result<T, UsvError>`.
pub type Result<T> = std::result::Result<T, UsvError>;

/// Range of a parameter whose square (or the reciprocal of its square) enters the equations
/// (barrier bounds `b1`, `b2`, `eps`, `delta`, `rho`): `[1e-100, 1e100]`, so that squares,
/// reciprocal squares and their products with the other terms stay within the 64-bit range.
pub const SQUARED_PARAMETER_RANGE: (f64, f64) = (1e-100, 1e100);

/// Validation helpers used by all constructors.
impl UsvError {
    /// The same error about another field (for the vector checks below).
    fn renamed(self, new_name: String) -> Self {
        match self {
            UsvError::InvalidParameter { value, reason, .. } => UsvError::InvalidParameter {
                name: new_name,
                value,
                reason,
            },
            other => other,
        }
    }
}

pub(crate) mod check {
    use super::{Result, UsvError};
    use nalgebra::Vector3;

    pub fn finite(name: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(UsvError::invalid(name, v, "must be a finite number"))
        }
    }

    pub fn positive(name: &str, v: f64) -> Result<f64> {
        finite(name, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(UsvError::invalid(name, v, "must be > 0"))
        }
    }

    pub fn non_negative(name: &str, v: f64) -> Result<f64> {
        finite(name, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(UsvError::invalid(name, v, "must be >= 0"))
        }
    }

    /// Positive, within [`super::SQUARED_PARAMETER_RANGE`] (the value is squared in the law).
    pub fn squarable(name: &str, v: f64) -> Result<f64> {
        positive(name, v)?;
        let (lo, hi) = super::SQUARED_PARAMETER_RANGE;
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(UsvError::invalid(
                name,
                v,
                format!("must lie in [{lo:e}, {hi:e}] (its square enters the equations)"),
            ))
        }
    }

    /// Names the component (`name[i]`) on failure; allocates nothing on success.
    pub fn squarable3(name: &str, v: &Vector3<f64>) -> Result<()> {
        for i in 0..3 {
            squarable("", v[i]).map_err(|e| e.renamed(format!("{name}[{i}]")))?;
        }
        Ok(())
    }

    /// Names the component (`name[i]`) on failure; allocates nothing on success (hot paths call it).
    pub fn finite3(name: &str, v: &Vector3<f64>) -> Result<()> {
        for i in 0..3 {
            finite("", v[i]).map_err(|e| e.renamed(format!("{name}[{i}]")))?;
        }
        Ok(())
    }

    /// Names the component (`name[i]`) on failure; allocates nothing on success (hot paths call it).
    pub fn positive3(name: &str, v: &Vector3<f64>) -> Result<()> {
        for i in 0..3 {
            positive("", v[i]).map_err(|e| e.renamed(format!("{name}[{i}]")))?;
        }
        Ok(())
    }

    /// Names the component (`name[i]`) on failure; allocates nothing on success (hot paths call it).
    pub fn non_negative3(name: &str, v: &Vector3<f64>) -> Result<()> {
        for i in 0..3 {
            non_negative("", v[i]).map_err(|e| e.renamed(format!("{name}[{i}]")))?;
        }
        Ok(())
    }

    pub fn in_open_unit(name: &str, v: f64) -> Result<f64> {
        finite(name, v)?;
        if v > 0.0 && v < 1.0 {
            Ok(v)
        } else {
            Err(UsvError::invalid(name, v, "must lie in (0, 1)"))
        }
    }
}
