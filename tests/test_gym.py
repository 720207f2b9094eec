"""Gymnasium environments on the engine's plant (extra ``[rl]``)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import usvdyn  # noqa: E402
import usvdyn.gym  # noqa: E402
from usvdyn.gym import TrackingEnv, TrackingVectorEnv  # noqa: E402

SCENARIO = usvdyn.Scenario.paper(
    dt=0.05, duration=10.0, disturbance=usvdyn.GaussMarkovDisturbance(seed=1, h_m=5.0, sigma=(3.0, 3.0, 1.0))
)
STABLE = dataclasses.replace(SCENARIO, vessel=usvdyn.Vessel.skjetne2004())


def test_the_single_environment_passes_gymnasiums_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(TrackingEnv(SCENARIO), skip_render_check=True)
    # The only advice it gives: the observation box is unbounded (errors have no a-priori bound).
    others = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not others, others


def test_registered_and_made_by_id() -> None:
    env = gymnasium.make("usvdyn/Tracking-v0", scenario=STABLE)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9,) and obs.dtype == np.float32
    vec = gymnasium.make_vec("usvdyn/Tracking-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario=STABLE)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 9)


def test_observation_and_reward_are_what_the_docs_say() -> None:
    env = TrackingEnv(STABLE, action_cost=0.5, randomize_disturbance=False)
    obs, info = env.reset(seed=0)
    eta, nu = np.array(STABLE.initial.eta), np.array(STABLE.initial.nu)
    ref = STABLE.reference.sample(0.0)
    c, s = np.cos(eta[2]), np.sin(eta[2])
    jt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    z1 = eta - ref.pos
    expected = np.concatenate([(jt @ z1)[:2], [z1[2]], nu - jt @ ref.vel, jt @ ref.vel])
    np.testing.assert_allclose(obs, expected.astype(np.float32), rtol=1e-6)
    np.testing.assert_allclose(info["z1"], z1)
    # One step with a known action: reward = -mean((z1/b1)^2) - action_cost mean(a^2).
    a = np.array([0.5, -0.2, 0.1], dtype=np.float32)
    obs, reward, terminated, truncated, info = env.step(a)
    b1 = np.array(STABLE.controller.b1)
    expect = -np.mean((info["z1"] / b1) ** 2) - 0.5 * np.mean(a.astype(np.float64) ** 2)
    assert reward == pytest.approx(expect, rel=1e-12)
    assert not terminated and not truncated
    # tau = a * tau_max was applied (through the plant's own saturation, which it respects).
    plant = usvdyn.Plant(STABLE)
    plant.reset()
    plant.step(a.astype(np.float64) * np.array(STABLE.saturation.tau_max))
    np.testing.assert_allclose(info["z1"][:2], plant.eta[:2] - STABLE.reference.sample(0.05).pos[:2])


def test_leaving_the_constraint_set_terminates_with_a_penalty() -> None:
    env = TrackingEnv(STABLE, constraint_penalty=7.0)
    env.reset(seed=0)
    for _ in range(400):
        _, reward, terminated, _, info = env.step(np.array([1.0, -1.0, 1.0], dtype=np.float32))
        if terminated:
            break
    assert terminated, "full thrust sideways leaves |z1| < b1"
    assert np.any(np.abs(info["z1"]) >= np.array(STABLE.controller.b1))
    assert reward < -7.0


def test_truncation_after_max_episode_steps() -> None:
    env = TrackingEnv(STABLE, max_episode_steps=5, terminate_on_constraint=False)
    env.reset(seed=0)
    flags = [env.step(np.zeros(3, dtype=np.float32))[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]


def test_the_vector_env_equals_sync_vector_env_over_the_single_one() -> None:
    n = 8
    sync = gymnasium.vector.SyncVectorEnv([lambda: TrackingEnv(SCENARIO, init_noise=0.05) for _ in range(n)])
    vec = TrackingVectorEnv(n, SCENARIO, init_noise=0.05)
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    o1, _ = sync.reset(seed=11)
    o2, _ = vec.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ended = 0
    for k in range(200):
        a = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        r1, r2 = sync.step(a), vec.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
        ended += int(np.sum(r1[2] | r1[3]))
    assert ended > 10, "autoreset was exercised"


def test_bad_inputs() -> None:
    env = TrackingEnv(STABLE)
    with pytest.raises(usvdyn.StateError):
        env.step(np.zeros(3, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(usvdyn.InvalidParameterError, match=r"action\[1\]"):
        env.step(np.array([0.0, np.nan, 0.0], dtype=np.float32))
    unlimited = dataclasses.replace(STABLE, saturation=usvdyn.Saturation(tau_max=(np.inf, 1.0, 1.0)))
    with pytest.raises(usvdyn.InvalidParameterError, match=r"tau_max\[0\]"):
        TrackingEnv(unlimited)
    with pytest.raises(usvdyn.InvalidParameterError, match="init_noise"):
        TrackingEnv(STABLE, init_noise=-1.0)
    with pytest.raises(usvdyn.InvalidParameterError, match="num_envs"):
        TrackingVectorEnv(0, STABLE)
    vec = TrackingVectorEnv(2, STABLE)
    with pytest.raises(usvdyn.InvalidParameterError, match="seed"):
        vec.reset(seed=[1, 2, 3])
