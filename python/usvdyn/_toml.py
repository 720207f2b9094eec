"""Scenario files are written with tomli-w (private wrapper): tables in the order of the
scenario's sections, absent optional parts (``None``) left out."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import tomli_w


def _prune(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_prune(v) if isinstance(v, Mapping) else v) for k, v in d.items() if v is not None}


def dumps(d: Mapping[str, Any]) -> str:
    return tomli_w.dumps(_prune(d))
