//! Line-of-sight steering (Fossen 2021, ch. 12): the heading that points at a spot a
//! lookahead distance `Delta` ahead of the vessel's projection on the path,
//!
//! ```text
//! LOS   psi_los = gamma_k - atan(e / Delta)
//! ILOS  psi_los = gamma_k - atan((e + sigma e_i) / Delta),
//!       e_i'    = Delta e / (Delta^2 + (e + sigma e_i)^2)
//! ```
//!
//! with `gamma_k` the path angle and `e` the cross-track error of the active segment
//! ([`super::path`]). ILOS is the integral LOS of Børhaug, Pavlov and Pettersen (2008): its
//! integral state `e_i` is part of the closed-loop state, integrated with the plant. The
//! denominator makes `e_i'` bounded by `1/2` (anti-windup by construction).
//!
//! Physics the tests check (a vessel that turns instantly to `psi_los`, speed `U`, body-frame
//! sideslip velocity `v_c`, straight path): `e' = U sin(psi - gamma) + v_c cos(psi - gamma)`, so
//! - LOS without sideslip: `e' = -U e / sqrt(Delta^2 + e^2)`;
//! - LOS with sideslip: `e` settles at `e_ss = Delta v_c / U` (it steers as if on the path);
//! - ILOS with sideslip: `e -> 0` and `sigma e_i -> Delta v_c / U` (the crab angle is learnt).
//!
//! The lookahead is constant, or shrinks with the cross-track error (Fossen 2021, ch. 12):
//! `Delta(e) = (Delta_max - Delta_min) exp(-gamma_e e^2) + Delta_min`, steering harder when far
//! from the path and gently near it.

use crate::error::{check, Result, UsvError};

/// Largest lookahead distance (m), so that every square formed from it stays finite.
pub const MAX_LOOKAHEAD: f64 = 1.0e9;

/// The lookahead distance `Delta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lookahead {
    /// `Delta` fixed.
    Constant {
        /// `Delta` (m); [`LineOfSight::new`] requires `0 < delta <=` [`MAX_LOOKAHEAD`].
        delta: f64,
    },
    /// `Delta(e) = (max - min) exp(-gamma e^2) + min`.
    CrossTrack {
        /// `Delta_min` (m), reached far from the path; `0 < min <= max`.
        min: f64,
        /// `Delta_max` (m), on the path (`e = 0`); `0 < max <=` [`MAX_LOOKAHEAD`].
        max: f64,
        /// `gamma_e` (1/m^2): how fast `Delta` shrinks with `e`; `>= 0`.
        gamma: f64,
    },
}

impl Lookahead {
    /// Validate; `prefix` names the section (e.g. `"reference."`).
    pub fn validated(self, prefix: &str) -> Result<Self> {
        let bounded = |name: &str, v: f64| -> Result<()> {
            check::positive(&format!("{prefix}{name}"), v)?;
            if v > MAX_LOOKAHEAD {
                return Err(UsvError::invalid(
                    format!("{prefix}{name}"),
                    v,
                    format!("must not exceed {MAX_LOOKAHEAD:e} m"),
                ));
            }
            Ok(())
        };
        match self {
            Lookahead::Constant { delta } => bounded("lookahead", delta)?,
            Lookahead::CrossTrack { min, max, gamma } => {
                bounded("lookahead", max)?;
                bounded("lookahead_min", min)?;
                if min > max {
                    return Err(UsvError::invalid(
                        format!("{prefix}lookahead_min"),
                        min,
                        format!("must not exceed lookahead = {max}"),
                    ));
                }
                check::non_negative(&format!("{prefix}lookahead_gamma"), gamma)?;
            }
        }
        Ok(self)
    }

    /// `Delta(e)`.
    #[inline]
    pub fn delta(&self, e: f64) -> f64 {
        match *self {
            Lookahead::Constant { delta } => delta,
            // exp of a non-positive number: in (0, 1], never overflows.
            Lookahead::CrossTrack { min, max, gamma } => (max - min) * (-gamma * e * e).exp() + min,
        }
    }
}

/// Which steering law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LosLaw {
    /// Proportional LOS: no state.
    Los,
    /// Integral LOS with gain `sigma > 0` on the integral state.
    Ilos {
        /// `sigma` (m/s: `e_i'` is dimensionless, so `e_i` is in s); [`LineOfSight::new`] requires
        /// `0 < sigma <= 1e6`.
        sigma: f64,
    },
}

/// A LOS law with its lookahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineOfSight {
    /// LOS or ILOS.
    pub law: LosLaw,
    /// The lookahead distance `Delta`.
    pub lookahead: Lookahead,
}

impl LineOfSight {
    /// Validate; `prefix` names the section.
    pub fn new(law: LosLaw, lookahead: Lookahead, prefix: &str) -> Result<Self> {
        if let LosLaw::Ilos { sigma } = law {
            check::positive(&format!("{prefix}ilos_gain"), sigma)?;
            if sigma > 1.0e6 {
                return Err(UsvError::invalid(
                    format!("{prefix}ilos_gain"),
                    sigma,
                    "must not exceed 1e6",
                ));
            }
        }
        Ok(LineOfSight {
            law,
            lookahead: lookahead.validated(prefix)?,
        })
    }

    /// `(psi_los, e_i')` for path angle `gamma`, cross-track error `e` and integral state `e_i`.
    #[inline]
    pub fn command(&self, gamma: f64, e: f64, e_i: f64) -> (f64, f64) {
        let delta = self.lookahead.delta(e);
        match self.law {
            LosLaw::Los => (gamma - (e / delta).atan(), 0.0),
            LosLaw::Ilos { sigma } => {
                let w = e + sigma * e_i;
                // Delta e / (Delta^2 + w^2) = (Delta / h)(e / h), h = hypot(Delta, w): no overflow.
                let h = delta.hypot(w);
                (gamma - (w / delta).atan(), (delta / h) * (e / h))
            }
        }
    }
}
