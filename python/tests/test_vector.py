"""The vector environment equals single environments with next-step autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gridnav


@pytest.mark.parametrize("copy", [True, False])
def test_vector_env_equals_single_envs_with_next_step_autoreset(copy):
    n, seed = 3, 100
    # a short max_steps so that every environment ends, by truncation as well as by its goal,
    # and autoresets several times
    vector = gridnav.VectorEnv(n, "sweep", copy=copy, max_steps=300)
    singles = [gridnav.GridNavEnv("sweep", max_steps=300) for _ in range(n)]
    obs, infos = vector.reset(seed=seed)
    episodes = [0] * n
    ended = [False] * n
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        assert tuple(infos["agent"][i]) == info["agent"]
        assert infos["seed"][i] == info["seed"] and infos["detections"][i] == info["detections"]
    policy = gridnav.WeightedPolicy(1.0)
    rng = np.random.default_rng(1)
    resets, truncations, goals = 0, 0, 0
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
            assert infos["seed"][i] == info["seed"] and infos["detections"][i] == info["detections"]
            assert infos["moved"][i] == info.get("moved", False)
            assert infos["cleared"][i] == info.get("cleared")
            assert infos["found_true_target"][i] == info.get("found_true_target", False)
            truncations += bool(tr)
            goals += bool(te)
            ended[i] = te or tr
    assert resets >= n, "every environment should have autoreset at least once"
    assert truncations >= 1 and goals >= 1, (truncations, goals)


def test_a_seed_list_starts_each_environment_on_its_own_seed():
    vector = gridnav.VectorEnv(2, "detection")
    obs, infos = vector.reset(seed=[7, 3])
    for i, s in enumerate([7, 3]):
        o, _ = gridnav.GridNavEnv("detection").reset(seed=s)
        np.testing.assert_array_equal(obs[i], o)
    assert list(infos["seed"]) == [7, 3]
    with pytest.raises(ValueError, match="one seed per environment"):
        vector.reset(seed=[1, 2, 3])
    with pytest.raises(TypeError):
        vector.reset(seed=[1, "2"])


def test_keyword_settings_change_the_scenario_and_are_checked():
    env = gym.make("gridnav/Sweep-v0", max_steps=7)
    assert env.unwrapped.max_steps == 7
    env.reset(seed=1)
    for step in range(7):
        *_, terminated, truncated, _ = env.step(0)
        assert not terminated
        assert truncated == (step == 6)
    nested = gridnav.GridNavEnv("detection", detection={"false_alarm_peak": 0.5})
    assert '"false_alarm_peak":0.5' in nested._core.scenario_json().replace(" ", "")
    with pytest.raises(TypeError, match="unknown scenario setting 'max_step'"):
        gridnav.GridNavEnv("detection", max_step=7)
    with pytest.raises(TypeError, match="unknown setting detection.nope"):
        gridnav.GridNavEnv("detection", detection={"nope": 1})
    with pytest.raises(ValueError, match="max_steps"):
        gridnav.VectorEnv(2, "detection", max_steps=0)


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
    vector = gym.make_vec(
        "gridnav/Detection-v0", num_envs=2, vectorization_mode="vector_entry_point", max_steps=50
    )
    assert isinstance(vector.unwrapped, gridnav.VectorEnv)
    direct = gridnav.VectorEnv(2, "detection", max_steps=50)
    a, _ = vector.reset(seed=4)
    b, _ = direct.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    for _ in range(60):
        actions = np.array([1, 3])
        a, ra, ta, tra, _ = vector.step(actions)
        b, rb, tb, trb, _ = direct.step(actions)
        np.testing.assert_array_equal(a, b)
        assert (list(ra), list(ta), list(tra)) == (list(rb), list(tb), list(trb))
