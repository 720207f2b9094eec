//! What a run records: one [`Sample`] per recorded step, delivered to an [`Observer`];
//! [`Recording`] is the column store sized once before the run.

use nalgebra::Vector3;

use super::config::SimConfig;
use crate::controller::ControlOutput;
use crate::error::{Result, UsvError};
use crate::guidance::PathErrors;
use crate::integrator::ControllerState;
use crate::reference::RefSample;

/// Everything known at one recorded instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a, S> {
    /// Time (s).
    pub t: f64,
    /// `eta = [x (m), y (m), psi (rad)]`, earth frame.
    pub eta: Vector3<f64>,
    /// `nu = [u (m/s), v (m/s), r (rad/s)]`, body frame.
    pub nu: Vector3<f64>,
    /// `x_d, x_d', x_d''` as the law saw them (heading on the branch
    /// [`SimConfig::heading_error`](super::SimConfig::heading_error) chose).
    pub reference: &'a RefSample,
    /// `nu_d = J(psi_d)^T x_d'`: the body velocity of a vessel exactly on the reference, eq. (22).
    pub nu_d: Vector3<f64>,
    /// The law's output: `tau`, the controller-state rate, `z1`, `z2`, `alpha`.
    pub control: &'a ControlOutput<S>,
    /// The applied force `sat(tau)`, eq. (1) (N, N, N m; body frame).
    pub tau_sat: Vector3<f64>,
    /// The controller's state.
    pub xc: &'a S,
    /// Cross-track and along-track errors, when the reference follows a path.
    pub path: Option<PathErrors>,
    /// The actuator values ([`crate::actuator::Actuation::record`]; empty without actuators).
    pub actuators: &'a [f64],
}

/// Receives the recorded samples.
pub trait Observer<S> {
    /// Called once per recorded step (steps `0, k, 2k, ...` and always the last), in time order.
    fn observe(&mut self, sample: &Sample<'_, S>);

    /// `false` if [`Observer::observe`] ignores its samples: the driver then builds none (it
    /// calls the observer through a `dyn` reference, so it cannot see that for itself).
    /// Default: `true`.
    fn wants_samples(&self) -> bool {
        true
    }
}

/// Discards everything (for metrics-only runs).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoRecording;

impl<S> Observer<S> for NoRecording {
    #[inline]
    fn observe(&mut self, _sample: &Sample<'_, S>) {}

    fn wants_samples(&self) -> bool {
        false
    }
}

/// Column store of recorded signals. Vectors are flat, row-major `(n, 3)`; `xc` is
/// `(n, dim(controller state))`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Time (s), `(n,)`.
    pub t: Vec<f64>,
    /// `eta = [x (m), y (m), psi (rad)]`, earth frame, `(n, 3)`.
    pub eta: Vec<f64>,
    /// `nu = [u (m/s), v (m/s), r (rad/s)]`, body frame, `(n, 3)`.
    pub nu: Vec<f64>,
    /// `x_d` (m, m, rad), earth frame, `(n, 3)`; the heading on the branch the law used
    /// ([`Sample::reference`]).
    pub eta_d: Vec<f64>,
    /// `nu_d = J(psi_d)^T x_d'` (m/s, m/s, rad/s), body frame, `(n, 3)` ([`Sample::nu_d`]).
    pub nu_d: Vec<f64>,
    /// `z1 = eta - x_d` (m, m, rad), `(n, 3)`.
    pub z1: Vec<f64>,
    /// `z2 = nu - alpha` (m/s, m/s, rad/s), `(n, 3)`.
    pub z2: Vec<f64>,
    /// The virtual control `alpha` of (9), or the law's velocity reference (m/s, m/s, rad/s),
    /// `(n, 3)`.
    pub alpha: Vec<f64>,
    /// Commanded force `tau` (N, N, N m; body frame), `(n, 3)`.
    pub tau: Vec<f64>,
    /// Applied force `sat(tau)` (N, N, N m; body frame), `(n, 3)`.
    pub tau_sat: Vec<f64>,
    /// Controller state, `(n, xc_dim)` (e.g. `[kappa_hat, mu_hat]` for the BLF law).
    pub xc: Vec<f64>,
    /// Dimension of the controller state (columns of `xc`).
    pub xc_dim: usize,
    /// Cross-track error `e` (m), one per sample; empty when the reference follows no path.
    pub cross_track: Vec<f64>,
    /// Along-track error (m), one per sample; empty when the reference follows no path.
    pub along_track: Vec<f64>,
    /// Actuator values, `(n, actuator_labels.len())` (states, commands, attained `tau`,
    /// saturation flags); empty without actuators.
    pub actuators: Vec<f64>,
    /// Names of the `actuators` columns.
    pub actuator_labels: Vec<String>,
}

impl Recording {
    /// Bytes per recorded sample for a controller state of dimension `xc_dim`.
    pub fn bytes_per_sample(xc_dim: usize) -> u64 {
        ((1 + 9 * 3 + xc_dim) * std::mem::size_of::<f64>()) as u64
    }

    /// A recording with room for every sample of `config` (refused, before allocating, when it
    /// would exceed `config.max_record_bytes`).
    pub fn for_config(config: &SimConfig, xc_dim: usize) -> Result<Self> {
        Self::for_run(config, xc_dim, false)
    }

    /// As [`Recording::for_config`], with room for the path errors when `path` (a guidance that
    /// follows a path, [`crate::guidance::Guidance::FOLLOWS_PATH`]): 16 more bytes per sample.
    pub fn for_run(config: &SimConfig, xc_dim: usize, path: bool) -> Result<Self> {
        Self::for_run_with(config, xc_dim, path, Vec::new())
    }

    /// As [`Recording::for_run`], with room for the actuator columns `actuator_labels`.
    pub fn for_run_with(config: &SimConfig, xc_dim: usize, path: bool, actuator_labels: Vec<String>) -> Result<Self> {
        let n = config.samples()?;
        let na = actuator_labels.len();
        let per = Self::bytes_per_sample(xc_dim) + if path { 16 } else { 0 } + 8 * na as u64;
        let needed = n.saturating_mul(per);
        if needed > config.max_record_bytes {
            return Err(UsvError::ResourceLimit {
                what: format!("recording memory in bytes ({n} samples; raise record_every or shorten the run)"),
                needed,
                limit: config.max_record_bytes,
            });
        }
        let n = n as usize;
        let v3 = || Vec::with_capacity(3 * n);
        Ok(Recording {
            t: Vec::with_capacity(n),
            eta: v3(),
            nu: v3(),
            eta_d: v3(),
            nu_d: v3(),
            z1: v3(),
            z2: v3(),
            alpha: v3(),
            tau: v3(),
            tau_sat: v3(),
            xc: Vec::with_capacity(xc_dim * n),
            xc_dim,
            cross_track: Vec::with_capacity(if path { n } else { 0 }),
            along_track: Vec::with_capacity(if path { n } else { 0 }),
            actuators: Vec::with_capacity(na * n),
            actuator_labels,
        })
    }

    /// Number of recorded samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

impl<S: ControllerState> Observer<S> for Recording {
    fn observe(&mut self, s: &Sample<'_, S>) {
        self.t.push(s.t);
        self.eta.extend_from_slice(s.eta.as_slice());
        self.nu.extend_from_slice(s.nu.as_slice());
        self.eta_d.extend_from_slice(s.reference.pos.as_slice());
        self.nu_d.extend_from_slice(s.nu_d.as_slice());
        self.z1.extend_from_slice(s.control.z1.as_slice());
        self.z2.extend_from_slice(s.control.z2.as_slice());
        self.alpha.extend_from_slice(s.control.alpha.as_slice());
        self.tau.extend_from_slice(s.control.tau.as_slice());
        self.tau_sat.extend_from_slice(s.tau_sat.as_slice());
        self.xc.extend_from_slice(s.xc.components());
        if let Some(pe) = s.path {
            self.cross_track.push(pe.cross_track);
            self.along_track.push(pe.along_track);
        }
        self.actuators.extend_from_slice(s.actuators);
    }
}
