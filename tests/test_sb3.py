"""stable-baselines3 VecEnv (extra ``[sb3]``; skipped where it is not installed: it brings torch)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")
sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

import usvdyn  # noqa: E402
from usvdyn.gym import TrackingEnv  # noqa: E402
from usvdyn.sb3 import TrackingVecEnv  # noqa: E402


def test_the_single_env_passes_sb3s_checker() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(TrackingEnv(), warn=True)
    # SB3 advises normalising observations; the box is unbounded (errors have no a-priori bound).
    others = [str(w.message) for w in caught if "infinity" not in str(w.message) and "normaliz" not in str(w.message)]
    assert not others, others


def test_equals_dummy_vec_env_over_the_single_env() -> None:
    n = 6
    dummy = DummyVecEnv([lambda: TrackingEnv(max_episode_steps=40) for _ in range(n)])
    ours = TrackingVecEnv(n, max_episode_steps=40)
    assert ours.num_envs == n and ours.observation_space == dummy.observation_space
    assert ours.action_space == dummy.action_space
    dummy.seed(5)
    ours.seed(5)
    np.testing.assert_array_equal(dummy.reset(), ours.reset())
    rng = np.random.default_rng(0)
    ended = truncated = 0
    for k in range(200):
        a = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        o1, r1, d1, i1 = dummy.step(a)
        o2, r2, d2, i2 = ours.step(a)
        np.testing.assert_array_equal(o1, o2, err_msg=f"step {k}")
        np.testing.assert_array_equal(r1, r2)
        assert r2.dtype == r1.dtype == np.float32
        np.testing.assert_array_equal(d1, d2)
        for a1, a2 in zip(i1, i2, strict=True):
            assert a1["TimeLimit.truncated"] == a2["TimeLimit.truncated"]
            assert ("terminal_observation" in a1) == ("terminal_observation" in a2)
            if "terminal_observation" in a1:
                np.testing.assert_array_equal(a1["terminal_observation"], a2["terminal_observation"])
                assert a1["reason"] == a2["reason"]
                truncated += a2["TimeLimit.truncated"]
        ended += int(d1.sum())
    assert ended > 10 and truncated > 0, (ended, truncated)


def test_attributes_and_bad_inputs() -> None:
    env = TrackingVecEnv(3)
    assert env.get_attr("render_mode") == [None, None, None]
    assert env.get_attr("control_dt", indices=1) == [0.2]
    assert env.env_is_wrapped(VecMonitor) == [False] * 3
    with pytest.raises(AttributeError):
        env.get_attr("nope")
    with pytest.raises(usvdyn.InvalidParameterError, match="attr_name"):
        env.set_attr("control_dt", 0.1)
    with pytest.raises(usvdyn.InvalidParameterError, match="method_name"):
        env.env_method("reset")
    with pytest.raises(usvdyn.InvalidParameterError, match="autoreset_mode"):
        TrackingVecEnv(2, autoreset_mode="next_step")
    with pytest.raises(usvdyn.InvalidParameterError, match="control_dt"):
        TrackingVecEnv(2, control_dt=-1.0)
    with pytest.raises(usvdyn.StateError):
        env.step_wait()


def test_a_short_seeded_ppo_run_improves_on_its_first_rollouts() -> None:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    returns: list[float] = []

    class Returns(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            returns.extend(float(i["episode"]["r"]) for i in self.locals["infos"] if "episode" in i)
            return True

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a small MLP: one thread is fastest (and many times so on a loaded machine)
    try:
        env = VecMonitor(TrackingVecEnv(16))
        env.seed(0)
        model = PPO("MlpPolicy", env, n_steps=256, batch_size=512, learning_rate=1e-3, seed=0, device="cpu")
        model.learn(32_768, callback=Returns())
    finally:
        torch.set_num_threads(threads)
    # Random actions return about 20 of at most 300, the zero action 32; PPO passes 100 by 32k steps.
    first, last = np.mean(returns[:20]), np.mean(returns[-20:])
    assert last > first + 30, (first, last)
