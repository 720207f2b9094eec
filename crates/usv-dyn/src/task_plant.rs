//! What a [`crate::task_batch::TaskBatch`] steps: a vessel driven by forces ([`Plant`], the
//! default, stepped in SIMD lanes) or by actuator commands ([`ActuatedPlant`], one by one), and
//! how an agent's action in `[-1, 1]^m` becomes its input:
//!
//! ```text
//! forces:    tau_i = clip(a_i, -1, 1) (hi_i if a_i >= 0 else -lo_i)      the task's force box, m = 3
//! actuators: c_i   = clip(a_i, -1, 1) (hi_i if a_i >= 0 else -lo_i)      the devices' command limits
//! ```
//!
//! (`lo, hi` of a device: `-n_max, n_max` for a propeller or tunnel thruster in rev/s,
//! `-delta_max, delta_max` for a rudder in rad; the zero action is every device at rest).

use nalgebra::Vector3;

use crate::actuator::{ActuatorSet, ActuatorVector};
use crate::disturbance::AnyDisturbance;
use crate::error::{Result, UsvError};
use crate::plant::{Plant, PlantModel, PlantSnapshot};
use crate::plant_actuated::{ActuatedPlant, ActuatedSnapshot};
use crate::spec::ScenarioSpec;
use crate::task::{scale_action, TrackingTask};

/// A plant a task batch steps (see the module docs).
pub trait TaskPlant: Clone + Send {
    /// One action (the first [`TaskPlant::actions`] entries used).
    type Action: Copy + Sync;
    /// The input held over a decision period (a force; commands).
    type Input: Copy + Sync + Send;
    /// Everything a step changes.
    type Snapshot: Copy + Send;
    /// `spec`'s vessel at its initial state at `t = 0`.
    fn build(spec: &ScenarioSpec) -> Result<Self>;
    /// The force-level plant (state, time, model).
    fn plant(&self) -> &Plant<AnyDisturbance>;
    /// The model, to draw an episode's vessel and disturbance.
    fn model_mut(&mut self) -> &mut PlantModel<AnyDisturbance>;
    /// Restart at `eta`, `nu`, `t = 0` (devices at rest).
    fn restart(&mut self, eta: Vector3<f64>, nu: Vector3<f64>) -> Result<()>;
    /// Values per action.
    fn actions(&self) -> usize;
    /// The used values of `a`.
    fn values<'a>(&self, a: &'a Self::Action) -> &'a [f64];
    /// An action from its [`TaskPlant::actions`] values (at most [`crate::actuator::MAX_ACTUATORS`]).
    fn action_of(row: &[f64]) -> Self::Action;
    /// The input of action `a` (module docs); a non-finite value is refused, naming
    /// `action[j]`.
    fn input(&self, task: &TrackingTask, a: &Self::Action) -> Result<Self::Input>;
    /// A held input before the first action.
    fn idle() -> Self::Input;
    /// See [`Plant::snapshot`].
    fn snapshot(&self) -> Self::Snapshot;
    /// See [`Plant::restore`].
    fn restore(&mut self, s: &Self::Snapshot);
    /// Step every `plants[i]` by `h` under `inputs[i]`; `refused(i, plant)` for each whose step
    /// was refused (it did not move).
    fn step_each(plants: &mut [Self], inputs: &[Self::Input], h: f64, refused: impl FnMut(usize, &Self));
    /// Take up to `substeps` steps of `h` of `plants` under `inputs` together, where the plant
    /// type can: `taken[i]` is how many plant `i` took, stopping right after a step that left a
    /// `watched[i]` plant with some `|nu_j| > limit_j`, and before a step
    /// [`TaskPlant::step_each`] would refuse. The caller takes the remaining steps with
    /// [`TaskPlant::step_each`]. The default takes none.
    fn step_together(
        plants: &mut [Self],
        inputs: &[Self::Input],
        h: f64,
        substeps: u64,
        watched: &[bool],
        limit: Vector3<f64>,
        taken: &mut [u64],
    ) {
        let _ = (plants, inputs, h, substeps, watched, limit);
        taken.fill(0);
    }
}

impl TaskPlant for Plant<AnyDisturbance> {
    type Action = Vector3<f64>;
    type Input = Vector3<f64>;
    type Snapshot = PlantSnapshot;
    fn build(spec: &ScenarioSpec) -> Result<Self> {
        Plant::new(
            spec.plant_model(0)?,
            spec.initial.eta.into(),
            spec.initial.nu.into(),
            0.0,
        )
    }
    fn plant(&self) -> &Plant<AnyDisturbance> {
        self
    }
    fn model_mut(&mut self) -> &mut PlantModel<AnyDisturbance> {
        Plant::model_mut(self)
    }
    fn restart(&mut self, eta: Vector3<f64>, nu: Vector3<f64>) -> Result<()> {
        self.reset(eta, nu, 0.0)
    }
    fn actions(&self) -> usize {
        3
    }
    fn values<'a>(&self, a: &'a Vector3<f64>) -> &'a [f64] {
        a.as_slice()
    }
    fn action_of(row: &[f64]) -> Vector3<f64> {
        Vector3::from_fn(|i, _| row.get(i).copied().unwrap_or(0.0))
    }
    #[inline]
    fn input(&self, task: &TrackingTask, a: &Vector3<f64>) -> Result<Vector3<f64>> {
        task.force(a)
    }
    fn idle() -> Vector3<f64> {
        Vector3::zeros()
    }
    fn snapshot(&self) -> PlantSnapshot {
        Plant::snapshot(self)
    }
    fn restore(&mut self, s: &PlantSnapshot) {
        Plant::restore(self, s)
    }
    fn step_each(plants: &mut [Self], taus: &[Vector3<f64>], h: f64, mut refused: impl FnMut(usize, &Self)) {
        // Groups of vessels in SIMD lanes where the CPU has them (plant_lanes); a vessel a lane
        // could not step steps alone.
        crate::plant_lanes::step_all(plants, taus, h, |i, p, tau| {
            if p.step(tau, h).is_err() {
                refused(i, p);
            }
            None
        });
    }
    fn step_together(
        plants: &mut [Self],
        taus: &[Vector3<f64>],
        h: f64,
        substeps: u64,
        watched: &[bool],
        limit: Vector3<f64>,
        taken: &mut [u64],
    ) {
        // Groups of vessels in SIMD lanes, each group over all its substeps (plant_lanes).
        let watch = crate::plant_lanes::Watch { watched, limit };
        crate::plant_lanes::step_together(plants, taus, h, substeps, watch, taken);
    }
}

impl TaskPlant for ActuatedPlant<AnyDisturbance> {
    type Action = ActuatorVector;
    type Input = ActuatorVector;
    type Snapshot = ActuatedSnapshot;
    fn build(spec: &ScenarioSpec) -> Result<Self> {
        let (model, set) = spec.actuated_plant_model(0)?;
        ActuatedPlant::new(model, set, spec.initial.eta.into(), spec.initial.nu.into(), 0.0)
    }
    fn plant(&self) -> &Plant<AnyDisturbance> {
        ActuatedPlant::plant(self)
    }
    fn model_mut(&mut self) -> &mut PlantModel<AnyDisturbance> {
        self.plant_mut().model_mut()
    }
    fn restart(&mut self, eta: Vector3<f64>, nu: Vector3<f64>) -> Result<()> {
        self.reset(eta, nu, None, 0.0)
    }
    fn actions(&self) -> usize {
        self.set().len()
    }
    fn values<'a>(&self, a: &'a ActuatorVector) -> &'a [f64] {
        &a.as_slice()[..self.set().len()]
    }
    fn action_of(row: &[f64]) -> ActuatorVector {
        ActuatorVector::from_fn(|i, _| row.get(i).copied().unwrap_or(0.0))
    }
    fn input(&self, _task: &TrackingTask, a: &ActuatorVector) -> Result<ActuatorVector> {
        let (lo, hi) = self.set().command_limits();
        let mut c = ActuatorVector::zeros();
        for j in 0..self.set().len() {
            if !a[j].is_finite() {
                return Err(UsvError::invalid(format!("action[{j}]"), a[j], "must be finite"));
            }
            c[j] = scale_action(a[j], lo[j], hi[j]);
        }
        Ok(c)
    }
    fn idle() -> ActuatorVector {
        ActuatorVector::zeros()
    }
    fn snapshot(&self) -> ActuatedSnapshot {
        ActuatedPlant::snapshot(self)
    }
    fn restore(&mut self, s: &ActuatedSnapshot) {
        ActuatedPlant::restore(self, s)
    }
    fn step_each(plants: &mut [Self], commands: &[ActuatorVector], h: f64, mut refused: impl FnMut(usize, &Self)) {
        for (i, (p, c)) in plants.iter_mut().zip(commands).enumerate() {
            let m = p.set().len();
            if p.step(&c.as_slice()[..m], h).is_err() {
                refused(i, p);
            }
        }
    }
}
