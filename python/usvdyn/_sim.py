"""Running scenarios: one (:func:`simulate`), many in parallel (:func:`simulate_many`), and
cartesian sweeps over named fields (:func:`sweep`)."""

from __future__ import annotations

import concurrent.futures
import itertools
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence, Set
from typing import Any, Literal

from . import _core
from ._fields import as_int, bad, is_bool, short
from .errors import UsvError
from .run import Run
from .scenario import Scenario

__all__ = ["Lanes", "RunFailure", "cpu_paths", "run_chunk", "simulate", "simulate_many", "sweep"]


def cpu_paths() -> list[str]:
    """The SIMD lane paths of :func:`simulate_many` this CPU can run, narrowest first:
    ``"baseline"`` (the x86-64 baseline: no lanes, each run alone), then ``"avx2"`` (4 lanes) and
    ``"avx512"`` (8)."""
    return list(_core.cpu_paths())


Progress = Callable[[int, int], None]
#: A user-supplied control law: ``tau = f(t, eta, nu, ref)`` (``ref``: :class:`usvdyn.RefSample`).
Controller = Callable[[float, Any, Any, Any], Any]


def simulate(scenario: Scenario, controller: Controller | None = None) -> Run:
    """Run one scenario in the Rust core with the GIL released; Ctrl-C stops it
    (``KeyboardInterrupt``). Raises :class:`~usvdyn.ConstraintViolation` on a strict-mode barrier
    exit and :class:`~usvdyn.NonFiniteError` if the state stops being finite.

    ``controller``: your own law in place of the scenario's, a callable
    ``f(t, eta, nu, ref) -> tau`` (or an object with ``__call__`` and an optional ``reset()``,
    called before the run). It is evaluated at the start of each step and its ``tau`` held over
    the step (a digital controller with sample time ``dt``), then saturated by ``tau_max``.
    ``eta``, ``nu`` are the measured state ``(3,)``; ``ref`` has ``pos``, ``vel``, ``acc``
    (``x_d, x_d', x_d''``) and ``nu_d = J(psi_d)^T x_d'``. The result is the same :class:`Run`:
    ``z1 = eta - x_d`` and, as the law has no virtual control, ``z2 = nu - nu_d`` (``alpha`` is
    recorded as ``nu_d``); events use the bounds ``b1``, ``b2`` of the scenario's controller
    section. The run holds the GIL (it calls Python every step). An exception raised by the law
    propagates with the step time in its notes; a returned value that is not 3 finite numbers
    raises :class:`~usvdyn.ControllerError` naming the step time.
    """
    if not isinstance(scenario, Scenario):
        raise bad("scenario", scenario, "must be a usvdyn.Scenario")
    t0 = time.perf_counter()
    if controller is None:
        raw = _core.simulate(scenario._to_core(), True)
    else:
        if not callable(controller):
            raise bad("controller", controller, "must be callable as controller(t, eta, nu, ref) -> tau")
        raw = _core.simulate_with(scenario._to_core(), controller, True)
    run = Run(scenario, raw, time.perf_counter() - t0)
    if controller is not None:
        run.user_controller = str(getattr(controller, "__qualname__", type(controller).__qualname__))
    return run


class RunFailure:
    """A batch slot whose run failed; ``error`` is the exception :func:`simulate` would raise."""

    def __init__(self, scenario: Scenario, error: UsvError) -> None:
        self.scenario = scenario
        self.error = error

    def __repr__(self) -> str:
        return f"RunFailure({self.scenario.name!r}, {self.error!r})"


class _Bar:
    """A tqdm progress bar on stderr, driven by ``progress(done, total)`` callbacks."""

    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        class _Quiet(tqdm):  # type: ignore[misc]
            monitor_interval = 0  # no monitor thread: nothing is left running after a Ctrl-C

        self.bar = _Quiet(total=total, unit="run", desc="usvdyn", file=sys.stderr, leave=True)

    def __call__(self, done: int, total: int) -> None:
        self.bar.update(done - self.bar.n)
        if done >= total:
            self.bar.close()

    def close(self) -> None:
        self.bar.close()


Lanes = Literal["auto", "off", "baseline", "avx2", "avx512"]
_LANES = ("auto", "off", "baseline", "avx2", "avx512")


def run_chunk(specs: list[dict[str, Any]], record: bool, lanes: Lanes = "auto") -> list[Any]:
    """Run a chunk of core scenario dicts in this process (one thread): the task that
    :func:`simulate_many` sends to an executor. Returns raw results or exception instances."""
    return list(_core.simulate_many(specs, 1, record, None, lanes))


def _progress_callback(progress: bool | Progress | None, total: int) -> Progress | None:
    if progress is None:
        return _Bar(total) if (sys.stderr.isatty() and total >= 50) else None
    if is_bool(progress):
        return _Bar(total) if progress else None
    if callable(progress):
        return progress
    raise bad("progress", progress, "must be None, a bool or a callable(done, total)")


def _run_on_executor(
    executor: concurrent.futures.Executor,
    specs: list[dict[str, Any]],
    record: bool,
    chunk_size: int | None,
    callback: Progress | None,
    lanes: Lanes = "auto",
) -> list[Any]:
    n = len(specs)
    size = chunk_size if chunk_size is not None else max(1, min(64, n // 16 or 1))
    chunks = [(i, specs[i : i + size]) for i in range(0, n, size)]
    futures: dict[concurrent.futures.Future[Any], tuple[int, int]] = {}
    results: list[Any] = [None] * n
    done = 0
    try:
        for start, chunk in chunks:
            fut = executor.submit(run_chunk, chunk, record, lanes)
            if not isinstance(fut, concurrent.futures.Future):
                raise bad("executor", executor, f"its submit() returned {short(fut)}, not a concurrent.futures.Future")
            futures[fut] = (start, len(chunk))
        for fut in concurrent.futures.as_completed(futures):
            start, count = futures[fut]
            part = fut.result()
            if not isinstance(part, list) or len(part) != count:
                raise bad(
                    "executor",
                    executor,
                    f"a task returned {short(part)} instead of the list of {count} results run_chunk returns",
                )
            results[start : start + count] = part
            done += count
            if callback is not None:
                callback(done, n)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    return results


def simulate_many(
    scenarios: Iterable[Scenario],
    threads: int | None = None,
    record: Literal["full", "metrics"] = "full",
    progress: bool | Progress | None = None,
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int | None = None,
    lanes: Lanes = "auto",
) -> list[Run | RunFailure]:
    """Run many scenarios on Rust threads (rayon) with the GIL released.

    Results come back in input order and are bit-identical whatever ``threads`` is (``None`` = one
    per core). ``record="metrics"`` keeps only metrics and events (arrays are empty), so very
    large sweeps need little memory. A run that fails (strict-mode barrier exit, non-finite state)
    becomes a :class:`RunFailure` in its slot and the others complete. ``progress``: ``None`` = a
    bar on stderr when it is a terminal and the batch is long, ``False`` = none, ``True`` = always,
    or a callable ``progress(done, total)``. Ctrl-C stops the batch (``KeyboardInterrupt``).

    ``executor``: any :class:`concurrent.futures.Executor` (a process pool, or a Dask
    ``distributed.Client(...).get_executor()``): the scenarios are sent to it in chunks of
    ``chunk_size`` (default: about 16 chunks, at most 64 scenarios each), each chunk runs on one
    thread of a worker, and the results are merged in input order; they are identical to the
    in-process run. ``threads`` is ignored then.

    ``lanes``: BLF/QLF scenarios with a time-only reference, no ocean current and the law
    evaluated at every stage with the implicit nominal solve are integrated several at a time,
    one per SIMD lane (``"auto"``: as wide as the runs fill, up to 8 lanes with AVX-512, 4 with
    AVX2, and a lone run or any run on a CPU without AVX2 alone; ``"avx2"``, ``"avx512"``: that
    path, or the widest available; ``"baseline"`` (no lane kernel) and ``"off"``: each run alone). Every choice gives the same results bit for bit, on one
    machine; only the speed differs. :func:`usvdyn.cpu_paths` lists what this CPU has.

    Limits, checked on both paths before any run starts or is sent: ``threads`` <= 256
    (``usvdyn._core.MAX_THREADS``; never more threads than scenarios are started), and with
    ``record="full"`` the recordings of the whole batch <= 4 GiB (:class:`~usvdyn.ResourceLimitError`).
    """
    if isinstance(scenarios, Scenario) or not isinstance(scenarios, Iterable):
        raise bad("scenarios", scenarios, "must be a list (or other iterable) of usvdyn.Scenario")
    items = list(scenarios)
    for i, s in enumerate(items):
        if not isinstance(s, Scenario):
            raise bad(f"scenarios[{i}]", s, "must be a usvdyn.Scenario")
    n_threads = 0 if threads is None else as_int("threads", threads, minimum=1, maximum=_core.MAX_THREADS)
    if record not in ("full", "metrics"):
        raise bad("record", record, "must be 'full' or 'metrics'")
    if chunk_size is not None:
        as_int("chunk_size", chunk_size, minimum=1)
    if not isinstance(lanes, str) or lanes not in _LANES:
        raise bad("lanes", lanes, "must be one of " + ", ".join(repr(v) for v in _LANES))
    if executor is not None and not isinstance(executor, concurrent.futures.Executor):
        raise bad("executor", executor, "must be a concurrent.futures.Executor (or None for in-process threads)")
    callback = _progress_callback(progress, len(items))
    specs = [s._to_core() for s in items]
    t0 = time.perf_counter()
    try:
        if executor is None:
            raw = _core.simulate_many(specs, n_threads, record == "full", callback, lanes)  # checks the limits first
        else:
            _core.check_batch(specs, n_threads, record == "full")
            raw = _run_on_executor(executor, specs, record == "full", chunk_size, callback, lanes)
    finally:
        if isinstance(callback, _Bar):
            callback.close()
    wall = time.perf_counter() - t0
    out: list[Run | RunFailure] = []
    for s, r in zip(items, raw, strict=True):
        if isinstance(r, BaseException):
            if not isinstance(r, UsvError):  # pragma: no cover - the core only returns UsvErrors
                raise r
            out.append(RunFailure(s, r))
        else:
            out.append(Run(s, r, wall / max(len(items), 1)))
    return out


def sweep(
    base: Scenario,
    grid: Mapping[str, Iterable[Any]] | Sequence[Mapping[str, Any]],
    threads: int | None = None,
    progress: bool | Progress | None = None,
    executor: concurrent.futures.Executor | None = None,
) -> list[dict[str, Any]]:
    """Run ``base`` with fields replaced by path: the cartesian product of ``grid`` (a mapping
    field path -> values), or an explicit list of parameter sets (a sequence of mappings
    ``{path: value}``, one run each).

    Returns a list of records (plain dicts, one per run, in product or list order): the varied values
    under their paths, then ``ok`` (bool), ``error`` (message or ``None``), the metrics
    (``max_abs_z1``, ``rms_z1_second_half``, ..., as 3-tuples), ``violated`` (signals that
    left their bound) and ``kappa_hat_final``/``mu_hat_final``. :func:`usvdyn.to_frame` turns the
    list into one DataFrame with flat numeric columns. ``executor``: as in :func:`simulate_many`.
    """
    if not isinstance(base, Scenario):
        raise bad("base", base, "must be a usvdyn.Scenario")
    if isinstance(grid, Mapping):
        keys = list(grid)
        values: list[Sequence[Any]] = []
        for k in keys:
            v = grid[k]
            if not isinstance(k, str):
                raise bad("grid", k, "keys must be field paths (str) such as 'controller.k2[0]'")
            if isinstance(v, (str, bytes, Mapping, Set)) or not isinstance(v, Iterable):
                what = "an unordered set" if isinstance(v, Set) else f"a {type(v).__name__}"
                raise bad(
                    f"grid[{k!r}]", v, f"must be a list of values to sweep, not {what} (for one value use [value])"
                )
            values.append(list(v))
        sets = [dict(zip(keys, c, strict=True)) for c in itertools.product(*values)]
    elif isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        sets = []
        for i, g in enumerate(grid):
            if not isinstance(g, Mapping):
                raise bad(f"grid[{i}]", g, "must be a mapping of field paths to values")
            sets.append(dict(g))
    else:
        raise bad("grid", grid, "must be a mapping {path: values} or a list of mappings {path: value}")
    scenarios = [base.with_values(p) for p in sets]
    runs = simulate_many(scenarios, threads=threads, record="metrics", progress=progress, executor=executor)
    table: list[dict[str, Any]] = []
    for params, r in zip(sets, runs, strict=True):
        rec: dict[str, Any] = dict(params)
        if isinstance(r, RunFailure):
            rec.update(ok=False, error=str(r.error))
        else:
            m = r.metrics()
            rec.update(ok=True, error=None)
            rec.update({k: v for k, v in m.to_dict().items() if k != "violations"})
            rec["violated"] = [e.signal for e in m.violations]
        table.append(rec)
    return table
