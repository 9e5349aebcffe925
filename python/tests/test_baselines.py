"""The baselines from Python walk the same episodes as `cargo xtask run`."""

from __future__ import annotations

import pytest

import gridnav
from conftest import xtask_json

CASES = [
    ("detection", "weighted", 1.0, lambda: gridnav.WeightedPolicy(1.0)),
    ("detection", "weighted", -0.5, lambda: gridnav.WeightedPolicy(-0.5)),
    ("detection", "greedy", None, gridnav.GreedyPolicy),
    ("detection", "oracle", None, gridnav.OraclePolicy),
    ("sweep", "weighted", 0.0, lambda: gridnav.WeightedPolicy(0.0)),
    ("sweep", "oracle", None, gridnav.OraclePolicy),
]


@pytest.mark.parametrize("scenario,kind,theta,make", CASES)
@pytest.mark.parametrize("seed", [1, 42])
def test_episode_equals_cargo_xtask_run(scenario, kind, theta, make, seed):
    args = ["run", "--scenario", scenario, "--policy", kind, "--seed", str(seed), "--json"]
    if theta is not None:
        args += ["--theta", str(theta)]
    cli = xtask_json(*args)
    env = gridnav.GridNavEnv(scenario)
    ours = gridnav.run_episode(env, make(), seed)
    assert ours["steps"] == cli["steps"]
    assert ours["terminated"] == cli["terminated"]
    assert ours["truncated"] == cli["truncated"]
    assert ours["path"] == cli["path"]
    assert ours["cleared"] == cli["cleared"]


def test_a_policy_replans_for_each_episode_and_each_env():
    oracle = gridnav.OraclePolicy()
    first = gridnav.run_episode(gridnav.GridNavEnv(), oracle, 3)
    other = gridnav.run_episode(gridnav.GridNavEnv(), oracle, 4)
    again = gridnav.run_episode(gridnav.GridNavEnv(), oracle, 3)
    assert first == again and first["path"] != other["path"]
    assert first["terminated"]


def test_policy_names():
    assert gridnav.WeightedPolicy(1.0).name == "weighted:1"
    assert gridnav.GreedyPolicy().name == "greedy"
    assert gridnav.OraclePolicy().name == "oracle"
