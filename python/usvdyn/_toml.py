"""A small TOML writer for scenario files (private): scalars and short arrays on one line,
tables and sub-tables in order, so a scenario file reads like its documentation."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        # JSON escapes are valid TOML basic-string escapes; TOML also forbids raw DEL (U+007F).
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(out: list[str], name: str, d: Mapping[str, Any]) -> None:
    scalars = {k: v for k, v in d.items() if not isinstance(v, Mapping) and v is not None}
    tables = {k: v for k, v in d.items() if isinstance(v, Mapping)}
    if name:
        out.append(f"\n[{name}]")
    for k, v in scalars.items():
        out.append(f"{k} = {_value(v)}")
    for k, v in tables.items():
        _table(out, f"{name}.{k}" if name else k, v)


def dumps(d: Mapping[str, Any]) -> str:
    out: list[str] = []
    _table(out, "", d)
    return "\n".join(out).lstrip("\n") + "\n"
