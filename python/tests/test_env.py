"""The single environment: Gymnasium's checker, spaces, seeding against the CLI, rendering."""

from __future__ import annotations

import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gridnav
from conftest import ROOT, xtask, xtask_json


@pytest.mark.parametrize("env_id", ["gridnav/Detection-v0", "gridnav/Sweep-v0"])
def test_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_spaces_match_the_spec():
    env = gridnav.GridNavEnv("detection")
    assert env.action_space == gym.spaces.Discrete(4)
    assert env.observation_space.shape == (6, 64, 64)
    assert env.observation_space.dtype == np.float32
    assert gridnav.INPUT_LAYERS == ("M_O", "M_P", "M_t1", "M_t2", "M_T", "M_A")
    assert gridnav.ACTIONS == ("up", "down", "left", "right")


def test_every_observation_of_an_episode_lies_in_the_space():
    env = gridnav.GridNavEnv("detection")
    obs, info = env.reset(seed=11)
    policy = gridnav.WeightedPolicy(-1.0)
    rng = np.random.default_rng(0)
    for _ in range(600):
        assert env.observation_space.contains(obs)
        # M_A is one-hot at the agent's cell
        assert obs[5].sum() == 1.0 and obs[5][info["agent"]] == 1.0
        action = policy(env) if rng.random() < 0.8 else int(rng.integers(4))
        obs, reward, terminated, truncated, info = env.step(action)
        assert isinstance(reward, float) and np.isfinite(reward)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        if terminated or truncated:
            obs, info = env.reset()


@pytest.mark.parametrize("seed", [0, 7, 2070])
def test_reset_seed_gives_the_map_of_the_cli(seed):
    env = gridnav.GridNavEnv("detection")
    env.reset(seed=seed)
    world = env.world()
    cli = xtask_json("map", "--scenario", "detection", "--seed", str(seed), "--json")
    assert world["cells"] == cli["cells"]
    assert list(world["agent"]) == cli["agent"]
    assert [list(t) for t in world["targets"]] == cli["targets"]
    assert list(world["true_target"]) == cli["true_target"]


def test_same_seed_same_episode_and_unseeded_resets_follow_the_seed():
    a, b = gridnav.GridNavEnv(), gridnav.GridNavEnv()
    seeds = []
    for env in (a, b):
        env.reset(seed=5)
        seeds.append([env.reset()[1]["seed"] for _ in range(3)])
    assert seeds[0] == seeds[1]
    assert len(set(seeds[0])) == 3
    a.reset(seed=9)
    b.reset(seed=9)
    for action in [0, 1, 2, 3] * 30:
        out_a, out_b = a.step(action), b.step(action)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:] == out_b[1:]


def test_a_scenario_file_is_accepted(tmp_path):
    env = gridnav.GridNavEnv("detection")
    path = tmp_path / "small.json"
    scenario = __import__("json").loads(env.unwrapped._core.scenario_json())
    scenario["max_steps"] = 5
    path.write_text(__import__("json").dumps(scenario))
    small = gridnav.GridNavEnv(path)
    small.reset(seed=1)
    truncated = False
    for _ in range(5):
        _, _, terminated, truncated, _ = small.step(0)
        if terminated:
            break
    assert truncated or terminated


def test_rgb_array_is_the_picture_of_cargo_xtask_render(tmp_path):
    pil = pytest.importorskip("PIL.Image")
    env = gridnav.GridNavEnv("detection", render_mode="rgb_array")
    env.reset(seed=4)
    picture = env.render()
    assert picture.dtype == np.uint8 and picture.ndim == 3 and picture.shape[2] == 3
    out = tmp_path / "scene.png"
    xtask("render", "--scenario", "detection", "--seed", "4", "--out", str(out))
    np.testing.assert_array_equal(picture, np.asarray(pil.open(out).convert("RGB")))
    # the picture follows the episode
    env.step(gridnav.WeightedPolicy(1.0)(env))
    assert not np.array_equal(env.render(), picture)
    assert gridnav.GridNavEnv().render() is None


def test_ansi_is_the_text_of_cargo_xtask_map():
    env = gridnav.GridNavEnv("detection", render_mode="ansi")
    env.reset(seed=4)
    text = env.render()
    cli = xtask("map", "--scenario", "detection", "--seed", "4").splitlines()
    # the CLI's first line names the scenario and counts; then the legend and the two panels
    assert text.splitlines()[1:] == cli[1:]
    assert text.startswith("seed 4 step 0")
    env.step(gridnav.WeightedPolicy(1.0)(env))
    assert env.render().startswith("seed 4 step 1") and env.render() != text
    vector = gridnav.VectorEnv(2, "detection", render_mode="ansi")
    vector.reset(seed=4)
    assert vector.render()[0] == text
    with pytest.raises(ValueError, match="render_mode"):
        gridnav.GridNavEnv(render_mode="window")


def test_human_mode_shows_each_step_in_a_window_at_render_fps(monkeypatch):
    pygame = pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # a window without a display
    env = gridnav.GridNavEnv("detection", render_mode="human")
    picture = gridnav.GridNavEnv("detection", render_mode="rgb_array")
    env.reset(seed=4)
    picture.reset(seed=4)
    assert env._window.is_open
    start = time.perf_counter()
    for action in (1, 1, 3, 3):
        env.step(action)
        picture.step(action)
        shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
        np.testing.assert_array_equal(shown, picture.render())
    # Four frames after the reset's, at most 8 a second: at least 4 / 8 s.
    assert time.perf_counter() - start >= 4 / env.metadata["render_fps"] - 0.02
    env.close()
    assert not env._window.is_open
