//! PyO3 bindings: the classes and functions of the private module `usvdyn._core` (its module
//! table is the `usv-py` crate). Each function converts its input (a scenario as a plain dict, see
//! `usvdyn.Scenario`), calls one core function with the GIL released, and converts back. Errors
//! become the exceptions of `usvdyn.errors`.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use usv_dyn::sim::ConstraintEvent;
use usv_dyn::spec::{ScenarioSpec, SpecRun};
use usv_dyn::vessel::VesselParams;
use usv_dyn::UsvError;

pub mod feedback;
pub mod gradient;
pub mod model;
pub mod plant;
pub mod plant_member;
pub mod reference;
pub mod task;

/// How often the waiting thread checks for Ctrl-C (and reports progress).
const POLL: Duration = Duration::from_millis(50);

/// Build an instance of a `usvdyn.errors` exception class.
pub(crate) fn py_error<'py, A: pyo3::call::PyCallArgs<'py>>(py: Python<'py>, class: &str, args: A) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let module = py.import("usvdyn.errors")?;
        let instance = module.getattr(class)?.call1(args)?;
        Ok(PyErr::from_value(instance))
    })();
    made.unwrap_or_else(|e| e)
}

pub(crate) fn usv_error_to_py(py: Python<'_>, e: UsvError) -> PyErr {
    let msg = e.to_string();
    match e {
        UsvError::InvalidParameter { name, value, reason } => {
            py_error(py, "InvalidParameterError", (msg, name, value, reason))
        }
        UsvError::ConstraintViolated {
            t,
            signal,
            value,
            bound,
        } => py_error(py, "ConstraintViolation", (msg, signal.to_string(), t, value, bound)),
        UsvError::NonFinite { t, what } => py_error(py, "NonFiniteError", (msg, what, t)),
        UsvError::Singular { t, what, .. } => py_error(py, "SingularError", (msg, what.to_string(), t)),
        UsvError::ResourceLimit { what, needed, limit } => {
            py_error(py, "ResourceLimitError", (msg, what, needed, limit))
        }
        UsvError::External { t, what, message } => py_error(py, "ControllerError", (msg, what, t, message)),
        UsvError::Cancelled { .. } => PyKeyboardInterrupt::new_err("simulation cancelled"),
    }
}

pub(crate) fn parse_spec(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<ScenarioSpec> {
    pythonize::depythonize::<ScenarioSpec>(obj).map_err(|e| {
        py_error(
            py,
            "InvalidParameterError",
            (
                format!("invalid {what}: {e}"),
                what.to_string(),
                "".to_string(),
                e.to_string(),
            ),
        )
    })
}

/// Run `work` on a worker thread with the GIL released; meanwhile poll for Ctrl-C and call
/// `tick` (progress) about every 50 ms. A pending signal, or an error raised by `tick` (a
/// KeyboardInterrupt is often delivered inside a Python callback), sets the cancel flag; the
/// worker then stops within a few thousand steps and the error is raised.
fn run_interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
    mut tick: impl FnMut(Python<'_>) -> PyResult<()> + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let mut interrupt: Option<PyErr> = None;
    let joined = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<()>();
            let cancel_ref = &cancel;
            let handle = s.spawn(move || {
                let out = work(cancel_ref);
                let _ = tx.send(());
                out
            });
            loop {
                match rx.recv_timeout(POLL) {
                    Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => break,
                    Err(mpsc::RecvTimeoutError::Timeout) => Python::attach(|py| {
                        if interrupt.is_none() {
                            let polled = py.check_signals().and_then(|()| tick(py));
                            if let Err(e) = polled {
                                interrupt = Some(e);
                                cancel.store(true, Ordering::Relaxed);
                            }
                        }
                    }),
                }
            }
            handle.join()
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    tick(py)?;
    match joined {
        Ok(v) => Ok(v),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(py_error(
                py,
                "InternalError",
                (format!(
                    "internal error in the simulation engine (please report): {what}"
                ),),
            ))
        }
    }
}

fn vec3(py: Python<'_>, v: &[f64]) -> PyResult<Py<PyAny>> {
    Ok(PyList::new(py, v.iter().copied())?.into_any().unbind())
}

fn event_dict<'py>(py: Python<'py>, e: &ConstraintEvent) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("signal", e.signal.to_string())?;
    d.set_item("bound", e.bound)?;
    d.set_item("first_t", e.first_t)?;
    d.set_item("last_t", e.last_t)?;
    d.set_item("time_outside", e.time_outside)?;
    d.set_item("time_guarded", e.time_guarded)?;
    d.set_item("max_abs", e.max_abs)?;
    Ok(d)
}

fn rows(py: Python<'_>, v: Vec<f64>, width: usize) -> PyResult<Py<PyAny>> {
    let n = v.len().checked_div(width).unwrap_or(0);
    let a = Array2::from_shape_vec((n, width), v)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("recording shape: {e}")))?;
    Ok(a.into_pyarray(py).into_any().unbind())
}

pub(crate) fn run_to_dict<'py>(py: Python<'py>, run: SpecRun) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_end", run.t_end)?;
    d.set_item("steps", run.steps)?;
    let m = &run.metrics;
    let metrics = PyDict::new(py);
    metrics.set_item("max_abs_z1", vec3(py, m.max_abs_z1.as_slice())?)?;
    metrics.set_item("max_abs_z2", vec3(py, m.max_abs_z2.as_slice())?)?;
    metrics.set_item("rms_z1_second_half", vec3(py, m.rms_z1_second_half.as_slice())?)?;
    metrics.set_item("rms_z2_second_half", vec3(py, m.rms_z2_second_half.as_slice())?)?;
    metrics.set_item("saturation_fraction", vec3(py, m.saturation_fraction.as_slice())?)?;
    metrics.set_item("thrust_integral", m.thrust_integral)?;
    metrics.set_item("max_abs_tau_sat", vec3(py, m.max_abs_tau_sat.as_slice())?)?;
    if let Some(p) = &m.cross_track {
        metrics.set_item("rms_cross_track", p.rms_cross_track)?;
        metrics.set_item("max_abs_cross_track", p.max_abs_cross_track)?;
        metrics.set_item("rms_along_track", p.rms_along_track)?;
    }
    d.set_item("metrics", metrics)?;
    if let Some(w) = &run.waypoints {
        let wd = PyDict::new(py);
        wd.set_item("reached", vec3(py, &w.reached)?)?;
        wd.set_item("finished", w.finished)?;
        d.set_item("waypoints", wd)?;
    }
    let events = PyList::empty(py);
    if let Some(evs) = &run.events {
        for e in evs {
            events.append(event_dict(py, e)?)?;
        }
    }
    d.set_item("events", events)?;
    if let Some(r) = &run.mpc {
        let md = PyDict::new(py);
        md.set_item("samples", r.samples)?;
        md.set_item("qps", r.qps)?;
        md.set_item("iterations", r.iterations)?;
        md.set_item("almost_solved", r.almost_solved)?;
        md.set_item("failures", r.failures)?;
        md.set_item("first_failure", r.first_failure.as_ref().map(|e| (e.t, e.what.clone())))?;
        md.set_item("infeasible", r.infeasible)?;
        md.set_item(
            "first_infeasible",
            r.first_infeasible.as_ref().map(|e| (e.t, e.what.clone())),
        )?;
        md.set_item("max_slack", r.max_slack)?;
        md.set_item("max_slack_signal", r.max_slack_signal.map(|s| s.to_string()))?;
        md.set_item("terminal_fallbacks", r.terminal_fallbacks)?;
        md.set_item(
            "step_seconds",
            Array1::from_vec(r.step_seconds.clone()).into_pyarray(py),
        )?;
        md.set_item(
            "step_cpu_seconds",
            Array1::from_vec(r.step_cpu_seconds.clone()).into_pyarray(py),
        )?;
        d.set_item("mpc", md)?;
    }
    d.set_item("final_eta", vec3(py, run.final_eta.as_slice())?)?;
    d.set_item("final_nu", vec3(py, run.final_nu.as_slice())?)?;
    d.set_item("final_xc", vec3(py, &run.final_xc)?)?;
    if let Some(rec) = run.recording {
        let arrays = PyDict::new(py);
        let samples = rec.t.len();
        arrays.set_item("t", Array1::from_vec(rec.t).into_pyarray(py))?;
        arrays.set_item("eta", rows(py, rec.eta, 3)?)?;
        arrays.set_item("nu", rows(py, rec.nu, 3)?)?;
        arrays.set_item("eta_d", rows(py, rec.eta_d, 3)?)?;
        arrays.set_item("nu_d", rows(py, rec.nu_d, 3)?)?;
        arrays.set_item("z1", rows(py, rec.z1, 3)?)?;
        arrays.set_item("z2", rows(py, rec.z2, 3)?)?;
        arrays.set_item("alpha", rows(py, rec.alpha, 3)?)?;
        arrays.set_item("tau", rows(py, rec.tau, 3)?)?;
        arrays.set_item("tau_sat", rows(py, rec.tau_sat, 3)?)?;
        // (samples, dim): a law without state of its own (a user's) has dim 0.
        let xc = Array2::from_shape_vec((samples, rec.xc_dim), rec.xc)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("recording shape: {e}")))?;
        arrays.set_item("xc", xc.into_pyarray(py))?;
        if !rec.cross_track.is_empty() {
            arrays.set_item("cross_track", Array1::from_vec(rec.cross_track).into_pyarray(py))?;
            arrays.set_item("along_track", Array1::from_vec(rec.along_track).into_pyarray(py))?;
        }
        if !rec.actuator_labels.is_empty() {
            let width = rec.actuator_labels.len();
            arrays.set_item("actuators", rows(py, rec.actuators, width)?)?;
            d.set_item("actuator_labels", rec.actuator_labels)?;
        }
        d.set_item("arrays", arrays)?;
    }
    Ok(d)
}

/// Run one scenario (a dict in the shape of `usvdyn.Scenario._to_core()`).
#[pyfunction]
#[pyo3(signature = (spec, record = true))]
pub fn simulate<'py>(py: Python<'py>, spec: &Bound<'py, PyAny>, record: bool) -> PyResult<Bound<'py, PyDict>> {
    let spec = parse_spec(py, spec, "scenario")?;
    let result = run_interruptible(py, |cancel| spec.run(record, Some(cancel)), |_| Ok(()))?;
    match result {
        Ok(run) => run_to_dict(py, run),
        Err(e) => Err(usv_error_to_py(py, e)),
    }
}

/// Run many scenarios on `threads` Rust threads (0 = one per core). Returns a list, in input
/// order, of result dicts or exception instances (a failed run does not stop the others).
/// `progress(done, total)` is called from the calling thread about every 50 ms.
#[pyfunction]
#[pyo3(signature = (specs, threads = 0, record = true, progress = None, lanes = "auto"))]
pub fn simulate_many<'py>(
    py: Python<'py>,
    specs: &Bound<'py, PyList>,
    threads: usize,
    record: bool,
    progress: Option<Bound<'py, PyAny>>,
    lanes: &str,
) -> PyResult<Bound<'py, PyList>> {
    let policy = lane_policy(lanes)?;
    let mut parsed = Vec::with_capacity(specs.len());
    for (i, s) in specs.iter().enumerate() {
        parsed.push(parse_spec(py, &s, &format!("scenarios[{i}]"))?);
    }
    let total = parsed.len();
    let done = AtomicUsize::new(0);
    let progress = progress.map(|p| p.unbind());
    let results = run_interruptible(
        py,
        |cancel| usv_dyn::batch::run_batch_with(&parsed, threads, record, Some(cancel), Some(&done), policy),
        |py| match &progress {
            Some(cb) => cb.call1(py, (done.load(Ordering::Relaxed), total)).map(drop),
            None => Ok(()),
        },
    )?;
    let results = results.map_err(|e| usv_error_to_py(py, e))?;
    let out = PyList::empty(py);
    for r in results {
        match r {
            Ok(run) => out.append(run_to_dict(py, run)?)?,
            Err(UsvError::Cancelled { .. }) => return Err(PyKeyboardInterrupt::new_err("batch cancelled")),
            Err(e) => out.append(usv_error_to_py(py, e).into_value(py))?,
        }
    }
    Ok(out)
}

/// The lane policy named `lanes` ("auto", "off", "baseline", "avx2", "avx512").
fn lane_policy(lanes: &str) -> PyResult<usv_dyn::batch::LanePolicy> {
    use usv_dyn::batch::LanePolicy;
    use usv_dyn::trig::CpuPath;
    Ok(match lanes {
        "auto" => LanePolicy::Auto,
        "off" => LanePolicy::Off,
        "baseline" => LanePolicy::Path(CpuPath::Baseline),
        "avx2" => LanePolicy::Path(CpuPath::Avx2),
        "avx512" => LanePolicy::Path(CpuPath::Avx512),
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "lanes: {other:?} is not one of 'auto', 'off', 'baseline', 'avx2', 'avx512'"
            )))
        }
    })
}

/// The lane paths this CPU can run, narrowest first ("baseline", then "avx2", "avx512").
#[pyfunction]
pub fn cpu_paths() -> Vec<&'static str> {
    usv_dyn::trig::CpuPath::available()
        .into_iter()
        .map(|p| match p {
            usv_dyn::trig::CpuPath::Baseline => "baseline",
            usv_dyn::trig::CpuPath::Avx2 => "avx2",
            usv_dyn::trig::CpuPath::Avx512 => "avx512",
        })
        .collect()
}

/// The limits of a batch (thread count, total recording memory), checked before any run is
/// sent anywhere: `simulate_many` calls it on the executor path too.
#[pyfunction]
#[pyo3(signature = (specs, threads = 0, record = true))]
pub fn check_batch(py: Python<'_>, specs: &Bound<'_, PyList>, threads: usize, record: bool) -> PyResult<()> {
    let mut parsed = Vec::with_capacity(specs.len());
    for (i, s) in specs.iter().enumerate() {
        parsed.push(parse_spec(py, &s, &format!("scenarios[{i}]"))?);
    }
    usv_dyn::batch::check_batch(&parsed, threads, record).map_err(|e| usv_error_to_py(py, e))
}

/// Validate a scenario without running it (raises the same errors `simulate` would).
#[pyfunction]
pub fn validate(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<()> {
    let spec = parse_spec(py, spec, "scenario")?;
    spec.validate().map_err(|e| usv_error_to_py(py, e))
}

/// The hydrodynamic coefficients of a preset vessel: `"paper"` or `"skjetne2004"`.
#[pyfunction]
pub fn vessel_preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let p = match name {
        "paper" => VesselParams::cybership2_paper(),
        "skjetne2004" => VesselParams::cybership2_skjetne2004(),
        other => {
            return Err(py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid parameter `vessel.preset` = {other}: must be \"paper\" or \"skjetne2004\""),
                    "vessel.preset".to_string(),
                    other.to_string(),
                    "must be \"paper\" or \"skjetne2004\"".to_string(),
                ),
            ))
        }
    };
    pythonize::pythonize(py, &p).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// The devices of an actuator preset (`"cs2"`, `"cs2_no_bow_thruster"`) as the `propellers`,
/// `rudders` and `tunnels` tables of a custom `[actuators]` section.
#[pyfunction]
pub fn actuator_preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let set = match name {
        "cs2" => usv_dyn::actuator::Actuators::cybership2(),
        "cs2_no_bow_thruster" => usv_dyn::actuator::Actuators::cybership2_no_bow_thruster(),
        other => {
            let reason = "must be \"cs2\" or \"cs2_no_bow_thruster\"".to_string();
            return Err(py_error(
                py,
                "InvalidParameterError",
                (
                    format!("invalid parameter `actuators.preset` = {other}: {reason}"),
                    "actuators.preset".to_string(),
                    other.to_string(),
                    reason,
                ),
            ));
        }
    };
    pythonize::pythonize(py, &set).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// One allocation by an `[actuators]` section (the dict of `Actuators._to_core()`): `tau_c` at
/// velocity `nu` from the previous commands `previous` over a control period `period`. Returns
/// the commands, the virtual forces `f`, the attained `tau`, the saturation flags and the linear
/// model of the kept pass (`b` (3, m), `offset` (3), `lo`, `hi`).
#[pyfunction]
pub fn allocate<'py>(
    py: Python<'py>,
    actuators: &Bound<'py, PyAny>,
    tau_c: [f64; 3],
    nu: [f64; 3],
    previous: Vec<f64>,
    period: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use usv_dyn::actuator::{ActuatorSet, ActuatorVector};
    let spec = pythonize::depythonize::<usv_dyn::spec::ActuatorsSpec>(actuators).map_err(|e| {
        let msg = format!("invalid actuators: {e}");
        py_error(
            py,
            "InvalidParameterError",
            (msg, "actuators".to_string(), String::new(), e.to_string()),
        )
    })?;
    let driven = spec.build().map_err(|e| usv_error_to_py(py, e))?;
    let n = driven.set.len();
    if previous.len() != n {
        let reason = format!("needs one command per device ({n})");
        let msg = format!("invalid parameter `previous` = {} values: {reason}", previous.len());
        return Err(py_error(
            py,
            "InvalidParameterError",
            (msg, "previous".to_string(), previous.len().to_string(), reason),
        ));
    }
    if !(period.is_finite() && period > 0.0) || previous.iter().chain(&tau_c).chain(&nu).any(|v| !v.is_finite()) {
        let reason = "tau_c, nu, previous and period must be finite (period > 0)".to_string();
        return Err(py_error(
            py,
            "InvalidParameterError",
            (reason.clone(), "tau_c".to_string(), String::new(), reason),
        ));
    }
    let mut c_prev = ActuatorVector::zeros();
    c_prev.as_mut_slice()[..n].copy_from_slice(&previous);
    let (tau_c, nu) = (nalgebra::Vector3::from(tau_c), nalgebra::Vector3::from(nu));
    let a = driven
        .allocator
        .allocate(&driven.set, &tau_c, &nu, &c_prev, period, None);
    let m = a.model;
    let d = PyDict::new(py);
    d.set_item("commands", a.commands.as_slice()[..n].to_vec())?;
    d.set_item("f", a.f.as_slice()[..n].to_vec())?;
    d.set_item("tau", a.tau.as_slice().to_vec())?;
    d.set_item("saturated", a.saturated[..n].to_vec())?;
    let b: Vec<Vec<f64>> = (0..3).map(|k| (0..n).map(|i| m.b[(k, i)]).collect()).collect();
    d.set_item("b", b)?;
    d.set_item("offset", m.offset.as_slice().to_vec())?;
    d.set_item("lo", m.lo.as_slice()[..n].to_vec())?;
    d.set_item("hi", m.hi.as_slice()[..n].to_vec())?;
    d.set_item("labels", driven.set.labels())?;
    Ok(d)
}

/// The vessel coefficients of a Python mapping (`Vessel.to_dict()`), not yet validated.
fn vessel_params_of(py: Python<'_>, params: &Bound<'_, PyAny>) -> PyResult<VesselParams> {
    pythonize::depythonize(params).map_err(|e| {
        py_error(
            py,
            "InvalidParameterError",
            (
                format!("invalid vessel: {e}"),
                "vessel".to_string(),
                "".to_string(),
                e.to_string(),
            ),
        )
    })
}

/// `VesselParams::dissipativity` on a box of velocities (a grid check).
#[pyfunction]
pub fn dissipativity<'py>(
    py: Python<'py>,
    params: &Bound<'py, PyAny>,
    half_width: [f64; 3],
    n: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = vessel_params_of(py, params)?;
    p.validate("vessel.").map_err(|e| usv_error_to_py(py, e))?;
    let r = p
        .dissipativity(&half_width.into(), n)
        .map_err(|e| usv_error_to_py(py, e))?;
    let d = PyDict::new(py);
    d.set_item("min_ratio", r.min_ratio)?;
    d.set_item("argmin", vec3(py, r.argmin.as_slice())?)?;
    d.set_item("min_diag", vec3(py, &r.min_diag)?)?;
    Ok(d)
}

/// The paper scenario as the core defines it (used by tests to check the Python side agrees).
#[pyfunction]
pub fn paper_spec(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    pythonize::pythonize(py, &ScenarioSpec::paper())
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

/// Benchmark helper: time `usv_dyn::batch::run_batch` on `n` copies of one scenario in pure Rust
/// (metrics only), returning the wall time in seconds. Lets `benchmarks/batch.py` compare the
/// Python batch call with the Rust one side by side in one process.
#[pyfunction]
pub fn _bench_rust_batch(py: Python<'_>, spec: &Bound<'_, PyAny>, n: usize, threads: usize) -> PyResult<f64> {
    let spec = parse_spec(py, spec, "scenario")?;
    let specs = vec![spec; n];
    let out = py.detach(|| {
        let t0 = std::time::Instant::now();
        let r = usv_dyn::batch::run_batch(&specs, threads, false, None, None);
        (t0.elapsed().as_secs_f64(), r)
    });
    match out.1 {
        Ok(runs) => match runs.into_iter().find_map(|r| r.err()) {
            None => Ok(out.0),
            Some(e) => Err(usv_error_to_py(py, e)),
        },
        Err(e) => Err(usv_error_to_py(py, e)),
    }
}

/// Raise a Rust panic inside the worker thread (tests that panics surface as exceptions).
#[pyfunction]
pub fn _panic_for_test(py: Python<'_>) -> PyResult<()> {
    run_interruptible(py, |_| -> () { panic!("deliberate test panic") }, |_| Ok(()))
}
