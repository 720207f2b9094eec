//! Many runs in parallel on a rayon thread pool. Results come back in input order and are
//! bit-identical whatever the thread count: each run is sequential and owns all its state.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{Result, UsvError};
use crate::sim::{Recording, DEFAULT_MAX_RECORD_BYTES};
use crate::spec::{ScenarioSpec, SpecRun};

/// Largest `threads` accepted by [`par_map`] and [`run_batch`]. No more threads than items are
/// started in any case (results do not depend on the thread count).
pub const MAX_THREADS: usize = 256;

/// Map `f` over `items` on `threads` worker threads (`0` = one per core), in input order.
/// `done` (if given) is incremented after each item, for progress reporting.
pub fn par_map<T, R, F>(items: &[T], threads: usize, done: Option<&AtomicUsize>, f: F) -> Result<Vec<R>>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
{
    check_threads(threads)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let wanted = if threads == 0 { cores } else { threads };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(wanted.min(items.len()).max(1))
        .build()
        .map_err(|e| UsvError::invalid("threads", threads, format!("cannot start thread pool: {e}")))?;
    Ok(pool.install(|| {
        items
            .par_iter()
            .map(|item| {
                let r = f(item);
                if let Some(d) = done {
                    d.fetch_add(1, Ordering::Relaxed);
                }
                r
            })
            .collect()
    }))
}

/// Largest total recording memory of one recorded batch (4 GiB); use `record = false` (metrics
/// only) beyond it.
pub const MAX_BATCH_RECORD_BYTES: u64 = 4 << 30;

/// Run every scenario; a failed run (bad input, constraint exit in strict mode, non-finite
/// state) is an `Err` in its slot and the others complete. After `cancel` is set, runs still
/// to start return [`UsvError::Cancelled`] and running ones stop within a few thousand steps.
pub fn run_batch(
    specs: &[ScenarioSpec],
    threads: usize,
    record: bool,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
) -> Result<Vec<Result<SpecRun>>> {
    check_batch(specs, threads, record)?;
    par_map(specs, threads, done, |spec| {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(UsvError::Cancelled { t: 0.0 });
        }
        spec.run(record, cancel)
    })
}

/// `threads` must not exceed [`MAX_THREADS`].
pub fn check_threads(threads: usize) -> Result<()> {
    if threads > MAX_THREADS {
        return Err(UsvError::invalid(
            "threads",
            threads,
            format!("must lie in [0, {MAX_THREADS}] (0 = one per core)"),
        ));
    }
    Ok(())
}

/// The limits of a batch, checked before any run starts (also by callers that send the runs
/// elsewhere, e.g. the Python executor path): the thread count, and with `record` each run's
/// recording memory ([`DEFAULT_MAX_RECORD_BYTES`]) and the batch's ([`MAX_BATCH_RECORD_BYTES`]).
pub fn check_batch(specs: &[ScenarioSpec], threads: usize, record: bool) -> Result<()> {
    check_threads(threads)?;
    if record {
        // Refuse before allocating anything if the recordings together would not fit.
        let mut total: u64 = 0;
        for (i, spec) in specs.iter().enumerate() {
            let Ok(n) = spec.config().samples() else { continue };
            let bytes = n.saturating_mul(Recording::bytes_per_sample(spec.controller_state_dim()));
            // The limit each run checks before it allocates, checked here before any run starts.
            if bytes > DEFAULT_MAX_RECORD_BYTES {
                return Err(UsvError::ResourceLimit {
                    what: format!(
                        "recording memory in bytes of scenarios[{i}] ({n} samples; raise record_every or shorten the run)"
                    ),
                    needed: bytes,
                    limit: DEFAULT_MAX_RECORD_BYTES,
                });
            }
            total = total.saturating_add(bytes);
        }
        if total > MAX_BATCH_RECORD_BYTES {
            return Err(UsvError::ResourceLimit {
                what: format!(
                    "recording memory of the whole batch in bytes ({} runs; record metrics only or raise record_every)",
                    specs.len()
                ),
                needed: total,
                limit: MAX_BATCH_RECORD_BYTES,
            });
        }
    }
    Ok(())
}
