//! Input saturation, eq. (1)–(2):
//! `sat(tau_i) = sign(tau_i) min(tau_i_max, |tau_i|)`, `dtau = sat(tau) - tau`.

use nalgebra::Vector3;

use crate::error::{Result, UsvError};
use crate::real::{Real, V3};

/// Per-axis thrust limits `tau_max = [X_max (N), Y_max (N), N_max (N m)]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    tau_max: Vector3<f64>,
}

impl Saturation {
    /// Limits must be positive; `f64::INFINITY` is allowed and means "no limit on this axis".
    pub fn new(tau_max: Vector3<f64>) -> Result<Self> {
        for i in 0..3 {
            let v = tau_max[i];
            if v.is_nan() || v <= 0.0 {
                return Err(UsvError::invalid(
                    format!("saturation.tau_max[{i}]"),
                    v,
                    "must be > 0 (inf = unlimited)",
                ));
            }
        }
        Ok(Saturation { tau_max })
    }

    /// No saturation on any axis.
    pub fn unlimited() -> Self {
        Saturation {
            tau_max: Vector3::repeat(f64::INFINITY),
        }
    }

    /// The paper's limits: 300 N, 350 N, 350 N m.
    pub fn paper() -> Self {
        Saturation {
            tau_max: Vector3::new(300.0, 350.0, 350.0),
        }
    }

    /// `tau_max = [X_max (N), Y_max (N), N_max (N m)]` (`f64::INFINITY`: no limit on that axis).
    pub fn limits(&self) -> &Vector3<f64> {
        &self.tau_max
    }

    /// `sat(tau)`, eq. (1). NaN in gives NaN out (caught by the simulator's finiteness check).
    #[inline]
    pub fn apply(&self, tau: &Vector3<f64>) -> Vector3<f64> {
        saturate(V3::of(tau), V3::of(&self.tau_max)).to_vector()
    }

    /// `dtau = sat(tau) - tau`, eq. (2).
    #[inline]
    pub fn deficit(&self, tau: &Vector3<f64>) -> Vector3<f64> {
        self.apply(tau) - tau
    }

    /// Which axes are saturated (`|tau_i| > tau_i_max`).
    #[inline]
    pub fn active(&self, tau: &Vector3<f64>) -> [bool; 3] {
        [0, 1, 2].map(|i| tau[i].abs() > self.tau_max[i])
    }
}

/// `sat(tau)`, eq. (1): `sign(tau_i) min(tau_max_i, |tau_i|)` (as `f64::clamp`, so NaN stays
/// NaN), over any [`Real`]: the one implementation for one run and for a lane of runs.
#[inline(always)]
pub fn saturate<T: Real>(tau: V3<T>, tau_max: V3<T>) -> V3<T> {
    V3::new(
        tau[0].clamp_sym(tau_max[0]),
        tau[1].clamp_sym(tau_max[1]),
        tau[2].clamp_sym(tau_max[2]),
    )
}
