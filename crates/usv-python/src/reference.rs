//! A reference section built once, sampled at arrays of times: `x_d(t), x_d'(t), x_d''(t)`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use usv_dyn::reference::{AnyReference, Reference as _};
use usv_dyn::spec::ReferenceSpec;

use crate::{py_error, usv_error_to_py};

type Arrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// The core's reference of a `[reference]` table.
#[pyclass(frozen, module = "usvdyn._core", name = "Reference")]
pub struct Reference {
    inner: AnyReference,
}

#[pymethods]
impl Reference {
    #[new]
    fn new(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<Self> {
        let spec: ReferenceSpec = pythonize::depythonize(spec).map_err(|e| {
            py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid reference: {e}"),
                    "reference".to_string(),
                    "".to_string(),
                    e.to_string(),
                ),
            )
        })?;
        let inner = spec.build().map_err(|e| usv_error_to_py(py, e))?;
        Ok(Reference { inner })
    }

    /// `(pos, vel, acc)` at every time in `t`, each `(len(t), 3)`.
    fn sample<'py>(&self, py: Python<'py>, t: PyReadonlyArray1<'py, f64>) -> PyResult<Arrays<'py>> {
        let t = t.as_array();
        if let Some(bad) = t.iter().find(|v| !v.is_finite()) {
            return Err(crate::plant::invalid(
                py,
                "t",
                &bad.to_string(),
                "every time must be finite",
            ));
        }
        let n = t.len();
        let (mut pos, mut vel, mut acc) = (Array2::zeros((n, 3)), Array2::zeros((n, 3)), Array2::zeros((n, 3)));
        for (k, &tk) in t.iter().enumerate() {
            let s = self.inner.sample(tk);
            for j in 0..3 {
                pos[(k, j)] = s.pos[j];
                vel[(k, j)] = s.vel[j];
                acc[(k, j)] = s.acc[j];
            }
        }
        Ok((pos.into_pyarray(py), vel.into_pyarray(py), acc.into_pyarray(py)))
    }
}
