//! Many runs in parallel on a rayon thread pool. Results come back in input order and are
//! bit-identical whatever the thread count: each run is sequential and owns all its state.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{Result, UsvError};
use crate::sim::Recording;
use crate::spec::{ScenarioSpec, SpecRun};

/// Map `f` over `items` on `threads` worker threads (`0` = one per core), in input order.
/// `done` (if given) is incremented after each item, for progress reporting.
pub fn par_map<T, R, F>(items: &[T], threads: usize, done: Option<&AtomicUsize>, f: F) -> Result<Vec<R>>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> R + Sync,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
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
    if record {
        // Refuse before allocating anything if the recordings together would not fit.
        let mut total: u64 = 0;
        for spec in specs {
            if let Ok(n) = spec.config().samples() {
                total = total.saturating_add(n.saturating_mul(Recording::bytes_per_sample(3)));
            }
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
    par_map(specs, threads, done, |spec| {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Err(UsvError::Cancelled { t: 0.0 });
        }
        spec.run(record, cancel)
    })
}
