//! `TaskBatch`: the core's batch of tracking episodes with autoreset (`usv_dyn::task_batch`),
//! what `usvdyn.gym` and `usvdyn.sb3` step. One call per step of the whole batch; the GIL is
//! released while the core integrates.

use nalgebra::{Vector3, Vector6};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use usv_dyn::task::{TrackingTask, OBS_DIM};
use usv_dyn::task_batch::{
    ActuatedTaskBatch, Autoreset, CurrentRange, EpisodeOptions, Goal, StepBuffers, TaskBatch as CoreTaskBatch,
};
use usv_dyn::task_plant::TaskPlant;

use crate::plant::invalid;
use crate::plant_member::{each, input_kind, ByInput};
use crate::{parse_spec, usv_error_to_py};

type F32Rows<'py> = Bound<'py, PyArray2<f32>>;
type F64Rows<'py> = Bound<'py, PyArray2<f64>>;
type F64Col<'py> = Bound<'py, PyArray1<f64>>;
type BoolCol<'py> = Bound<'py, PyArray1<bool>>;
/// `(obs, z1, t)`.
type Observed<'py> = (F32Rows<'py>, F64Rows<'py>, F64Col<'py>);
/// `(obs, z1, t, reward, terminated, truncated, reason, final_obs, final_z1, final_t)`.
type Stepped<'py> = (
    F32Rows<'py>,
    F64Rows<'py>,
    F64Col<'py>,
    F64Col<'py>,
    BoolCol<'py>,
    BoolCol<'py>,
    Bound<'py, PyArray1<u8>>,
    F32Rows<'py>,
    F64Rows<'py>,
    F64Col<'py>,
);

/// `n` tracking episodes, the vessel driven by forces or by actuator commands (`usvdyn.gym`
/// wraps it).
#[pyclass(module = "usvdyn._core", name = "TaskBatch")]
pub struct TaskBatch {
    inner: ByInput<CoreTaskBatch, ActuatedTaskBatch>,
}

#[pymethods]
impl TaskBatch {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (spec, n, control_dt, max_steps, terminate_on_constraint, init_noise, randomize_disturbance, nu_limit, vessel_spread, action_cost, termination_penalty, same_step, force_box=None, cross_track_limit=1.0, current=None, input="tau"))]
    fn new(
        py: Python<'_>,
        spec: &Bound<'_, PyAny>,
        n: usize,
        control_dt: f64,
        max_steps: u64,
        terminate_on_constraint: bool,
        init_noise: [f64; 6],
        randomize_disturbance: bool,
        nu_limit: [f64; 3],
        vessel_spread: f64,
        action_cost: f64,
        termination_penalty: f64,
        same_step: bool,
        force_box: Option<([f64; 3], [f64; 3])>,
        cross_track_limit: f64,
        current: Option<([f64; 2], [f64; 2])>,
        input: &str,
    ) -> PyResult<Self> {
        let kind = input_kind(py, input)?;
        let spec = parse_spec(py, spec, "scenario")?;
        let (b1, _) = spec.monitor_bounds();
        let mut task = TrackingTask::new(spec.saturation.tau_max.into(), b1, action_cost, termination_penalty)
            .map_err(|e| usv_error_to_py(py, e))?;
        if let Some((lo, hi)) = force_box {
            task = task
                .with_force_box(lo.into(), hi.into())
                .map_err(|e| usv_error_to_py(py, e))?;
        }
        let goal = Goal::of(&spec, cross_track_limit).map_err(|e| usv_error_to_py(py, e))?;
        let opts = EpisodeOptions {
            control_dt,
            max_steps,
            terminate_on_constraint,
            init_noise: Vector6::from(init_noise),
            randomize_disturbance,
            nu_limit: Vector3::from(nu_limit),
            vessel_spread,
            current: current.map(|(speed, direction)| CurrentRange { speed, direction }),
            autoreset: if same_step {
                Autoreset::SameStep
            } else {
                Autoreset::NextStep
            },
        };
        let inner = match kind {
            ByInput::Tau(()) => ByInput::Tau(CoreTaskBatch::new(&spec, n, task, goal, opts)),
            ByInput::Actuators(()) => ByInput::Actuators(ActuatedTaskBatch::actuated(&spec, n, task, goal, opts)),
        };
        let inner = match inner {
            ByInput::Tau(b) => ByInput::Tau(b.map_err(|e| usv_error_to_py(py, e))?),
            ByInput::Actuators(b) => ByInput::Actuators(b.map_err(|e| usv_error_to_py(py, e))?),
        };
        Ok(TaskBatch { inner })
    }

    /// Reset the sub-environments where `mask` (bool, `(n,)`) is set; where `seeded` is set too,
    /// restart its random stream at `seeds[i]` (all or nothing). Returns `(obs, errors, t)` of
    /// every sub-environment.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        mask: PyReadonlyArray1<'py, bool>,
        seeds: PyReadonlyArray1<'py, u64>,
        seeded: PyReadonlyArray1<'py, bool>,
    ) -> PyResult<Observed<'py>> {
        let n = self.len();
        let (mask, seeds, seeded) = (mask.as_array(), seeds.as_array(), seeded.as_array());
        if mask.len() != n || seeds.len() != n || seeded.len() != n {
            return Err(invalid(
                py,
                "reset_mask",
                &format!("arrays of length {}, {}, {}", mask.len(), seeds.len(), seeded.len()),
                &format!("mask, seeds and seeded must have length num_envs = {n}"),
            ));
        }
        let flags: Vec<bool> = mask.iter().copied().collect();
        let seeds: Vec<Option<u64>> = (0..n).map(|i| seeded[i].then_some(seeds[i])).collect();
        each!(&mut self.inner, b => b.reset_many(&flags, &seeds)).map_err(|e| usv_error_to_py(py, e))?;
        let mut obs = Array2::<f32>::zeros((n, OBS_DIM));
        let mut z1 = Array2::<f64>::zeros((n, 3));
        for i in 0..n {
            let (o, z) = (obs.row_mut(i), z1.row_mut(i));
            if let (Some(o), Some(z)) = (o.into_slice(), z.into_slice()) {
                each!(&self.inner, b => b.observe(i, o, z));
            }
        }
        Ok((obs.into_pyarray(py), z1.into_pyarray(py), self.times(py)))
    }

    /// One decision period of every sub-environment under `actions` (`(n, m)`, float32 or
    /// float64; `m` = `action_len`), with autoreset.
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<Stepped<'py>> {
        let (n, m) = (self.len(), self.action_len());
        let acts = action_rows(py, actions, n, m)?;
        let mut obs = vec![0f32; n * OBS_DIM];
        let mut z1 = vec![0f64; 3 * n];
        let mut t = vec![0f64; n];
        let mut reward = vec![0f64; n];
        let mut terminated = vec![false; n];
        let mut truncated = vec![false; n];
        let mut reason = vec![0u8; n];
        let mut final_obs = vec![0f32; n * OBS_DIM];
        let mut final_z1 = vec![0f64; 3 * n];
        let mut final_t = vec![0f64; n];
        let inner = &mut self.inner;
        py.detach(|| {
            let out = StepBuffers {
                obs: &mut obs,
                z1: &mut z1,
                t: &mut t,
                reward: &mut reward,
                terminated: &mut terminated,
                truncated: &mut truncated,
                reason: &mut reason,
                final_obs: &mut final_obs,
                final_z1: &mut final_z1,
                final_t: &mut final_t,
            };
            each!(inner, b => b.step(&actions_of(b, &acts, m), out))
        })
        .map_err(|e| usv_error_to_py(py, e))?;
        Ok((
            rows(py, obs, OBS_DIM)?,
            rows(py, z1, 3)?,
            Array1::from_vec(t).into_pyarray(py),
            Array1::from_vec(reward).into_pyarray(py),
            Array1::from_vec(terminated).into_pyarray(py),
            Array1::from_vec(truncated).into_pyarray(py),
            Array1::from_vec(reason).into_pyarray(py),
            rows(py, final_obs, OBS_DIM)?,
            rows(py, final_z1, 3)?,
            Array1::from_vec(final_t).into_pyarray(py),
        ))
    }

    /// `(count, length (s))` of the RK4 substeps of one decision period.
    #[getter]
    fn substeps(&self) -> (u64, f64) {
        each!(&self.inner, b => b.substeps())
    }
    /// Values per action: 3 forces, or one command per device.
    #[getter]
    fn action_len(&self) -> usize {
        each!(&self.inner, b => b.action_len())
    }
    /// `(n, 6)`: `[x, y, psi, u, v, r]` of each sub-environment.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<F64Rows<'py>> {
        let v: Vec<f64> = each!(&self.inner, b => b
            .plants()
            .iter()
            .flat_map(|p| p.plant().state().as_slice().to_vec())
            .collect());
        rows(py, v, 6)
    }
    /// `(n,)`: steps of each running episode.
    #[getter]
    fn elapsed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        Array1::from_iter(each!(&self.inner, b => b.elapsed().collect::<Vec<_>>())).into_pyarray(py)
    }
}

/// The task's reward and constraint flag for rows of `z1` and actions (`(k, 3)` each), with the
/// scenario's `tau_max` and `b1`: to score any controller's run on the environments' scale.
#[pyfunction]
pub fn task_reward<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    z1: PyReadonlyArray2<'py, f64>,
    actions: PyReadonlyArray2<'py, f64>,
    action_cost: f64,
) -> PyResult<(F64Col<'py>, BoolCol<'py>)> {
    let spec = parse_spec(py, spec, "scenario")?;
    let (b1, _) = spec.monitor_bounds();
    let task =
        TrackingTask::new(spec.saturation.tau_max.into(), b1, action_cost, 0.0).map_err(|e| usv_error_to_py(py, e))?;
    let (z1, a) = (z1.as_array(), actions.as_array());
    if z1.ncols() != 3 || a.dim() != z1.dim() {
        return Err(invalid(
            py,
            "actions",
            &format!("arrays of shapes {:?} and {:?}", z1.dim(), a.dim()),
            "z1 and actions must both have shape (k, 3)",
        ));
    }
    let (mut reward, mut outside) = (Vec::with_capacity(z1.nrows()), Vec::with_capacity(z1.nrows()));
    for (z, a) in z1.rows().into_iter().zip(a.rows()) {
        let (r, o) = task.reward(&Vector3::new(z[0], z[1], z[2]), &[a[0], a[1], a[2]]);
        reward.push(r);
        outside.push(o);
    }
    Ok((
        Array1::from_vec(reward).into_pyarray(py),
        Array1::from_vec(outside).into_pyarray(py),
    ))
}

impl TaskBatch {
    fn times<'py>(&self, py: Python<'py>) -> F64Col<'py> {
        let t: Vec<f64> = each!(&self.inner, b => b.plants().iter().map(|p| p.plant().t()).collect());
        Array1::from_vec(t).into_pyarray(py)
    }
    fn len(&self) -> usize {
        each!(&self.inner, b => b.len())
    }
}

/// The actions of `batch` from `n` rows of `m` values.
fn actions_of<P: TaskPlant>(_batch: &usv_dyn::task_batch::TaskBatch<P>, flat: &[f64], m: usize) -> Vec<P::Action> {
    flat.chunks(m.max(1)).map(P::action_of).collect()
}

/// The `(n, m)` values of a float32 or float64 array, row by row.
fn action_rows(py: Python<'_>, a: &Bound<'_, PyAny>, n: usize, m: usize) -> PyResult<Vec<f64>> {
    let shape_error = |shape: (usize, usize)| {
        invalid(
            py,
            "actions",
            &format!("array of shape {shape:?}"),
            &format!("must have shape ({n}, {m})"),
        )
    };
    if let Ok(a) = a.extract::<PyReadonlyArray2<'_, f32>>() {
        let a = a.as_array();
        if a.dim() != (n, m) {
            return Err(shape_error(a.dim()));
        }
        return Ok(a.iter().map(|&v| f64::from(v)).collect());
    }
    match a.extract::<PyReadonlyArray2<'_, f64>>() {
        Ok(a) => {
            let a = a.as_array();
            if a.dim() != (n, m) {
                return Err(shape_error(a.dim()));
            }
            Ok(a.iter().copied().collect())
        }
        Err(_) => Err(invalid(
            py,
            "actions",
            &crate::plant::short_repr(a),
            &format!("must be a float32 or float64 array of shape (n, {m})"),
        )),
    }
}

fn rows<T: numpy::Element>(py: Python<'_>, v: Vec<T>, width: usize) -> PyResult<Bound<'_, PyArray2<T>>> {
    let n = v.len() / width;
    Array2::from_shape_vec((n, width), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("array shape: {e}")))
}
