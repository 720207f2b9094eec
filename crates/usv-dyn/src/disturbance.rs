//! Environmental disturbances `H` of eq. (4) (body-frame forces and moment), bounded as in
//! Assumption 3 (`|H| <= h_m`). The controller never sees them.

use nalgebra::Vector3;

use crate::error::{check, Result, UsvError};
use crate::sea::{Current, CurrentSample, Waves, Wind};
use crate::vessel::rotation;

/// A disturbance force `H(t, eta, nu)` in the body frame.
///
/// `force` takes `&mut self` so that a seeded random process can advance an internal cache
/// without allocating; its value must nevertheless be a deterministic function of `t` (and of
/// the state), whatever order the integrator asks in, so that RK4 stages agree and runs are
/// reproducible bit for bit.
pub trait Disturbance {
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
}

/// Which frame a force vector is given in. Earth-frame forces are rotated into the body frame
/// with `J(psi)^T` (the moment is unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Frame {
    #[default]
    Body,
    Earth,
}

#[inline]
fn to_body(frame: Frame, psi: f64, f: Vector3<f64>) -> Vector3<f64> {
    match frame {
        Frame::Body => f,
        Frame::Earth => rotation(psi).transpose() * f,
    }
}

/// `H = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoDisturbance;

impl Disturbance for NoDisturbance {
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

/// SplitMix64 finaliser: a good 64-bit mixing function (Steele, Lea, Flood 2014).
#[inline]
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in (0, 1) from 53 random bits (never exactly 0).
#[inline]
fn unit_open(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// A uniform number in (0, 1) that is a pure function of `(seed, stream, index)`.
#[inline]
pub fn counter_uniform(seed: u64, stream: u64, index: u64) -> f64 {
    unit_open(splitmix64(
        seed ^ splitmix64(stream.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ index),
    ))
}

/// A standard normal that is a pure function of `(seed, stream, index)` (counter-based, so any
/// sample can be recomputed without replaying a stream). Box–Muller on two hashed uniforms.
#[inline]
pub fn counter_normal(seed: u64, stream: u64, index: u64) -> f64 {
    let key = splitmix64(seed ^ splitmix64(stream.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ index));
    let u1 = unit_open(key);
    let u2 = unit_open(splitmix64(key));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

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

/// The sea: any of an ocean current, first-order wave forces and a bounded random force,
/// acting together (see [`crate::sea`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeaDisturbance {
    pub current: Option<Current>,
    pub waves: Option<Waves>,
    pub random: Option<GaussMarkovDisturbance>,
    pub wind: Option<Wind>,
}

impl Disturbance for SeaDisturbance {
    #[inline]
    fn force(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        if let Some(w) = &self.waves {
            f += w.force(t, eta);
        }
        if let Some(r) = self.random.as_mut() {
            f += r.force(t, eta, nu);
        }
        if let Some(w) = self.wind.as_mut() {
            f += w.force(t, eta, nu);
        }
        f
    }
    /// The wind part is bounded for vessels slower than 5 m/s (the force grows with the relative wind).
    fn bound(&self) -> f64 {
        self.waves.map_or(0.0, |w| w.bound())
            + self.random.map_or(0.0, |r| r.bound())
            + self.wind.map_or(0.0, |w| w.bound(5.0))
    }
    fn reset(&mut self, t0: f64) {
        if let Some(r) = self.random.as_mut() {
            r.reset(t0);
        }
        if let Some(w) = self.wind.as_mut() {
            w.reset(t0);
        }
    }
    fn check_horizon(&self, t0: f64, t_end: f64) -> Result<()> {
        self.random.map_or(Ok(()), |r| r.check_horizon(t0, t_end))?;
        self.wind.map_or(Ok(()), |w| w.check_horizon(t0, t_end))
    }
    #[inline]
    fn current(&mut self, t: f64) -> CurrentSample {
        self.current.map_or_else(CurrentSample::default, |c| c.sample(t))
    }
}

/// Any built-in disturbance (static dispatch by `match`).
#[derive(Debug, Clone, PartialEq)]
pub enum AnyDisturbance {
    None(NoDisturbance),
    Constant(ConstantDisturbance),
    Sinusoidal(SinusoidalDisturbance),
    GaussMarkov(GaussMarkovDisturbance),
    Sea(Box<SeaDisturbance>),
}

impl Disturbance for AnyDisturbance {
    #[inline]
    fn force(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64> {
        match self {
            AnyDisturbance::None(d) => d.force(t, eta, nu),
            AnyDisturbance::Constant(d) => d.force(t, eta, nu),
            AnyDisturbance::Sinusoidal(d) => d.force(t, eta, nu),
            AnyDisturbance::GaussMarkov(d) => d.force(t, eta, nu),
            AnyDisturbance::Sea(d) => d.force(t, eta, nu),
        }
    }
    fn bound(&self) -> f64 {
        match self {
            AnyDisturbance::None(d) => d.bound(),
            AnyDisturbance::Constant(d) => d.bound(),
            AnyDisturbance::Sinusoidal(d) => d.bound(),
            AnyDisturbance::GaussMarkov(d) => d.bound(),
            AnyDisturbance::Sea(d) => d.bound(),
        }
    }
    fn reset(&mut self, t0: f64) {
        match self {
            AnyDisturbance::None(d) => d.reset(t0),
            AnyDisturbance::Constant(d) => d.reset(t0),
            AnyDisturbance::Sinusoidal(d) => d.reset(t0),
            AnyDisturbance::GaussMarkov(d) => d.reset(t0),
            AnyDisturbance::Sea(d) => d.reset(t0),
        }
    }
    fn check_horizon(&self, t0: f64, t_end: f64) -> Result<()> {
        match self {
            AnyDisturbance::GaussMarkov(d) => d.check_horizon(t0, t_end),
            AnyDisturbance::Sea(d) => d.check_horizon(t0, t_end),
            _ => Ok(()),
        }
    }
    #[inline]
    fn current(&mut self, t: f64) -> CurrentSample {
        match self {
            AnyDisturbance::Sea(d) => d.current(t),
            _ => CurrentSample::default(),
        }
    }
}
