"""The exceptions of usvdyn. Everything raised on purpose derives from :class:`UsvError`.

Bad input raises a subclass of :class:`ValueError` whose ``field`` names the offending field by its
full path (``controller.k1[2]``, ``vessel.x_du``, ``dt``); numerical failures and constraint exits
raise project exceptions that carry their data as attributes.
"""

from __future__ import annotations

__all__ = [
    "ConstraintViolation",
    "ControllerError",
    "InternalError",
    "InvalidParameterError",
    "NonFiniteError",
    "NumericalError",
    "ResourceLimitError",
    "RunFileError",
    "ScenarioFileError",
    "SingularError",
    "StateError",
    "UsvError",
]


class UsvError(Exception):
    """Base class of every exception usvdyn raises on purpose.

    Instances pickle with their attributes (so errors cross process boundaries, e.g. Dask)."""

    _fields: tuple[str, ...] = ()

    def __reduce__(self) -> tuple[type[UsvError], tuple[object, ...]]:
        return (type(self), (str(self), *(getattr(self, f) for f in self._fields)))


class InvalidParameterError(UsvError, ValueError):
    """A field of a scenario (or an argument) is invalid.

    Attributes: ``field`` (full path, e.g. ``controller.k1[2]``), ``value`` (as text), ``reason``;
    ``problems``: when several fields are wrong at once (a scenario file), each of them (the
    attributes above are then the first one's).
    """

    _fields = ("field", "value", "reason")
    problems: tuple[InvalidParameterError, ...] = ()

    def __init__(self, message: str, field: str, value: str = "", reason: str = "") -> None:
        super().__init__(message)
        self.field = field
        self.value = value
        self.reason = reason


class ScenarioFileError(InvalidParameterError):
    """A scenario file is unreadable, is not TOML, or has unknown/missing keys."""


class RunFileError(InvalidParameterError):
    """A file given to ``Run.load`` is unreadable or not a valid run (empty, truncated, not an
    archive, a key missing or of the wrong type, an array whose length disagrees with the time
    axis). ``field`` is ``"path"``, ``value`` the file name, ``reason`` what is wrong."""


class ResourceLimitError(UsvError, ValueError):
    """The run would exceed a documented limit (steps, recording memory)."""

    _fields = ("what", "needed", "limit")

    def __init__(self, message: str, what: str, needed: int, limit: int) -> None:
        super().__init__(message)
        self.field = what
        self.what = what
        self.needed = needed
        self.limit = limit


class ConstraintViolation(UsvError):
    """Strict barrier mode: a constrained error reached its bound.

    Attributes: ``signal`` (``"z1[2]"``), ``t`` (s), ``value``, ``bound``.
    """

    _fields = ("signal", "t", "value", "bound")

    def __init__(self, message: str, signal: str, t: float, value: float, bound: float) -> None:
        super().__init__(message)
        self.signal = signal
        self.t = t
        self.value = value
        self.bound = bound


class NumericalError(UsvError, ArithmeticError):
    """The integration failed numerically. Attributes: ``what``, ``t`` (s)."""

    _fields = ("what", "t")

    def __init__(self, message: str, what: str, t: float) -> None:
        super().__init__(message)
        self.what = what
        self.t = t


class NonFiniteError(NumericalError):
    """A state or signal became NaN or infinite."""


class SingularError(NumericalError):
    """A linear solve inside the control law was singular."""


class ControllerError(UsvError, ValueError):
    """A controller supplied by the user returned something unusable (wrong shape or type, NaN)
    at a step. Attributes: ``what`` (which callable), ``t`` (the step time, s), ``reason``."""

    _fields = ("what", "t", "reason")

    def __init__(self, message: str, what: str, t: float, reason: str = "") -> None:
        super().__init__(message)
        self.what = what
        self.t = t
        self.reason = reason


class StateError(UsvError, RuntimeError):
    """An object was used in a state that does not allow it (e.g. ``Plant.step`` before
    ``Plant.reset``)."""


class InternalError(UsvError, RuntimeError):
    """A bug in the engine (a Rust panic); please report it."""
