"""Batch and sweep results as one table (a ``pandas.DataFrame``, optional extra ``[pandas]``).

One row per run; the swept parameters (or any ``params`` you pass) are columns under their field
paths (``controller.k2[0]``), the metrics are flat numeric columns (``max_abs_z1_0``,
``time_outside_z1_2``, ...; see :meth:`usvdyn.Run.flat_metrics`), plus ``name``, ``ok`` and
``error`` (the message of a failed run, whose metric columns are NaN).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from ._fields import bad
from ._sim import RunFailure
from .run import Metrics, Run, _optional, column_of

__all__ = ["to_frame", "to_records"]

_METRICS = {f for f in Metrics.__dataclass_fields__ if f != "violations"}
_SIGNALS = tuple(f"z{k}[{i}]" for k in (1, 2) for i in range(3))


def _flat_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """A list of numbers under a path becomes one column per component: ``controller.k2[0]``..."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        if isinstance(v, (list, tuple)) and v and all(isinstance(x, numbers.Real) for x in v):
            for i, x in enumerate(v):
                out[f"{k}[{i}]"] = x
        else:
            out[k] = v
    return out


def _from_sweep_record(rec: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    params = {k: v for k, v in rec.items() if k not in _METRICS and k not in ("ok", "error", "violated")}
    row.update(_flat_params(params))
    row["ok"] = rec["ok"]
    row["error"] = rec["error"]
    for k in _METRICS:
        v = rec.get(k)
        if isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                row[f"{k}_{i}"] = x
        elif v is not None:
            row[k] = v
    if rec["ok"]:
        for s in _SIGNALS:
            row[f"left_{column_of(s)}"] = s in rec["violated"]
    return row


def to_records(
    results: Sequence[Run | RunFailure | Mapping[str, Any]], params: Sequence[Mapping[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """The rows of :func:`to_frame` as plain dicts (no pandas needed)."""
    if params is not None and len(params) != len(results):
        raise bad("params", f"<{len(params)} items>", f"must have one mapping per result ({len(results)})")
    rows: list[dict[str, Any]] = []
    for i, r in enumerate(results):
        row: dict[str, Any] = _flat_params(params[i]) if params is not None else {}
        if isinstance(r, Run):
            row.update(name=r.scenario.name, ok=True, error=None)
            row.update(r.flat_metrics())
        elif isinstance(r, RunFailure):
            row.update(name=r.scenario.name, ok=False, error=str(r.error))
        elif isinstance(r, Mapping) and "ok" in r:
            row.update(_from_sweep_record(r))
        else:
            raise bad(f"results[{i}]", r, "must be a Run, a RunFailure or a record of usvdyn.sweep")
        rows.append(row)
    return rows


def to_frame(
    results: Sequence[Run | RunFailure | Mapping[str, Any]], params: Sequence[Mapping[str, Any]] | None = None
) -> Any:
    """One ``pandas.DataFrame`` for the results of :func:`usvdyn.simulate_many` (``Run`` and
    ``RunFailure`` items) or the records of :func:`usvdyn.sweep`; ``params`` (one mapping per
    result) adds columns, e.g. the seeds of a Monte Carlo batch. Needs pandas
    (``pip install "usv-dyn[pandas]"``)."""
    pd = _optional("pandas", "usvdyn.to_frame", "pandas")
    return pd.DataFrame(to_records(results, params))
