//! The sea: ocean current (through the relative velocity) and first-order wave forces from a
//! wave spectrum.
//!
//! **Current** (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2011,
//! ch. 10.3): an irrotational current of earth-frame velocity `V_c(t) = [V_x, V_y]` gives the
//! body-frame current `nu_c = J(psi)^T [V_x, V_y, 0]` and the relative velocity
//! `nu_r = nu - nu_c`. The plant becomes
//!
//! ```text
//! eta' = J(psi) nu
//! M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = sat(tau) + H        (Fossen 2011, eq. 10.134, 3 DOF)
//! nu' = nu_r' + nu_c',   nu_c' = r S^T J^T V_c + J^T V_c'
//! ```
//!
//! (the rigid-body Coriolis term written in `nu_r`, which is exact for an irrotational current
//! that is constant in the earth frame; for a slowly varying one the `M_RB V_c'` term is
//! neglected, as usual). A vessel with zero thrust then drifts with the current: `nu_r -> 0`.
//!
//! **Waves** (Fossen 2011, ch. 8.2 and 10.2): the elevation at the vessel is a sum of `N`
//! harmonics with amplitudes `a_k = sqrt(2 S(w_k) dw)` from the spectrum, seeded random phases
//! and random frequencies inside equal bins of `[w_min, w_max]`, and wave numbers `k = w^2 / g`
//! (deep water), so that the vessel's motion gives the encounter frequency by itself:
//! `zeta(t, x, y) = sum_k a_k cos(w_k t - k_k (x cos beta + y sin beta) + phi_k)`.
//! The first-order force is `[X, Y, N] = [g_X cos(beta - psi), g_Y sin(beta - psi),
//! g_N sin(beta - psi)] zeta` with constant force-per-elevation gains (no frequency-dependent
//! RAO: a deliberate simplification, stated here). Spectra: Pierson–Moskowitz (two-parameter,
//! ITTC) `S(w) = 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4)` and JONSWAP
//! `S_J = (1 - 0.287 ln gamma) S_PM gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2))`, sigma = 0.07
//! (w <= wp) or 0.09 (DNV-RP-C205).

use nalgebra::{Vector2, Vector3};

use super::force::{CurrentSample, Disturbance};
use super::gauss_markov::GaussMarkovDisturbance;
use crate::error::{check, Result, UsvError};
use crate::random::counter_uniform;

/// Gravity (m/s^2).
pub const G: f64 = 9.81;
/// Largest number of wave components.
pub const MAX_COMPONENTS: usize = 256;

/// An irrotational ocean current `V_c(t) = V_0 (1 + a sin(2 pi t / T))` in the earth frame
/// (`a = 0`: constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Current {
    velocity: Vector2<f64>,
    amplitude: f64,
    period: f64,
}

impl Current {
    /// `velocity` (m/s, earth frame); `amplitude` in [0, 1): relative slow variation; `period` (s).
    pub fn new(velocity: [f64; 2], amplitude: f64, period: f64) -> Result<Self> {
        check::finite("disturbance.current.velocity[0]", velocity[0])?;
        check::finite("disturbance.current.velocity[1]", velocity[1])?;
        check::non_negative("disturbance.current.amplitude", amplitude)?;
        if amplitude >= 1.0 {
            return Err(UsvError::invalid(
                "disturbance.current.amplitude",
                amplitude,
                "must be < 1",
            ));
        }
        check::positive("disturbance.current.period", period)?;
        Ok(Current {
            velocity: Vector2::new(velocity[0], velocity[1]),
            amplitude,
            period,
        })
    }

    /// The current and its time derivative at `t` (s): `V_c(t)` and `V_c'(t)`, earth frame.
    #[inline]
    pub fn sample(&self, t: f64) -> CurrentSample {
        let w = std::f64::consts::TAU / self.period;
        let (s, c) = (w * t).sin_cos();
        CurrentSample {
            vel: self.velocity * (1.0 + self.amplitude * s),
            acc: self.velocity * (self.amplitude * w * c),
        }
    }
}

/// Which wave spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spectrum {
    /// Pierson–Moskowitz (two-parameter, ITTC), set by `hs` and the peak frequency.
    PiersonMoskowitz,
    /// JONSWAP with peak-enhancement factor `gamma` (3.3 is the classical North Sea value).
    Jonswap {
        /// Peak-enhancement factor; [`Waves::new`] requires it in [1, 10] (1 gives
        /// Pierson–Moskowitz).
        gamma: f64,
    },
}

impl Spectrum {
    /// `S(w)` (m^2 s / rad) for significant wave height `hs` (m) and peak frequency `wp` (rad/s).
    pub fn density(&self, w: f64, hs: f64, wp: f64) -> f64 {
        if w <= 0.0 {
            return 0.0;
        }
        let r = wp / w;
        let pm = 5.0 / 16.0 * hs * hs * wp.powi(4) / w.powi(5) * (-1.25 * r.powi(4)).exp();
        match *self {
            Spectrum::PiersonMoskowitz => pm,
            Spectrum::Jonswap { gamma } => {
                let sigma = if w <= wp { 0.07 } else { 0.09 };
                let e = (-(w - wp).powi(2) / (2.0 * sigma * sigma * wp * wp)).exp();
                (1.0 - 0.287 * gamma.ln()) * pm * gamma.powf(e)
            }
        }
    }
}

/// First-order wave forces from a spectrum, as a seeded sum of harmonics. Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waves {
    n: usize,
    amp: [f64; MAX_COMPONENTS],
    omega: [f64; MAX_COMPONENTS],
    wavenumber: [f64; MAX_COMPONENTS],
    phase: [f64; MAX_COMPONENTS],
    direction: f64,
    gain: Vector3<f64>,
    variance: f64,
}

impl Waves {
    /// `hs` significant height (m), `tp` peak period (s), `direction` (rad, earth frame, the
    /// direction the waves travel towards), `gain` force per metre of elevation
    /// `[N/m, N/m, N m/m]`, `n` components over `[w_min, w_max]` (rad/s), `seed`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        spectrum: Spectrum,
        hs: f64,
        tp: f64,
        direction: f64,
        gain: Vector3<f64>,
        n: usize,
        w_range: [f64; 2],
        seed: u64,
    ) -> Result<Self> {
        if let Spectrum::Jonswap { gamma } = spectrum {
            check::finite("disturbance.waves.gamma", gamma)?;
            if !(1.0..=10.0).contains(&gamma) {
                return Err(UsvError::invalid(
                    "disturbance.waves.gamma",
                    gamma,
                    "must lie in [1, 10]",
                ));
            }
        }
        check::non_negative("disturbance.waves.hs", hs)?;
        check::positive("disturbance.waves.tp", tp)?;
        check::finite("disturbance.waves.direction", direction)?;
        check::finite3("disturbance.waves.gain", &gain)?;
        if n == 0 || n > MAX_COMPONENTS {
            return Err(UsvError::invalid(
                "disturbance.waves.components",
                n,
                format!("must lie in 1..={MAX_COMPONENTS}"),
            ));
        }
        check::positive("disturbance.waves.omega_range[0]", w_range[0])?;
        check::positive("disturbance.waves.omega_range[1]", w_range[1])?;
        if w_range[1] <= w_range[0] {
            return Err(UsvError::invalid(
                "disturbance.waves.omega_range[1]",
                w_range[1],
                "must exceed omega_range[0]",
            ));
        }
        let wp = std::f64::consts::TAU / tp;
        let dw = (w_range[1] - w_range[0]) / n as f64;
        let mut w = Waves {
            n,
            amp: [0.0; MAX_COMPONENTS],
            omega: [0.0; MAX_COMPONENTS],
            wavenumber: [0.0; MAX_COMPONENTS],
            phase: [0.0; MAX_COMPONENTS],
            direction,
            gain,
            variance: 0.0,
        };
        for k in 0..n {
            let frac = counter_uniform(seed, 101, k as u64); // frequency inside its bin

            let wk = w_range[0] + (k as f64 + frac) * dw;
            let s = spectrum.density(wk, hs, wp);
            w.omega[k] = wk;
            w.amp[k] = (2.0 * s * dw).sqrt();
            w.wavenumber[k] = wk * wk / G;
            w.phase[k] = std::f64::consts::TAU * counter_uniform(seed, 102, k as u64);
            w.variance += 0.5 * w.amp[k] * w.amp[k];
        }
        Ok(w)
    }

    /// Elevation variance of the synthesized sea, `sum a_k^2 / 2` (about `Hs^2 / 16`).
    pub fn elevation_variance(&self) -> f64 {
        self.variance
    }

    /// The components `(omega_k, a_k)`.
    pub fn components(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        (0..self.n).map(|k| (self.omega[k], self.amp[k]))
    }

    /// Elevation `zeta(t, x, y)`.
    #[inline]
    pub fn elevation(&self, t: f64, x: f64, y: f64) -> f64 {
        let (sb, cb) = self.direction.sin_cos();
        let xi = x * cb + y * sb;
        let mut z = 0.0;
        for k in 0..self.n {
            z += self.amp[k] * (self.omega[k] * t - self.wavenumber[k] * xi + self.phase[k]).cos();
        }
        z
    }

    /// Body-frame force at time `t` for a vessel at `eta`.
    #[inline]
    pub fn force(&self, t: f64, eta: &Vector3<f64>) -> Vector3<f64> {
        let z = self.elevation(t, eta[0], eta[1]);
        let (s, c) = (self.direction - eta[2]).sin_cos();
        Vector3::new(self.gain[0] * c * z, self.gain[1] * s * z, self.gain[2] * s * z)
    }

    /// Bound on `|force|`: `|gain| sum a_k`.
    pub fn bound(&self) -> f64 {
        self.gain.norm() * self.amp[..self.n].iter().sum::<f64>()
    }
}

/// Wind force from the relative wind, with a coefficient model (Fossen 2011, ch. 8.1, with the
/// simple coefficient shapes `C_X = -c_x cos g`, `C_Y = c_y sin g`, `C_N = c_n sin 2g`):
///
/// ```text
/// V(t) = V_mean + gust(t)   (earth frame, blowing towards `direction`; gust: seeded Gauss-Markov, |gust| <= 3 sigma)
/// u_rw = u - V cos(direction - psi),  v_rw = v - V sin(direction - psi),  V_rw^2 = u_rw^2 + v_rw^2
/// g = -atan2(v_rw, u_rw),  q = rho_a V_rw^2 / 2
/// [X, Y, N] = q [A_F C_X(g), A_L C_Y(g), A_L L C_N(g)]
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    mean: f64,
    direction: f64,
    gust: Option<GaussMarkovDisturbance>,
    rho_a: f64,
    area_front: f64,
    area_lateral: f64,
    length: f64,
    coeffs: Vector3<f64>,
}

impl Wind {
    /// `mean` wind speed (m/s), `direction` it blows towards (rad, earth frame), gust standard
    /// deviation `gust_sigma` (m/s, 0 = steady) with correlation time `gust_t_corr` (s) and `seed`;
    /// air density `rho_a` (kg/m^3); frontal and lateral projected areas (m^2); length (m);
    /// coefficients `[c_x, c_y, c_n]`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mean: f64,
        direction: f64,
        gust_sigma: f64,
        gust_t_corr: f64,
        seed: u64,
        rho_a: f64,
        areas: [f64; 2],
        length: f64,
        coeffs: Vector3<f64>,
    ) -> Result<Self> {
        check::non_negative("disturbance.wind.mean", mean)?;
        check::finite("disturbance.wind.direction", direction)?;
        check::non_negative("disturbance.wind.gust_sigma", gust_sigma)?;
        check::positive("disturbance.wind.gust_t_corr", gust_t_corr)?;
        check::positive("disturbance.wind.rho_a", rho_a)?;
        check::non_negative("disturbance.wind.areas[0]", areas[0])?;
        check::non_negative("disturbance.wind.areas[1]", areas[1])?;
        check::positive("disturbance.wind.length", length)?;
        check::finite3("disturbance.wind.coefficients", &coeffs)?;
        let gust = if gust_sigma > 0.0 {
            // One axis of the bounded Gauss-Markov process: |gust| <= 3 sigma, knots every t_corr/20.
            Some(GaussMarkovDisturbance::new(
                seed,
                3.0 * gust_sigma,
                Vector3::new(gust_sigma, 0.0, 0.0),
                gust_t_corr,
                gust_t_corr / 20.0,
            )?)
        } else {
            None
        };
        Ok(Wind {
            mean,
            direction,
            gust,
            rho_a,
            area_front: areas[0],
            area_lateral: areas[1],
            length,
            coeffs,
        })
    }

    /// Wind speed at `t`.
    #[inline]
    pub fn speed(&mut self, t: f64) -> f64 {
        let z = Vector3::zeros();
        self.mean + self.gust.as_mut().map_or(0.0, |g| g.force(t, &z, &z)[0])
    }

    /// Body-frame wind force on a vessel at `eta` moving with `nu`.
    #[inline]
    pub fn force(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64> {
        let v = self.speed(t);
        let (s, c) = (self.direction - eta[2]).sin_cos();
        let (u_rw, v_rw) = (nu[0] - v * c, nu[1] - v * s);
        let q = 0.5 * self.rho_a * (u_rw * u_rw + v_rw * v_rw);
        if q == 0.0 {
            return Vector3::zeros();
        }
        let g = -v_rw.atan2(u_rw);
        Vector3::new(
            q * self.area_front * (-self.coeffs[0] * g.cos()),
            q * self.area_lateral * (self.coeffs[1] * g.sin()),
            q * self.area_lateral * self.length * (self.coeffs[2] * (2.0 * g).sin()),
        )
    }

    pub(crate) fn reset(&mut self, t0: f64) {
        if let Some(g) = self.gust.as_mut() {
            g.reset(t0);
        }
    }

    pub(crate) fn check_horizon(&self, t0: f64, t_end: f64) -> Result<()> {
        self.gust.map_or(Ok(()), |g| g.check_horizon(t0, t_end))
    }

    /// A bound on `|force|` for a vessel slower than `vessel_speed` (m/s).
    pub fn bound(&self, vessel_speed: f64) -> f64 {
        let vmax = self.mean + self.gust.map_or(0.0, |g| g.bound()) + vessel_speed;
        let q = 0.5 * self.rho_a * vmax * vmax;
        q * (self.area_front * self.coeffs[0].abs()
            + self.area_lateral * (self.coeffs[1].abs() + self.length * self.coeffs[2].abs()))
    }
}

/// The sea: any of an ocean current, first-order wave forces and a bounded random force,
/// acting together (see [`crate::sea`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeaDisturbance {
    /// The ocean current (enters the plant through the relative velocity; adds no force here).
    pub current: Option<Current>,
    /// First-order wave forces.
    pub waves: Option<Waves>,
    /// A bounded random force.
    pub random: Option<GaussMarkovDisturbance>,
    /// Wind force from the relative wind.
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
    fn has_current(&self) -> bool {
        self.current.is_some()
    }
    #[inline]
    fn current(&mut self, t: f64) -> CurrentSample {
        self.current.map_or_else(CurrentSample::default, |c| c.sample(t))
    }
}
