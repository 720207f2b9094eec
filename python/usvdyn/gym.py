"""Gymnasium environments: trajectory tracking on the engine's plant (``pip install "usv-dyn[rl]"``).

Importing this module registers ``usvdyn/Tracking-v0``::

    import gymnasium
    import usvdyn.gym  # registers the environments

    env = gymnasium.make("usvdyn/Tracking-v0", scenario=usvdyn.Scenario.paper(dt=0.05))
    envs = gymnasium.make_vec("usvdyn/Tracking-v0", num_envs=256, vectorization_mode="vector_entry_point")

Both environments step the scenario's plant (vessel, saturation, disturbance: eqs. (4)-(5), the
same Rust code as every simulation) along the scenario's reference, one RK4 step of
``scenario.dt`` per action, the action held over the step.

**Action** ``a`` in ``[-1, 1]^3`` (float32): ``tau = clip(a, -1, 1) * tau_max`` (the scenario's
``saturation.tau_max``, which must be finite).

**Observation** (float32, 9 numbers), all in the body frame of the vessel, with
``J = J(psi)`` and ``x_d, x_d'`` the reference at the vessel's time::

    [ (J^T (eta - x_d))[0:2],  wrap(psi - psi_d),      position error (m), heading error (rad, in (-pi, pi])
      nu - J^T x_d',                                   velocity error (m/s, m/s, rad/s)
      J^T x_d' ]                                       reference velocity (m/s, m/s, rad/s)

**Reward** ``-mean((z1 / b1)^2) - action_cost * mean(a^2)`` with ``z1 = [x - x_d, y - y_d,
wrap(psi - psi_d)]`` and ``b1`` the bounds of the scenario's controller section (the paper's
``[4.6, 0.57, 0.14]``).

**Termination**: when ``|z1_i| >= b1_i`` for some ``i`` (leaving the constraint set of the paper);
off with ``terminate_on_constraint=False``. Every step outside the set also adds
``-constraint_penalty`` to the reward (so the terminating step carries it).
**Truncation**: after ``max_episode_steps`` steps (default ``round(duration / dt)``).

**Reset**: the scenario's initial state plus ``init_noise * N(0, 1)`` per component (default no
noise), at ``t = 0``; with ``randomize_disturbance`` (default) each episode draws a new seed offset
for a seeded disturbance (see :class:`usvdyn.PlantBatch`) from the environment's ``np_random``.

:class:`TrackingVectorEnv` runs ``num_envs`` of these on one :class:`usvdyn.PlantBatch` with no
Python loop over sub-environments in ``step``; it autoresets in gymnasium's default
``NEXT_STEP`` mode (the step after an episode ends resets that sub-environment and ignores its
action), exactly as ``SyncVectorEnv`` over :class:`TrackingEnv` with the same seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from ._fields import as_float, as_int, bad
from .plant import PlantBatch
from .scenario import Scenario, _TimeReference

__all__ = ["TrackingEnv", "TrackingVectorEnv"]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]


class _Tracker:
    """Both environments' state: a :class:`PlantBatch` of ``n`` vessels with the tracking task of
    the core (``usv_dyn::task``: action scaling, observation, reward, constraint flag)."""

    def __init__(
        self,
        n: int,
        scenario: Scenario | None,
        *,
        max_episode_steps: int | None,
        action_cost: float,
        constraint_penalty: float,
        terminate_on_constraint: bool,
        init_noise: float | Sequence[float],
        randomize_disturbance: bool,
        threads: int | None,
    ) -> None:
        scenario = Scenario.paper() if scenario is None else scenario
        if not isinstance(scenario, Scenario):
            raise bad("scenario", scenario, "must be a usvdyn.Scenario")
        if not isinstance(scenario.reference, _TimeReference):
            raise bad("reference", scenario.reference, "the tracking environment needs a reference of time only")
        self.scenario = scenario
        steps = round(scenario.duration / scenario.dt)
        limit = steps if max_episode_steps is None else max_episode_steps
        self.max_steps = as_int("max_episode_steps", limit, minimum=1)
        self.terminate = bool(terminate_on_constraint)
        noise = np.broadcast_to(np.asarray(init_noise, dtype=np.float64), (6,)).copy()
        if not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise bad("init_noise", init_noise, "must be one or six finite numbers >= 0")
        self.noise = noise
        self.randomize = bool(randomize_disturbance)
        self.batch = PlantBatch(n, scenario, threads=threads)
        cost, penalty = as_float("action_cost", action_cost), as_float("constraint_penalty", constraint_penalty)
        self.batch._core.set_task(cost, penalty)
        self.x0 = np.array([*scenario.initial.eta, *scenario.initial.nu], dtype=np.float64)
        self.elapsed = np.zeros(n, dtype=np.int64)

    def reset_rows(self, index: npt.NDArray[np.intp], rngs: Sequence[np.random.Generator]) -> None:
        """Reset the vessels ``index``, drawing from ``rngs[k]`` for vessel ``index[k]``."""
        x = np.tile(self.x0, (len(index), 1))
        seeds: list[int] | None = [] if self.randomize else None
        for k, rng in enumerate(rngs):
            if np.any(self.noise > 0):
                x[k] += self.noise * rng.standard_normal(6)
            if seeds is not None:
                seeds.append(int(rng.integers(0, 2**32)))
        mask = np.zeros(self.batch.n, dtype=np.bool_)
        mask[index] = True
        self.batch.reset(mask, eta=x[:, :3], nu=x[:, 3:], t0=0.0, seeds=seeds)
        self.elapsed[index] = 0

    def observe(self) -> tuple[F32, F64]:
        """Observations ``(n, 9)`` and ``z1`` ``(n, 3)`` at the vessels' current states."""
        return self.batch._core.task_observe()

    def step(self, actions: npt.ArrayLike) -> tuple[F32, F64, npt.NDArray[np.bool_], npt.NDArray[np.bool_], F64]:
        a = np.ascontiguousarray(np.asarray(actions, dtype=np.float64).reshape(self.batch.n, 3))
        obs, reward, outside, z1 = self.batch._core.task_step(a, self.batch.dt)
        self.elapsed += 1
        terminated = outside if self.terminate else np.zeros(self.batch.n, dtype=np.bool_)
        truncated = (self.elapsed >= self.max_steps) & ~terminated
        return obs, reward, terminated, truncated, z1


def _spaces() -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=(9,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    return obs, act


class TrackingEnv(gymnasium.Env[Any, Any]):
    """Track the scenario's reference with ``tau`` chosen by an agent (see the module docs for
    observation, action, reward and termination)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        scenario: Scenario | None = None,
        *,
        max_episode_steps: int | None = None,
        action_cost: float = 0.01,
        constraint_penalty: float = 10.0,
        terminate_on_constraint: bool = True,
        init_noise: float | Sequence[float] = 0.0,
        randomize_disturbance: bool = True,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise bad("render_mode", render_mode, "no render modes are supported (plot a usvdyn.Run instead)")
        self._tracker = _Tracker(
            1,
            scenario,
            max_episode_steps=max_episode_steps,
            action_cost=action_cost,
            constraint_penalty=constraint_penalty,
            terminate_on_constraint=terminate_on_constraint,
            init_noise=init_noise,
            randomize_disturbance=randomize_disturbance,
            threads=1,
        )
        self.scenario = self._tracker.scenario
        self.observation_space, self.action_space = _spaces()
        self._ready = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[F32, dict[str, Any]]:
        super().reset(seed=seed)
        self._tracker.reset_rows(np.array([0]), [self.np_random])
        self._ready = True
        obs, z1 = self._tracker.observe()
        return obs[0], {"t": 0.0, "z1": z1[0]}

    def step(self, action: F32) -> tuple[F32, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            from .errors import StateError

            raise StateError("TrackingEnv.step before reset()")
        obs, reward, terminated, truncated, z1 = self._tracker.step(action)
        t = float(self._tracker.batch.t[0])
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), {"t": t, "z1": z1[0]}


class TrackingVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` tracking environments on one :class:`usvdyn.PlantBatch` (``threads`` as there),
    autoreset ``NEXT_STEP``. Sub-environment ``i`` reset with ``seed`` draws from
    ``np_random(seed + i)``, so it equals ``SyncVectorEnv`` over :class:`TrackingEnv`."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        scenario: Scenario | None = None,
        *,
        max_episode_steps: int | None = None,
        action_cost: float = 0.01,
        constraint_penalty: float = 10.0,
        terminate_on_constraint: bool = True,
        init_noise: float | Sequence[float] = 0.0,
        randomize_disturbance: bool = True,
        threads: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise bad("render_mode", render_mode, "no render modes are supported")
        self.num_envs = as_int("num_envs", num_envs, minimum=1, maximum=10_000_000)
        self._tracker = _Tracker(
            self.num_envs,
            scenario,
            max_episode_steps=max_episode_steps,
            action_cost=action_cost,
            constraint_penalty=constraint_penalty,
            terminate_on_constraint=terminate_on_constraint,
            init_noise=init_noise,
            randomize_disturbance=randomize_disturbance,
            threads=threads,
        )
        self.scenario = self._tracker.scenario
        self.single_observation_space, self.single_action_space = _spaces()
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[F32, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise bad("seed", f"{len(seeds)} seeds", f"must be one int or one seed per sub-environment ({n})")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._tracker.reset_rows(np.arange(n), self._rngs)
        self._autoreset[:] = False
        obs, z1 = self._tracker.observe()
        return obs, {"t": self._tracker.batch.t, "z1": z1}

    def step(self, actions: F32) -> tuple[F32, F64, npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        if not self._rngs:
            from .errors import StateError

            raise StateError("TrackingVectorEnv.step before reset()")
        tr = self._tracker
        done = self._autoreset
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3).copy()
        index = np.flatnonzero(done)
        if len(index):
            # NEXT_STEP autoreset: these sub-environments are reset now and their actions ignored.
            tr.reset_rows(index, [self._rngs[i] for i in index])
            start = tr.batch.state[index]
            a[index] = 0.0
        obs, reward, terminated, truncated, z1 = tr.step(a)
        if len(index):
            # The batch stepped every vessel: put the reset ones back at their start.
            mask = np.zeros(self.num_envs, dtype=np.bool_)
            mask[index] = True
            tr.batch.reset(mask, eta=start[:, :3], nu=start[:, 3:], t0=0.0)
            tr.elapsed[index] = 0
            obs_r, z1_r = tr.observe()
            obs[index], z1[index] = obs_r[index], z1_r[index]
            reward[index] = 0.0
            terminated[index] = False
            truncated[index] = False
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, {"t": tr.batch.t, "z1": z1}


gymnasium.register(
    id="usvdyn/Tracking-v0",
    entry_point="usvdyn.gym:TrackingEnv",
    vector_entry_point="usvdyn.gym:TrackingVectorEnv",
)
