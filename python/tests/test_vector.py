"""The vector environment equals single environments with next-step autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gridnav


@pytest.mark.parametrize("copy", [True, False])
def test_vector_env_equals_single_envs_with_next_step_autoreset(copy):
    n, seed = 3, 100
    # a short max_steps so that every environment ends and autoresets several times
    vector = gridnav.VectorEnv(n, "sweep", copy=copy)
    singles = [gridnav.GridNavEnv("sweep") for _ in range(n)]
    obs, infos = vector.reset(seed=seed)
    episodes = [0] * n
    ended = [False] * n
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        assert tuple(infos["agent"][i]) == info["agent"]
    policy = gridnav.WeightedPolicy(1.0)
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(900):
        actions = np.array(
            [policy(env) if rng.random() < 0.9 else int(rng.integers(4)) for env in singles]
        )
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:
                episodes[i] += 1
                resets += 1
                o, info = env.reset(seed=seed + i + episodes[i] * n)
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(int(actions[i]))
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
            assert tuple(infos["agent"][i]) == info["agent"] and infos["steps"][i] == info["steps"]
            ended[i] = te or tr
    assert resets >= n, "every environment should have autoreset at least once"


def test_spaces_and_metadata():
    vector = gridnav.VectorEnv(4)
    assert vector.observation_space.shape == (4, 6, 64, 64)
    assert vector.single_action_space == gym.spaces.Discrete(4)
    assert vector.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = vector.reset(seed=0)
    assert vector.observation_space.contains(obs)
    obs, *_ = vector.step(vector.action_space.sample())
    assert vector.observation_space.contains(obs)


def test_copy_false_returns_the_shared_buffer_and_copy_true_does_not():
    shared = gridnav.VectorEnv(2, copy=False)
    first, _ = shared.reset(seed=0)
    second, *_ = shared.step(np.array([0, 1]))
    assert first is second
    copied = gridnav.VectorEnv(2)
    first, _ = copied.reset(seed=0)
    second, *_ = copied.step(np.array([0, 1]))
    assert first is not second


def test_gym_make_vec_uses_the_rust_vector_env():
    vector = gym.make_vec("gridnav/Detection-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(vector.unwrapped, gridnav.VectorEnv)
