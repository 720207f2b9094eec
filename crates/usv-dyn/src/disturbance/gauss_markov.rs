//! A seeded, bounded random force: a first-order Gauss–Markov process on knots.

use nalgebra::Vector3;

use super::force::Disturbance;
use crate::error::{check, Result, UsvError};
use crate::random::counter_normal;

/// A seeded, bounded random disturbance: on knots `t_k = k dt_knot` each axis follows a
/// first-order Gauss–Markov process
/// `x_{k+1} = a x_k + sqrt(1 - a^2) sigma w_k`, `a = exp(-dt_knot / t_corr)`, `w_k ~ N(0, 1)`,
/// started from its stationary law at the knot of the run's start time `t0` (set by
/// [`Disturbance::reset`]; 0 until then); the knot vector is projected radially onto the ball
/// `|H| <= h_m`, and `H(t)` interpolates linearly between knots (so it stays inside the ball and
/// is continuous, which RK4 needs). Reproducible bit for bit from `seed`; no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMarkovDisturbance {
    seed: u64,
    h_m: f64,
    sigma: Vector3<f64>,
    t_corr: f64,
    dt_knot: f64,
    a: f64,
    // First knot of the run (the process starts there in its stationary law).
    k0: i64,
    // Cache: raw process value at knot `k`, and the projected knots k and k + 1.
    k: i64,
    x_k: Vector3<f64>,
    p_k: Vector3<f64>,
    p_k1: Vector3<f64>,
    x_k1: Vector3<f64>,
}

/// Largest knot index magnitude (about 10^15): keeps `t / dt_knot` exactly representable.
const MAX_KNOT: f64 = 1.0e15;
/// Most knots one run may walk through (`duration / dt_knot`); each costs three normals, so this
/// bounds the disturbance's work (and the longest stretch between two cancel checks).
pub const MAX_KNOTS_PER_RUN: f64 = 2.0e8;

impl GaussMarkovDisturbance {
    /// `sigma`: per-axis standard deviation before projection; `h_m`: the bound; `t_corr`:
    /// correlation time (s); `dt_knot`: knot spacing (s).
    pub fn new(seed: u64, h_m: f64, sigma: Vector3<f64>, t_corr: f64, dt_knot: f64) -> Result<Self> {
        check::non_negative("disturbance.h_m", h_m)?;
        check::non_negative3("disturbance.sigma", &sigma)?;
        check::positive("disturbance.t_corr", t_corr)?;
        check::positive("disturbance.dt_knot", dt_knot)?;
        let mut d = GaussMarkovDisturbance {
            seed,
            h_m,
            sigma,
            t_corr,
            dt_knot,
            a: (-dt_knot / t_corr).exp(),
            k0: 0,
            k: 0,
            x_k: Vector3::zeros(),
            p_k: Vector3::zeros(),
            p_k1: Vector3::zeros(),
            x_k1: Vector3::zeros(),
        };
        d.rewind();
        Ok(d)
    }

    /// The seed of the random process.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    #[inline]
    fn noise(&self, k: i64) -> Vector3<f64> {
        // Knot indices map to counter indices by two's complement (a bijection).
        Vector3::from_fn(|i, _| counter_normal(self.seed, i as u64, k as u64))
    }

    #[inline]
    fn project(&self, x: Vector3<f64>) -> Vector3<f64> {
        let n = x.norm();
        if n > self.h_m {
            if n > 0.0 {
                x * (self.h_m / n)
            } else {
                Vector3::zeros()
            }
        } else {
            x
        }
    }

    #[inline]
    fn next(&self, x: &Vector3<f64>, k: i64) -> Vector3<f64> {
        let b = (1.0 - self.a * self.a).sqrt();
        x * self.a + self.noise(k + 1).component_mul(&self.sigma) * b
    }

    fn rewind(&mut self) {
        self.k = self.k0;
        self.x_k = self.noise(self.k0).component_mul(&self.sigma);
        self.x_k1 = self.next(&self.x_k, self.k0);
        self.p_k = self.project(self.x_k);
        self.p_k1 = self.project(self.x_k1);
    }

    fn advance(&mut self) {
        self.k += 1;
        self.x_k = self.x_k1;
        self.p_k = self.p_k1;
        self.x_k1 = self.next(&self.x_k, self.k);
        self.p_k1 = self.project(self.x_k1);
    }
}

impl Disturbance for GaussMarkovDisturbance {
    /// Cost: the knot cache only moves forward, so a run costs `O(duration / dt_knot)` in all;
    /// asking for a time before the cached knot replays from the start knot. Times before the
    /// start are given the start value; a non-finite `t` gives zero.
    fn force(&mut self, t: f64, _eta: &Vector3<f64>, _nu: &Vector3<f64>) -> Vector3<f64> {
        if !t.is_finite() {
            return Vector3::zeros();
        }
        let s = (t / self.dt_knot).clamp(self.k0 as f64, MAX_KNOT);
        let j = s.floor() as i64;
        if j < self.k {
            self.rewind();
        }
        while self.k < j {
            self.advance();
        }
        let frac = s - j as f64;
        self.p_k * (1.0 - frac) + self.p_k1 * frac
    }
    fn bound(&self) -> f64 {
        self.h_m
    }
    fn check_horizon(&self, t0: f64, t_end: f64) -> Result<()> {
        let knots = (t_end - t0) / self.dt_knot;
        if knots.is_nan() || knots > MAX_KNOTS_PER_RUN {
            return Err(UsvError::ResourceLimit {
                what: format!(
                    "random-disturbance knots (duration / dt_knot = {:e} / {:e}; raise dt_knot)",
                    t_end - t0,
                    self.dt_knot
                ),
                needed: if knots.is_finite() { knots as u64 } else { u64::MAX },
                limit: MAX_KNOTS_PER_RUN as u64,
            });
        }
        Ok(())
    }
    fn reset(&mut self, t0: f64) {
        self.k0 = if t0.is_finite() {
            (t0 / self.dt_knot).clamp(-MAX_KNOT, MAX_KNOT).floor() as i64
        } else {
            0
        };
        self.rewind();
    }
}
