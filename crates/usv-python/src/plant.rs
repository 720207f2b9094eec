//! `Plant` and `PlantBatch`: the core's steppable plants (`usv_dyn::plant`, stepped by forces,
//! and `usv_dyn::plant_actuated`, stepped by actuator commands: `input="tau"|"actuators"`),
//! built from a scenario dict; the code both kinds share is `plant_member`. Each method converts, calls the core, converts back; the GIL is released while
//! the core integrates.

use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usv_dyn::disturbance::AnyDisturbance;
use usv_dyn::plant::Plant as CorePlant;
use usv_dyn::plant_actuated::ActuatedPlant;
use usv_dyn::plant_batch::{ActuatedPlantBatch, PlantBatch as CoreBatch};
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::UsvError;

use crate::plant_member::{each, input_kind, new_batch, reset_batch, rollout, rows, ByInput, Member, ResetRows};
use crate::{parse_spec, py_error, usv_error_to_py};

/// A `(3,)` vector from a float64 array or any sequence of three numbers.
pub(crate) fn vec3_arg(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vector3<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        let a = a.as_array();
        if a.len() == 3 {
            return Ok(Vector3::new(a[0], a[1], a[2]));
        }
        return Err(invalid(
            obj.py(),
            field,
            &format!("array of shape ({},)", a.len()),
            "must have shape (3,)",
        ));
    }
    match obj.extract::<[f64; 3]>() {
        Ok(v) => Ok(v.into()),
        Err(_) => {
            let shown = obj
                .getattr("shape")
                .map(|s| format!("array of shape {s}"))
                .unwrap_or_else(|_| short_repr(obj));
            Err(invalid(
                obj.py(),
                field,
                &shown,
                "must be 3 numbers (a sequence or an array of shape (3,))",
            ))
        }
    }
}

/// A bounded `repr` for messages.
pub(crate) fn short_repr(obj: &Bound<'_, PyAny>) -> String {
    let ty = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    let r = obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    let r = if r.chars().count() > 60 {
        format!("{}...", r.chars().take(57).collect::<String>())
    } else {
        r
    };
    format!("{r} ({ty})")
}

pub(crate) fn invalid(py: Python<'_>, field: &str, value: &str, reason: &str) -> PyErr {
    py_error(
        py,
        "InvalidParameterError",
        (
            format!("invalid parameter `{field}` = {value}: {reason}"),
            field.to_string(),
            value.to_string(),
            reason.to_string(),
        ),
    )
}

pub(crate) fn not_reset(py: Python<'_>, what: &str) -> PyErr {
    py_error(
        py,
        "StateError",
        (format!("{what} before reset(): call reset(eta, nu) first"),),
    )
}

/// The error of a refused step, with the time it was asked at (the plant did not move).
pub(crate) fn step_error(py: Python<'_>, e: UsvError, t: f64) -> PyErr {
    let e = match e {
        UsvError::InvalidParameter { name, value, reason } => UsvError::InvalidParameter {
            name,
            value,
            reason: format!("{reason} (step from t = {t} s refused; the plant did not move)"),
        },
        other => other,
    };
    usv_error_to_py(py, e)
}

/// One vessel you step yourself, by forces or by actuator commands (`usvdyn.Plant` wraps it).
#[pyclass(module = "usvdyn._core", name = "Plant")]
pub struct Plant {
    inner: ByInput<CorePlant<AnyDisturbance>, ActuatedPlant<AnyDisturbance>>,
    ready: bool,
}

#[pymethods]
impl Plant {
    /// `input`: `"tau"` (steps take `[X, Y, N]`) or `"actuators"` (one command per device of
    /// the scenario's `actuators` section).
    #[new]
    #[pyo3(signature = (spec, seed_offset = 0, input = "tau"))]
    fn new(py: Python<'_>, spec: &Bound<'_, PyAny>, seed_offset: u64, input: &str) -> PyResult<Self> {
        let kind = input_kind(py, input)?;
        let spec = parse_spec(py, spec, "scenario")?;
        let (eta, nu) = (spec.initial.eta.into(), spec.initial.nu.into());
        let err = |e| usv_error_to_py(py, e);
        let inner = match kind {
            ByInput::Tau(()) => ByInput::Tau(Member::build(&spec, seed_offset, eta, nu, 0.0).map_err(err)?),
            ByInput::Actuators(()) => ByInput::Actuators(Member::build(&spec, seed_offset, eta, nu, 0.0).map_err(err)?),
        };
        Ok(Plant { inner, ready: false })
    }

    /// Put the vessel at `eta`, `nu` (and the devices at `actuators`, default at rest) at `t0`.
    #[pyo3(signature = (eta, nu, t0, actuators = None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        eta: &Bound<'_, PyAny>,
        nu: &Bound<'_, PyAny>,
        t0: f64,
        actuators: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<()> {
        let eta = vec3_arg(eta, "eta")?;
        let nu = vec3_arg(nu, "nu")?;
        let xa = actuators.as_ref().map(|a| a.as_array().to_vec());
        each!(&mut self.inner, p => p.put(eta, nu, xa.as_deref(), t0)).map_err(|e| usv_error_to_py(py, e))?;
        self.ready = true;
        Ok(())
    }

    /// One RK4 step with `u` held (`tau` `(3,)` or `commands` `(m,)`); returns the new state
    /// `[x, y, psi, u, v, r]`.
    fn step<'py>(&mut self, py: Python<'py>, u: &Bound<'py, PyAny>, dt: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !self.ready {
            return Err(not_reset(py, "Plant.step"));
        }
        let t = self.base().t();
        let stepped = match &mut self.inner {
            ByInput::Tau(p) => p.step(&vec3_arg(u, "tau")?, dt),
            ByInput::Actuators(p) => {
                let c: PyReadonlyArray1<'_, f64> = u
                    .extract()
                    .map_err(|_| invalid(py, "commands", &short_repr(u), "must be a float64 array of shape (m,)"))?;
                let c = c.as_array().to_vec();
                p.step(&c, dt)
            }
        };
        stepped.map_err(|e| step_error(py, e, t))?;
        Ok(PyArray1::from_slice(py, self.base().state().as_slice()))
    }

    /// Apply the rows of `inputs` (`(n, 3)` forces or `(n, m)` commands) one step each, all or
    /// nothing. Returns a dict of arrays: `t` `(n+1,)`, `state` `(n+1, 6)` (the start
    /// included), `tau_sat` `(n, 3)`, `disturbance` `(n, 3)` (at the start of each step); with
    /// actuators also `actuators` `(n+1, m)` and `commands` `(n, m)` (as applied, clamped).
    fn rollout<'py>(
        &mut self,
        py: Python<'py>,
        inputs: PyReadonlyArray2<'py, f64>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !self.ready {
            return Err(not_reset(py, "Plant.rollout"));
        }
        each!(&mut self.inner, p => rollout(py, p, inputs.as_array(), dt))
    }

    #[getter]
    fn ready(&self) -> bool {
        self.ready
    }
    #[getter]
    fn t(&self) -> f64 {
        self.base().t()
    }
    #[getter]
    fn steps(&self) -> u64 {
        self.base().steps()
    }
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.base().state().as_slice())
    }
    #[getter]
    fn tau_sat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.base().tau_sat().as_slice())
    }
    #[getter]
    fn disturbance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.base().disturbance_force().as_slice())
    }
    /// The devices' states `(m,)` (`(0,)` for `input="tau"`).
    #[getter]
    fn actuators<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, each!(&self.inner, p => p.devices()))
    }
    /// The commands held over the last step `(m,)`.
    #[getter]
    fn commands<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, each!(&self.inner, p => Member::commands(p)))
    }
    #[getter]
    fn labels(&self) -> Vec<String> {
        each!(&self.inner, p => p.labels())
    }
    /// `(m, 2)`: each device's `[lo, hi]` command limits.
    #[getter]
    fn command_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(py, each!(&self.inner, p => p.limits()), 2)
    }
}

impl Plant {
    fn base(&self) -> &CorePlant<AnyDisturbance> {
        each!(&self.inner, p => p.base())
    }
}

pub(crate) fn array2(py: Python<'_>, v: Vec<f64>, width: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = v.len() / width;
    Array2::from_shape_vec((n, width), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("array shape: {e}")))
}

/// A pool of `threads` threads for a batch's steps (none for one thread).
pub(crate) fn pool(py: Python<'_>, threads: usize) -> PyResult<Option<rayon::ThreadPool>> {
    if threads <= 1 {
        return Ok(None);
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Some)
        .map_err(|e| {
            invalid(
                py,
                "threads",
                &threads.to_string(),
                &format!("cannot start threads: {e}"),
            )
        })
}

/// `n` vessels stepped in one call, by forces or by actuator commands (`usvdyn.PlantBatch`
/// wraps it).
#[pyclass(module = "usvdyn._core", name = "PlantBatch")]
pub struct PlantBatch {
    inner: ByInput<CoreBatch<AnyDisturbance>, ActuatedPlantBatch<AnyDisturbance>>,
    spec: ScenarioSpec,
    ready: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
}

/// Vessels per rayon task in a threaded step.
const MIN_CHUNK: usize = 64;

#[pymethods]
impl PlantBatch {
    /// `seeds[i]` offsets every seed of vessel `i`'s disturbance (see `DisturbanceSpec::reseeded`);
    /// `input` as for `Plant`.
    #[new]
    #[pyo3(signature = (spec, seeds, threads = 1, input = "tau"))]
    fn new(py: Python<'_>, spec: &Bound<'_, PyAny>, seeds: Vec<u64>, threads: usize, input: &str) -> PyResult<Self> {
        let kind = input_kind(py, input)?;
        let spec = parse_spec(py, spec, "scenario")?;
        let inner = match kind {
            ByInput::Tau(()) => ByInput::Tau(new_batch(py, &spec, &seeds)?),
            ByInput::Actuators(()) => ByInput::Actuators(new_batch(py, &spec, &seeds)?),
        };
        let pool = pool(py, threads)?;
        let n = seeds.len();
        Ok(PlantBatch {
            inner,
            spec,
            ready: vec![false; n],
            pool,
        })
    }

    fn __len__(&self) -> usize {
        each!(&self.inner, b => b.len())
    }

    /// Reset the vessels `index[k]` to `eta[k]`, `nu[k]` (and the devices to `actuators[k]`,
    /// default at rest) at `t0[k]`; with `seeds`, vessel `index[k]` gets a new disturbance
    /// realisation `seeds[k]`. All or nothing.
    #[pyo3(signature = (index, eta, nu, t0, seeds = None, actuators = None))]
    #[allow(clippy::too_many_arguments)] // the Python method's arguments
    fn reset(
        &mut self,
        py: Python<'_>,
        index: Vec<usize>,
        eta: PyReadonlyArray2<'_, f64>,
        nu: PyReadonlyArray2<'_, f64>,
        t0: PyReadonlyArray1<'_, f64>,
        seeds: Option<Vec<u64>>,
        actuators: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        if actuators.is_some() && matches!(self.inner, ByInput::Tau(_)) {
            return Err(invalid(
                py,
                "actuators",
                "given",
                "a batch with input=\"tau\" has no actuator states",
            ));
        }
        let rows = ResetRows {
            index: &index,
            eta: eta.as_array(),
            nu: nu.as_array(),
            t0: t0.as_array(),
            seeds: seeds.as_deref(),
            xa: actuators.as_ref().map(|a| a.as_array()),
        };
        let (spec, ready) = (&self.spec, &mut self.ready);
        each!(&mut self.inner, b => reset_batch(py, b, spec, ready, rows))
    }

    /// Step every vessel under `inputs[i]` (`(n, 3)` forces or `(n, m)` commands, float64);
    /// returns the states `(n, 6)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        inputs: PyReadonlyArray2<'py, f64>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if let Some(i) = self.ready.iter().position(|r| !r) {
            return Err(not_reset(py, &format!("PlantBatch.step (vessel {i} was never reset)")));
        }
        let pool = &self.pool;
        each!(&mut self.inner, b => step_batch(py, b, inputs.as_array(), dt, pool))?;
        Ok(self.state(py))
    }

    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        each!(&self.inner, b => rows(py, b, 6, |p, r| r.copy_from_slice(p.base().state().as_slice())))
    }
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let t: Vec<f64> = each!(&self.inner, b => b.plants().iter().map(|p| p.base().t()).collect());
        Array1::from_vec(t).into_pyarray(py)
    }
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let s: Vec<u64> = each!(&self.inner, b => b.plants().iter().map(|p| p.base().steps()).collect());
        Array1::from_vec(s).into_pyarray(py)
    }
    #[getter]
    fn tau_sat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        each!(&self.inner, b => rows(py, b, 3, |p, r| r.copy_from_slice(p.base().tau_sat().as_slice())))
    }
    #[getter]
    fn disturbance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        each!(&self.inner, b => rows(py, b, 3, |p, r| r.copy_from_slice(p.base().disturbance_force().as_slice())))
    }
    #[getter]
    fn ready<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        Array1::from_vec(self.ready.clone()).into_pyarray(py)
    }
    /// `(n, m)`: the devices' states (`(n, 0)` for `input="tau"`).
    #[getter]
    fn actuators<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        each!(&self.inner, b => rows(py, b, b.plants()[0].devices().len(), |p, r| r.copy_from_slice(p.devices())))
    }
    /// `(n, m)`: the commands held over the last step.
    #[getter]
    fn commands<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        each!(&self.inner, b => rows(py, b, b.plants()[0].devices().len(), |p, r| r.copy_from_slice(Member::commands(p))))
    }
    #[getter]
    fn labels(&self) -> Vec<String> {
        each!(&self.inner, b => b.plants()[0].labels())
    }
    /// `(m, 2)`: each device's `[lo, hi]` command limits.
    #[getter]
    fn command_limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(py, each!(&self.inner, b => b.plants()[0].limits()), 2)
    }
}

/// Step every vessel of `batch` under the rows of `inputs` with the GIL released, on the pool
/// if there is one.
fn step_batch<P: Member>(
    py: Python<'_>,
    batch: &mut usv_dyn::plant_batch::Batch<P>,
    inputs: numpy::ndarray::ArrayView2<'_, f64>,
    dt: f64,
    pool: &Option<rayon::ThreadPool>,
) -> PyResult<()> {
    let (n, w) = (batch.len(), batch.plants()[0].width());
    if inputs.dim() != (n, w) {
        return Err(invalid(
            py,
            P::INPUTS,
            &format!("array of shape ({}, {})", inputs.nrows(), inputs.ncols()),
            &format!("must have shape ({n}, {w})"),
        ));
    }
    let first = &batch.plants()[0];
    // A row of a C-contiguous array is a slice: no copy per vessel (a strided one is copied).
    let rows: Vec<P::Input> = inputs
        .rows()
        .into_iter()
        .map(|r| match r.as_slice() {
            Some(s) => first.input(s),
            None => first.input(&r.to_vec()),
        })
        .collect();
    py.detach(|| match pool {
        Some(pool) => batch.par_step(&rows, dt, pool, MIN_CHUNK),
        None => batch.step(&rows, dt),
    })
    .map_err(|e| usv_error_to_py(py, e))
}
