//! The vessel model of eqs. (4)-(5) for a user's own MPC or observer: `M`, `C(nu)`, `D(nu)`,
//! the right-hand side and its Jacobians, and the MPC's discrete map with its sensitivities,
//! each from the one core implementation.

use nalgebra::{Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usv_dyn::controller::mpc::discrete_step;
use usv_dyn::plant::{rates, rates_jacobian};
use usv_dyn::vessel::{CoriolisForm, Vessel};

use crate::{py_error, usv_error_to_py, vessel_params_of};

fn vessel_of(py: Python<'_>, params: &Bound<'_, PyAny>, coriolis: &str) -> PyResult<Vessel> {
    let p = vessel_params_of(py, params)?;
    let form = match coriolis {
        "skew_symmetric" => CoriolisForm::SkewSymmetric,
        "printed" => CoriolisForm::Printed,
        other => {
            let reason = "must be \"skew_symmetric\" or \"printed\"".to_string();
            return Err(py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid parameter `vessel.coriolis` = {other}: {reason}"),
                    "vessel.coriolis".to_string(),
                    other.to_string(),
                    reason,
                ),
            ));
        }
    };
    Vessel::with_coriolis(p, form).map_err(|e| usv_error_to_py(py, e))
}

fn finite(py: Python<'_>, field: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => {
            let reason = "must be finite".to_string();
            Err(py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid parameter `{field}[{i}]` = {}: {reason}", v[i]),
                    format!("{field}[{i}]"),
                    v[i].to_string(),
                    reason,
                ),
            ))
        }
    }
}

fn mat<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn vec1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// `M`, `M^-1`, `C(nu)`, `D(nu)`, `n(nu) = C(nu) nu + D(nu) nu` and `dn/dnu` of a vessel.
#[pyfunction]
pub fn vessel_matrices<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    coriolis: &str,
    nu: [f64; 3],
) -> PyResult<Bound<'py, PyDict>> {
    let v = vessel_of(py, params, coriolis)?;
    finite(py, "nu", &nu)?;
    let nu = Vector3::from(nu);
    let d = PyDict::new(py);
    d.set_item("M", mat(py, v.mass()))?;
    d.set_item("M_inv", mat(py, v.mass_inv()))?;
    d.set_item("C", mat(py, &v.coriolis(&nu)))?;
    d.set_item("D", mat(py, &v.damping(&nu)))?;
    d.set_item("n", vec1(py, v.forces(&nu).as_slice()))?;
    d.set_item("dn_dnu", mat(py, &v.forces_jacobian(&nu)))?;
    Ok(d)
}

/// `f(x, tau)` of eqs. (4)-(5) (still water, `H = 0`) and its Jacobians `A = df/dx`,
/// `B = df/dtau`; with `ts`, also the MPC's discrete map `F(x, tau)` over `ts` seconds in
/// `substeps` RK4 steps (`tau` held) and its Jacobians.
#[pyfunction]
#[pyo3(signature = (params, coriolis, x, tau, ts = None, substeps = 1))]
pub fn vessel_rates<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    coriolis: &str,
    x: [f64; 6],
    tau: [f64; 3],
    ts: Option<f64>,
    substeps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let v = vessel_of(py, params, coriolis)?;
    finite(py, "x", &x)?;
    finite(py, "tau", &tau)?;
    let x = Vector6::from(x);
    let tau = Vector3::from(tau);
    let (a, b) = rates_jacobian(&v, &x);
    let d = PyDict::new(py);
    d.set_item("f", vec1(py, rates(&v, &x, &tau).as_slice()))?;
    d.set_item("A", mat(py, &a))?;
    d.set_item("B", mat(py, &b))?;
    if let Some(ts) = ts {
        if !(ts.is_finite() && ts > 0.0 && (1..=100_000).contains(&substeps)) {
            let reason = "ts must be finite and > 0, substeps in 1..=100000".to_string();
            return Err(py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid parameter `ts` = {ts}: {reason}"),
                    "ts".to_string(),
                    ts.to_string(),
                    reason,
                ),
            ));
        }
        let s = discrete_step(&v, &x, &tau, ts, substeps).map_err(|e| usv_error_to_py(py, e))?;
        d.set_item("next", vec1(py, s.next.as_slice()))?;
        d.set_item("Ad", mat(py, &s.a))?;
        d.set_item("Bd", mat(py, &s.b))?;
    }
    Ok(d)
}
