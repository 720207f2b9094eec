"""Field coercion and validation shared by every scenario section (private).

Each section is a frozen dataclass whose fields carry a ``kind`` in their metadata; the base class
normalises values on construction (lists to tuples of floats, ints to floats), checks types, lengths
and finiteness, and raises :class:`~usvdyn.errors.InvalidParameterError` naming the full path.
Value ranges (positivity, barrier set, ...) are checked by the Rust core, which names fields the same
way.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
import reprlib
from collections.abc import Iterable, Mapping, Sequence, Set
from typing import Any, ClassVar, TypeVar

import numpy as np
import numpy.typing as npt

from .errors import InvalidParameterError, ScenarioFileError

T = TypeVar("T", bound="Section")

#: Longest representation of a value shown in a message (longer ones are cut with ``...``).
MAX_REPR = 80

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxstring = MAX_REPR
_repr.maxother = MAX_REPR
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6


def short(value: object) -> str:
    """A bounded repr (at most :data:`MAX_REPR` characters) for messages: a 10 MB string or a
    deeply nested list is shown by its beginning."""
    try:
        r = _repr.repr(value)
    except Exception:  # a broken __repr__ must not hide the real error
        r = f"<{type(value).__name__} object>"
    return r if len(r) <= MAX_REPR else r[: MAX_REPR - 3] + "..."


def clip(text: str) -> str:
    """``text`` cut to :data:`MAX_REPR` characters (for names and paths shown in messages): its
    beginning and its end, which for a path is the file name, with ``...`` between."""
    if len(text) <= MAX_REPR:
        return text
    head = (MAX_REPR - 3) // 3
    return text[:head] + "..." + text[len(text) - (MAX_REPR - 3 - head) :]


def bad(path: str, value: object, reason: str) -> InvalidParameterError:
    return InvalidParameterError(
        f"invalid parameter `{clip(path)}` = {short(value)}: {reason}",
        field=path,
        value=short(value),
        reason=reason,
    )


def suggest(name: object, choices: Iterable[str], prefix: str = "") -> str:
    """`` (did you mean `k1`?)`` for a near miss among ``choices``, else an empty string."""
    if not isinstance(name, str):
        return ""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean `{prefix}{close[0]}`?)" if close else ""


def combine(problems: Sequence[InvalidParameterError]) -> InvalidParameterError:
    """One error for several problems, each on its own line; ``.problems`` lists them. A single
    problem is returned as it is."""
    flat: list[InvalidParameterError] = []
    for p in problems:
        flat.extend(p.problems or (p,))
    if len(flat) == 1:
        return flat[0]
    cls = ScenarioFileError if any(isinstance(p, ScenarioFileError) for p in flat) else InvalidParameterError
    lines = "\n".join(f"  - {p}" for p in flat)
    err = cls(
        f"{len(flat)} problems:\n{lines}", field=flat[0].field, value=flat[0].value, reason=f"{len(flat)} problems"
    )
    err.problems = tuple(flat)
    return err


def is_bool(v: object) -> bool:
    """A Python or numpy boolean."""
    return isinstance(v, (bool, np.bool_))


def as_bool(path: str, v: object) -> bool:
    if not is_bool(v):
        raise bad(path, v, "must be true or false")
    return bool(v)


def as_float(path: str, v: object, *, allow_inf: bool = False) -> float:
    if isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "fiu":
        v = v.item()  # a 0-d array holds one number
    if is_bool(v) or not isinstance(v, numbers.Real):
        raise bad(path, v, "must be a number")
    try:
        x = float(v)
    except OverflowError:
        raise bad(path, v, "must be a number within the 64-bit float range") from None
    if math.isnan(x):
        raise bad(path, v, "must be a finite number, not NaN")
    if math.isinf(x) and not allow_inf:
        raise bad(path, v, "must be a finite number")
    return x


def as_int(path: str, v: object, *, minimum: int = 0, maximum: int = 2**64 - 1) -> int:
    if isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "iu":
        v = v.item()
    if is_bool(v) or not isinstance(v, numbers.Integral):
        raise bad(path, v, "must be an integer")
    i = int(v)
    if i < minimum or i > maximum:
        raise bad(path, v, f"must lie in [{minimum}, {maximum}]")
    return i


def as_vec(path: str, v: object, n: int, *, allow_inf: bool = False) -> tuple[float, ...]:
    if isinstance(v, Set):
        raise bad(path, v, f"must be an ordered list of {n} numbers, not a {type(v).__name__} (its order is arbitrary)")
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Iterable):
        raise bad(path, v, f"must be a list of {n} numbers")
    try:
        items = list(v)
    except TypeError:  # e.g. a 0-d numpy array
        raise bad(path, v, f"must be a list of {n} numbers") from None
    if len(items) != n:
        raise bad(path, v, f"must have {n} components, got {len(items)}")
    return tuple(as_float(f"{path}[{i}]", x, allow_inf=allow_inf) for i, x in enumerate(items))


def _holds_bool(v: object, depth: int = 0) -> bool:
    """A bool anywhere in nested lists/tuples (numpy would silently take it as 0 or 1)."""
    if is_bool(v):
        return True
    if isinstance(v, (list, tuple)) and depth < 32:
        return any(_holds_bool(x, depth + 1) for x in v)
    return False


def as_array(path: str, v: object, *, keep_float32: bool = False, floats_only: bool = False) -> npt.NDArray[Any]:
    """An array argument checked before numpy or the core sees it: a number or (nested) list or
    array of real numbers, rectangular; booleans (which numpy takes as 0 and 1), strings, mappings,
    sets and ragged lists are refused naming ``path``, and with ``floats_only`` integers too (the
    envs take float32 or float64 actions only). Returns float64 (float32 kept with
    ``keep_float32``); the caller checks the shape and the core the values."""
    if isinstance(v, (str, bytes, Mapping, Set)) or v is None or _holds_bool(v):
        raise bad(path, v, "must be an array of numbers (not a bool, string, mapping or set)")
    try:
        a = np.asarray(v)
    except (ValueError, TypeError):
        raise bad(path, v, "must be a rectangular array of numbers (rows of equal length)") from None
    if a.dtype.kind == "b":
        raise bad(path, f"array of dtype {a.dtype}", "must hold numbers, not booleans")
    if a.dtype.kind not in ("f" if floats_only else "fiu"):
        raise bad(
            path,
            f"array of dtype {a.dtype}",
            "must hold float32 or float64 numbers" if floats_only else "must hold real numbers",
        )
    if keep_float32 and a.dtype == np.float32:
        return a
    return a.astype(np.float64, copy=False)


def as_choice(path: str, v: object, choices: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in choices:
        raise bad(path, v, "must be one of " + ", ".join(repr(c) for c in choices) + suggest(v, choices))
    return str(v)  # a numpy str_ becomes a str


def as_str(path: str, v: object) -> str:
    if not isinstance(v, str):
        raise bad(path, v, "must be a string")
    try:
        v.encode("utf-8")
    except UnicodeEncodeError:
        raise bad(path, v, "must be valid Unicode text (no lone surrogates)") from None
    return str(v)


def num(default: float, doc: str = "", *, allow_inf: bool = False) -> Any:
    return dataclasses.field(default=default, metadata={"kind": "float", "allow_inf": allow_inf, "doc": doc})


def integer(default: int, doc: str = "", *, minimum: int = 0) -> Any:
    return dataclasses.field(default=default, metadata={"kind": "int", "minimum": minimum, "doc": doc})


def vec(default: tuple[float, ...], doc: str = "", *, allow_inf: bool = False) -> Any:
    return dataclasses.field(
        default=default, metadata={"kind": "vec", "n": len(default), "allow_inf": allow_inf, "doc": doc}
    )


def choice(default: str, choices: tuple[str, ...], doc: str = "") -> Any:
    return dataclasses.field(default=default, metadata={"kind": "choice", "choices": choices, "doc": doc})


def text(default: str, doc: str = "") -> Any:
    return dataclasses.field(default=default, metadata={"kind": "str", "doc": doc})


def coerce(path: str, f: dataclasses.Field[Any], v: object) -> object:
    kind = f.metadata.get("kind")
    if kind == "float":
        return as_float(path, v, allow_inf=f.metadata["allow_inf"])
    if kind == "int":
        return as_int(path, v, minimum=f.metadata["minimum"])
    if kind == "vec":
        return as_vec(path, v, f.metadata["n"], allow_inf=f.metadata["allow_inf"])
    if kind == "choice":
        return as_choice(path, v, f.metadata["choices"])
    if kind == "str":
        return as_str(path, v)
    if kind == "bool":
        return as_bool(path, v)
    return v


class Section:
    """Base of the scenario sections: normalises its fields, converts to and from plain dicts."""

    section: ClassVar[str] = ""
    kind: ClassVar[str] = ""

    def _path(self, name: str) -> str:
        return f"{self.section}.{name}" if self.section else name

    def __post_init__(self) -> None:
        problems: list[InvalidParameterError] = []
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "kind" in f.metadata:
                try:
                    object.__setattr__(self, f.name, coerce(self._path(f.name), f, getattr(self, f.name)))
                except InvalidParameterError as e:
                    problems.append(e)
        if problems:
            raise combine(problems)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.kind:
            out["kind"] = self.kind
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "kind" in f.metadata:
                v = getattr(self, f.name)
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls) if "kind" in f.metadata]  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls: type[T], d: Mapping[str, Any], path: str) -> T:
        """Build from a plain dict; every key is required and unknown keys are an error."""
        names = cls.field_names()
        check_keys(d, path, required=[*names, *(["kind"] if cls.kind else [])], optional=[], fields_of=cls)
        return cls(**{n: d[n] for n in names})


def _frozen_hint(obj: object, name: str) -> str:
    section = getattr(obj, "section", "")
    path = f"{section}.{name}" if section else name
    return (
        f"cannot assign to field {name!r}: {type(obj).__name__} is frozen (a scenario stays what was "
        f"run); make a changed copy with dataclasses.replace(obj, {name}=...), or from the scenario "
        f"with scenario.with_values({{{path!r}: ...}})"
    )


def _named_kwargs(cls: type) -> None:
    """Make an unknown keyword argument of ``cls(...)`` (or of ``dataclasses.replace``) an
    :class:`InvalidParameterError` naming it, with a "did you mean" suggestion, instead of the bare
    ``TypeError: __init__() got an unexpected keyword argument``."""
    init = cls.__init__  # type: ignore[misc]
    known = [f.name for f in dataclasses.fields(cls) if f.init]

    @functools.wraps(init)
    def checked_init(self: Any, *args: Any, **kwargs: Any) -> None:
        unknown = [k for k in kwargs if k not in known]
        if unknown:
            section = getattr(cls, "section", "")
            problems = [
                bad(
                    f"{section}.{k}" if section else k,
                    kwargs[k],
                    f"unknown field of {cls.__name__}{suggest(k, known)} (known: {', '.join(known)})",
                )
                for k in unknown
            ]
            raise combine(problems)
        init(self, *args, **kwargs)

    cls.__init__ = checked_init  # type: ignore[misc]


def hint_frozen(namespace: Mapping[str, Any], module: str) -> None:
    """Give the frozen dataclasses defined in ``module`` a ``FrozenInstanceError`` that says what
    to do instead (``dataclasses.replace`` / ``Scenario.with_values``), and a named error with a
    suggestion for a misspelt keyword argument (:func:`_named_kwargs`)."""

    def setattr_(self: object, name: str, value: Any) -> None:
        raise dataclasses.FrozenInstanceError(_frozen_hint(self, name))

    def delattr_(self: object, name: str) -> None:
        raise dataclasses.FrozenInstanceError(_frozen_hint(self, name))

    for obj in list(namespace.values()):
        params = getattr(obj, "__dataclass_params__", None)
        if isinstance(obj, type) and obj.__module__ == module and params is not None and params.frozen:
            obj.__setattr__ = setattr_  # type: ignore[assignment]
            obj.__delattr__ = delattr_  # type: ignore[assignment]
            _named_kwargs(obj)


def check_keys(
    d: object, path: str, required: Iterable[str], optional: Iterable[str], fields_of: type | None = None
) -> None:
    """Raise :class:`ScenarioFileError` for a non-table, unknown keys or missing keys.

    ``fields_of``: the section class the table builds. When a key is unknown or missing, the
    values of its known fields that are present are checked too, so that the one error lists every
    problem of the table (an unknown key does not hide a mistyped value beside it)."""
    where = path or "the top level"
    if not isinstance(d, Mapping):
        raise ScenarioFileError(
            f"`{where}` must be a table, got {type(d).__name__}", field=path, value=short(d), reason="must be a table"
        )
    req = list(required)
    allowed = set(req) | set(optional)
    problems: list[InvalidParameterError] = []
    prefix = f"{path}." if path else ""
    missing = [k for k in req if k not in d]
    for k in d:
        if k not in allowed:
            full = f"{prefix}{k}"
            close = difflib.get_close_matches(str(k), missing, n=1, cutoff=0.6)
            if close:  # a misspelt required key: one problem, not an unknown and a missing one
                missing.remove(close[0])
                hint = f" (did you mean `{prefix}{close[0]}`, which is missing?)"
            else:
                hint = suggest(k, allowed, prefix)
            problems.append(
                ScenarioFileError(
                    f"unknown key `{clip(full)}`{hint} (allowed in {where}: {', '.join(sorted(allowed))})",
                    field=full,
                    value=short(d[k]),
                    reason="unknown key",
                )
            )
    for k in missing:
        full = f"{prefix}{k}"
        problems.append(ScenarioFileError(f"missing key `{full}`", field=full, reason="missing key"))
    if problems and fields_of is not None and dataclasses.is_dataclass(fields_of):
        for f in dataclasses.fields(fields_of):
            if "kind" in f.metadata and f.name in d:
                try:
                    coerce(f"{prefix}{f.name}", f, d[f.name])
                except InvalidParameterError as e:
                    problems.append(e)
    if problems:
        raise combine(problems)
