"""Plants you step yourself: one vessel (:class:`Plant`) or many at once (:class:`PlantBatch`).

Both are the engine's own plant, eqs. (4)-(5) of the paper (the same Rust code the closed-loop
simulations run), with the scenario's vessel, thrust saturation (1) and disturbance/sea::

    plant = usvdyn.Plant(usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004()))
    plant.reset()                       # the scenario's initial state, t = 0
    state = plant.step([10.0, 0.0, 1.0])  # one RK4 step of dt with tau held: [x, y, psi, u, v, r]

A step integrates with classical RK4 and holds ``tau`` over the step (as a digital controller
with a zero-order hold applies it); ``tau`` is saturated by the scenario's ``tau_max`` first. A
refused step (wrong shape, NaN or infinite ``tau``, bad ``dt``, a state that would stop being
finite) raises and leaves the plant where it was.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._fields import as_array, as_float, as_int, as_vec, bad
from .scenario import Disturbance, Saturation, Scenario, Vessel

__all__ = ["Plant", "PlantBatch", "Rollout"]

FloatArray = npt.NDArray[np.float64]

#: Vessels in a batch below which :class:`PlantBatch` steps on one thread by default: waking a
#: second thread costs tens of microseconds per call here, as much as stepping ~1000 vessels
#: (BENCHMARKS.md, "Open loop").
THREADED_FROM = 4096
#: Most threads a :class:`PlantBatch` may start (the batch runners' limit).
MAX_THREADS = _core.MAX_THREADS


def _scenario(
    scenario: Scenario | None,
    vessel: Vessel | None,
    saturation: Saturation | None,
    disturbance: Disturbance | None,
    dt: float | None,
) -> Scenario:
    if scenario is None:
        scenario = Scenario.paper()
    elif not isinstance(scenario, Scenario):
        raise bad("scenario", scenario, "must be a usvdyn.Scenario (or None for Scenario.paper())")
    changes: dict[str, Any] = {}
    if vessel is not None:
        changes["vessel"] = vessel
    if saturation is not None:
        changes["saturation"] = saturation
    if disturbance is not None:
        changes["disturbance"] = disturbance
    if dt is not None:
        changes["dt"] = dt
    return dataclasses.replace(scenario, **changes) if changes else scenario


@dataclass(frozen=True)
class Rollout:
    """What :meth:`Plant.rollout` returns: ``t`` ``(n+1,)`` and ``state`` ``(n+1, 6)`` with the start
    included; ``tau_sat`` and ``disturbance`` (``H`` at the start of each step) ``(n, 3)``."""

    t: FloatArray
    state: FloatArray
    tau_sat: FloatArray
    disturbance: FloatArray

    @property
    def eta(self) -> FloatArray:
        return self.state[:, :3]

    @property
    def nu(self) -> FloatArray:
        return self.state[:, 3:]


class Plant:
    """One vessel under the scenario's vessel, saturation and disturbance, stepped by you.

    Build it from a :class:`~usvdyn.Scenario` (default :meth:`Scenario.paper`) and/or sections
    that replace the scenario's (``vessel=``, ``saturation=``, ``disturbance=``, ``dt=``). Call
    :meth:`reset` before the first :meth:`step`. The scenario's reference, controller and duration
    are not used (:attr:`scenario` keeps them, e.g. for :meth:`Scenario.reference` sampling).
    """

    __slots__ = ("_core", "dt", "scenario")

    def __init__(
        self,
        scenario: Scenario | None = None,
        *,
        vessel: Vessel | None = None,
        saturation: Saturation | None = None,
        disturbance: Disturbance | None = None,
        dt: float | None = None,
    ) -> None:
        self.scenario = _scenario(scenario, vessel, saturation, disturbance, dt)
        #: Default step (s): the scenario's ``dt``.
        self.dt: float = self.scenario.dt
        self._core = _core.Plant(self.scenario._to_core())

    def reset(
        self, eta: Sequence[float] | FloatArray | None = None, nu: Sequence[float] | FloatArray | None = None,
        t0: float = 0.0,
    ) -> FloatArray:  # fmt: skip
        """Put the vessel at ``eta``, ``nu`` (default: the scenario's initial state) at time ``t0``
        and restart the disturbance there. Returns the state ``[x, y, psi, u, v, r]``."""
        e = list(as_vec("eta", self.scenario.initial.eta if eta is None else eta, 3))
        n = list(as_vec("nu", self.scenario.initial.nu if nu is None else nu, 3))
        self._core.reset(e, n, as_float("t0", t0))
        return self._core.state

    def step(self, tau: Sequence[float] | FloatArray, dt: float | None = None) -> FloatArray:
        """One RK4 step of ``dt`` (default :attr:`dt`) with ``tau`` ``[X, Y, N]`` held; returns the
        new state ``[x, y, psi, u, v, r]`` (a new array)."""
        a = as_array("tau", tau)
        if a.shape != (3,):
            raise bad("tau", f"array of shape {a.shape}", "must have shape (3,)")
        return self._core.step(a, self._dt(dt))

    def _dt(self, dt: object) -> float:
        return self.dt if dt is None else as_float("dt", dt)

    def rollout(self, taus: npt.ArrayLike, dt: float | None = None) -> Rollout:
        """Apply a whole ``(n, 3)`` thrust sequence, one row per step, in one call (the GIL is
        released). All or nothing: if a step is refused the plant stays where it started."""
        a = np.ascontiguousarray(as_array("taus", taus))
        if a.ndim != 2 or a.shape[1] != 3:
            raise bad("taus", f"array of shape {a.shape}", "must have shape (n, 3)")
        r = self._core.rollout(a, self._dt(dt))
        return Rollout(t=r["t"], state=r["state"], tau_sat=r["tau_sat"], disturbance=r["disturbance"])

    @property
    def t(self) -> float:
        """Time (s)."""
        return self._core.t

    @property
    def state(self) -> FloatArray:
        """``[x, y, psi, u, v, r]`` (a copy)."""
        return self._core.state

    @property
    def eta(self) -> FloatArray:
        """``[x, y, psi]``: earth-frame position (m) and heading (rad)."""
        return self._core.state[:3]

    @property
    def nu(self) -> FloatArray:
        """``[u, v, r]``: body-frame surge, sway (m/s) and yaw rate (rad/s)."""
        return self._core.state[3:]

    @property
    def tau_sat(self) -> FloatArray:
        """``sat(tau)`` applied over the last step (zeros before the first)."""
        return self._core.tau_sat

    @property
    def disturbance(self) -> FloatArray:
        """The disturbance force ``H`` at the start of the last step (body frame)."""
        return self._core.disturbance

    @property
    def steps(self) -> int:
        """Steps since the last reset."""
        return self._core.steps

    def __repr__(self) -> str:
        if not self._core.ready:
            return f"Plant({self.scenario.name!r}, not reset)"
        return f"Plant({self.scenario.name!r}, t={self.t:.6g}, state={np.array2string(self.state, precision=4)})"


class PlantBatch:
    """``n`` independent vessels stepped in one call, with the GIL released.

    Vessel ``i``'s disturbance is the scenario's with every seed offset by ``seeds[i]`` (default
    ``seeds = range(n)``: vessel 0 is the scenario itself). ``threads`` (default: 1 below
    ``THREADED_FROM`` vessels, else one per core) splits the vessels across Rust threads; the
    result is the same, bit for bit, whatever the thread count. A step is all or nothing: if one
    vessel's step is refused, no vessel moves and the error names the vessel.
    """

    __slots__ = ("_core", "dt", "n", "scenario")

    def __init__(
        self,
        n: int,
        scenario: Scenario | None = None,
        *,
        vessel: Vessel | None = None,
        saturation: Saturation | None = None,
        disturbance: Disturbance | None = None,
        dt: float | None = None,
        seeds: Sequence[int] | npt.NDArray[np.integer[Any]] | None = None,
        threads: int | None = None,
    ) -> None:
        self.n: int = as_int("n", n, minimum=1, maximum=10_000_000)
        self.scenario = _scenario(scenario, vessel, saturation, disturbance, dt)
        self.dt: float = self.scenario.dt
        seed_list = list(range(self.n)) if seeds is None else self._seeds("seeds", seeds, self.n)
        if threads is None:
            threads = 1 if self.n < THREADED_FROM else (os.cpu_count() or 1)
        threads = as_int("threads", threads, minimum=1, maximum=MAX_THREADS)
        self._core = _core.PlantBatch(self.scenario._to_core(), seed_list, threads)

    @staticmethod
    def _seeds(name: str, seeds: Any, k: int) -> list[int]:
        if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__"):
            raise bad(name, seeds, f"must be a sequence of {k} integers")
        out = [as_int(f"{name}[{i}]", s) for i, s in enumerate(seeds)]
        if len(out) != k:
            raise bad(name, f"{len(out)} seeds", f"must have one seed per vessel ({k})")
        return out

    def _rows(self, name: str, v: object, k: int) -> FloatArray:
        a = as_array(name, v)
        if a.shape == (3,):
            a = np.broadcast_to(a, (k, 3))
        if a.shape != (k, 3):
            raise bad(name, f"array of shape {a.shape}", f"must have shape (3,) or ({k}, 3)")
        return np.ascontiguousarray(a)

    def reset(
        self,
        mask: npt.ArrayLike | None = None,
        eta: npt.ArrayLike | None = None,
        nu: npt.ArrayLike | None = None,
        t0: float | npt.ArrayLike = 0.0,
        seeds: Sequence[int] | npt.NDArray[np.integer[Any]] | None = None,
    ) -> FloatArray:
        """Reset the vessels selected by ``mask`` (a boolean array of length ``n``; default all).
        ``eta``, ``nu`` are ``(3,)`` (the same for all) or one row per *selected* vessel; default
        the scenario's initial state. ``seeds`` (one per selected vessel) draws new disturbance
        realisations. Returns the states ``(n, 6)``."""
        if mask is None:
            index = np.arange(self.n)
        else:
            m = np.asarray(mask)
            if m.dtype != np.bool_ or m.shape != (self.n,):
                shown = f"array of dtype {m.dtype} and shape {m.shape}"
                raise bad("mask", shown, f"must be a boolean array of shape ({self.n},)")
            index = np.flatnonzero(m)
        k = len(index)
        if k == 0:
            return self.state
        e = self._rows("eta", self.scenario.initial.eta if eta is None else eta, k)
        v = self._rows("nu", self.scenario.initial.nu if nu is None else nu, k)
        t = as_array("t0", t0)
        t = np.ascontiguousarray(np.broadcast_to(t, (k,)) if t.ndim == 0 else t)
        if t.shape != (k,):
            raise bad("t0", f"array of shape {t.shape}", f"must be a number or have shape ({k},)")
        s = None if seeds is None else self._seeds("seeds", seeds, k)
        self._core.reset([int(i) for i in index], e, v, t, s)
        return self.state

    def step(self, taus: npt.ArrayLike, dt: float | None = None) -> FloatArray:
        """Step every vessel ``i`` by ``dt`` under ``taus[i]`` (shape ``(n, 3)``); returns the new
        states ``(n, 6)``."""
        a = taus if isinstance(taus, np.ndarray) and taus.dtype == np.float64 else as_array("taus", taus)
        if a.ndim != 2:  # (n, 3) is checked by the core; another rank would be PyO3's TypeError
            raise bad("taus", f"array of shape {a.shape}", f"must have shape ({self.n}, 3)")
        if not a.flags.c_contiguous:
            a = np.ascontiguousarray(a)
        return self._core.step(a, self.dt if dt is None else as_float("dt", dt))

    def __len__(self) -> int:
        return self.n

    @property
    def state(self) -> FloatArray:
        """``(n, 6)``: ``[x, y, psi, u, v, r]`` of each vessel."""
        return self._core.state

    @property
    def eta(self) -> FloatArray:
        return self._core.state[:, :3]

    @property
    def nu(self) -> FloatArray:
        return self._core.state[:, 3:]

    @property
    def t(self) -> FloatArray:
        """``(n,)``: each vessel's time (s)."""
        return self._core.t

    @property
    def tau_sat(self) -> FloatArray:
        """``(n, 3)``: ``sat(tau)`` applied over the last step."""
        return self._core.tau_sat

    @property
    def disturbance(self) -> FloatArray:
        """``(n, 3)``: ``H`` at the start of the last step."""
        return self._core.disturbance

    def __repr__(self) -> str:
        return f"PlantBatch(n={self.n}, {self.scenario.name!r})"
