//! Many runs in parallel on a rayon thread pool. Results come back in input order and are
//! bit-identical whatever the thread count: each run is sequential and owns all its state.
//! BLF/QLF runs with a time-only reference are integrated several at a time in SIMD lanes
//! ([`crate::sim::lanes`], [`LanePolicy`]), with bit for bit the results they have alone.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{Result, UsvError};
use crate::sim::lanes::{lane_compatible, run_lanes, LaneKey};
use crate::sim::{Recording, DEFAULT_MAX_RECORD_BYTES};
use crate::spec::{BlfSimulation, ScenarioSpec, SpecRun};
use crate::trig::CpuPath;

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
        // The lane kernel's frames are large in unoptimised builds.
        .stack_size(16 << 20)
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
/// Compatible runs go through the lane kernel ([`LanePolicy::Auto`]).
pub fn run_batch(
    specs: &[ScenarioSpec],
    threads: usize,
    record: bool,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
) -> Result<Vec<Result<SpecRun>>> {
    run_batch_with(specs, threads, record, cancel, done, LanePolicy::Auto)
}

/// Whether a batch integrates compatible runs (BLF/QLF law at every stage with the implicit
/// nominal solve, a time-only reference, no current: [`lane_compatible`]) in SIMD lanes. Every
/// choice gives the same bits; only the speed differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LanePolicy {
    /// Lanes as wide as the runs fill ([`auto_path`]): 8 with AVX-512, 4 with AVX2; a lone run,
    /// or any run on a CPU without AVX2, alone. Default.
    #[default]
    Auto,
    /// This path, or the widest this CPU has if it lacks it ([`CpuPath::Baseline`] has no lane
    /// kernel: its runs go one by one through the scalar driver, as with [`LanePolicy::Off`]).
    Path(CpuPath),
    /// Every run alone in [`crate::sim::Simulation::run`] (the scalar driver).
    Off,
}

/// Most runs one worker takes at a time (several lane groups' worth: threads stay balanced).
const CHUNK: usize = 64;

/// As [`run_batch`], with a [`LanePolicy`].
pub fn run_batch_with(
    specs: &[ScenarioSpec],
    threads: usize,
    record: bool,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
    lanes: LanePolicy,
) -> Result<Vec<Result<SpecRun>>> {
    check_batch(specs, threads, record)?;
    let path = match lanes {
        LanePolicy::Off => {
            return par_map(specs, threads, done, |spec| {
                if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    return Err(UsvError::Cancelled { t: 0.0 });
                }
                spec.run(record, cancel)
            });
        }
        LanePolicy::Auto => None,
        LanePolicy::Path(p) => Some(p),
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = if threads == 0 { cores } else { threads }.max(1);
    let chunk = specs.len().div_ceil(workers).clamp(1, CHUNK);
    let chunks: Vec<&[ScenarioSpec]> = specs.chunks(chunk).collect();
    let out = par_map(&chunks, threads, None, |c| run_chunk(c, record, path, cancel, done))?;
    Ok(out.into_iter().flatten().collect())
}

/// The path [`LanePolicy::Auto`] takes for `k` compatible runs on a CPU whose widest path is
/// `best`; `None`: run them one at a time. A lane group costs about the same per step whether
/// its lanes are all busy or not (idle lanes shadow a busy one), so the width follows the number
/// of runs. Measured on the paper run (BENCHMARKS.md): one run alone ~310 ns per step, a 4-lane
/// AVX2 step ~570 ns, an 8-lane AVX-512 step ~880 ns. Hence: one run alone, two to four in 4
/// lanes, more in the widest; without AVX2 (the baseline path has no lane kernel) one at a time.
pub fn auto_path(k: usize, best: CpuPath) -> Option<CpuPath> {
    match (k, best) {
        (0 | 1, _) | (_, CpuPath::Baseline) => None,
        (2..=4, _) => Some(CpuPath::Avx2),
        (_, p) => Some(p),
    }
}

/// One worker's share: compatible runs in lane groups (one per structure), the others alone.
fn run_chunk(
    specs: &[ScenarioSpec],
    record: bool,
    path: Option<CpuPath>,
    cancel: Option<&AtomicBool>,
    done: Option<&AtomicUsize>,
) -> Vec<Result<SpecRun>> {
    let mut results: Vec<Option<Result<SpecRun>>> = (0..specs.len()).map(|_| None).collect();
    let mut groups: Vec<(LaneKey, Vec<usize>, Vec<BlfSimulation>)> = Vec::new();
    let count = || {
        if let Some(d) = done {
            d.fetch_add(1, Ordering::Relaxed);
        }
    };
    for (i, spec) in specs.iter().enumerate() {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            results[i] = Some(Err(UsvError::Cancelled { t: 0.0 }));
            count();
            continue;
        }
        match spec.blf_simulation() {
            Err(e) => {
                results[i] = Some(Err(e));
                count();
            }
            Ok(Some(sim)) if lane_compatible(&sim).is_some() => {
                let key = lane_compatible(&sim).expect("checked");
                match groups.iter_mut().find(|g| g.0 == key) {
                    Some(g) => {
                        g.1.push(i);
                        g.2.push(sim);
                    }
                    None => groups.push((key, vec![i], vec![sim])),
                }
            }
            Ok(_) => {
                results[i] = Some(spec.run(record, cancel));
                count();
            }
        }
    }
    for (_, ids, sims) in groups {
        let chosen = match path {
            Some(p) => Some(p),
            None => auto_path(sims.len(), CpuPath::detect()),
        };
        let Some(chosen) = chosen else {
            // Narrower than a lane group pays for: each alone (the same bits).
            for i in ids {
                results[i] = Some(specs[i].run(record, cancel));
                count();
            }
            continue;
        };
        let rec = vec![record; sims.len()];
        for (i, r) in ids.into_iter().zip(run_lanes(sims, &rec, Some(chosen), cancel, done)) {
            results[i] = Some(r.map(|(rec, o)| SpecRun::of_blf(rec, o)));
        }
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or(Err(UsvError::Cancelled { t: 0.0 })))
        .collect()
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
