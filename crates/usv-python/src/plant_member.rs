//! What the `Plant` and `PlantBatch` bindings need of a core plant, written once for a vessel
//! stepped by forces (`usv_dyn::plant::Plant`) and one stepped by actuator commands
//! (`usv_dyn::plant_actuated::ActuatedPlant`): [`Member`], with the one rollout and the one
//! batch reset of both. The bindings hold either kind behind [`ByInput`].

use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usv_dyn::actuator::{ActuatorSet, ActuatorVector};
use usv_dyn::disturbance::AnyDisturbance;
use usv_dyn::plant::Plant as CorePlant;
use usv_dyn::plant_actuated::ActuatedPlant;
use usv_dyn::plant_batch::{Batch, BatchMember};
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::UsvError;

use crate::plant::{array2, invalid, step_error};
use crate::usv_error_to_py;

/// A force-driven plant (`input="tau"`) or an actuated one (`input="actuators"`).
pub(crate) enum ByInput<T, A> {
    /// Steps take `[X, Y, N]`.
    Tau(T),
    /// Steps take one command per device.
    Actuators(A),
}

/// `each!(value, p => expr)`: `expr` for whichever plant kind `value` holds (the code is the
/// same; the types differ).
macro_rules! each {
    ($v:expr, $p:ident => $e:expr) => {
        match $v {
            $crate::plant_member::ByInput::Tau($p) => $e,
            $crate::plant_member::ByInput::Actuators($p) => $e,
        }
    };
}
pub(crate) use each;

/// The input kind named by a binding's `input` argument.
pub(crate) fn input_kind(py: Python<'_>, input: &str) -> PyResult<ByInput<(), ()>> {
    match input {
        "tau" => Ok(ByInput::Tau(())),
        "actuators" => Ok(ByInput::Actuators(())),
        other => Err(invalid(
            py,
            "input",
            &format!("{other:?}"),
            "must be \"tau\" or \"actuators\"",
        )),
    }
}

/// A core plant as the bindings use it.
pub(crate) trait Member: BatchMember<Input: Send + Sync, Snapshot: Send> + Send {
    /// One step's input in errors (`"tau"`, `"commands"`).
    const INPUT: &'static str;
    /// Whether the plant has devices (a rollout then records their states and commands).
    const DEVICES: bool;
    /// The vessel of `spec` at `eta`, `nu`, `t0`, its disturbance's seeds offset by `seed`.
    fn build(spec: &ScenarioSpec, seed: u64, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<Self, UsvError>;
    /// The force-level plant (state, time, forces).
    fn base(&self) -> &CorePlant<AnyDisturbance>;
    /// Values per step input (3 forces; one command per device).
    fn width(&self) -> usize;
    /// One input from a row of [`Member::width`] values.
    fn input(&self, row: &[f64]) -> Self::Input;
    /// One step under `input`.
    fn advance(&mut self, input: &Self::Input, dt: f64) -> Result<(), UsvError>;
    /// Put the vessel (and devices, `xa`) at a state.
    fn put(&mut self, eta: Vector3<f64>, nu: Vector3<f64>, xa: Option<&[f64]>, t0: f64) -> Result<(), UsvError>;
    /// The devices' states (empty without devices).
    fn devices(&self) -> &[f64];
    /// The commands held over the last step (empty without devices).
    fn commands(&self) -> &[f64];
    /// The devices, in command order.
    fn labels(&self) -> Vec<String>;
    /// Each device's `[lo, hi]` command limits, flattened.
    fn limits(&self) -> Vec<f64>;
}

impl Member for CorePlant<AnyDisturbance> {
    const INPUT: &'static str = "tau";
    const DEVICES: bool = false;
    fn build(spec: &ScenarioSpec, seed: u64, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<Self, UsvError> {
        CorePlant::new(spec.plant_model(seed)?, eta, nu, t0)
    }
    fn base(&self) -> &CorePlant<AnyDisturbance> {
        self
    }
    fn width(&self) -> usize {
        3
    }
    fn input(&self, row: &[f64]) -> Vector3<f64> {
        Vector3::from_column_slice(row)
    }
    fn advance(&mut self, tau: &Vector3<f64>, dt: f64) -> Result<(), UsvError> {
        self.step(tau, dt)
    }
    fn put(&mut self, eta: Vector3<f64>, nu: Vector3<f64>, xa: Option<&[f64]>, t0: f64) -> Result<(), UsvError> {
        if xa.is_some() {
            return Err(UsvError::invalid(
                "actuators",
                "given",
                "a plant with input=\"tau\" has no actuator states",
            ));
        }
        self.reset(eta, nu, t0)
    }
    fn devices(&self) -> &[f64] {
        &[]
    }
    fn commands(&self) -> &[f64] {
        &[]
    }
    fn labels(&self) -> Vec<String> {
        Vec::new()
    }
    fn limits(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl Member for ActuatedPlant<AnyDisturbance> {
    const INPUT: &'static str = "commands";
    const DEVICES: bool = true;
    fn build(spec: &ScenarioSpec, seed: u64, eta: Vector3<f64>, nu: Vector3<f64>, t0: f64) -> Result<Self, UsvError> {
        let (model, set) = spec.actuated_plant_model(seed)?;
        ActuatedPlant::new(model, set, eta, nu, t0)
    }
    fn base(&self) -> &CorePlant<AnyDisturbance> {
        self.plant()
    }
    fn width(&self) -> usize {
        self.set().len()
    }
    fn input(&self, row: &[f64]) -> ActuatorVector {
        let mut c = ActuatorVector::zeros();
        c.as_mut_slice()[..row.len()].copy_from_slice(row);
        c
    }
    fn advance(&mut self, c: &ActuatorVector, dt: f64) -> Result<(), UsvError> {
        let m = self.set().len();
        self.step(&c.as_slice()[..m], dt)
    }
    fn put(&mut self, eta: Vector3<f64>, nu: Vector3<f64>, xa: Option<&[f64]>, t0: f64) -> Result<(), UsvError> {
        self.reset(eta, nu, xa, t0)
    }
    fn devices(&self) -> &[f64] {
        self.actuators()
    }
    fn commands(&self) -> &[f64] {
        ActuatedPlant::commands(self)
    }
    fn labels(&self) -> Vec<String> {
        self.set().labels()
    }
    fn limits(&self) -> Vec<f64> {
        let (lo, hi) = self.set().command_limits();
        (0..self.set().len()).flat_map(|i| [lo[i], hi[i]]).collect()
    }
}

/// `name` with `vessel {i}: ` in front (an error of one vessel of a batch).
fn of_vessel(i: usize, e: UsvError) -> UsvError {
    match e {
        UsvError::InvalidParameter { name, value, reason } => UsvError::InvalidParameter {
            name: format!("vessel {i}: {name}"),
            value,
            reason,
        },
        other => other,
    }
}

/// The rows of `inputs` (`(n, width)`, named by `P::INPUTS`) applied one step each, all or
/// nothing. Returns a dict of arrays: `t` `(n+1,)`, `state` `(n+1, 6)` (the start included),
/// `tau_sat` `(n, 3)`, `disturbance` `(n, 3)` (at the start of each step); with devices also
/// `actuators` `(n+1, m)` and `commands` `(n, m)` (as applied, clamped).
pub(crate) fn rollout<'py, P: Member>(
    py: Python<'py>,
    p: &mut P,
    inputs: numpy::ndarray::ArrayView2<'_, f64>,
    dt: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let w = p.width();
    if inputs.ncols() != w {
        let names = if P::DEVICES {
            format!(": {}", p.labels().join(", "))
        } else {
            String::new()
        };
        return Err(invalid(
            py,
            P::INPUTS,
            &format!("array of shape ({}, {})", inputs.nrows(), inputs.ncols()),
            &format!("must have shape (n, {w}){names}"),
        ));
    }
    let n = inputs.nrows();
    let rows: Vec<P::Input> = inputs.rows().into_iter().map(|r| p.input(&r.to_vec())).collect();
    let m = p.devices().len();
    let start = p.snapshot();
    let inner = &mut *p;
    let out = py.detach(|| {
        let mut t = Vec::with_capacity(n + 1);
        let mut state = Vec::with_capacity(6 * (n + 1));
        let mut xa = Vec::with_capacity(m * (n + 1));
        let mut applied = Vec::with_capacity(m * n);
        let mut tau_sat = Vec::with_capacity(3 * n);
        let mut dist = Vec::with_capacity(3 * n);
        t.push(inner.base().t());
        state.extend_from_slice(inner.base().state().as_slice());
        xa.extend_from_slice(inner.devices());
        for (k, row) in rows.iter().enumerate() {
            let t_k = inner.base().t();
            if let Err(e) = inner.advance(row, dt) {
                return Err((k, t_k, e));
            }
            t.push(inner.base().t());
            state.extend_from_slice(inner.base().state().as_slice());
            xa.extend_from_slice(inner.devices());
            applied.extend_from_slice(inner.commands());
            tau_sat.extend_from_slice(inner.base().tau_sat().as_slice());
            dist.extend_from_slice(inner.base().disturbance_force().as_slice());
        }
        Ok((t, state, xa, applied, tau_sat, dist))
    });
    match out {
        Ok((t, state, xa, applied, tau_sat, dist)) => {
            let d = PyDict::new(py);
            d.set_item("t", Array1::from_vec(t).into_pyarray(py))?;
            d.set_item("state", array2(py, state, 6)?)?;
            if P::DEVICES {
                d.set_item("actuators", array2(py, xa, m)?)?;
                d.set_item("commands", array2(py, applied, m)?)?;
            }
            d.set_item("tau_sat", array2(py, tau_sat, 3)?)?;
            d.set_item("disturbance", array2(py, dist, 3)?)?;
            Ok(d)
        }
        Err((k, t_k, e)) => {
            p.restore(&start);
            let e = match e {
                UsvError::InvalidParameter { name, value, reason } => UsvError::InvalidParameter {
                    name: name.replacen(P::INPUT, &format!("{}[{k}]", P::INPUTS), 1),
                    value,
                    reason,
                },
                other => other,
            };
            Err(step_error(py, e, t_k))
        }
    }
}

/// A batch of `seeds.len()` vessels of `spec` (at least one), within the batch memory limit.
pub(crate) fn new_batch<P: Member>(py: Python<'_>, spec: &ScenarioSpec, seeds: &[u64]) -> PyResult<Batch<P>> {
    let Some(&first) = seeds.first() else {
        return Err(invalid(py, "n", "0", "a batch needs at least one vessel"));
    };
    let (eta, nu) = (spec.initial.eta.into(), spec.initial.nu.into());
    let one = P::build(spec, first, eta, nu, 0.0).map_err(|e| usv_error_to_py(py, e))?;
    let per =
        std::mem::size_of::<P>() + std::mem::size_of::<P::Snapshot>() + one.base().model().disturbance.heap_bytes();
    usv_dyn::plant_batch::check_batch_memory("n", seeds.len(), per).map_err(|e| usv_error_to_py(py, e))?;
    let mut plants = Vec::with_capacity(seeds.len());
    plants.push(one);
    for &s in &seeds[1..] {
        plants.push(P::build(spec, s, eta, nu, 0.0).map_err(|e| usv_error_to_py(py, e))?);
    }
    Batch::new(plants).map_err(|e| usv_error_to_py(py, e))
}

/// The rows a batch reset asks for: vessel `index[k]` to `eta[k]`, `nu[k]`, devices `xa[k]`
/// at `t0[k]`, with a new disturbance realisation `seeds[k]` if given.
pub(crate) struct ResetRows<'a> {
    pub index: &'a [usize],
    pub eta: numpy::ndarray::ArrayView2<'a, f64>,
    pub nu: numpy::ndarray::ArrayView2<'a, f64>,
    pub t0: numpy::ndarray::ArrayView1<'a, f64>,
    pub seeds: Option<&'a [u64]>,
    pub xa: Option<numpy::ndarray::ArrayView2<'a, f64>>,
}

/// Reset the vessels of `r` in `batch`, all or nothing (every row is checked before anything
/// changes); `ready[i]` is set for each vessel reset.
pub(crate) fn reset_batch<P: Member>(
    py: Python<'_>,
    batch: &mut Batch<P>,
    spec: &ScenarioSpec,
    ready: &mut [bool],
    r: ResetRows<'_>,
) -> PyResult<()> {
    let k = r.index.len();
    let m = if P::DEVICES { batch.plants()[0].width() } else { 0 };
    if r.eta.dim() != (k, 3)
        || r.nu.dim() != (k, 3)
        || r.t0.len() != k
        || r.seeds.is_some_and(|s| s.len() != k)
        || r.xa.as_ref().is_some_and(|a| a.dim() != (k, m))
    {
        let rows = if P::DEVICES {
            format!("and seeds, actuators ({k}, {m})")
        } else {
            "and seeds".into()
        };
        return Err(invalid(
            py,
            "reset",
            &format!("{k} vessels"),
            &format!("eta, nu, t0 ({rows}) need one row per vessel reset"),
        ));
    }
    let n = batch.len();
    if let Some(&bad) = r.index.iter().find(|&&i| i >= n) {
        return Err(invalid(py, "index", &bad.to_string(), &format!("must be < n = {n}")));
    }
    let mut fresh = Vec::with_capacity(k);
    for (row, &i) in r.index.iter().enumerate() {
        let e = Vector3::new(r.eta[(row, 0)], r.eta[(row, 1)], r.eta[(row, 2)]);
        let v = Vector3::new(r.nu[(row, 0)], r.nu[(row, 1)], r.nu[(row, 2)]);
        let xa = r.xa.as_ref().map(|a| a.row(row).to_vec());
        let mut p = match r.seeds {
            Some(s) => P::build(spec, s[row], e, v, r.t0[row]).map_err(|err| usv_error_to_py(py, of_vessel(i, err)))?,
            None => batch.plants()[i].clone(),
        };
        p.put(e, v, xa.as_deref(), r.t0[row])
            .map_err(|err| usv_error_to_py(py, of_vessel(i, err)))?;
        fresh.push((i, p));
    }
    for (i, p) in fresh {
        if let Some(slot) = batch.plant_mut(i) {
            *slot = p;
        }
        ready[i] = true;
    }
    Ok(())
}

/// An `(n, width)` array of one row per vessel of `batch`, each written by `f`.
pub(crate) fn rows<'py, P: Member>(
    py: Python<'py>,
    batch: &Batch<P>,
    width: usize,
    f: impl Fn(&P, &mut [f64]),
) -> Bound<'py, PyArray2<f64>> {
    let mut a = Array2::<f64>::zeros((batch.len(), width));
    for (mut row, p) in a.rows_mut().into_iter().zip(batch.plants()) {
        if let Some(row) = row.as_slice_mut() {
            f(p, row);
        }
    }
    a.into_pyarray(py)
}
