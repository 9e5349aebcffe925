"""gridnav.sb3.VecEnv behind stable-baselines3's VecEnv: the environments of DummyVecEnv step
for step (until their first automatic reset, whose seeds SB3 draws itself), same-step
autoreset with the terminal observation, SB3's env checker on the environment, and PPO
running on it with both policies. Skipped where stable-baselines3 is not installed."""

from __future__ import annotations

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import gridnav  # noqa: E402
from gridnav.sb3 import VecEnv  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402


@pytest.mark.parametrize("observation", ["uint8", "normalized", "layers"])
def test_sb3s_env_checker_passes(observation):
    check_env(gridnav.GridNavEnv("detection", observation=observation), warn=True)


def test_it_steps_as_dummyvecenv_and_resets_on_the_same_step():
    n, horizon = 4, 40
    ours = VecEnv(n, "sweep", max_steps=horizon)
    theirs = DummyVecEnv([lambda: gridnav.GridNavEnv("sweep", observation="uint8", max_steps=horizon)] * n)
    ours.seed(100)
    theirs.seed(100)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    for step in range(horizon):
        actions = rng.integers(0, 4, n)
        o, r, d, infos = ours.step(actions)
        o2, r2, d2, infos2 = theirs.step(actions)
        np.testing.assert_array_equal(r, r2)
        np.testing.assert_array_equal(d, d2)
        for a, b in zip(infos, infos2):
            assert a["steps"] == b["steps"] and a["agent"] == tuple(b["agent"])
            assert a.get("TimeLimit.truncated") == b.get("TimeLimit.truncated")
            if "terminal_observation" in b:
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
        if d.any():
            break
        np.testing.assert_array_equal(o, o2)
    assert d.all() and all(i["TimeLimit.truncated"] for i in infos), "every episode truncated at max_steps"
    # Reset on the same step: the returned observations start new episodes (seed + n).
    assert [i["steps"] for i in ours._infos()] == [0] * n
    assert [i["seed"] for i in ours._infos()] == [100 + n + k for k in range(n)]
    first = gridnav.GridNavEnv("sweep", observation="uint8", max_steps=horizon).reset(seed=100 + n)[0]
    np.testing.assert_array_equal(o[0], first)


@pytest.mark.parametrize("policy, observation", [("CnnPolicy", "uint8"), ("MlpPolicy", "uint8"), ("MlpPolicy", "normalized")])
def test_ppo_learns_on_it_without_extra_arguments(policy, observation):
    env = VecEnv(4, "sweep", observation=observation, max_steps=64)
    model = sb3.PPO(policy, env, n_steps=32, batch_size=64, n_epochs=1, seed=0, verbose=0)
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (4,)


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="num_envs"):
        VecEnv(0)
    with pytest.raises(ValueError, match="observation"):
        VecEnv(2, observation="rgb")
    env = VecEnv(2)
    env.reset()
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.int64))
