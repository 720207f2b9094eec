"""Results of a simulation: recorded signals as numpy arrays, constraint events and metrics."""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from .scenario import BacksteppingController, Scenario

__all__ = ["ConstraintEvent", "Metrics", "Run", "atomic_write"]

FloatArray = npt.NDArray[np.float64]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ConstraintEvent:
    """How one constrained signal (``z1[i]`` or ``z2[i]``) behaved, checked at every RK4 step.

    ``first_t``/``last_t``: first and last step time with ``|z| >= bound`` (``None`` if never);
    ``time_outside``: time spent on or outside the bound (s); ``time_guarded``: time the law's
    guard was engaged (the guarded barrier clamps at ``(1 - margin) bound``; 0 without a guard);
    ``max_abs``: largest ``|z|``.
    """

    signal: str
    bound: float
    first_t: float | None
    last_t: float | None
    time_outside: float
    time_guarded: float
    max_abs: float

    @property
    def violated(self) -> bool:
        return self.first_t is not None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _vec3(v: Any) -> Vec3:
    a, b, c = (float(x) for x in v)
    return (a, b, c)


@dataclass(frozen=True)
class Metrics:
    """Run metrics over every integration step (not only the recorded samples)."""

    max_abs_z1: Vec3
    max_abs_z2: Vec3
    rms_z1_second_half: Vec3
    rms_z2_second_half: Vec3
    #: Fraction of steps with ``|tau_i| > tau_i_max`` (commanded force beyond the limit).
    saturation_fraction: Vec3
    #: ``integral |sat(tau)| dt`` (N s), left rectangles on the step grid.
    thrust_integral: float
    max_abs_tau_sat: Vec3
    kappa_hat_final: float
    mu_hat_final: float
    violations: tuple[ConstraintEvent, ...]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["violations"] = [v.to_dict() for v in self.violations]
        return d


class Run:
    """One completed simulation.

    Arrays (row ``k`` is the ``k``-th recorded sample): ``t`` (n,); ``eta``, ``nu``, ``eta_d``
    (= x_d), ``nu_d`` (= J(psi_d)^T x_d', eq. 22), ``z1``, ``z2``, ``alpha``, ``tau`` (commanded),
    ``tau_sat`` (applied) (n, 3); ``kappa_hat``, ``mu_hat`` (n,).
    """

    t: FloatArray
    eta: FloatArray
    nu: FloatArray
    eta_d: FloatArray
    nu_d: FloatArray
    z1: FloatArray
    z2: FloatArray
    alpha: FloatArray
    tau: FloatArray
    tau_sat: FloatArray
    kappa_hat: FloatArray
    mu_hat: FloatArray

    ARRAYS: tuple[str, ...] = ("t", "eta", "nu", "eta_d", "nu_d", "z1", "z2", "alpha", "tau", "tau_sat")

    def __init__(self, scenario: Scenario, raw: Mapping[str, Any], wall_time_s: float) -> None:
        self.scenario = scenario
        self.wall_time_s = float(wall_time_s)
        self.t_end = float(raw["t_end"])
        self.steps = int(raw["steps"])
        self.events: tuple[ConstraintEvent, ...] = tuple(ConstraintEvent(**e) for e in raw["events"])
        self._raw_metrics = dict(raw["metrics"])
        final_xc = list(raw["final_xc"])
        self._final_xc = final_xc
        arrays = raw.get("arrays")
        self.recorded = arrays is not None
        if arrays is not None:
            for name in self.ARRAYS:
                setattr(self, name, np.asarray(arrays[name], dtype=np.float64))
            xc = np.asarray(arrays["xc"], dtype=np.float64)
        else:
            self.t = np.empty(0)
            for name in self.ARRAYS[1:]:
                setattr(self, name, np.empty((0, 3)))
            xc = np.empty((0, len(final_xc)))
        #: The controller's own state, (n, k): ``[kappa_hat, mu_hat]`` for the backstepping laws,
        #: the integrators ``xi`` for PID.
        self.controller_state = xc
        # A user-supplied law (``simulate(..., controller=f)``) has no controller state.
        adaptive = isinstance(scenario.controller, BacksteppingController) and xc.shape[1] == 2
        self.kappa_hat = xc[:, 0].copy() if adaptive else np.full(len(self.t), np.nan)
        self.mu_hat = xc[:, 1].copy() if adaptive else np.full(len(self.t), np.nan)
        self._adaptive = adaptive

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        v = [e.signal for e in self.events if e.violated]
        return (
            f"Run(scenario={self.scenario.name!r}, t_end={self.t_end:g}, samples={len(self)}, "
            f"violations={v}, wall_time_s={self.wall_time_s:.3f})"
        )

    @property
    def violations(self) -> tuple[ConstraintEvent, ...]:
        """The constraint events of the signals that reached or left their bound."""
        return tuple(e for e in self.events if e.violated)

    def event(self, signal: str) -> ConstraintEvent:
        """The event record of ``"z1[0]"`` ... ``"z2[2]"``."""
        for e in self.events:
            if e.signal == signal:
                return e
        raise KeyError(signal)

    def metrics(self) -> Metrics:
        m = self._raw_metrics
        xc = self._final_xc
        return Metrics(
            max_abs_z1=_vec3(m["max_abs_z1"]),
            max_abs_z2=_vec3(m["max_abs_z2"]),
            rms_z1_second_half=_vec3(m["rms_z1_second_half"]),
            rms_z2_second_half=_vec3(m["rms_z2_second_half"]),
            saturation_fraction=_vec3(m["saturation_fraction"]),
            thrust_integral=float(m["thrust_integral"]),
            max_abs_tau_sat=_vec3(m["max_abs_tau_sat"]),
            kappa_hat_final=float(xc[0]) if self._adaptive else math.nan,
            mu_hat_final=float(xc[1]) if self._adaptive else math.nan,
            violations=self.violations,
        )

    def finite(self) -> bool:
        """Every recorded array is finite (a run that went non-finite raises instead)."""
        return all(bool(np.isfinite(getattr(self, n)).all()) for n in (*self.ARRAYS, "controller_state"))

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json`` written by the command line."""
        m = self.metrics()
        return {
            "scenario": self.scenario.name,
            "duration": self.scenario.duration,
            "dt": self.scenario.dt,
            "finite": self.finite(),
            "violations": [
                {
                    "signal": e.signal,
                    "bound": e.bound,
                    "first_t": e.first_t,
                    "last_t": e.last_t,
                    "max_abs": e.max_abs,
                }
                for e in m.violations
            ],
            "max_abs": {"z1": list(m.max_abs_z1), "z2": list(m.max_abs_z2)},
            "rms_second_half": {"z1": list(m.rms_z1_second_half), "z2": list(m.rms_z2_second_half)},
            "saturation_fraction": list(m.saturation_fraction),
            "kappa_hat_final": _json_number(m.kappa_hat_final),
            "mu_hat_final": _json_number(m.mu_hat_final),
            "wall_time_s": self.wall_time_s,
        }

    # ----------------------------------------------------------------------------------- saving
    def columns(self) -> dict[str, FloatArray]:
        """Flat named columns (``x``, ``y``, ``psi``, ``u``, ... ``kappa_hat``, ``mu_hat``)."""
        cols: dict[str, FloatArray] = {"t": self.t}
        names = {
            "eta": ("x", "y", "psi"),
            "nu": ("u", "v", "r"),
            "eta_d": ("x_d", "y_d", "psi_d"),
            "nu_d": ("u_d", "v_d", "r_d"),
            "z1": ("z1_0", "z1_1", "z1_2"),
            "z2": ("z2_0", "z2_1", "z2_2"),
            "alpha": ("alpha_0", "alpha_1", "alpha_2"),
            "tau": ("tau_0", "tau_1", "tau_2"),
            "tau_sat": ("tau_sat_0", "tau_sat_1", "tau_sat_2"),
        }
        for arr, cnames in names.items():
            a = getattr(self, arr)
            for i, c in enumerate(cnames):
                cols[c] = a[:, i]
        cols["kappa_hat"] = self.kappa_hat
        cols["mu_hat"] = self.mu_hat
        return cols

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the recorded signals to ``.npz`` (arrays plus the scenario as TOML) or ``.csv``.
        The file is written under a temporary name and renamed, so it is never half-written."""
        p = os.fspath(path)
        if p.endswith(".npz"):
            arrays: dict[str, Any] = {n: getattr(self, n) for n in self.ARRAYS}
            arrays["kappa_hat"] = self.kappa_hat
            arrays["mu_hat"] = self.mu_hat
            arrays["scenario_toml"] = np.array(self.scenario.to_toml())
            with atomic_write(p, "wb") as fh:
                np.savez(fh, **arrays)
        elif p.endswith(".csv"):
            cols = self.columns()
            data = np.column_stack(list(cols.values())) if len(self) else np.empty((0, len(cols)))
            with atomic_write(p, "w") as fh:
                np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
        elif p.endswith(".json"):
            with atomic_write(p, "w") as fh:
                json.dump(self.summary(), fh, indent=2)
                fh.write("\n")
        else:
            from ._fields import bad

            raise bad("path", p, "the file name must end in .npz, .csv or .json")


def _json_number(x: float) -> float | None:
    """NaN (e.g. kappa_hat of a controller without adaptation) is ``null`` in JSON."""
    return None if math.isnan(x) else x


def _create_exclusive(directory: str, prefix: str, suffix: str = "") -> tuple[int, str]:
    """Create a new file under a random name in ``directory`` with mode 0o666 filtered by the
    umask (like ``open``; ``tempfile.mkstemp`` would make it owner-only)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        path = os.path.join(directory, f"{prefix}{secrets.token_hex(6)}{suffix}")
        try:
            return os.open(path, flags, 0o666), path
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name in {directory!r}")  # pragma: no cover


@contextmanager
def atomic_write(path: str, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only if the block succeeds.
    The file gets the permissions ``open`` would give it (0o666 filtered by the umask)."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = _create_exclusive(directory, ".usvdyn-", ".tmp")
    try:
        fh: IO[Any] = os.fdopen(fd, mode) if "b" in mode else os.fdopen(fd, mode, encoding="utf-8", newline="")
        with fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
