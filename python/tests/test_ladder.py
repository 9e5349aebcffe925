"""The ladder's registered ids and the waypoint actions, in the single, vector and SB3 adapters."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gridnav


@pytest.mark.parametrize("env_id", list(gridnav.ENV_IDS))
def test_every_registered_id_makes_its_scenario(env_id):
    env = gym.make(env_id)
    side = {"16": 16, "32": 32}.get(env_id.split("-")[0][-2:], 64)
    assert env.unwrapped.rows == env.unwrapped.cols == side
    obs, info = env.reset(seed=3)
    assert obs.shape == (6, side, side)
    assert env.action_space == gym.spaces.Discrete(4)


@pytest.mark.parametrize("env_id", ["gridnav/Find16-v0", "gridnav/Search16-v0"])
def test_gymnasiums_checker_passes_with_waypoints(env_id):
    env = gym.make(env_id, actions="waypoints").unwrapped
    assert env.action_space == gym.spaces.Discrete(16)
    check_env(env, skip_render_check=True)


def test_a_waypoint_walks_several_steps_and_sums_their_rewards():
    env = gridnav.GridNavEnv("search-16", actions="waypoints")
    rng = np.random.default_rng(0)
    for seed in range(20):
        _, info = env.reset(seed=seed)
        steps = 0
        while True:
            _, reward, terminated, truncated, info = env.step(int(rng.integers(16)))
            assert info["walked"] >= 1
            assert reward == -info["walked"]  # -1 a step on every rung
            steps += info["walked"]
            assert info["steps"] == steps
            if terminated or truncated:
                break
        assert steps <= env.max_steps


def test_the_vector_env_walks_waypoints_as_single_envs_do():
    n, seed = 3, 40
    vector = gridnav.VectorEnv(n, "search-16", actions="waypoints")
    singles = [gridnav.GridNavEnv("search-16", actions="waypoints") for _ in range(n)]
    obs, _ = vector.reset(seed=seed)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
    rng = np.random.default_rng(2)
    episodes, ended = [0] * n, [False] * n
    for _ in range(60):
        actions = rng.integers(16, size=n)
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:
                episodes[i] += 1
                o, _ = env.reset(seed=seed + i + episodes[i] * n)
                r, te, tr, walked = 0.0, False, False, 0
            else:
                o, r, te, tr, info = env.step(int(actions[i]))
                walked = info["walked"]
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], terminated[i], truncated[i], infos["walked"][i]) == (r, te, tr, walked)
            ended[i] = te or tr


def test_bad_action_sets_and_waypoints_are_refused():
    with pytest.raises(ValueError, match="'steps' or 'waypoints'"):
        gridnav.GridNavEnv("find-16", actions="jumps")
    env = gridnav.GridNavEnv("find-16", actions="waypoints")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="0..15"):
        env.step(16)
    vector = gridnav.VectorEnv(2, "find-16", actions="waypoints")
    vector.reset(seed=0)
    with pytest.raises(ValueError, match="0..15"):
        vector.step(np.array([0, 16]))


def test_sb3_vec_env_takes_waypoints():
    pytest.importorskip("stable_baselines3")
    from gridnav.sb3 import VecEnv

    env = VecEnv(4, scenario="find-16", actions="waypoints")
    assert env.action_space.n == 16
    env.seed(5)
    env.reset()
    walked = 0
    for _ in range(30):
        _, rewards, dones, infos = env.step(np.arange(4) % 16)
        assert all(info["walked"] >= 1 for info in infos)
        assert np.allclose(rewards, [-info["walked"] for info in infos])
        walked += sum(info["walked"] for info in infos)
    assert walked > 30 * 4  # walks are longer than a step


def test_the_window_is_the_egocentric_observation_around_the_agent():
    env = gridnav.GridNavEnv("find-16", observation="window")
    ego = gridnav.GridNavEnv("find-16", observation="egocentric")
    assert env.observation_space.shape == (6, 7, 7)
    obs, _ = env.reset(seed=300000)
    ref, _ = ego.reset(seed=300000)
    for a in [0, 3, 3, 1, 2, 0, 0, 3]:
        np.testing.assert_array_equal(obs, ref[:, 12:19, 12:19])
        assert obs[5, 3, 3] == 1.0 and env.observation_space.contains(obs)
        obs, _, terminated, truncated, _ = env.step(a)
        ref, *_ = ego.step(a)
        if terminated or truncated:
            break
    batch, _ = gridnav.VectorEnv(2, "find-16", observation="window").reset(seed=300000)
    assert batch.shape == (2, 6, 7, 7)
    np.testing.assert_array_equal(batch[0], env.reset(seed=300000)[0])


def test_the_egocentric_observation_is_the_normalized_one_centred_on_the_agent():
    env = gridnav.GridNavEnv("search-16", observation="egocentric")
    plain = gridnav.GridNavEnv("search-16", observation="normalized")
    assert env.observation_space.shape == (6, 31, 31)
    rng = np.random.default_rng(4)
    obs, info = env.reset(seed=9)
    ref, _ = plain.reset(seed=9)
    for _ in range(40):
        r, c = info["agent"]
        assert obs[5, 15, 15] == 1.0 and obs[5].sum() == 1.0  # the agent at the centre
        np.testing.assert_array_equal(obs[:, 15 - r : 31 - r, 15 - c : 31 - c], ref)
        outside = np.ones((31, 31), dtype=bool)
        outside[15 - r : 31 - r, 15 - c : 31 - c] = False
        assert not obs[:, outside].any()  # beyond the map: a known wall in every layer
        assert env.observation_space.contains(obs)
        a = int(rng.integers(4))
        obs, _, terminated, truncated, info = env.step(a)
        ref, *_ = plain.step(a)
        if terminated or truncated:
            break
    vector = gridnav.VectorEnv(3, "search-16", observation="egocentric")
    batch, _ = vector.reset(seed=9)
    first, _ = gridnav.GridNavEnv("search-16", observation="egocentric").reset(seed=9)
    assert batch.shape == (3, 6, 31, 31)
    np.testing.assert_array_equal(batch[0], first)
