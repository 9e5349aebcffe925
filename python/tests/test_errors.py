"""Bad arguments raise clear Python exceptions, never crash the interpreter."""

from __future__ import annotations

import math

import numpy as np
import pytest

import gridnav


def test_bad_scenarios():
    with pytest.raises(ValueError, match="scenario"):
        gridnav.GridNavEnv("no-such-scenario")
    with pytest.raises(ValueError):
        gridnav.GridNavEnv("/nonexistent/scenario.toml")
    with pytest.raises(TypeError):
        gridnav.GridNavEnv(3)
    with pytest.raises(ValueError, match="render_mode"):
        gridnav.GridNavEnv(render_mode="window")


def test_bad_scenario_file_content(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("rows = -4\n")
    with pytest.raises(ValueError):
        gridnav.GridNavEnv(str(path))


def test_bad_actions_and_order_of_calls():
    env = gridnav.GridNavEnv()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for bad, error in [(4, ValueError), (-1, ValueError), (1.5, TypeError), ("up", TypeError), (True, TypeError)]:
        with pytest.raises(error):
            env.step(bad)
    env.step(np.int64(1))
    env.step(np.array(2))


def test_stepping_a_finished_episode_raises(tmp_path):
    env = gridnav.GridNavEnv()
    policy = gridnav.OraclePolicy()
    gridnav.run_episode(env, policy, 2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def test_bad_seeds():
    env = gridnav.GridNavEnv()
    with pytest.raises(ValueError):
        env.reset(seed=-1)
    with pytest.raises(ValueError):
        env.reset(seed=2**64)
    with pytest.raises(TypeError):
        env.reset(seed="zero")
    env.reset(seed=2**64 - 1)


def test_bad_policies():
    with pytest.raises(ValueError):
        gridnav.WeightedPolicy(math.nan)
    with pytest.raises(TypeError):
        gridnav.WeightedPolicy("1")
    with pytest.raises(TypeError, match="GridNavEnv"):
        gridnav.GreedyPolicy().act(object())
    with pytest.raises(RuntimeError, match="reset"):
        gridnav.GreedyPolicy().act(gridnav.GridNavEnv())


def test_bad_vector_arguments():
    with pytest.raises(ValueError):
        gridnav.VectorEnv(0)
    with pytest.raises(TypeError):
        gridnav.VectorEnv(2.0)
    vector = gridnav.VectorEnv(2)
    with pytest.raises(RuntimeError):
        vector.step(np.array([0, 0]))
    vector.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vector.step(np.array([0, 0, 0]))
    with pytest.raises(ValueError):
        vector.step(np.array([0, 7]))
    with pytest.raises(TypeError):
        vector.step(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="one seed per environment"):
        vector.reset(seed=[1, 2, 3])
    with pytest.raises(TypeError):
        vector.reset(seed=[1, 2.5])


def test_bad_label_stream_arguments():
    with pytest.raises(ValueError):
        gridnav.LabelStream(batch=0)
    with pytest.raises(ValueError):
        gridnav.LabelStream(workers=0)
    with pytest.raises(TypeError):
        gridnav.LabelStream(batch=2.5)
    with pytest.raises(ValueError):
        gridnav.LabelStream(seed=-3)


def test_a_missing_scenario_file_names_the_file_and_its_cause_once():
    with pytest.raises(ValueError) as caught:
        gridnav.GridNavEnv("/nonexistent/scenario.toml")
    message = str(caught.value)
    assert "/nonexistent/scenario.toml" in message
    assert message.count("No such file or directory") == 1, message
