//! Plain-data scenario descriptions ([`ScenarioSpec`]) that build a [`Simulation`] and run it
//! without the caller naming concrete types. This is what the Python package and the batch
//! runner use; with the `serde` feature every type here (de)serializes, with unknown fields
//! rejected.

use nalgebra::Vector3;

use crate::controller::{
    AlgebraicLoop, AntiWindup, BarrierMode, BlfController, BlfGains, BlfOptions, Controller, EpsDeltaSign,
    PidController, PidGains, PseudoInverse,
};
use crate::disturbance::{
    AnyDisturbance, ConstantDisturbance, Frame, GaussMarkovDisturbance, NoDisturbance, SeaDisturbance,
    SinusoidalDisturbance,
};
use crate::error::{Result, UsvError};
use crate::guidance::{
    Guidance, HeadingError, LineOfSight, Lookahead, LosLaw, ModelStart, Path, ReferenceModel, SpeedProfile, Switching,
    WaypointGuidance,
};
use crate::integrator::ControllerState;
use crate::plant::PlantModel;
use crate::reference::{AnyReference, Circle, PaperReference, StraightLine};
use crate::saturation::Saturation;
use crate::sea::{Current, Spectrum, Waves, Wind};
use crate::sim::{
    ClosedLoop, ConstraintEvent, ControlTiming, InitialState, Metrics, NoRecording, Recording, RunOutcome, SimConfig,
    Simulation,
};
use crate::vessel::{CoriolisForm, Vessel, VesselParams};
use std::sync::atomic::AtomicBool;

/// The vessel: all coefficients, and the Coriolis form.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct VesselSpec {
    /// The coefficients, validated by [`Vessel::with_coriolis`].
    pub params: VesselParams,
    /// The Coriolis form (absent in a file: [`CoriolisForm::SkewSymmetric`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub coriolis: CoriolisForm,
}

/// Reference trajectory: time-only (paper, circle, line) or guided by waypoints.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)
)]
pub enum ReferenceSpec {
    /// Eq. (21): `x_d = ax sin(w t)`, `y_d = ay cos(4 w t)`, `psi_d = atan(y_d'/x_d')`.
    Paper {
        /// `a_x` (m); > 0 (paper: 4).
        ax: f64,
        /// `a_y` (m); finite, with `16 |a_y / a_x| <= 1e100` (paper: 1.4).
        ay: f64,
        /// `w` (rad/s), the frequency of `x_d` (`y_d` has `4 w`); > 0 (paper: 0.5).
        w: f64,
    },
    /// A circle ([`Circle::new`]).
    Circle {
        /// `[x, y]` (m, earth frame).
        center: [f64; 2],
        /// Radius (m); > 0.
        radius: f64,
        /// Angular rate (rad/s), non-zero; its sign is the direction.
        omega: f64,
        /// Polar angle at `t = 0` (rad).
        phase: f64,
    },
    /// A straight line at constant speed ([`StraightLine::new`]).
    Line {
        /// `[x, y]` (m, earth frame) at `t = 0`.
        start: [f64; 2],
        /// Heading `psi_d` and direction of travel (rad).
        heading: f64,
        /// Speed (m/s).
        speed: f64,
    },
    /// Waypoints with LOS/ILOS heading and a reference model ([`crate::guidance`]).
    Waypoints(WaypointsSpec),
}

/// Speed profile of the target point, flat form ([`SpeedProfile`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SpeedProfileKind {
    /// [`SpeedProfile::Constant`]: `speed` until the last waypoint. Default.
    #[default]
    Constant,
    /// [`SpeedProfile::SlowDown`] over the last `slow_down_distance`.
    SlowDown,
}

/// Steering law, flat form ([`LosLaw`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LosKind {
    /// Proportional LOS ([`LosLaw::Los`]). Default.
    #[default]
    Los,
    /// Integral LOS with gain `ilos_gain` ([`LosLaw::Ilos`]).
    Ilos,
}

/// Lookahead law, flat form ([`Lookahead`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LookaheadKind {
    /// [`Lookahead::Constant`]: `Delta = lookahead`. Default.
    #[default]
    Constant,
    /// [`Lookahead::CrossTrack`]: `Delta(e)` from `lookahead` (on the path) down to `lookahead_min`.
    CrossTrack,
}

/// [`WaypointGuidance`] parameters (the `[reference]` table with `kind = "waypoints"`).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct WaypointsSpec {
    /// `[[x, y], ...]` (m), at least two, no two consecutive equal.
    pub points: Vec<[f64; 2]>,
    /// Target-point speed `U` (m/s).
    pub speed: f64,
    /// How the target point's speed varies along the path.
    pub speed_profile: SpeedProfileKind,
    /// Slow-down distance before the last waypoint (m; used with `slow_down`).
    pub slow_down_distance: f64,
    /// The heading law: LOS or ILOS.
    pub guidance: LosKind,
    /// ILOS integral gain `sigma` (used with `ilos`).
    pub ilos_gain: f64,
    /// Constant or cross-track-dependent lookahead.
    pub lookahead_kind: LookaheadKind,
    /// `Delta` (constant), or `Delta_max` (cross-track dependent) (m).
    pub lookahead: f64,
    /// `Delta_min` (m; cross-track dependent).
    pub lookahead_min: f64,
    /// `gamma_e` in `exp(-gamma_e e^2)` (1/m^2; cross-track dependent).
    pub lookahead_gamma: f64,
    /// Acceptance radius `R` (m).
    pub acceptance_radius: f64,
    /// When the active segment moves on.
    pub switching: Switching,
    /// Reference-model natural frequencies `[x, y, psi]` (rad/s).
    pub model_omega: [f64; 3],
    /// Reference-model damping `[x, y, psi]`.
    pub model_zeta: [f64; 3],
    /// Where the reference model starts.
    pub model_start: ModelStart,
}

impl WaypointsSpec {
    /// A lawnmower survey of six waypoints: three 12 m legs, 3 m apart, at 0.4 m/s, LOS.
    pub fn lawnmower() -> Self {
        WaypointsSpec {
            points: vec![
                [0.0, 0.0],
                [12.0, 0.0],
                [12.0, 3.0],
                [0.0, 3.0],
                [0.0, 6.0],
                [12.0, 6.0],
            ],
            speed: 0.4,
            speed_profile: SpeedProfileKind::SlowDown,
            slow_down_distance: 2.0,
            guidance: LosKind::Los,
            ilos_gain: 0.2,
            lookahead_kind: LookaheadKind::Constant,
            lookahead: 2.0,
            lookahead_min: 1.0,
            lookahead_gamma: 0.5,
            acceptance_radius: 0.5,
            switching: Switching::Circle,
            model_omega: [1.0, 1.0, 1.0],
            model_zeta: [1.0, 1.0, 1.0],
            model_start: ModelStart::Vessel,
        }
    }

    /// Validate and build (errors name `reference.<field>`).
    pub fn build(&self) -> Result<WaypointGuidance> {
        let p = "reference.";
        let path = Path::new("reference.points", &self.points)?;
        let speed = match self.speed_profile {
            SpeedProfileKind::Constant => SpeedProfile::Constant { speed: self.speed },
            SpeedProfileKind::SlowDown => SpeedProfile::SlowDown {
                speed: self.speed,
                distance: self.slow_down_distance,
            },
        };
        let law = match self.guidance {
            LosKind::Los => LosLaw::Los,
            LosKind::Ilos => LosLaw::Ilos { sigma: self.ilos_gain },
        };
        let lookahead = match self.lookahead_kind {
            LookaheadKind::Constant => Lookahead::Constant { delta: self.lookahead },
            LookaheadKind::CrossTrack => Lookahead::CrossTrack {
                min: self.lookahead_min,
                max: self.lookahead,
                gamma: self.lookahead_gamma,
            },
        };
        let los = LineOfSight::new(law, lookahead, p)?;
        let model = ReferenceModel::new(self.model_omega.into(), self.model_zeta.into(), "reference.model_")?;
        WaypointGuidance::new(
            path,
            speed,
            los,
            self.acceptance_radius,
            self.switching,
            model,
            self.model_start,
        )
    }
}

impl ReferenceSpec {
    /// Build the time-only reference this spec describes (an error for waypoints, see
    /// [`WaypointsSpec::build`]).
    pub fn build(&self) -> Result<AnyReference> {
        Ok(match *self {
            ReferenceSpec::Waypoints(_) => return Err(UsvError::invalid(
                "reference.kind",
                "\"waypoints\"",
                "waypoint guidance depends on the vessel's state: it has no time-only sample (run it in a closed loop)",
            )),
            ReferenceSpec::Paper { ax, ay, w } => AnyReference::Paper(PaperReference::new(ax, ay, w)?),
            ReferenceSpec::Circle {
                center,
                radius,
                omega,
                phase,
            } => AnyReference::Circle(Circle::new(center, radius, omega, phase)?),
            ReferenceSpec::Line { start, heading, speed } => {
                AnyReference::Line(StraightLine::new(start, heading, speed)?)
            }
        })
    }
}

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

/// `(z2^T)^+` choice, flat form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum PseudoInverseKind {
    /// [`PseudoInverse::Exact`]. Default.
    #[default]
    Exact,
    /// [`PseudoInverse::Damped`] with [`BacksteppingSpec::rho`].
    Damped,
}

/// Barrier behaviour, flat form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum BarrierKind {
    /// [`BarrierMode::Strict`]. Default.
    #[default]
    Strict,
    /// [`BarrierMode::Guarded`] with [`BacksteppingSpec::margin`].
    Guarded,
}

/// The backstepping law of the paper (BLF), or its quadratic-Lyapunov twin (QLF).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct BacksteppingSpec {
    /// Diagonal of K1 ([`BlfGains::k1`]); > 0.
    pub k1: [f64; 3],
    /// Diagonal of K2 ([`BlfGains::k2`]); > 0.
    pub k2: [f64; 3],
    /// Bounds on `|z1_i|` (m, m, rad; [`BlfGains::b1`]).
    pub b1: [f64; 3],
    /// Bounds on `|z2_i|` (m/s, m/s, rad/s; [`BlfGains::b2`]).
    pub b2: [f64; 3],
    /// [`BlfGains::gamma0`]; > 0.
    pub gamma0: f64,
    /// [`BlfGains::beta0`]; > 0.
    pub beta0: f64,
    /// [`BlfGains::eps`].
    pub eps: f64,
    /// [`BlfGains::delta`].
    pub delta: f64,
    /// `kappa_hat(0)`; >= 0 (the paper does not state it; 0 in [`BacksteppingSpec::paper`]).
    pub kappa_hat0: f64,
    /// `mu_hat(0)`; >= 0 (the paper does not state it; 0 in [`BacksteppingSpec::paper`]).
    pub mu_hat0: f64,
    /// [`BlfOptions::algebraic_loop`].
    pub algebraic_loop: AlgebraicLoop,
    /// [`BlfOptions::pseudo_inverse`], with `rho` below.
    pub pseudo_inverse: PseudoInverseKind,
    /// Damping of the pseudo-inverse (used when `pseudo_inverse = damped`).
    pub rho: f64,
    /// [`BlfOptions::barrier`], with `margin` below.
    pub barrier: BarrierKind,
    /// Guard margin (used when `barrier = guarded`).
    pub margin: f64,
    /// [`BlfOptions::eps_delta_sign`].
    pub eps_delta_sign: EpsDeltaSign,
    /// [`BlfOptions::leakage`]; >= 0 (0: the paper's law).
    pub leakage: f64,
    /// The controller's model of the vessel; `None` = the plant's own parameters.
    #[cfg_attr(feature = "serde", serde(default))]
    pub model: Option<VesselParams>,
}

impl BacksteppingSpec {
    /// The paper's gains, with the paper-reproduction options (guarded barrier, margin 0.01).
    pub fn paper() -> Self {
        let g = BlfGains::paper();
        BacksteppingSpec {
            k1: g.k1.into(),
            k2: g.k2.into(),
            b1: g.b1.into(),
            b2: g.b2.into(),
            gamma0: g.gamma0,
            beta0: g.beta0,
            eps: g.eps,
            delta: g.delta,
            kappa_hat0: 0.0,
            mu_hat0: 0.0,
            algebraic_loop: AlgebraicLoop::ImplicitNominal,
            pseudo_inverse: PseudoInverseKind::Exact,
            rho: 0.1,
            barrier: BarrierKind::Guarded,
            margin: 0.01,
            eps_delta_sign: EpsDeltaSign::Printed,
            leakage: 0.0,
            model: None,
        }
    }

    fn build(&self, plant: &Vessel, coriolis: CoriolisForm, quadratic: bool) -> Result<BlfController> {
        let model = match &self.model {
            None => *plant,
            Some(p) => {
                Vessel::with_coriolis(*p, coriolis).map_err(|e| prefix_error(e, "vessel.", "controller.model."))?
            }
        };
        let gains = BlfGains {
            k1: self.k1.into(),
            k2: self.k2.into(),
            b1: self.b1.into(),
            b2: self.b2.into(),
            gamma0: self.gamma0,
            beta0: self.beta0,
            eps: self.eps,
            delta: self.delta,
        };
        let options = BlfOptions {
            algebraic_loop: self.algebraic_loop,
            pseudo_inverse: match self.pseudo_inverse {
                PseudoInverseKind::Exact => PseudoInverse::Exact,
                PseudoInverseKind::Damped => PseudoInverse::Damped { rho: self.rho },
            },
            barrier: match self.barrier {
                BarrierKind::Strict => BarrierMode::Strict,
                BarrierKind::Guarded => BarrierMode::Guarded { margin: self.margin },
            },
            eps_delta_sign: self.eps_delta_sign,
            leakage: self.leakage,
            quadratic,
        };
        BlfController::new(model, gains, options)?.with_initial_estimates(self.kappa_hat0, self.mu_hat0)
    }
}

fn prefix_error(e: UsvError, from: &str, to: &str) -> UsvError {
    match e {
        UsvError::InvalidParameter { name, value, reason } => UsvError::InvalidParameter {
            name: name.replacen(from, to, 1),
            value,
            reason,
        },
        other => other,
    }
}

/// The PID baseline ([`PidController`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PidSpec {
    /// [`PidGains::kp`] (N/m, N/m, N m/rad); > 0.
    pub kp: [f64; 3],
    /// [`PidGains::ki`] (N/(m s), N/(m s), N m/(rad s)); >= 0.
    pub ki: [f64; 3],
    /// [`PidGains::kd`] (N s/m, N s/m, N m s/rad); >= 0.
    pub kd: [f64; 3],
    /// Add the model feed-forward `tau_ff = M nu_d' + C(nu_d) nu_d + D(nu_d) nu_d`.
    pub feedforward: bool,
    /// The anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Bound on `|z1|` monitored for events (m, m, rad; the Python package defaults to the
    /// paper's `b1`); > 0.
    pub b1: [f64; 3],
    /// Bound on `|z2|` monitored for events (m/s, m/s, rad/s; the Python package defaults to the
    /// paper's `b2`); > 0.
    pub b2: [f64; 3],
    /// The controller's model of the vessel (feed-forward); `None` = the plant's own parameters.
    #[cfg_attr(feature = "serde", serde(default))]
    pub model: Option<VesselParams>,
}

impl PidSpec {
    fn build(&self, plant: &Vessel, coriolis: CoriolisForm, saturation: Saturation) -> Result<PidController> {
        let model = match &self.model {
            None => *plant,
            Some(p) => {
                Vessel::with_coriolis(*p, coriolis).map_err(|e| prefix_error(e, "vessel.", "controller.model."))?
            }
        };
        let gains = PidGains {
            kp: self.kp.into(),
            ki: self.ki.into(),
            kd: self.kd.into(),
        };
        PidController::new(model, gains, saturation, self.feedforward, self.anti_windup)?
            .with_monitor_bounds(self.b1.into(), self.b2.into())
    }
}

/// The control law.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum ControllerSpec {
    /// The paper's adaptive BLF law, eqs. (9), (10), (15), (16).
    Blf(BacksteppingSpec),
    /// The same design with quadratic Lyapunov functions (barrier terms removed).
    Qlf(BacksteppingSpec),
    /// PID on body-frame errors with feed-forward and anti-windup.
    Pid(PidSpec),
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

/// Initial plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct InitialSpec {
    /// `eta(0) = [x (m), y (m), psi (rad)]`, earth frame; finite.
    pub eta: [f64; 3],
    /// `nu(0) = [u (m/s), v (m/s), r (rad/s)]`, body frame; finite.
    pub nu: [f64; 3],
}

/// Saturation limits (`inf` = unlimited axis).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SaturationSpec {
    /// `[X_max (N), Y_max (N), N_max (N m)]`; > 0 (`inf`: no limit on that axis).
    pub tau_max: [f64; 3],
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ScenarioSpec {
    /// A label for the caller (the run does not read it).
    pub name: String,
    /// Duration (s); > 0 and at least `dt`.
    pub duration: f64,
    /// Step size (s); > 0.
    pub dt: f64,
    /// Record every `record_every`-th step (and always the last); >= 1.
    pub record_every: u64,
    /// When the law is evaluated.
    pub timing: ControlTiming,
    /// How the heading error `z1[2]` is formed; absent in a file = wrapped.
    #[cfg_attr(feature = "serde", serde(default))]
    pub heading_error: HeadingError,
    /// The plant's vessel.
    pub vessel: VesselSpec,
    /// The initial plant state.
    pub initial: InitialSpec,
    /// The thrust limits.
    pub saturation: SaturationSpec,
    /// The reference trajectory or guidance.
    pub reference: ReferenceSpec,
    /// The disturbance and the sea.
    pub disturbance: DisturbanceSpec,
    /// The control law.
    pub controller: ControllerSpec,
}

impl ScenarioSpec {
    /// The paper's simulation section (40 s at dt = 1e-3, H = 0, guarded barrier).
    pub fn paper() -> Self {
        let init = InitialState::paper();
        ScenarioSpec {
            name: "paper".into(),
            duration: 40.0,
            dt: 1e-3,
            record_every: 10,
            timing: ControlTiming::Continuous,
            heading_error: HeadingError::Wrapped,
            vessel: VesselSpec {
                params: VesselParams::cybership2_paper(),
                coriolis: CoriolisForm::SkewSymmetric,
            },
            initial: InitialSpec {
                eta: init.eta.into(),
                nu: init.nu.into(),
            },
            saturation: SaturationSpec {
                tau_max: [300.0, 350.0, 350.0],
            },
            reference: ReferenceSpec::Paper {
                ax: 4.0,
                ay: 1.4,
                w: 0.5,
            },
            disturbance: DisturbanceSpec::None,
            controller: ControllerSpec::Blf(BacksteppingSpec::paper()),
        }
    }

    /// Dimension of the controller's own state (`[kappa_hat, mu_hat]` or the PID integrators).
    pub fn controller_state_dim(&self) -> usize {
        match self.controller {
            ControllerSpec::Blf(_) | ControllerSpec::Qlf(_) => 2,
            ControllerSpec::Pid(_) => 3,
        }
    }

    /// The simulation config this spec describes.
    pub fn config(&self) -> SimConfig {
        SimConfig::new(self.dt, self.duration)
            .record_every(self.record_every)
            .timing(self.timing)
            .heading_error(self.heading_error)
    }

    fn parts(&self) -> Result<Parts> {
        let vessel = Vessel::with_coriolis(self.vessel.params, self.vessel.coriolis)?;
        let saturation = Saturation::new(self.saturation.tau_max.into())?;
        let reference = match &self.reference {
            ReferenceSpec::Waypoints(w) => PartsReference::Waypoints(w.build()?),
            r => PartsReference::Time(r.build()?),
        };
        let disturbance = self.disturbance.build()?;
        let initial = InitialState {
            eta: self.initial.eta.into(),
            nu: self.initial.nu.into(),
        };
        Ok(Parts {
            vessel,
            saturation,
            reference,
            disturbance,
            initial,
        })
    }

    /// Validate everything (including the initial barrier check) without running.
    pub fn validate(&self) -> Result<()> {
        let p = self.parts()?;
        let c = self.vessel.coriolis;
        match &self.controller {
            ControllerSpec::Blf(b) => p.check(b.build(&p.vessel, c, false)?, self.config()),
            ControllerSpec::Qlf(b) => p.check(b.build(&p.vessel, c, true)?, self.config()),
            ControllerSpec::Pid(b) => p.check(b.build(&p.vessel, c, p.saturation)?, self.config()),
        }
    }

    /// Build and run. `record = false` keeps only metrics and events.
    pub fn run(&self, record: bool, cancel: Option<&AtomicBool>) -> Result<SpecRun> {
        let p = self.parts()?;
        let cfg = self.config();
        let c = self.vessel.coriolis;
        match &self.controller {
            ControllerSpec::Blf(b) => p.run(b.build(&p.vessel, c, false)?, cfg, record, cancel),
            ControllerSpec::Qlf(b) => p.run(b.build(&p.vessel, c, true)?, cfg, record, cancel),
            ControllerSpec::Pid(b) => p.run(b.build(&p.vessel, c, p.saturation)?, cfg, record, cancel),
        }
    }
}

impl ScenarioSpec {
    /// The plant of this scenario (vessel, saturation, disturbance), for stepping by hand, with
    /// every disturbance seed offset by `seed_offset` ([`DisturbanceSpec::reseeded`]; 0: the
    /// scenario's own). Builds nothing else (no reference, no controller).
    pub fn plant_model(&self, seed_offset: u64) -> Result<PlantModel<AnyDisturbance>> {
        let vessel = Vessel::with_coriolis(self.vessel.params, self.vessel.coriolis)?;
        let saturation = Saturation::new(self.saturation.tau_max.into())?;
        let disturbance = self.disturbance.reseeded(seed_offset).build()?;
        Ok(PlantModel::new(vessel, saturation, disturbance))
    }

    /// The reference of this scenario, when it is a function of time (waypoint guidance is
    /// not: it depends on the vessel's state).
    pub fn reference(&self) -> Result<AnyReference> {
        self.reference.build()
    }

    /// The bounds `(b1, b2)` the scenario's controller section monitors (BLF/QLF: its barrier
    /// bounds; PID: its monitor bounds).
    pub fn monitor_bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        match &self.controller {
            ControllerSpec::Blf(b) | ControllerSpec::Qlf(b) => (b.b1.into(), b.b2.into()),
            ControllerSpec::Pid(p) => (p.b1.into(), p.b2.into()),
        }
    }

    /// Run the scenario's plant, reference, initial state and time grid under another
    /// controller (e.g. a [`crate::controller::Sampled`] user law); the scenario's own
    /// controller section is not used.
    pub fn run_with<C: Controller>(&self, controller: C, record: bool, cancel: Option<&AtomicBool>) -> Result<SpecRun> {
        self.parts()?.run(controller, self.config(), record, cancel)
    }
}

/// A BLF or QLF run with a time-only reference, the type the lane kernel
/// ([`crate::sim::lanes`]) integrates.
pub type BlfSimulation = Simulation<BlfController, AnyReference, AnyDisturbance>;

impl ScenarioSpec {
    /// This scenario built and validated exactly as [`ScenarioSpec::run`] builds it (same
    /// errors), when its law is BLF or QLF and its reference a function of time; `None`
    /// otherwise (PID, waypoint guidance).
    pub fn blf_simulation(&self) -> Result<Option<BlfSimulation>> {
        let p = self.parts()?;
        let c = self.vessel.coriolis;
        let law = match &self.controller {
            ControllerSpec::Blf(b) => b.build(&p.vessel, c, false)?,
            ControllerSpec::Qlf(b) => b.build(&p.vessel, c, true)?,
            ControllerSpec::Pid(_) => return Ok(None),
        };
        match &p.reference {
            PartsReference::Time(r) => Ok(Some(p.simulation(law, *r, self.config())?)),
            PartsReference::Waypoints(_) => Ok(None),
        }
    }
}

impl SpecRun {
    /// The result of a run of a [`BlfSimulation`] (e.g. from the lane kernel).
    pub fn of_blf(recording: Option<Recording>, outcome: RunOutcome<BlfController, AnyReference>) -> Self {
        SpecRun {
            recording,
            t_end: outcome.t_end,
            steps: outcome.steps,
            metrics: outcome.metrics,
            events: outcome.events,
            final_eta: outcome.final_state.eta(),
            final_nu: outcome.final_state.nu(),
            final_xc: outcome.final_state.xc.components().to_vec(),
            waypoints: None,
        }
    }
}

/// A time-only reference, or a guidance with a state (its own closed-loop type).
// Built once per run: the size of the waypoint variant does not matter.
#[allow(clippy::large_enum_variant)]
enum PartsReference {
    Time(AnyReference),
    Waypoints(WaypointGuidance),
}

struct Parts {
    vessel: Vessel,
    saturation: Saturation,
    reference: PartsReference,
    disturbance: AnyDisturbance,
    initial: InitialState,
}

impl Parts {
    fn simulation<C: Controller, R: Guidance>(
        &self,
        c: C,
        r: R,
        cfg: SimConfig,
    ) -> Result<Simulation<C, R, AnyDisturbance>> {
        let system = ClosedLoop::new(self.vessel, self.saturation, c, r, self.disturbance.clone());
        Simulation::new(system, self.initial, cfg)
    }

    fn check<C: Controller>(&self, c: C, cfg: SimConfig) -> Result<()> {
        match &self.reference {
            PartsReference::Time(r) => self.simulation(c, *r, cfg).map(drop),
            PartsReference::Waypoints(w) => self.simulation(c, w.clone(), cfg).map(drop),
        }
    }

    fn run<C: Controller>(&self, c: C, cfg: SimConfig, record: bool, cancel: Option<&AtomicBool>) -> Result<SpecRun> {
        match &self.reference {
            PartsReference::Time(r) => self.run_with(c, *r, cfg, record, cancel, |_| None),
            PartsReference::Waypoints(w) => self.run_with(c, w.clone(), cfg, record, cancel, |w| {
                Some(WaypointsOutcome {
                    reached: w.reached().to_vec(),
                    finished: w.finished(),
                })
            }),
        }
    }

    fn run_with<C: Controller, R: Guidance>(
        &self,
        c: C,
        r: R,
        cfg: SimConfig,
        record: bool,
        cancel: Option<&AtomicBool>,
        waypoints: impl FnOnce(&R) -> Option<WaypointsOutcome>,
    ) -> Result<SpecRun> {
        let mut sim = self.simulation(c, r, cfg)?;
        let (recording, outcome) = if record {
            let dim = sim.system.controller.initial_state().components().len();
            let mut rec = Recording::for_run(&cfg, dim, R::FOLLOWS_PATH)?;
            let out = sim.run(&mut rec, cancel)?;
            (Some(rec), out)
        } else {
            (None, sim.run(&mut NoRecording, cancel)?)
        };
        Ok(SpecRun {
            recording,
            t_end: outcome.t_end,
            steps: outcome.steps,
            metrics: outcome.metrics,
            events: outcome.events,
            final_eta: outcome.final_state.eta(),
            final_nu: outcome.final_state.nu(),
            final_xc: outcome.final_state.xc.components().to_vec(),
            waypoints: waypoints(&sim.system.reference),
        })
    }
}

/// How a waypoint run went.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointsOutcome {
    /// Per waypoint: the first time the vessel was inside its acceptance circle (`NaN`: never).
    pub reached: Vec<f64>,
    /// When the last waypoint was reached or passed.
    pub finished: Option<f64>,
}

/// The result of [`ScenarioSpec::run`], independent of the controller type.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecRun {
    /// The recording (`None` when the run was asked not to record).
    pub recording: Option<Recording>,
    /// Time (s) at the end of the run.
    pub t_end: f64,
    /// Number of RK4 steps taken.
    pub steps: u64,
    /// Error, force and constraint statistics over the run.
    pub metrics: Metrics,
    /// `z1[0..3]` then `z2[0..3]`; `None` if the controller has no bounds.
    pub events: Option<[ConstraintEvent; 6]>,
    /// `eta` at `t_end` (m, m, rad), earth frame.
    pub final_eta: Vector3<f64>,
    /// `nu` at `t_end` (m/s, m/s, rad/s), body frame.
    pub final_nu: Vector3<f64>,
    /// Final controller state (backstepping laws: `[kappa_hat, mu_hat]`; PID: the integrators).
    pub final_xc: Vec<f64>,
    /// Waypoint guidance only.
    pub waypoints: Option<WaypointsOutcome>,
}
