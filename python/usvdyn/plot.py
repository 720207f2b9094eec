"""Figures matching the paper's Figures 1-5, plus the x-y path.

Each function takes a :class:`~usvdyn.Run` and returns a matplotlib ``Figure``;
:func:`save_all` writes ``fig1.png`` ... ``fig5.png`` and ``path.png``. Uses the non-interactive
Agg backend unless a backend was already chosen.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .run import Run, atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["fig1", "fig2", "fig3", "fig4", "fig5", "path", "save_all"]

_POS = (("x", "m"), ("y", "m"), (r"\psi", "rad"))
_VEL = (("u", "m/s"), ("v", "m/s"), ("r", "rad/s"))
_TAU = ((r"\tau_1", "N"), (r"\tau_2", "N"), (r"\tau_3", "N m"))


def _figure(nrows: int, title: str) -> tuple[Figure, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 2.3 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True)
    fig.suptitle(title)
    return fig, axes


def _finish(axes: Sequence[Any]) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")


def _compare(
    run: Run, actual: np.ndarray, desired: np.ndarray, labels: Any, title: str, sub: tuple[str, str]
) -> Figure:
    fig, axes = _figure(3, title)
    for i, ax in enumerate(axes):
        name, unit = labels[i]
        ax.plot(run.t, desired[:, i], "--", color="tab:red", lw=1.4, label=f"${name}_d$ (desired)")
        ax.plot(run.t, actual[:, i], color="tab:blue", lw=1.1, label=f"${name}$ (vessel)")
        ax.set_ylabel(f"${sub[0]}_{{{sub[1]}{i + 1}}}$ = ${name}$ ({unit})")
        ax.legend(loc="upper right", fontsize=8)
    _finish(axes)
    return fig


def fig1(run: Run) -> Figure:
    """Figure 1: ``x1 = eta`` against ``x_d``."""
    return _compare(run, run.eta, run.eta_d, _POS, r"Fig. 1: position and heading $x_1$ vs. $x_d$", ("x", "1"))


def fig2(run: Run) -> Figure:
    """Figure 2: ``x2 = nu`` against ``x_2d = J(psi_d)^T x_d'``."""
    return _compare(run, run.nu, run.nu_d, _VEL, r"Fig. 2: body velocities $x_2$ vs. $x_{2d}$", ("x", "2"))


def _bounded(run: Run, z: np.ndarray, bound: Sequence[float], labels: Any, title: str, sym: str) -> Figure:
    fig, axes = _figure(3, title)
    for i, ax in enumerate(axes):
        _, unit = labels[i]
        b = bound[i]
        ax.axhspan(-b, b, color="tab:green", alpha=0.08, label="constraint set")
        ax.axhline(b, color="tab:green", lw=1.0, ls="--", label=f"$\\pm b = \\pm{b:g}$")
        ax.axhline(-b, color="tab:green", lw=1.0, ls="--")
        label = f"${sym[0]}_{{{sym[2]}{i + 1}}}$"
        ax.plot(run.t, z[:, i], color="tab:blue", lw=1.1, label=label)
        outside = np.abs(z[:, i]) >= b
        if outside.any():
            ax.plot(run.t[outside], z[outside, i], ".", color="tab:red", ms=3, label="outside the bound")
        lim = max(1.15 * b, 1.05 * float(np.max(np.abs(z[:, i]))) if len(z) else b)
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{label} ({unit})")
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    _finish(axes)
    return fig


def fig3(run: Run) -> Figure:
    """Figure 3: ``z1 = eta - x_d`` with its bounds ``b1``."""
    c = run.scenario.controller
    return _bounded(run, run.z1, c.b1, _POS, r"Fig. 3: tracking error $z_1 = x_1 - x_d$", "z_1")


def fig4(run: Run) -> Figure:
    """Figure 4: ``z2 = nu - alpha`` with its bounds ``b2``."""
    c = run.scenario.controller
    return _bounded(run, run.z2, c.b2, _VEL, r"Fig. 4: velocity error $z_2 = x_2 - \alpha$", "z_2")


def fig5(run: Run) -> Figure:
    """Figure 5: applied ``sat(tau)`` with the limits (and the commanded ``tau`` faintly)."""
    fig, axes = _figure(3, r"Fig. 5: control input sat$(\tau)$")
    tau_max = run.scenario.saturation.tau_max
    for i, ax in enumerate(axes):
        name, unit = _TAU[i]
        lim = tau_max[i]
        ax.plot(run.t, run.tau_sat[:, i], color="tab:blue", lw=1.0, label=f"sat$({name})$ (applied)")
        if np.isfinite(lim):
            ax.axhline(lim, color="tab:red", lw=1.0, ls="--", label=f"$\\pm\\tau_{{{i + 1},max}} = \\pm{lim:g}$")
            ax.axhline(-lim, color="tab:red", lw=1.0, ls="--")
            ax.set_ylim(-1.25 * lim, 1.25 * lim)
        ax.set_ylabel(f"sat$({name})$ ({unit})")
        ax.legend(loc="upper right", fontsize=8)
    _finish(axes)
    return fig


def path(run: Run) -> Figure:
    """The x-y path of vessel and reference."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(run.eta_d[:, 0], run.eta_d[:, 1], "--", color="tab:red", lw=1.4, label="reference $(x_d, y_d)$")
    ax.plot(run.eta[:, 0], run.eta[:, 1], color="tab:blue", lw=1.1, label="vessel $(x, y)$")
    if len(run):
        ax.plot(run.eta[0, 0], run.eta[0, 1], "o", color="tab:blue", label="start")
        ax.plot(run.eta[-1, 0], run.eta[-1, 1], "s", color="tab:blue", label="end")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"Path ({run.scenario.name}, {run.t_end:g} s)")
    return fig


FIGURES = {"fig1": fig1, "fig2": fig2, "fig3": fig3, "fig4": fig4, "fig5": fig5, "path": path}


def save_all(run: Run, directory: str | os.PathLike[str], dpi: int = 130) -> list[str]:
    """Write every figure as PNG into ``directory`` (each written to a temporary name, then renamed)."""
    out = []
    for name, make in FIGURES.items():
        target = os.path.join(os.fspath(directory), f"{name}.png")
        fig = make(run)
        with atomic_write(target, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi)
        out.append(target)
    return out
