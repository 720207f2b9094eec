//! A vessel you step with actuator commands (shaft speeds, rudder angles, tunnel-thruster
//! speeds) instead of a force: [`ActuatedPlant`].
//!
//! The commands `c` are held over a step (a zero-order hold, as a digital controller applies
//! them). The actuator states `x_a` (first-order shafts, rate-limited rudders) are integrated
//! with the vessel in the same RK4 step, the hull feeling the force the devices make:
//!
//! ```text
//! eta' = J(psi) nu,  M nu' + C(nu) nu + D(nu) nu = sat(B f(x_a, nu)) + H     (4)-(5)
//! x_a' = g(x_a, c)                                                           (ActuatorSet::rates)
//! ```
//!
//! The same force and dynamics ([`ActuatorSet::force`], [`ActuatorSet::rates`]) and the same
//! RK4 as an actuated closed-loop run ([`crate::actuator::Driven`]): the commands such a run
//! held, replayed here from the same state, give its trajectory. `sat` is the plant's box
//! (unlimited when built from a scenario whose `[actuators]` section leaves `apply_box` off).
//!
//! A command outside a device's magnitude limit ([`ActuatorSet::command_limits`]: the rated
//! shaft speed, the rudder's stop) is clamped to it, as the drive would; [`ActuatedPlant::commands`]
//! reports what was applied. Rate limits are the devices' own dynamics (a rudder turns at most
//! at its rate), not a check on the commands.

use nalgebra::Vector3;

use crate::actuator::{ActuatorSet, ActuatorVector, Actuators};
use crate::disturbance::Disturbance;
use crate::error::{Result, UsvError};
use crate::plant::{Plant, PlantModel, PlantSnapshot, StepInput};
use crate::saturation::Saturation;

/// Commands held over a step, driving a set.
struct HeldCommands<'a, S> {
    set: &'a S,
    c: ActuatorVector,
    saturation: Saturation,
}

impl<S: ActuatorSet> StepInput for HeldCommands<'_, S> {
    type State = ActuatorVector;
    #[inline(always)]
    fn force(&self, xa: &ActuatorVector, nu: &Vector3<f64>) -> Vector3<f64> {
        self.saturation.apply(&self.set.force(xa, nu))
    }
    #[inline(always)]
    fn rates(&self, xa: &ActuatorVector) -> ActuatorVector {
        self.set.rates(xa, &self.c)
    }
}

/// A [`Plant`] driven through an actuator set: state `[eta, nu]` and the devices' states.
#[derive(Debug, Clone)]
pub struct ActuatedPlant<D, S = Actuators> {
    plant: Plant<D>,
    set: S,
    xa: ActuatorVector,
    commands: ActuatorVector,
    lo: ActuatorVector,
    hi: ActuatorVector,
}

impl<D: Disturbance, S: ActuatorSet> ActuatedPlant<D, S> {
    /// The plant of `model` driven by `set`, at `eta`, `nu` at time `t0`, the devices at rest.
    pub fn new(model: PlantModel<D>, set: S, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<Self> {
        let (lo, hi) = set.command_limits();
        let mut p = ActuatedPlant {
            plant: Plant::new(model, eta, nu, t0)?,
            set,
            xa: ActuatorVector::zeros(),
            commands: ActuatorVector::zeros(),
            lo,
            hi,
        };
        p.reset(eta, nu, None, t0)?;
        Ok(p)
    }

    /// Put the vessel at `eta`, `nu` and the devices at `xa` (one value per device, in the
    /// set's order and units; `None`: at rest, shafts stopped and rudders amidships) at time
    /// `t0`; the held commands become the devices' states. Refused (nothing changed) if a value
    /// is not finite or a device's state is outside its magnitude limit.
    pub fn reset(&mut self, eta: Vector3<f64>, nu: Vector3<f64>, xa: Option<&[f64]>, t0: f64) -> Result<()> {
        let xa = match xa {
            Some(v) => self.checked(v, "actuators", false)?,
            None => ActuatorVector::zeros(),
        };
        self.plant.reset(eta, nu, t0)?;
        self.xa = xa;
        self.commands = xa;
        Ok(())
    }

    /// `v` as one value per device, each finite; `clamp`: clamped to the command limits,
    /// else refused outside them. `name` names the argument in errors.
    fn checked(&self, v: &[f64], name: &str, clamp: bool) -> Result<ActuatorVector> {
        let n = self.set.len();
        if v.len() != n {
            return Err(UsvError::invalid(
                name,
                format!("{} values", v.len()),
                format!("must have one value per device ({n}: {})", self.set.labels().join(", ")),
            ));
        }
        let mut out = ActuatorVector::zeros();
        for (i, &x) in v.iter().enumerate() {
            let (lo, hi) = (self.lo[i], self.hi[i]);
            if !x.is_finite() || (!clamp && !(lo..=hi).contains(&x)) {
                let label = &self.set.labels()[i];
                let reason = if x.is_finite() {
                    format!("must be within the device's limits [{lo}, {hi}]")
                } else {
                    "must be a finite number".into()
                };
                return Err(UsvError::invalid(format!("{name}[{i}] ({label})"), x, reason));
            }
            out[i] = x.clamp(lo, hi);
        }
        Ok(out)
    }

    /// Advance by one RK4 step of length `dt` with `commands` (one per device, in the set's
    /// order and units: rev/s for shafts, rad for rudders) held over it, each clamped to its
    /// device's limit. Refused, with the state unchanged, when the count is wrong, a command is
    /// not finite, `dt` is not a positive finite number, the step would pass `|t| = MAX_T`, or a
    /// new state would not be finite.
    pub fn step(&mut self, commands: &[f64], dt: f64) -> Result<()> {
        let c = self.checked(commands, "commands", true)?;
        crate::error::check::positive("dt", dt)?;
        let input = HeldCommands {
            set: &self.set,
            c,
            saturation: self.plant.model().saturation,
        };
        let st = self.plant.integrate(&input, self.xa, dt)?;
        if let Some(i) = st.s.xa.iter().take(self.set.len()).position(|v| !v.is_finite()) {
            return Err(UsvError::NonFinite {
                t: st.grid.2,
                what: format!("actuators[{i}] ({})", self.set.labels()[i]),
            });
        }
        self.plant.commit_steps(st.s.x, st.grid, dt, st.tau, st.h, 1);
        self.xa = st.s.xa;
        self.commands = c;
        Ok(())
    }

    /// The vessel (state, time, steps, force and disturbance of the last step). Its
    /// [`Plant::tau_sat`] is the devices' force at the last step's start (it changes over the
    /// step as the devices move).
    pub fn plant(&self) -> &Plant<D> {
        &self.plant
    }
    /// The vessel, for a task batch's episode draws (its model's vessel and disturbance).
    pub(crate) fn plant_mut(&mut self) -> &mut Plant<D> {
        &mut self.plant
    }
    /// The devices.
    pub fn set(&self) -> &S {
        &self.set
    }
    /// The devices' states, one per device (the first `set().len()` entries).
    pub fn actuators(&self) -> &[f64] {
        &self.xa.as_slice()[..self.set.len()]
    }
    /// The commands held over the last step, after clamping (the devices' states after a
    /// reset, before the first step).
    pub fn commands(&self) -> &[f64] {
        &self.commands.as_slice()[..self.set.len()]
    }
    /// The devices' force `B f(x_a, nu)` at the current state (before the plant's box).
    pub fn actuator_force(&self) -> Vector3<f64> {
        self.set.force(&self.xa, &self.plant.nu())
    }

    /// Everything that a step changes.
    pub fn snapshot(&self) -> ActuatedSnapshot {
        ActuatedSnapshot {
            plant: self.plant.snapshot(),
            xa: self.xa,
            commands: self.commands,
        }
    }

    /// Go back to an [`ActuatedPlant::snapshot`] of this plant.
    pub fn restore(&mut self, s: &ActuatedSnapshot) {
        self.plant.restore(&s.plant);
        self.xa = s.xa;
        self.commands = s.commands;
    }
}

/// The state of an [`ActuatedPlant`] at one instant (plain data, `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatedSnapshot {
    plant: PlantSnapshot,
    xa: ActuatorVector,
    commands: ActuatorVector,
}
