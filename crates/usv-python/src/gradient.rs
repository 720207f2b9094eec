//! Sensitivities of a run and of an open-loop plant (`usv_dyn::gradient`), for
//! `usvdyn.gradient`, `usvdyn.identify` and `usvdyn.tune` (python/usvdyn/gradient.py).

use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usv_dyn::gradient::{plant_sensitivity, sensitivity, CHANNELS, METRICS};
use usv_dyn::UsvError;

use crate::{parse_spec, run_interruptible, usv_error_to_py, vessel_params_of};

fn shape_error(e: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyRuntimeError::new_err(format!("sensitivity shape: {e}"))
}

/// The run of `spec` with derivatives along `wrt`: `t (n,)`, `values (n, channels)`,
/// `grads (n, channels, P)`, `metrics (m,)`, `metric_grads (m, P)`, their names and the kinks met.
#[pyfunction]
pub fn sensitivity_run<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    wrt: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = parse_spec(py, spec, "scenario")?;
    let names: Vec<&str> = wrt.iter().map(String::as_str).collect();
    let s = run_interruptible(py, |_| sensitivity(&spec, &names), |_| Ok(()))?.map_err(|e| usv_error_to_py(py, e))?;
    let (n, c, np) = (s.t.len(), CHANNELS.len(), s.params.len());
    let d = PyDict::new(py);
    d.set_item("params", wrt)?;
    d.set_item("channels", CHANNELS.to_vec())?;
    d.set_item("metric_names", METRICS.to_vec())?;
    d.set_item("t", Array1::from_vec(s.t).into_pyarray(py))?;
    d.set_item(
        "values",
        Array2::from_shape_vec((n, c), s.values)
            .map_err(shape_error)?
            .into_pyarray(py),
    )?;
    d.set_item(
        "grads",
        Array3::from_shape_vec((n, c, np), s.grads)
            .map_err(shape_error)?
            .into_pyarray(py),
    )?;
    d.set_item("metrics", Array1::from_vec(s.metrics).into_pyarray(py))?;
    d.set_item(
        "metric_grads",
        Array2::from_shape_vec((METRICS.len(), np), s.metric_grads)
            .map_err(shape_error)?
            .into_pyarray(py),
    )?;
    let k = PyDict::new(py);
    k.set_item("evaluations", s.kinks.evaluations)?;
    k.set_item("saturated", s.kinks.saturated.to_vec())?;
    k.set_item("guarded", s.kinks.guarded.to_vec())?;
    k.set_item("zero_z2", s.kinks.zero_z2)?;
    d.set_item("kinks", k)?;
    Ok(d)
}

fn vec3_rows(py: Python<'_>, field: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vector3<f64>>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        let reason = format!("must have shape (n, 3), not {:?}", v.shape());
        return Err(usv_error_to_py(py, UsvError::invalid(field, "", reason)));
    }
    Ok(v.rows().into_iter().map(|r| Vector3::new(r[0], r[1], r[2])).collect())
}

/// The open-loop plant under `tau` (held over steps of `dt`) from `eta0, nu0`, with derivatives
/// along `wrt`: `states (n + 1, 6)`, `grads (n + 1, 6, P)`, `saturated_steps`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn plant_sensitivity_run<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    coriolis: &str,
    tau_max: [f64; 3],
    eta0: [f64; 3],
    nu0: [f64; 3],
    dt: f64,
    tau: PyReadonlyArray2<'py, f64>,
    wrt: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = vessel_params_of(py, params)?;
    let form = match coriolis {
        "printed" => usv_dyn::vessel::CoriolisForm::Printed,
        _ => usv_dyn::vessel::CoriolisForm::SkewSymmetric,
    };
    let vessel = usv_dyn::vessel::Vessel::with_coriolis(p, form).map_err(|e| usv_error_to_py(py, e))?;
    let tau = vec3_rows(py, "tau", &tau)?;
    let names: Vec<&str> = wrt.iter().map(String::as_str).collect();
    let s = run_interruptible(
        py,
        |_| plant_sensitivity(&vessel, &tau_max.into(), &eta0.into(), &nu0.into(), dt, &tau, &names),
        |_| Ok(()),
    )?
    .map_err(|e| usv_error_to_py(py, e))?;
    let (n, np) = (tau.len() + 1, s.params.len());
    let d = PyDict::new(py);
    d.set_item(
        "states",
        Array2::from_shape_vec((n, 6), s.states)
            .map_err(shape_error)?
            .into_pyarray(py),
    )?;
    d.set_item(
        "grads",
        Array3::from_shape_vec((n, 6, np), s.grads)
            .map_err(shape_error)?
            .into_pyarray(py),
    )?;
    d.set_item("saturated_steps", s.saturated_steps)?;
    Ok(d)
}
