//! A PID tracking controller on body-frame errors with model feed-forward and anti-windup: the
//! kind of law practitioners deploy, as a baseline for the BLF law.
//!
//! ```text
//! e   = J(psi)^T (eta - x_d)                 position/heading error in the body frame
//! nu_d = J(psi_d)^T x_d'                     desired body velocity (eq. 22)
//! ev  = nu - J(psi)^T x_d'                   velocity error in the body frame
//! tau = tau_ff - Kp e - Kd ev - Ki xi,       xi' = e  (unless anti-windup stops it)
//! tau_ff = M nu_d' + C(nu_d) nu_d + D(nu_d) nu_d   (feed-forward of the desired motion; optional)
//! nu_d' = psi_d' S^T J(psi_d)^T x_d' + J(psi_d)^T x_d''
//! ```
//!
//! Anti-windup by conditional integration (clamping): on an axis whose command is saturated,
//! `xi_i` stops integrating when integrating would push the command further into saturation.
//! Reported signals: `z1 = eta - x_d`, `z2 = nu - nu_d`, `alpha = nu_d`.

use nalgebra::{Matrix3, Vector3};

use super::{ControlOutput, Controller};
use crate::error::{check, Result};
use crate::reference::RefSample;
use crate::saturation::Saturation;
use crate::vessel::{rotation, Vessel};

/// Anti-windup scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AntiWindup {
    /// Conditional integration (clamping). Default.
    #[default]
    Clamping,
    /// Integrate always.
    None,
}

/// Gains of [`PidController`] (diagonal, per axis: surge, sway, yaw).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gains on the body-frame position/heading error `e` (N/m, N/m, N m/rad); > 0.
    pub kp: Vector3<f64>,
    /// Integral gains on `xi`, the integral of `e` (N/(m s), N/(m s), N m/(rad s)); >= 0.
    pub ki: Vector3<f64>,
    /// Derivative gains on the body-frame velocity error `ev` (N s/m, N s/m, N m s/rad); >= 0.
    pub kd: Vector3<f64>,
}

impl PidGains {
    /// Critically damped per axis with natural frequency `omega_n` on the CyberShip II inertia
    /// (`Kp = m_ii omega_n^2`, `Kd = 2 m_ii omega_n`, `Ki = Kp omega_n / 10`).
    pub fn cybership2(omega_n: f64) -> Self {
        let m = Vector3::new(25.8, 33.8, 2.76);
        let kp = m * omega_n * omega_n;
        PidGains {
            kp,
            ki: kp * (omega_n / 10.0),
            kd: m * (2.0 * omega_n),
        }
    }

    /// Check that `kp` is finite and > 0 and `ki`, `kd` are finite and >= 0 (per component; the
    /// error names `controller.kp[i]`, ...).
    pub fn validate(&self) -> Result<()> {
        check::positive3("controller.kp", &self.kp)?;
        check::non_negative3("controller.ki", &self.ki)?;
        check::non_negative3("controller.kd", &self.kd)?;
        Ok(())
    }
}

/// PID (PD plus feed-forward, with integral action) tracking controller. State: `xi` (3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidController {
    model: Vessel,
    gains: PidGains,
    saturation: Saturation,
    feedforward: bool,
    anti_windup: AntiWindup,
    bounds: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl PidController {
    /// `saturation` is what the controller knows of the thrust limits (for anti-windup).
    pub fn new(
        model: Vessel,
        gains: PidGains,
        saturation: Saturation,
        feedforward: bool,
        anti_windup: AntiWindup,
    ) -> Result<Self> {
        gains.validate()?;
        Ok(PidController {
            model,
            gains,
            saturation,
            feedforward,
            anti_windup,
            bounds: None,
        })
    }

    /// Bounds on `|z1|`, `|z2|` to monitor (the law itself ignores them).
    pub fn with_monitor_bounds(mut self, b1: Vector3<f64>, b2: Vector3<f64>) -> Result<Self> {
        check::positive3("controller.b1", &b1)?;
        check::positive3("controller.b2", &b2)?;
        self.bounds = Some((b1, b2));
        Ok(self)
    }
}

impl Controller for PidController {
    const AVX2_LOOP: bool = true;

    type State = Vector3<f64>;

    fn initial_state(&self) -> Vector3<f64> {
        Vector3::zeros()
    }

    fn control(
        &self,
        t: f64,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        xi: &Vector3<f64>,
        rf: &RefSample,
    ) -> Result<ControlOutput<Vector3<f64>>> {
        self.control_rotated(t, eta, nu, &rotation(eta[2]), xi, rf)
    }

    fn control_rotated(
        &self,
        _t: f64,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        j: &Matrix3<f64>,
        xi: &Vector3<f64>,
        rf: &RefSample,
    ) -> Result<ControlOutput<Vector3<f64>>> {
        let g = &self.gains;
        let jt = j.transpose();
        let z1 = eta - rf.pos;
        let e = jt * z1;
        let ev = nu - jt * rf.vel;
        let (nu_d, nu_d_dot) = rf.body_motion(); // (22)
        let tau_ff = if self.feedforward {
            self.model.mass() * nu_d_dot + self.model.forces(&nu_d)
        } else {
            Vector3::zeros()
        };
        let tau = tau_ff - g.kp.component_mul(&e) - g.kd.component_mul(&ev) - g.ki.component_mul(xi);
        let mut dxi = e;
        if self.anti_windup == AntiWindup::Clamping {
            let active = self.saturation.active(&tau);
            for i in 0..3 {
                // Integrating e_i changes tau_i at the rate -Ki e_i: stop if that pushes deeper.
                if active[i] && (-g.ki[i] * e[i]) * tau[i] > 0.0 {
                    dxi[i] = 0.0;
                }
            }
        }
        Ok(ControlOutput {
            tau,
            dxc: dxi,
            z1,
            z2: nu - nu_d,
            alpha: nu_d,
        })
    }

    fn constraint_bounds(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.bounds
    }
}
