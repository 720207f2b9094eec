"""Figures matching the paper's Figures 1-5, the path, the path-following errors of waypoint
guidance, and an animation.

Each figure function takes a :class:`~usvdyn.Run` and returns a matplotlib ``Figure``;
:func:`save_all` writes ``fig1`` ... ``fig5`` and ``path`` (with the waypoints and their acceptance
circles under waypoint guidance, plus ``cross_track``) as PNG, PDF or SVG; :func:`animate`
writes a GIF (Pillow) or MP4 (ffmpeg) of the vessel on its path. Figures are built on
matplotlib's object API (no pyplot state, no backend chosen).

Conventions, stated on the figures too: ``eta = [x, y, psi]`` in the earth frame with ``x``
north, ``y`` east and ``psi`` the heading from north, clockwise seen from above (the marine NED
convention of the paper's model); the path and the animation draw north up and east to the right.
Legends sit outside the axes, so they never cover a bound or a curve. Labels give the paper's
symbol and the package's name of each component: the paper numbers from 1 (``z_13``), Python
and the files from 0 (``z1[2]``, column ``z1_2``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ._fields import as_choice, as_float, as_int, bad
from .run import Run, atomic_write

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "FIGURES", "FORMATS", "actuators", "animate", "cross_track", "fig1", "fig2", "fig3", "fig4", "fig5", "hull_outline",
    "path", "save_all",
]  # fmt: skip

_POS = (("x", "m"), ("y", "m"), (r"\psi", "rad"))
_VEL = (("u", "m/s"), ("v", "m/s"), ("r", "rad/s"))
_TAU = ((r"\tau_1", "N"), (r"\tau_2", "N"), (r"\tau_3", "N m"))
_LEGEND: dict[str, Any] = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0, "fontsize": 8}
FORMATS = ("png", "pdf", "svg")
FRAME_NOTE = r"earth frame (NED): $x$ north, $y$ east, heading $\psi$ measured from north, clockwise"
MAP_NOTE = FRAME_NOTE + "; drawn north up, east right"

#: CyberShip II: length overall and beam (m), for the hull outline.
HULL_LENGTH = 1.255
HULL_BEAM = 0.29


def _figure(nrows: int, title: str) -> tuple[Figure, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 2.3 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True)
    fig.suptitle(title)
    return fig, axes


def _finish(axes: Sequence[Any]) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")


def _compare(
    run: Run, actual: np.ndarray, desired: np.ndarray, labels: Any, title: str, sub: tuple[str, str], arr: str
) -> Figure:
    fig, axes = _figure(3, title)
    for i, ax in enumerate(axes):
        name, unit = labels[i]
        ax.plot(run.t, desired[:, i], "--", color="tab:red", lw=1.4, label=f"${name}_d$ (desired)")
        ax.plot(run.t, actual[:, i], color="tab:blue", lw=1.1, label=f"${name}$ (vessel)")
        ax.set_ylabel(f"${sub[0]}_{{{sub[1]}{i + 1}}} = {name}$ ({unit})\n{arr}[{i}]")
        ax.legend(**_LEGEND)
    _finish(axes)
    return fig


def fig1(run: Run) -> Figure:
    """Figure 1: ``x1 = eta`` against ``x_d`` (``x`` north, ``y`` east, ``psi`` from north, clockwise)."""
    fig = _compare(run, run.eta, run.eta_d, _POS, r"Fig. 1: position and heading $x_1$ vs. $x_d$", ("x", "1"), "eta")
    fig.supxlabel(FRAME_NOTE, fontsize=8)
    return fig


def fig2(run: Run) -> Figure:
    """Figure 2: ``x2 = nu`` against ``x_2d = J(psi_d)^T x_d'``."""
    return _compare(run, run.nu, run.nu_d, _VEL, r"Fig. 2: body velocities $x_2$ vs. $x_{2d}$", ("x", "2"), "nu")


def _short_exits(run: Run, prefix: str) -> dict[int, tuple[float, float]]:
    """Components whose exit from the bound is too short to see at full scale (< 5 % of the run)."""
    out = {}
    for e in run.events:
        if e.signal.startswith(prefix + "[") and e.first_t is not None and e.last_t is not None:
            if e.last_t - e.first_t < 0.05 * max(run.t_end, 1e-12):
                out[int(e.signal[len(prefix) + 1])] = (e.first_t, e.last_t)
    return out


def _fine(run: Run, t_stop: float) -> Run:
    """The run's first ``t_stop`` seconds at every step, for an inset. The integration is causal and
    deterministic, so this is the same trajectory as the run's, only recorded densely."""
    dt = run.scenario.dt
    n = max(1, math.ceil(t_stop / dt - 1e-9))
    if run.scenario.record_every == 1 or n >= round(run.scenario.duration / dt) or run.user_controller is not None:
        return run  # already dense, or a user's law that cannot be re-run from the scenario alone
    from ._sim import simulate
    from .errors import UsvError

    try:
        return simulate(dataclasses.replace(run.scenario, duration=n * dt, record_every=1))
    except UsvError:  # pragma: no cover - the prefix of a run that completed completes too
        return run


def _inset(ax: Axes, run: Run, arr: str, i: int, b: float, window: tuple[float, float], lim: float) -> None:
    """An inset above the data (the y range is extended to make room) zooming on a short exit."""
    first, last = window
    span = max(last - first, 5 * run.scenario.dt)
    lo, hi = max(0.0, first - span), min(run.t_end, last + span)
    fine = _fine(run, hi)
    sel = (fine.t >= lo) & (fine.t <= hi)
    t, z = fine.t[sel], getattr(fine, arr)[sel, i]
    ax.set_ylim(-lim, -lim + 2 * lim / 0.55)  # the data in the lower 55 %, the inset above it
    inset = ax.inset_axes((0.3, 0.6, 0.42, 0.28))
    inset.axhline(b, color="tab:green", lw=1.0, ls="--")
    inset.axhline(-b, color="tab:green", lw=1.0, ls="--")
    inset.plot(t, z, color="tab:blue", lw=1.1)
    out = np.abs(z) >= b
    inset.plot(t[out], z[out], ".", color="tab:red", ms=3)
    inset.set_xlim(lo, hi)
    zlo, zhi = float(np.min(z)), float(np.max(z))
    pad = 0.15 * max(zhi - zlo, 1e-12)
    inset.set_ylim(min(zlo, b if zhi > 0 else -b) - pad, max(zhi, b if zhi > 0 else -b) + pad)
    inset.tick_params(labelsize=7)
    inset.set_title(f"zoom: outside from t = {first:.3f} to {last:.3f} s ({1e3 * (last - first):.0f} ms)", fontsize=7)
    inset.grid(True, alpha=0.3)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def _bounded(
    run: Run, z: np.ndarray, bound: Sequence[float], labels: Any, title: str, sym: str, arr: str, inset: bool
) -> Figure:
    fig, axes = _figure(3, title)
    exits = _short_exits(run, arr) if inset and len(run) else {}
    for i, ax in enumerate(axes):
        _, unit = labels[i]
        b = bound[i]
        ax.axhspan(-b, b, color="tab:green", alpha=0.08, label="constraint set")
        ax.axhline(b, color="tab:green", lw=1.0, ls="--", label=f"$\\pm b = \\pm{b:g}$")
        ax.axhline(-b, color="tab:green", lw=1.0, ls="--")
        label = f"${sym[0]}_{{{sym[2]}{i + 1}}}$"
        ax.plot(run.t, z[:, i], color="tab:blue", lw=1.1, label=f"{label} ({arr}[{i}])")
        outside = np.abs(z[:, i]) >= b
        if outside.any():
            ax.plot(run.t[outside], z[outside, i], ".", color="tab:red", ms=3, label="outside the bound")
        e = next((ev for ev in run.events if ev.signal == f"{arr}[{i}]"), None)
        peak = e.max_abs if e is not None else (float(np.max(np.abs(z[:, i]))) if len(z) else b)
        lim = max(1.15 * b, 1.05 * peak)
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{label} ({unit})")
        if i in exits:
            _inset(ax, run, arr, i, b, exits[i], lim)
        ax.legend(**_LEGEND)
    _finish(axes)
    return fig


def fig3(run: Run, inset: bool = True) -> Figure:
    """Figure 3: ``z1 = eta - x_d`` with its bounds ``b1``. A component that leaves its bound only
    briefly (the paper run: ``z1[2]`` for 31 ms near t = 0.06 s) gets an inset of that exit,
    drawn from the run's first fraction of a second re-simulated at every step (from the recorded
    samples for a run of a user-supplied law; ``inset=False`` to leave it out)."""
    c = run.scenario.controller
    return _bounded(run, run.z1, c.b1, _POS, r"Fig. 3: tracking error $z_1 = x_1 - x_d$", "z_1", "z1", inset)


def fig4(run: Run, inset: bool = True) -> Figure:
    """Figure 4: ``z2 = nu - alpha`` with its bounds ``b2`` (insets as in :func:`fig3`)."""
    c = run.scenario.controller
    return _bounded(run, run.z2, c.b2, _VEL, r"Fig. 4: velocity error $z_2 = x_2 - \alpha$", "z_2", "z2", inset)


def fig5(run: Run) -> Figure:
    """Figure 5: the applied ``sat(tau)`` with its limits, beside the commanded ``tau`` (the law's
    output before saturation). The y range covers the commanded peaks up to 4 limits; a larger
    peak is marked off scale with its value."""
    fig, axes = _figure(3, r"Fig. 5: control input: commanded $\tau$ and applied sat$(\tau)$")
    tau_max = run.scenario.saturation.tau_max
    for i, ax in enumerate(axes):
        name, unit = _TAU[i]
        lim = tau_max[i]
        ax.plot(run.t, run.tau[:, i], color="tab:orange", lw=0.8, alpha=0.8, label=f"${name}$ (commanded, tau[{i}])")
        ax.plot(run.t, run.tau_sat[:, i], color="tab:blue", lw=1.0, label=f"sat$({name})$ (applied, tau_sat[{i}])")
        peak = float(np.max(np.abs(run.tau[:, i]))) if len(run) else 0.0
        if np.isfinite(lim):
            ax.axhline(lim, color="tab:red", lw=1.0, ls="--", label=f"$\\pm\\tau_{{{i + 1},max}} = \\pm{lim:g}$")
            ax.axhline(-lim, color="tab:red", lw=1.0, ls="--")
            top = min(max(1.25 * lim, 1.05 * peak), 4.0 * lim)
            ax.set_ylim(-top, top)
            if peak > top:
                ax.text(0.01, 0.97, f"commanded peak |{name}| = {peak:.3g} {unit} (off scale)",
                        transform=ax.transAxes, va="top", fontsize=7)  # fmt: skip
        ax.set_ylabel(f"${name}$ ({unit})")
        ax.legend(**_LEGEND)
    _finish(axes)
    return fig


def hull_outline(north: float, east: float, psi: float, scale: float = 1.0) -> np.ndarray:
    """The CyberShip II hull (1.255 m x 0.29 m, pointed bow) at ``(north, east)`` with heading
    ``psi`` (from north, clockwise), as ``(k, 2)`` points ``(east, north)`` for plotting."""
    half_l, half_b = 0.5 * HULL_LENGTH * scale, 0.5 * HULL_BEAM * scale
    body = np.array(
        [(half_l, 0.0), (0.45 * half_l, half_b), (-half_l, half_b), (-half_l, -half_b), (0.45 * half_l, -half_b)]
    )
    c, s = math.cos(psi), math.sin(psi)
    n = north + c * body[:, 0] - s * body[:, 1]  # eta' = J(psi) nu: body x along psi, body y to starboard
    e = east + s * body[:, 0] + c * body[:, 1]
    return np.column_stack([e, n])


def _path_axes(ax: Axes, adjustable: Literal["box", "datalim"] = "datalim") -> None:
    ax.set_xlabel("y, east (m)")
    ax.set_ylabel("x, north (m)")
    ax.set_aspect("equal", adjustable=adjustable)
    ax.grid(True, alpha=0.3)


def path(run: Run, hulls: int = 8) -> Figure:
    """The path of vessel and reference, north up and east to the right (NED seen from above), with
    ``hulls`` hull outlines spread over the run showing the heading."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(run.eta_d[:, 1], run.eta_d[:, 0], "--", color="tab:red", lw=1.4, label="reference $(x_d, y_d)$")
    ax.plot(run.eta[:, 1], run.eta[:, 0], color="tab:blue", lw=1.1, label="vessel $(x, y)$")
    if len(run):
        n = as_int("hulls", hulls, minimum=0, maximum=1000)
        for j, k in enumerate(np.linspace(0, len(run) - 1, n).astype(int) if n else []):
            x, y, psi = run.eta[k]
            ax.add_patch(Polygon(hull_outline(x, y, psi), closed=True, fill=False, ec="0.35", lw=0.8,
                                 label="hull, heading $\\psi$" if j == 0 else None))  # fmt: skip
        _waypoints(ax, run)
        ax.plot(run.eta[0, 1], run.eta[0, 0], "o", color="tab:blue", label="start")
        ax.plot(run.eta[-1, 1], run.eta[-1, 0], "s", color="tab:blue", label="end")
    _path_axes(ax)
    ax.legend(**_LEGEND)
    ax.set_title(f"Path ({run.scenario.name}, {run.t_end:g} s)")
    fig.supxlabel(MAP_NOTE, fontsize=8)
    return fig


#: Waypoint labels drawn at most (the first, the last and evenly spaced ones between).
_MAX_WAYPOINT_LABELS = 25


def _waypoints(ax: Axes, run: Run) -> None:
    """The polyline, its waypoints and their acceptance circles (filled once reached), north up."""
    from .scenario import WaypointsReference

    ref = run.scenario.reference
    if not isinstance(ref, WaypointsReference):
        return
    pts = np.asarray(ref.points)
    ax.plot(pts[:, 1], pts[:, 0], "-", color="0.55", lw=0.9, zorder=1, label="path (waypoints)")
    reached = run.waypoints_reached or (None,) * len(pts)
    hit = np.array([t is not None for t in reached], dtype=bool)
    # One collection of circles (not a patch per waypoint), so a survey of thousands of waypoints
    # draws in about the time of a short one; at most _MAX_WAYPOINT_LABELS labels, evenly spread.
    from matplotlib.collections import EllipseCollection

    d = 2.0 * ref.acceptance_radius
    for mask, face, alpha, edge in ((hit, "tab:green", 0.25, "tab:green"), (~hit, "none", 1.0, "tab:red")):
        if mask.any():
            ax.add_collection(
                EllipseCollection(
                    d,
                    d,
                    0.0,
                    units="xy",
                    offsets=pts[mask][:, ::-1],
                    offset_transform=ax.transData,
                    facecolors=face,
                    edgecolors=edge,
                    alpha=alpha,
                    linewidths=0.9,
                    zorder=1,
                )
            )
    n = len(pts)
    shown = (
        range(n) if n <= _MAX_WAYPOINT_LABELS else np.unique(np.linspace(0, n - 1, _MAX_WAYPOINT_LABELS).astype(int))
    )
    for i in shown:
        p = pts[i]
        ax.annotate(str(i), (float(p[1]), float(p[0])), fontsize=7, ha="center", va="center", zorder=3)
    label = f"acceptance circle R = {ref.acceptance_radius:g} m (filled: reached)"
    ax.plot([], [], "o", mfc="tab:green", mec="tab:green", alpha=0.4, label=label)


def cross_track(run: Run) -> Figure:
    """Waypoint guidance: cross-track and along-track errors against time, with ``+-R`` and the
    times each waypoint was reached. The cross-track error is positive on the side the leg's
    normal ``[-sin gamma, cos gamma]`` points to: starboard (right, looking along the leg) in NED."""
    fig, axes = _figure(2, "Path-following errors (waypoint guidance)")
    r = getattr(run.scenario.reference, "acceptance_radius", None)
    m = run.metrics()
    ax = axes[0]
    if r is not None:
        ax.axhspan(-r, r, color="tab:green", alpha=0.08, label=f"$\\pm R = \\pm{r:g}$ m")
    label = f"cross-track $e$ (RMS {m.rms_cross_track:.3g} m)"
    ax.plot(run.t, run.cross_track, color="tab:blue", lw=1.1, label=label)
    ax.set_ylabel("$e$ (m), > 0 starboard")
    axes[1].plot(run.t, run.along_track, color="tab:purple", lw=1.1, label="along-track (vessel - target)")
    axes[1].set_ylabel("along-track (m)")
    for i, t in enumerate(run.waypoints_reached):
        if t is not None:
            for a in axes:
                a.axvline(t, color="0.6", lw=0.7, ls=":")
            axes[0].annotate(f"{i}", (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7, ha="center", va="bottom")
    for a in axes:
        a.legend(**_LEGEND)
    _finish(axes)
    return fig


def actuators(run: Run) -> Figure:
    """The actuators of a run with ``[actuators]``: shaft speeds (rpm) and rudder angles (deg),
    each beside its held command and limit, and per axis the law's commanded ``tau``, the
    allocation's attained ``tau_alloc`` (steady state of the commands) and the force the devices
    make (``tau_sat``, lagging the commands). Marks where a device sits at a limit."""
    if not run.actuator_labels:
        raise bad("run", run.scenario.name, "has no actuators (the scenario has no [actuators] section)")
    fig, axes = _figure(5, "Actuators: device states and commands; commanded, allocated and produced force")
    labels = run.actuator_labels
    devices = [lab for lab in labels if lab.endswith((".n", ".delta"))]
    for name in devices:
        is_rudder = name.endswith(".delta")
        scale = 180.0 / math.pi if is_rudder else 60.0
        ax = axes[1] if is_rudder else axes[0]
        (line,) = ax.plot(run.t, scale * run.actuator(name), lw=1.1, label=name)
        ax.plot(run.t, scale * run.actuator(f"{name}_command"), "--", lw=0.8, color=line.get_color())
        sat = run.actuator(f"{name}_saturated") > 0.5
        if sat.any():
            ax.plot(run.t[sat], scale * run.actuator(f"{name}_command")[sat], "|", ms=4, color=line.get_color())
    axes[0].set_ylabel("shaft speed n (rpm)\n-- command, | at a limit")
    axes[1].set_ylabel("rudder angle (deg)\n-- command, | at a limit")
    for i in range(3):
        ax = axes[2 + i]
        name, unit = _TAU[i]
        ax.plot(run.t, run.tau[:, i], color="tab:orange", lw=0.8, label=f"${name}$ commanded (tau[{i}])")
        ax.plot(run.t, run.actuator(f"tau_alloc[{i}]"), color="tab:green", lw=0.9, label=f"attained (tau_alloc[{i}])")
        ax.plot(run.t, run.tau_sat[:, i], color="tab:blue", lw=1.0, label=f"produced (tau_sat[{i}])")
        peak = float(np.max(np.abs(run.tau_sat[:, i]))) if len(run) else 0.0
        if peak > 0.0:
            ax.set_ylim(-3.0 * peak, 3.0 * peak)  # the devices' range; a far larger command runs off scale
        ax.set_ylabel(f"${name}$ ({unit})")
    for ax in axes:
        ax.legend(**_LEGEND)
    _finish(axes)
    return fig


FIGURES = {"fig1": fig1, "fig2": fig2, "fig3": fig3, "fig4": fig4, "fig5": fig5, "path": path}


def save_all(run: Run, directory: str | os.PathLike[str], dpi: int = 130, format: str = "png") -> list[str]:
    """Write every figure as ``NAME.FORMAT`` (``png``, ``pdf`` or ``svg``; ``dpi`` sets the raster
    resolution) into ``directory``, each written to a temporary name, then renamed. A missing
    ``directory`` is created (with its parents); one that exists as a file is refused, naming it."""
    fmt = as_choice("format", format, FORMATS)
    dots = as_int("dpi", dpi, minimum=10, maximum=2400)
    d = os.fspath(directory)
    if d:
        if os.path.exists(d) and not os.path.isdir(d):
            raise bad("directory", d, "exists and is not a directory")
        os.makedirs(d, exist_ok=True)
    out = []
    figures = dict(FIGURES)
    if run.waypoints_reached:
        figures["cross_track"] = cross_track
    if run.actuator_labels:
        figures["actuators"] = actuators
    for name, make in figures.items():
        target = os.path.join(d, f"{name}.{fmt}")
        fig = make(run)
        with atomic_write(target, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=dots)
        out.append(target)
    return out


def animate(
    run: Run,
    filename: str | os.PathLike[str],
    fps: int = 15,
    speed: float = 4.0,
    trail: float = 5.0,
    dpi: int = 80,
) -> int:
    """Write an animation of the vessel on its path: the hull outline with its heading, the
    reference point, a trail of the last ``trail`` seconds and a time stamp, north up and east to
    the right. ``speed`` is simulated seconds per second of animation; frames are taken at the
    recorded sample nearest to each frame time. ``.gif`` is written with Pillow (matplotlib's
    ``PillowWriter``), ``.mp4`` with ffmpeg (needs ``ffmpeg`` on the ``PATH``). Returns the
    number of frames written."""
    from matplotlib import animation
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    p = os.fspath(filename)
    ext = os.path.splitext(p)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise bad("filename", p, "the animation must be a .gif (Pillow) or .mp4 (ffmpeg) file")
    if ext == ".mp4" and shutil.which("ffmpeg") is None:
        raise bad("filename", p, "writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    if len(run) < 2:
        raise bad("run", run, "has fewer than 2 recorded samples (was it run with record='metrics'?)")
    fps = as_int("fps", fps, minimum=1, maximum=120)
    speed = as_float("speed", speed)
    if speed <= 0:
        raise bad("speed", speed, "must be > 0")
    trail = as_float("trail", trail)
    if trail < 0:
        raise bad("trail", trail, "must be >= 0 (seconds of path behind the vessel)")
    n_frames = max(2, math.floor(run.t_end / speed * fps) + 1)
    frame_t = np.linspace(run.t[0], run.t[-1], n_frames)
    index = np.clip(np.searchsorted(run.t, frame_t), 0, len(run) - 1)

    fig = Figure(figsize=(5.5, 6.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(run.eta_d[:, 1], run.eta_d[:, 0], "--", color="tab:red", lw=0.8, alpha=0.5, label="reference path")
    north, east = run.eta[:, 0], run.eta[:, 1]
    margin = HULL_LENGTH
    ax.set_xlim(min(east.min(), run.eta_d[:, 1].min()) - margin, max(east.max(), run.eta_d[:, 1].max()) + margin)
    ax.set_ylim(min(north.min(), run.eta_d[:, 0].min()) - margin, max(north.max(), run.eta_d[:, 0].max()) + margin)
    _path_axes(ax, adjustable="box")
    (trail_line,) = ax.plot([], [], color="tab:blue", lw=1.2, label=f"vessel, last {trail:g} s")
    (ref_point,) = ax.plot([], [], "o", color="tab:red", ms=5, label="reference point $x_d$")
    hull = Polygon(hull_outline(north[0], east[0], run.eta[0, 2]), closed=True, fc="tab:blue", alpha=0.6, ec="k")
    ax.add_patch(hull)
    stamp = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=3, fontsize=7, borderaxespad=0.0)
    fig.supxlabel(MAP_NOTE.replace("; ", "\n"), fontsize=7)

    def draw(f: int) -> list[Any]:
        k = int(index[f])
        t = run.t[k]
        start = int(np.searchsorted(run.t, t - trail))
        trail_line.set_data(east[start : k + 1], north[start : k + 1])
        ref_point.set_data([run.eta_d[k, 1]], [run.eta_d[k, 0]])
        hull.set_xy(hull_outline(north[k], east[k], run.eta[k, 2]))
        stamp.set_text(f"t = {t:6.2f} s")
        return [trail_line, ref_point, hull, stamp]

    anim = animation.FuncAnimation(fig, draw, frames=n_frames, blit=False)
    writer: Any = animation.PillowWriter(fps=fps) if ext == ".gif" else animation.FFMpegWriter(fps=fps)
    directory = os.path.dirname(os.path.abspath(p))
    tmp = os.path.join(directory, f".usvdyn-anim-{os.getpid()}{ext}")
    try:
        anim.save(tmp, writer=writer, dpi=dpi)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return n_frames
