//! The extension module `usvdyn._core`: only the module table. The bindings live in the
//! `usv-python` library so they compile while the core is still in code generation (a `cdylib`
//! waits for all of its dependencies; a library starts on their metadata).

use pyo3::prelude::*;

#[pymodule]
mod _core {
    #[pymodule_export]
    use usv_python::{
        _bench_rust_batch, _panic_for_test, actuator_preset, allocate, check_batch, cpu_paths, dissipativity,
        paper_spec, simulate, simulate_many, validate, vessel_preset,
    };

    #[pymodule_export]
    use usv_python::feedback::{simulate_with, RefSample};
    #[pymodule_export]
    use usv_python::gradient::{plant_sensitivity_run, sensitivity_run};
    #[pymodule_export]
    use usv_python::model::{vessel_matrices, vessel_rates};
    #[pymodule_export]
    use usv_python::plant::{Plant, PlantBatch};
    #[pymodule_export]
    use usv_python::reference::Reference;
    #[pymodule_export]
    use usv_python::task::{task_reward, TaskBatch};

    #[pymodule_export]
    const VERSION: &str = env!("CARGO_PKG_VERSION");

    /// Largest `threads` of a batch.
    #[pymodule_export]
    const MAX_THREADS: usize = usv_dyn::batch::MAX_THREADS;

    /// Largest total recording memory of a recorded batch (bytes).
    #[pymodule_export]
    const MAX_BATCH_RECORD_BYTES: u64 = usv_dyn::batch::MAX_BATCH_RECORD_BYTES;

    /// Most waypoints of a waypoint reference.
    #[pymodule_export]
    const MAX_WAYPOINTS: usize = usv_dyn::guidance::path::MAX_WAYPOINTS;
}
