"""Gymnasium environments: trajectory tracking on the engine's plant (``pip install "usv-dyn[rl]"``).

Importing this module registers ``usvdyn/Tracking-v0`` and ``usvdyn/PathFollowing-v0``::

    import gymnasium
    import usvdyn.gym  # registers the environments

    env = gymnasium.make("usvdyn/Tracking-v0")                    # CyberShip II's envelope, acts every 0.2 s
    envs = gymnasium.make_vec("usvdyn/Tracking-v0", num_envs=256, vectorization_mode="vector_entry_point")
    paper = gymnasium.make("usvdyn/Tracking-v0", config="paper")  # the paper's vessel, limits, reference
    path = gymnasium.make("usvdyn/PathFollowing-v0")              # task="path": follow waypoints

Both environments step the scenario's plant (vessel, saturation, disturbance: eqs. (4)-(5), the
same Rust code as every simulation) along the scenario's time reference. The core's
``usv_dyn::task_batch`` does all of a step, for every sub-environment, in one call.

**Decision period**: an action is held for ``control_dt`` seconds while the plant integrates
``ceil(control_dt / scenario.dt)`` RK4 substeps of equal length (at most ``scenario.dt``).

**Configurations** (:func:`tracking_scenario`): ``config="cs2"`` (default) is the CyberShip II
model of Skjetne, Smogeli and Fossen (2004) (``Vessel.skjetne2004()``, 1:70 model ship, 23.8 kg)
with CyberShip II's force envelope :data:`CS2_FORCE_BOX` ``X in [-4, 8] N, Y in [-4, 4] N, N in
[-2.5, 2.5] N m`` (the colav-simulator's CS2 box, which the actuator model
``usvdyn.Actuators.cs2()`` reproduces ahead and abeam; the plant's own box is ``(8, 4, 2.5)``),
on a circle of radius 3 m at 0.3 m/s, ``control_dt = 0.2`` s integrated in two RK4 substeps
(``dt = 0.1`` s: a 60-s episode of random actions in the force box ends within 0.15 mm and 6e-5
rad of a 1-ms integration, worst of 5), 60-s episodes (300 decisions), termination bounds ``b1 = (1 m, 1 m, 0.8
rad)``.
``config="paper"`` is :meth:`usvdyn.Scenario.paper` (the paper's vessel, ``tau_max = (300, 350,
350)``, reference (21)-(22), ``b1``, ``dt = 1e-3``) with ``control_dt = 0.05`` s. With ``scenario=``
given, ``config`` only chooses the defaults of ``control_dt`` and ``init_noise``.

**Action** ``a`` in ``[-1, 1]^3`` (float32), scaled to the force box ``force_box = (lo, hi)``
(``lo_i < 0 < hi_i``): ``tau_i = clip(a_i, -1, 1) * (hi_i if a_i >= 0 else -lo_i)``, linear on each
side of 0, so the zero action is the zero force and ``+-1`` are the box's faces (an affine map
of ``[-1, 1]`` onto ``[lo, hi]`` would make ``a = 0`` push 2 N ahead). Default: :data:`CS2_FORCE_BOX`
for a scenario whose ``saturation.tau_max`` is :data:`CS2_TAU_MAX` (the ``"cs2"`` scenarios),
else the symmetric ``+-saturation.tau_max`` (which must then be finite). The plant still applies
its own saturation (eq. (1)) to the force.

**Actuator-level actions** (``input="actuators"``, for a scenario with an ``[actuators]``
section, e.g. ``tracking_scenario("cs2")`` with ``actuators=Actuators.cs2()``): the action has one
value per device (:attr:`TrackingEnv.actuator_labels`, e.g. CyberShip II's two propellers, two
rudders and the bow thruster: ``[-1, 1]^5``), scaled the same way to the device's command limits
:attr:`TrackingEnv.command_limits` (``+-n_max`` rev/s for a propeller or tunnel thruster,
``+-delta_max`` rad for a rudder): ``c_i = clip(a_i, -1, 1) * (hi_i if a_i >= 0 else -lo_i)``, so
the zero action is every device at rest. The commands are held over the decision period while the
devices' own dynamics (shaft lag, rudder rate) are integrated with the vessel, as
``usvdyn.Plant(..., input="actuators")`` steps them; there is no allocation and no force box
(``force_box`` is refused; the devices' envelope is the limit). The action cost is
``mean(clip(a)^2)`` over the devices. Default ``input="tau"`` (the force actions above).

**Observation** (float32, 9 numbers), all in the body frame of the vessel, with
``J = J(psi)`` and ``x_d, x_d'`` the reference at the vessel's time::

    [ (J^T (eta - x_d))[0:2],  wrap(psi - psi_d),      position error (m), heading error (rad, in (-pi, pi])
      nu - J^T x_d',                                   velocity error (m/s, m/s, rad/s)
      J^T x_d' ]                                       reference velocity (m/s, m/s, rad/s)

**Reward**, in ``[0, 1]`` on every step that does not terminate::

    r = 1 - (1 - action_cost) mean(min((z1 / b1)^2, 1)) - action_cost mean(clip(a)^2)

with ``z1 = [x - x_d, y - y_d, wrap(psi - psi_d)]`` and ``b1`` the bounds of the scenario's
controller section, ``0 <= action_cost <= 1`` (default 0.1). A step that terminates earns
``-termination_penalty`` (default 0) instead. So ending an episode early never returns more than
staying on, however badly: every step it gives up is worth at least 0.

**Termination** (``info["reason"]`` says why; ``""`` while running): ``"constraint"`` when some
``|z1_i| >= b1_i`` (off with ``terminate_on_constraint=False``); ``"diverged"`` when some
``|nu_j| > nu_limit_j`` (default 10 m/s, 10 m/s, 10 rad/s) or an observation exceeds ``1e6``;
``"non_finite"`` when a substep would make the state NaN or infinite (the vessel stays at its last
finite state). The environment stays usable: nothing it reaches raises.
**Truncation**: after ``max_episode_steps`` steps (default ``round(duration / control_dt)``).

**Path following** (``task="path"``, ``usvdyn/PathFollowing-v0``, :func:`path_scenario`): follow
the polyline of the scenario's :class:`usvdyn.WaypointsReference` (its points, ``speed`` and speed
profile, ``acceptance_radius``, ``switching``; its LOS law and reference model are not used: the
agent steers). With the active segment ``k`` (path angle ``gamma_k``, length ``L_k``), the
vessel's along- and cross-track coordinates ``(s_e, e)`` on it, its speed along the path
``v_p`` and the profile's speed ``U_d`` at the vessel's arc length, the observation is::

    [ e, wrap(psi - gamma_k), v_p - U_d,      cross-track (m), heading from the path (rad), speed error (m/s)
      u, v, r,                               body velocities
      cross-track rate (m/s), L_k - s_e,     distance to the segment's end (m)
      wrap(gamma_{k+1} - gamma_k) ]          the next turn (rad; 0 on the last segment)

and the reward ``1 - (1 - action_cost) mean(min((e / b_e)^2, 1), min(((v_p - U_d) / U)^2, 1)) -
action_cost mean(clip(a)^2)`` with ``b_e = cross_track_limit`` (default 1 m) and ``U`` the nominal
speed: a reward on the cross-track error alone would pay for stopping on the path. ``"constraint"``
ends an episode when ``|e| >= b_e``. The segment moves on after a step when the vessel is inside the
next waypoint's acceptance circle or past it (the guidance's switching rule); past the last
waypoint the profile asks for 0 m/s. ``info["path_errors"]`` holds ``[e, wrap(psi - gamma_k),
v_p - U_d]`` (``info["z1"]`` in the tracking task).

**Reset**: the scenario's initial state plus ``init_noise * N(0, 1)`` per component (default
``(0.2 m, 0.2 m, 0.1 rad, 0.05 m/s, 0.05 m/s, 0.02 rad/s)`` for ``"cs2"``, none for ``"paper"``),
at ``t = 0``; with ``randomize_disturbance`` (default) each episode draws a new seed offset for a
seeded disturbance; with ``randomize_vessel = x`` (in ``[0, 0.5]``, default 0) every coefficient of
the vessel is multiplied by its own factor drawn uniformly in ``[1 - x, 1 + x]`` each episode
(domain randomisation; ``N_dv`` stays equal to ``Y_dr``); with ``randomize_current={"speed":
(lo, hi), "direction": (lo, hi)}`` (m/s, rad towards which it flows, earth frame; direction
default ``(-pi, pi)``) each episode draws its current speed and direction uniformly (the
scenario's sea keeps its other parts and the current's slow variation; no disturbance or a random
force becomes a sea with that current; not observed: the agent infers it). Episode ``e`` after ``reset(seed=s)``
is a pure function of ``(s, e)`` (counter-based draws in the core), the same in the single and the
vector environment.

:class:`TrackingVectorEnv` runs ``num_envs`` of these with no Python loop over sub-environments in
``step`` or ``reset``: the core resets finished ones itself, in gymnasium's ``NEXT_STEP`` mode
(default: the step after an episode ends resets that sub-environment, ignores its action and
returns reward 0) or ``SAME_STEP`` (the step that ends it returns the new episode's first
observation, the last one in ``info["final_obs"]``), exactly as ``SyncVectorEnv`` over
:class:`TrackingEnv` with the same seeds. ``reset(options={"reset_mask": mask})`` resets only the
sub-environments selected. A refused ``step`` or ``reset`` (bad input: a NaN action, a wrong
shape or dtype, a bad seed or mask) changes nothing, also when episodes have just ended: every
check, and every new episode's draw, comes before the first sub-environment is touched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence, Set
from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from . import _core
from ._fields import as_array, as_bool, as_choice, as_float, as_int, as_vec, bad, check_keys
from .errors import StateError
from .scenario import (
    BacksteppingController,
    CircleReference,
    Initial,
    Saturation,
    Scenario,
    Vessel,
    WaypointsReference,
    _TimeReference,
)

__all__ = [
    "CONFIGS",
    "CS2_FORCE_BOX",
    "INPUTS",
    "REASONS",
    "TASKS",
    "TrackingEnv",
    "TrackingVectorEnv",
    "path_scenario",
    "tracking_reward",
    "tracking_scenario",
]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

#: The configurations of :func:`tracking_scenario`.
CONFIGS = ("cs2", "paper")
#: ``info["reason"]`` of a step: index = the core's end code (0: not terminated).
REASONS = np.array(["", "constraint", "diverged", "non_finite"])
#: The tasks: ``"tracking"`` (a time reference) and ``"path"`` (follow a waypoint path).
TASKS = ("tracking", "path")
#: What an action is: ``"tau"`` (a force in the force box) or ``"actuators"`` (one command per device).
INPUTS = ("tau", "actuators")
#: CyberShip II's generalized force box ``(lo, hi)`` of ``(X, Y, N)`` (N, N, N m): the
#: colav-simulator's CS2 envelope ``X in [-4, 8] N, Y +-4 N, N +-2.5 N m``, which the actuator
#: model (``usvdyn.Actuators.cs2()``) was calibrated to: ``X = 8`` is its two propellers at 2000 rpm
#: at rest (8.11 N), ``|Y| = 4`` its two rudders at full slipstream plus the bow thruster (2 x 1.25
#: + 1.57 N), ``|N| = 2.5`` their moments. Astern the propellers could give -11.3 N at rest; the
#: box keeps the published -4 N (no rudder lift astern; docs "Reinforcement learning").
CS2_FORCE_BOX = ((-4.0, -4.0, -2.5), (8.0, 4.0, 2.5))
#: The plant's symmetric saturation box of the ``"cs2"`` scenarios: the force box's largest
#: magnitude per axis, so that the plant never clips inside the force box.
CS2_TAU_MAX = (8.0, 4.0, 2.5)
#: Per configuration: decision period (s), initial-state noise.
_DEFAULTS: dict[str, tuple[float, tuple[float, ...]]] = {
    "cs2": (0.2, (0.2, 0.2, 0.1, 0.05, 0.05, 0.02)),
    "paper": (0.05, (0.0,) * 6),
}


def tracking_scenario(config: str = "cs2") -> Scenario:
    """The scenario of a configuration (see the module docs): ``"cs2"`` (CyberShip II of Skjetne
    et al. 2004, CS2-sized force limits, a circle at 0.3 m/s) or ``"paper"`` (:meth:`Scenario.paper`)."""
    config = as_choice("config", config, CONFIGS)
    if config == "paper":
        return Scenario.paper()
    radius, omega = 3.0, 0.1  # 0.3 m/s; centripetal 0.03 m/s^2 needs about 1 N of the 4 N of sway
    return Scenario(
        name="cs2-circle",
        duration=60.0,
        dt=0.1,  # RK4 within 0.15 mm of dt = 1e-3 over 60 s of random actions (module docs)
        vessel=Vessel.skjetne2004(),
        saturation=Saturation(tau_max=CS2_TAU_MAX),
        reference=CircleReference(center=(0.0, 0.0), radius=radius, omega=omega),
        # On the circle at t = 0: (R, 0), heading tangent (counter-clockwise), moving with it.
        initial=Initial(eta=(radius, 0.0, np.pi / 2), nu=(radius * omega, 0.0, omega)),
        controller=BacksteppingController(b1=(1.0, 1.0, 0.8), b2=(2.0, 2.0, 2.0)),
    )


def path_scenario(config: str = "cs2") -> Scenario:
    """The scenario of the path-following task (``task="path"``): CyberShip II (as
    :func:`tracking_scenario`) on the lawnmower survey of :class:`usvdyn.WaypointsReference`
    (six waypoints, three 12-m legs 3 m apart, 0.4 m/s slowing down over the last 2 m, acceptance
    radius 0.5 m), starting at the first waypoint along the first leg at 0.4 m/s; 60-s episodes.
    Only ``"cs2"``: the paper's vessel and limits have no path of their own."""
    config = as_choice("config", config, ("cs2",))
    base = tracking_scenario(config)
    reference = WaypointsReference()
    (x0, y0), (x1, y1) = reference.points[:2]
    return Scenario(
        name="cs2-lawnmower",
        duration=60.0,
        dt=base.dt,
        vessel=base.vessel,
        saturation=base.saturation,
        reference=reference,
        initial=Initial(eta=(x0, y0, float(np.arctan2(y1 - y0, x1 - x0))), nu=(reference.speed, 0.0, 0.0)),
        controller=base.controller,
    )


def tracking_reward(
    scenario: Scenario, z1: npt.ArrayLike, actions: npt.ArrayLike, action_cost: float = 0.1
) -> tuple[F64, npt.NDArray[np.bool_]]:
    """The tracking task's per-step reward (module docs; the core's own function) and the flag
    ``any |z1_i| >= b1_i`` for rows of ``z1`` (m, m, rad) and actions ``a`` (``(k, 3)`` each; the
    action that gives a force ``tau`` is ``tau_i / hi_i`` or ``tau_i / -lo_i`` by its sign, with the
    env's ``force_box``), with the scenario's ``b1``: to score any controller's run (e.g. the BLF
    law's) on the same scale as an agent."""
    if not isinstance(scenario, Scenario):
        raise bad("scenario", scenario, "must be a usvdyn.Scenario")
    z = np.ascontiguousarray(as_array("z1", z1))
    a = np.ascontiguousarray(as_array("actions", actions))
    for name, v in (("z1", z), ("actions", a)):
        if v.ndim != 2 or v.shape[1] != 3:
            raise bad(name, f"array of shape {v.shape}", "must have shape (k, 3)")
    return _core.task_reward(scenario._to_core(), z, a, as_float("action_cost", action_cost))


class _Settings:
    """Validated arguments of both environments, and the core batch they build."""

    def __init__(
        self,
        scenario: Scenario | None,
        config: str,
        control_dt: float | None,
        max_episode_steps: int | None,
        action_cost: float,
        termination_penalty: float,
        terminate_on_constraint: bool,
        init_noise: float | Sequence[float] | None,
        randomize_disturbance: bool,
        nu_limit: Sequence[float],
        randomize_vessel: float,
        task: str = "tracking",
        force_box: Sequence[Sequence[float]] | None = None,
        cross_track_limit: float = 1.0,
        randomize_current: Mapping[str, Sequence[float]] | None = None,
        input: str = "tau",
    ) -> None:
        self.task = as_choice("task", task, TASKS)
        self.input = as_choice("input", input, INPUTS)
        config = as_choice("config", config, CONFIGS)
        if scenario is None:
            scenario = path_scenario(config) if self.task == "path" else tracking_scenario(config)
        elif not isinstance(scenario, Scenario):
            raise bad("scenario", scenario, "must be a usvdyn.Scenario (or None for the config's scenario)")
        if self.task == "tracking" and not isinstance(scenario.reference, _TimeReference):
            raise bad("reference", scenario.reference, "the tracking task needs a reference of time only")
        if self.task == "path" and not isinstance(scenario.reference, WaypointsReference):
            raise bad("reference", scenario.reference, 'task="path" needs a waypoints reference (its path)')
        self.scenario = scenario
        #: Per device (``input="actuators"``): its name and ``[lo, hi]`` command limits.
        self.labels: tuple[str, ...] = ()
        self.limits = np.zeros((0, 2))
        if self.input == "actuators":
            if scenario.actuators is None:
                raise bad(
                    "input", "actuators", "the scenario has no [actuators] section (e.g. actuators=Actuators.cs2())"
                )
            if force_box is not None:
                raise bad(
                    "force_box",
                    force_box,
                    'input="actuators" has no force box (the devices\' limits scale the actions)',
                )
            plant = _core.Plant(scenario._to_core(), input="actuators")
            self.labels, self.limits = tuple(plant.labels), plant.command_limits
        if force_box is None:
            # The CS2 box for a plant saturated at CS2's limits (the "cs2" scenarios), else the
            # plant's own symmetric box.
            tau_max = tuple(scenario.saturation.tau_max)
            force_box = CS2_FORCE_BOX if tau_max == CS2_TAU_MAX else None
        #: An explicit box for the core (``None``: ``+-saturation.tau_max``, checked by the core).
        self.force_box = None if force_box is None else _force_box(force_box)
        lo, hi = self.force_box or ([-v for v in scenario.saturation.tau_max], list(scenario.saturation.tau_max))
        self.box = (tuple(lo), tuple(hi))
        self.cross_track_limit = as_float("cross_track_limit", cross_track_limit)
        if not self.cross_track_limit > 0:  # checked for either task (the core uses it for "path")
            raise bad("cross_track_limit", cross_track_limit, "must be > 0 (m)")
        self.current = None if randomize_current is None else _current_range(randomize_current)
        default_dt, default_noise = _DEFAULTS[config]
        self.control_dt = as_float("control_dt", default_dt if control_dt is None else control_dt)
        if not self.control_dt > 0:
            raise bad("control_dt", control_dt, "must be > 0 (s)")
        steps = max(1, round(scenario.duration / self.control_dt))
        self.max_steps = as_int(
            "max_episode_steps", steps if max_episode_steps is None else max_episode_steps, minimum=1
        )
        self.action_cost = as_float("action_cost", action_cost)
        self.penalty = as_float("termination_penalty", termination_penalty)
        self.terminate = as_bool("terminate_on_constraint", terminate_on_constraint)
        noise = as_array("init_noise", default_noise if init_noise is None else init_noise)
        if noise.shape not in ((), (6,)) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise bad("init_noise", init_noise, "must be one or six finite numbers >= 0")
        self.noise = np.broadcast_to(noise, (6,)).copy()
        self.randomize = as_bool("randomize_disturbance", randomize_disturbance)
        limit = as_array("nu_limit", nu_limit)
        if limit.shape != (3,) or not np.all(np.isfinite(limit)) or np.any(limit <= 0):
            raise bad("nu_limit", nu_limit, "must be three finite numbers > 0 (m/s, m/s, rad/s)")
        self.nu_limit = limit
        self.vessel_spread = as_float("randomize_vessel", randomize_vessel)

    def batch(self, n: int, same_step: bool) -> _core.TaskBatch:
        return _core.TaskBatch(
            self.scenario._to_core(), n, self.control_dt, self.max_steps, self.terminate,
            [float(v) for v in self.noise], self.randomize, [float(v) for v in self.nu_limit],
            self.vessel_spread, self.action_cost, self.penalty, same_step, self.force_box,
            self.cross_track_limit, self.current, self.input,
        )  # fmt: skip

    @property
    def action_len(self) -> int:
        """Values per action: 3 forces, or one per device."""
        return 3 if self.input == "tau" else len(self.labels)

    @property
    def errors_key(self) -> str:
        """The ``info`` key of the task's error vector."""
        return "z1" if self.task == "tracking" else "path_errors"


def _force_box(box: object) -> tuple[list[float], list[float]]:
    """``(lo, hi)``, each three numbers (the core checks ``lo < 0 < hi``)."""
    if isinstance(box, (str, bytes, Mapping, Set)) or not isinstance(box, Sequence) or len(box) != 2:
        raise bad("force_box", box, "must be a pair (lo, hi) of three numbers each (N, N, N m)")
    return list(as_vec("force_box.lo", box[0], 3)), list(as_vec("force_box.hi", box[1], 3))


def _current_range(spec: object) -> tuple[list[float], list[float]]:
    """``randomize_current = {"speed": (lo, hi), "direction": (lo, hi)}`` (direction optional)."""
    name = "randomize_current"
    if not isinstance(spec, Mapping):
        raise bad(name, spec, 'must be a mapping {"speed": (lo, hi), "direction": (lo, hi)} or None')
    check_keys(spec, name, required=["speed"], optional=["direction"])
    speed = list(as_vec(f"{name}.speed", spec["speed"], 2))
    direction = list(as_vec(f"{name}.direction", spec.get("direction", (-np.pi, np.pi)), 2))
    return speed, direction


def _spaces(m: int) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=(9,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
    return obs, act


def _seed(name: str, seed: object) -> int:
    return as_int(name, seed, minimum=0, maximum=2**64 - 1)


def _check_options(options: dict[str, Any] | None, allowed: tuple[str, ...]) -> dict[str, Any]:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise bad("options", options, "must be a dict or None")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        known = ", ".join(allowed) if allowed else "none"
        raise bad(f"options[{unknown[0]!r}]", options[unknown[0]], f"is not an option (known: {known})")
    return options


class TrackingEnv(gymnasium.Env[Any, Any]):
    """Track the scenario's reference with ``tau`` chosen by an agent (see the module docs for
    configurations, decision period, observation, action, reward and termination)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        scenario: Scenario | None = None,
        *,
        config: str = "cs2",
        control_dt: float | None = None,
        max_episode_steps: int | None = None,
        action_cost: float = 0.1,
        termination_penalty: float = 0.0,
        terminate_on_constraint: bool = True,
        init_noise: float | Sequence[float] | None = None,
        randomize_disturbance: bool = True,
        nu_limit: Sequence[float] = (10.0, 10.0, 10.0),
        randomize_vessel: float = 0.0,
        randomize_current: Mapping[str, Sequence[float]] | None = None,
        task: str = "tracking",
        force_box: Sequence[Sequence[float]] | None = None,
        cross_track_limit: float = 1.0,
        input: str = "tau",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise bad("render_mode", render_mode, "no render modes are supported (plot a usvdyn.Run instead)")
        s = _Settings(
            scenario, config, control_dt, max_episode_steps, action_cost, termination_penalty,
            terminate_on_constraint, init_noise, randomize_disturbance, nu_limit, randomize_vessel,
            task, force_box, cross_track_limit, randomize_current, input,
        )  # fmt: skip
        self.scenario, self.control_dt, self.max_episode_steps = s.scenario, s.control_dt, s.max_steps
        self.task, self._errors = s.task, s.errors_key
        #: The force box ``(lo, hi)`` of ``(X, Y, N)`` the actions are scaled to (module docs;
        #: unused with ``input="actuators"``).
        self.force_box = s.box
        #: ``"tau"`` (force actions) or ``"actuators"`` (one action per device).
        self.input = s.input
        #: The devices, in action order (``input="actuators"``; empty otherwise).
        self.actuator_labels = s.labels
        #: ``(m, 2)``: each device's ``[lo, hi]`` command limits (rev/s, rad) that ``a = -1, 1`` give.
        self.command_limits = s.limits
        self._m = s.action_len
        self._core = s.batch(1, same_step=False)
        self.observation_space, self.action_space = _spaces(self._m)
        self._state = "new"  # new | running | done

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[F32, dict[str, Any]]:
        _check_options(options, ())
        if seed is not None:
            seed = _seed("seed", seed)
        super().reset(seed=seed)
        first = self._state == "new"
        if seed is None and first:
            seed = int(self.np_random.integers(0, 2**63))  # gymnasium's entropy-seeded generator
        s = np.array([0 if seed is None else seed], dtype=np.uint64)
        obs, z1, t = self._core.reset(np.ones(1, np.bool_), s, np.array([seed is not None]))
        self._state = "running"
        return obs[0], {"t": float(t[0]), self._errors: z1[0], "reason": ""}

    def step(self, action: F32) -> tuple[F32, float, bool, bool, dict[str, Any]]:
        if self._state != "running":
            what = "before reset()" if self._state == "new" else "after the episode ended: call reset()"
            raise StateError(f"TrackingEnv.step {what}")
        a = as_array("action", action, keep_float32=True, floats_only=True)
        if a.shape != (self._m,):
            raise bad("action", f"array of shape {a.shape}", f"must have shape ({self._m},)")
        obs, z1, t, reward, term, trunc, reason, *_ = self._core.step(a.reshape(1, self._m))
        terminated, truncated = bool(term[0]), bool(trunc[0])
        if terminated or truncated:
            self._state = "done"
        info = {"t": float(t[0]), self._errors: z1[0], "reason": str(REASONS[reason[0]])}
        return obs[0], float(reward[0]), terminated, truncated, info

    @property
    def state(self) -> F64:
        """The plant's ``[x, y, psi, u, v, r]`` now (a copy)."""
        state: F64 = self._core.state[0]
        return state


class TrackingVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` tracking environments in one core batch, autoreset in the core
    (``autoreset_mode`` ``NEXT_STEP``, the default, or ``SAME_STEP``). Sub-environment ``i`` reset
    with ``seed`` is seeded ``seed + i``, so it equals ``SyncVectorEnv`` over :class:`TrackingEnv`.
    The other arguments are :class:`TrackingEnv`'s."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        scenario: Scenario | None = None,
        *,
        config: str = "cs2",
        control_dt: float | None = None,
        max_episode_steps: int | None = None,
        action_cost: float = 0.1,
        termination_penalty: float = 0.0,
        terminate_on_constraint: bool = True,
        init_noise: float | Sequence[float] | None = None,
        randomize_disturbance: bool = True,
        nu_limit: Sequence[float] = (10.0, 10.0, 10.0),
        randomize_vessel: float = 0.0,
        randomize_current: Mapping[str, Sequence[float]] | None = None,
        task: str = "tracking",
        force_box: Sequence[Sequence[float]] | None = None,
        cross_track_limit: float = 1.0,
        input: str = "tau",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise bad("render_mode", render_mode, "no render modes are supported")
        self.num_envs = as_int("num_envs", num_envs, minimum=1, maximum=10_000_000)
        modes = {m.value: m for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)}
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        self.autoreset_mode = modes[as_choice("autoreset_mode", mode, tuple(modes))]
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        s = _Settings(
            scenario, config, control_dt, max_episode_steps, action_cost, termination_penalty,
            terminate_on_constraint, init_noise, randomize_disturbance, nu_limit, randomize_vessel,
            task, force_box, cross_track_limit, randomize_current, input,
        )  # fmt: skip
        self.scenario, self.control_dt, self.max_episode_steps = s.scenario, s.control_dt, s.max_steps
        self.task, self._errors = s.task, s.errors_key
        #: As :class:`TrackingEnv`'s.
        self.force_box = s.box
        #: As :class:`TrackingEnv`'s.
        self.input = s.input
        #: As :class:`TrackingEnv`'s.
        self.actuator_labels = s.labels
        #: As :class:`TrackingEnv`'s.
        self.command_limits = s.limits
        self._core = s.batch(self.num_envs, same_step=self.autoreset_mode == AutoresetMode.SAME_STEP)
        self.single_observation_space, self.single_action_space = _spaces(s.action_len)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._seeded = np.zeros(self.num_envs, dtype=np.bool_)
        self._ready = False

    @property
    def state(self) -> F64:
        """``(num_envs, 6)``: each plant's ``[x, y, psi, u, v, r]`` now (a copy)."""
        return self._core.state

    def _seeds(self, seed: int | Sequence[int | None] | None) -> tuple[npt.NDArray[np.uint64], npt.NDArray[np.bool_]]:
        """``(seeds, given)``: one seed per sub-environment and whether it restarts its stream."""
        n = self.num_envs
        if seed is None:
            return np.zeros(n, dtype=np.uint64), np.zeros(n, dtype=np.bool_)
        if isinstance(seed, (bool, np.bool_)):
            raise bad("seed", seed, "must be None, an int or one int-or-None per sub-environment")
        if isinstance(seed, (int, np.integer)):
            first = _seed("seed", seed)
            if first + n - 1 >= 2**64:
                raise bad("seed", seed, f"seed + num_envs - 1 must be < 2**64 (num_envs = {n})")
            return np.arange(n, dtype=np.uint64) + np.uint64(first), np.ones(n, dtype=np.bool_)
        if isinstance(seed, np.ndarray) and seed.ndim == 0:
            return self._seeds(seed.item())  # one number (a 0-d float or bool is refused there)
        unordered = isinstance(seed, (str, bytes, Mapping, Set))  # a dict's keys are no seeds
        if unordered or not hasattr(seed, "__len__") or (isinstance(seed, np.ndarray) and seed.ndim != 1):
            raise bad("seed", seed, "must be None, an int or one int-or-None per sub-environment")
        listed: list[Any] = list(seed)
        if len(listed) != n:
            raise bad("seed", f"{len(listed)} seeds", f"must be one int or one seed per sub-environment ({n})")
        given = np.array([s is not None for s in listed], dtype=np.bool_)
        seeds = np.array([0 if s is None else _seed(f"seed[{i}]", s) for i, s in enumerate(listed)], dtype=np.uint64)
        return seeds, given

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[F32, dict[str, Any]]:
        opts = _check_options(options, ("reset_mask",))
        n = self.num_envs
        if "reset_mask" in opts:
            mask = opts["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                shown = f"array of dtype {mask.dtype} and shape {mask.shape}" if isinstance(mask, np.ndarray) else mask
                raise bad("options['reset_mask']", shown, f"must be a numpy bool array of shape ({n},)")
            if not mask.any():
                raise bad("options['reset_mask']", "no True value", "must select at least one sub-environment")
            if not self._ready and not mask.all():
                raise StateError("TrackingVectorEnv.reset with a reset_mask before a full reset()")
        else:
            mask = np.ones(n, dtype=np.bool_)
        seeds, given = self._seeds(seed)
        # A sub-environment never seeded gets one from fresh entropy (as gymnasium's np_random).
        fresh = mask & ~given & ~self._seeded
        if fresh.any():
            seeds[fresh] = np.random.SeedSequence().generate_state(int(fresh.sum()), np.uint64)
            given = given | fresh
        obs, z1, t = self._core.reset(mask, seeds, given & mask)
        self._seeded |= mask
        self._ready = True
        return obs, {"t": t, self._errors: z1, "reason": REASONS[np.zeros(n, dtype=np.intp)]}

    def step(self, actions: F32) -> tuple[F32, F64, npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        if not self._ready:
            raise StateError("TrackingVectorEnv.step before reset()")
        obs, z1, t, reward, terminated, truncated, reason, final_obs, final_z1, final_t = self._core.step(
            actions
            if isinstance(actions, np.ndarray) and actions.dtype == np.float32
            else as_array("actions", actions, keep_float32=True, floats_only=True)
        )
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            # `take`: the same array as `REASONS[reason]` in under half the time (uint8 indices).
            return obs, reward, terminated, truncated, {"t": t, self._errors: z1, "reason": REASONS.take(reason)}
        done = terminated | truncated
        final = {"t": final_t, self._errors: final_z1, "reason": REASONS.take(reason)}
        info: dict[str, Any] = {"t": t, self._errors: z1, "reason": REASONS.take(reason * ~done)}
        info.update(final_obs=final_obs, _final_obs=done, final_info=final, _final_info=done)
        return obs, reward, terminated, truncated, info


gymnasium.register(
    id="usvdyn/Tracking-v0",
    entry_point="usvdyn.gym:TrackingEnv",
    vector_entry_point="usvdyn.gym:TrackingVectorEnv",
)
gymnasium.register(
    id="usvdyn/PathFollowing-v0",
    entry_point="usvdyn.gym:TrackingEnv",
    vector_entry_point="usvdyn.gym:TrackingVectorEnv",
    kwargs={"task": "path"},
)
