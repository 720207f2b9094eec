//! A Python callable as the control law of a closed-loop run: `tau = f(t, eta, nu, ref)`,
//! evaluated once at the start of each step and held over it (`usv_dyn::controller::Sampled`).
//! The run holds the GIL (it calls Python every step); an exception raised by `f` stops it and is
//! re-raised with the step time attached.

use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use usv_dyn::controller::{Sampled, StateFeedback};
use usv_dyn::reference::RefSample as CoreRef;
use usv_dyn::spec::ScenarioSpec;
use usv_dyn::vessel::rotation;
use usv_dyn::UsvError;

use crate::plant::short_repr;
use crate::{parse_spec, py_error, run_to_dict, usv_error_to_py};

/// How often (in steps) the run checks for Ctrl-C by itself (a Python `f` sees it sooner).
const SIGNAL_CHECK_EVERY: u64 = 256;

/// `x_d, x_d', x_d''` (and `nu_d = J(psi_d)^T x_d'`) at the step, as `(3,)` arrays.
#[pyclass(frozen, module = "usvdyn._core", name = "RefSample")]
pub struct RefSample {
    #[pyo3(get)]
    pos: Py<PyArray1<f64>>,
    #[pyo3(get)]
    vel: Py<PyArray1<f64>>,
    #[pyo3(get)]
    acc: Py<PyArray1<f64>>,
    #[pyo3(get)]
    nu_d: Py<PyArray1<f64>>,
}

#[pymethods]
impl RefSample {
    fn __repr__(&self, py: Python<'_>) -> String {
        let show = |a: &Py<PyArray1<f64>>| a.bind(py).repr().map(|r| r.to_string()).unwrap_or_default();
        format!(
            "RefSample(pos={}, vel={}, acc={}, nu_d={})",
            show(&self.pos),
            show(&self.vel),
            show(&self.acc),
            show(&self.nu_d)
        )
    }
}

impl RefSample {
    fn new(py: Python<'_>, r: &CoreRef) -> Self {
        let nu_d = rotation(r.pos[2]).transpose() * r.vel; // eq. (22)
        let a = |v: &Vector3<f64>| PyArray1::from_slice(py, v.as_slice()).unbind();
        RefSample {
            pos: a(&r.pos),
            vel: a(&r.vel),
            acc: a(&r.acc),
            nu_d: a(&nu_d),
        }
    }
}

/// The Python law behind [`StateFeedback`]; the first error it meets is kept in `error`.
struct PyLaw<'py> {
    f: Bound<'py, PyAny>,
    error: Rc<RefCell<Option<PyErr>>>,
    calls: u64,
}

impl PyLaw<'_> {
    fn fail(&self, t: f64, err: PyErr, message: &str) -> UsvError {
        self.error.borrow_mut().get_or_insert(err);
        UsvError::External {
            t,
            what: "controller".into(),
            message: message.into(),
        }
    }

    fn bad_output(&self, t: f64, step: u64, got: &str, reason: &str) -> UsvError {
        let py = self.f.py();
        let msg = format!("the controller returned {got} at t = {t} s (step {step}): {reason}");
        let err = py_error(
            py,
            "ControllerError",
            (msg.clone(), "controller".to_string(), t, reason.to_string()),
        );
        self.fail(t, err, &msg)
    }
}

impl StateFeedback for PyLaw<'_> {
    fn tau(
        &mut self,
        t: f64,
        eta: &Vector3<f64>,
        nu: &Vector3<f64>,
        reference: &CoreRef,
    ) -> usv_dyn::Result<Vector3<f64>> {
        let py = self.f.py();
        let step = self.calls;
        self.calls += 1;
        if self.error.borrow().is_some() {
            return Err(UsvError::External {
                t,
                what: "controller".into(),
                message: "reset() failed".into(),
            });
        }
        if step.is_multiple_of(SIGNAL_CHECK_EVERY) {
            if let Err(e) = py.check_signals() {
                return Err(self.fail(t, e, "interrupted"));
            }
        }
        let eta_a = PyArray1::from_slice(py, eta.as_slice());
        let nu_a = PyArray1::from_slice(py, nu.as_slice());
        let rf = Bound::new(py, RefSample::new(py, reference)).map_err(|e| self.fail(t, e, "internal"))?;
        let out = match self.f.call1((t, eta_a, nu_a, rf)) {
            Ok(out) => out,
            Err(e) => {
                // Attach the step time to the user's own exception (Python >= 3.11).
                let note = format!("raised by the controller at t = {t} s (step {step}) of usvdyn.simulate");
                let _ = e.value(py).call_method1("add_note", (note,));
                return Err(self.fail(t, e, "raised an exception"));
            }
        };
        let tau = match crate::plant::vec3_arg(&out, "tau") {
            Ok(v) => v,
            Err(_) => {
                let got = match out.getattr("shape") {
                    Ok(s) => format!("an array of shape {s}"),
                    Err(_) => short_repr(&out),
                };
                return Err(self.bad_output(t, step, &got, "expected 3 numbers (tau_x, tau_y, tau_n)"));
            }
        };
        if let Some(i) = tau.iter().position(|v| !v.is_finite()) {
            return Err(self.bad_output(
                t,
                step,
                &format!("tau[{i}] = {}", tau[i]),
                "every component must be finite",
            ));
        }
        Ok(tau)
    }

    fn reset(&mut self) {
        self.calls = 0;
        if let Ok(reset) = self.f.getattr("reset") {
            if reset.is_callable() {
                if let Err(e) = reset.call0() {
                    self.error.borrow_mut().get_or_insert(e);
                }
            }
        }
    }
}

/// Run a scenario under the Python law `controller` (its own controller section only lends
/// its bounds, monitored for events). Returns the same dict as `simulate`.
#[pyfunction]
#[pyo3(signature = (spec, controller, record = true))]
pub fn simulate_with<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    controller: Bound<'py, PyAny>,
    record: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let spec: ScenarioSpec = parse_spec(py, spec, "scenario")?;
    let error = Rc::new(RefCell::new(None));
    let law = PyLaw {
        f: controller,
        error: error.clone(),
        calls: 0,
    };
    let (b1, b2) = spec.monitor_bounds();
    let result = spec.run_with(Sampled::new(law).with_monitor_bounds(b1, b2), record, None);
    if let Some(e) = error.borrow_mut().take() {
        return Err(e);
    }
    match result {
        Ok(run) => run_to_dict(py, run),
        Err(e) => Err(usv_error_to_py(py, e)),
    }
}
