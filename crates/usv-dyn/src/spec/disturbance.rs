//! The `[disturbance]` section: constant, wind, Gauss–Markov, current and waves, flat form.

use super::prefix_error;
use crate::disturbance::{
    AnyDisturbance, ConstantDisturbance, Frame, GaussMarkovDisturbance, NoDisturbance, SeaDisturbance,
    SinusoidalDisturbance,
};
use crate::error::Result;
use crate::sea::{Current, Spectrum, Waves, Wind};

/// Disturbance `H`.
// Plain data built once per run: the size of the `Sea` variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)
)]
pub enum DisturbanceSpec {
    /// `H = 0` ([`NoDisturbance`]).
    None,
    /// A constant force ([`ConstantDisturbance::new`]).
    Constant {
        /// `[X, Y, N]` (N, N, N m); finite.
        value: [f64; 3],
        /// The frame `value` is given in.
        frame: Frame,
    },
    /// `H_i = A_i sin(omega_i t + phi_i)` ([`SinusoidalDisturbance::new`]).
    Sinusoidal {
        /// `A` (N, N, N m); finite.
        amplitude: [f64; 3],
        /// `omega` (rad/s); finite.
        omega: [f64; 3],
        /// `phi` (rad); finite.
        phase: [f64; 3],
        /// The frame the force is given in.
        frame: Frame,
    },
    /// A seeded, bounded random force ([`GaussMarkovDisturbance::new`]).
    GaussMarkov(GaussMarkovSpec),
    /// Current, waves and a random force together; each part optional.
    Sea {
        /// Ocean current (absent in a file: none).
        #[cfg_attr(feature = "serde", serde(default))]
        current: Option<CurrentSpec>,
        /// First-order wave forces (absent in a file: none).
        #[cfg_attr(feature = "serde", serde(default))]
        waves: Option<WavesSpec>,
        /// Bounded random force (absent in a file: none).
        #[cfg_attr(feature = "serde", serde(default))]
        random: Option<GaussMarkovSpec>,
        /// Wind force (absent in a file: none).
        #[cfg_attr(feature = "serde", serde(default))]
        wind: Option<WindSpec>,
    },
}

/// [`Wind`] parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct WindSpec {
    /// Mean wind speed (m/s); >= 0.
    pub mean: f64,
    /// Direction the wind blows towards (rad, earth frame); finite.
    pub direction: f64,
    /// Gust standard deviation (m/s; 0 = steady); >= 0. Gusts are bounded by `3 gust_sigma`.
    pub gust_sigma: f64,
    /// Gust correlation time (s); > 0.
    pub gust_t_corr: f64,
    /// Seed of the gust process.
    pub seed: u64,
    /// Air density (kg/m^3); > 0.
    pub rho_a: f64,
    /// `[A_F, A_L]`: frontal and lateral projected areas (m^2); >= 0.
    pub areas: [f64; 2],
    /// Length `L` (m), the arm of the yaw moment; > 0.
    pub length: f64,
    /// `[c_x, c_y, c_n]` of `C_X = -c_x cos g`, `C_Y = c_y sin g`, `C_N = c_n sin 2g`; finite.
    pub coefficients: [f64; 3],
}

/// [`GaussMarkovDisturbance`] parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct GaussMarkovSpec {
    /// Seed of the process.
    pub seed: u64,
    /// The bound `h_m` of Assumption 3: `|H| <= h_m` (the knots are projected onto that ball); >= 0.
    pub h_m: f64,
    /// Per-axis standard deviation before projection (N, N, N m; body frame); >= 0.
    pub sigma: [f64; 3],
    /// Correlation time (s); > 0.
    pub t_corr: f64,
    /// Knot spacing (s), `H` linear between knots; > 0.
    pub dt_knot: f64,
}

impl GaussMarkovSpec {
    fn build(&self) -> Result<GaussMarkovDisturbance> {
        GaussMarkovDisturbance::new(self.seed, self.h_m, self.sigma.into(), self.t_corr, self.dt_knot)
    }
}

/// [`Current`] parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct CurrentSpec {
    /// `V_0 = [V_x, V_y]` (m/s, earth frame); finite.
    pub velocity: [f64; 2],
    /// `a` in `V_c = V_0 (1 + a sin(2 pi t / T))`; in [0, 1).
    pub amplitude: f64,
    /// `T` (s); > 0.
    pub period: f64,
}

/// Wave spectrum choice, flat form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SpectrumKind {
    /// [`Spectrum::PiersonMoskowitz`].
    PiersonMoskowitz,
    /// [`Spectrum::Jonswap`] with [`WavesSpec::gamma`].
    Jonswap,
}

/// [`Waves`] parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct WavesSpec {
    /// The wave spectrum.
    pub spectrum: SpectrumKind,
    /// JONSWAP peak enhancement (ignored for Pierson–Moskowitz).
    pub gamma: f64,
    /// Significant wave height `Hs` (m); >= 0.
    pub hs: f64,
    /// Peak period `Tp` (s); > 0.
    pub tp: f64,
    /// Direction the waves travel towards (rad, earth frame); finite.
    pub direction: f64,
    /// Force per metre of elevation `[g_X (N/m), g_Y (N/m), g_N (N m/m)]`; finite.
    pub gain: [f64; 3],
    /// Number of harmonics, `1..=`[`MAX_COMPONENTS`](crate::sea::MAX_COMPONENTS).
    pub components: usize,
    /// `[w_min, w_max]` (rad/s), `0 < w_min < w_max`.
    pub omega_range: [f64; 2],
    /// Seed of the random frequencies and phases.
    pub seed: u64,
}

impl WavesSpec {
    fn build(&self) -> Result<Waves> {
        let spectrum = match self.spectrum {
            SpectrumKind::PiersonMoskowitz => Spectrum::PiersonMoskowitz,
            SpectrumKind::Jonswap => Spectrum::Jonswap { gamma: self.gamma },
        };
        Waves::new(
            spectrum,
            self.hs,
            self.tp,
            self.direction,
            self.gain.into(),
            self.components,
            self.omega_range,
            self.seed,
        )
    }
}

impl DisturbanceSpec {
    /// Build the disturbance this spec describes.
    pub fn build(&self) -> Result<AnyDisturbance> {
        Ok(match *self {
            DisturbanceSpec::None => AnyDisturbance::None(NoDisturbance),
            DisturbanceSpec::Constant { value, frame } => {
                AnyDisturbance::Constant(ConstantDisturbance::new(value.into(), frame)?)
            }
            DisturbanceSpec::Sinusoidal {
                amplitude,
                omega,
                phase,
                frame,
            } => AnyDisturbance::Sinusoidal(SinusoidalDisturbance::new(
                amplitude.into(),
                omega.into(),
                phase.into(),
                frame,
            )?),
            DisturbanceSpec::GaussMarkov(g) => AnyDisturbance::GaussMarkov(g.build()?),
            DisturbanceSpec::Sea {
                current,
                waves,
                random,
                wind,
            } => AnyDisturbance::Sea(Box::new(SeaDisturbance {
                wind: wind
                    .map(|w| {
                        Wind::new(
                            w.mean,
                            w.direction,
                            w.gust_sigma,
                            w.gust_t_corr,
                            w.seed,
                            w.rho_a,
                            w.areas,
                            w.length,
                            w.coefficients.into(),
                        )
                    })
                    .transpose()?,
                current: current
                    .map(|c| Current::new(c.velocity, c.amplitude, c.period))
                    .transpose()?,
                waves: waves.map(|w| w.build()).transpose()?,
                random: random
                    .map(|r| r.build())
                    .transpose()
                    .map_err(|e| prefix_error(e, "disturbance.", "disturbance.random."))?,
            })),
        })
    }

    /// The same disturbance with every seed `s` of its random parts replaced by `s + offset`
    /// (wrapping): one scenario, many independent realisations (offset 0 is the spec itself).
    pub fn reseeded(&self, offset: u64) -> Self {
        let mut d = *self;
        match &mut d {
            DisturbanceSpec::GaussMarkov(g) => g.seed = g.seed.wrapping_add(offset),
            DisturbanceSpec::Sea {
                waves, random, wind, ..
            } => {
                if let Some(w) = waves {
                    w.seed = w.seed.wrapping_add(offset);
                }
                if let Some(r) = random {
                    r.seed = r.seed.wrapping_add(offset);
                }
                if let Some(w) = wind {
                    w.seed = w.seed.wrapping_add(offset);
                }
            }
            DisturbanceSpec::None | DisturbanceSpec::Constant { .. } | DisturbanceSpec::Sinusoidal { .. } => {}
        }
        d
    }
}
