"""gridnav: partially observable cave grid-worlds for exploration and target search.

The environment, its scenarios, the hand-written baselines and the teacher's label stream of
the gridnav Rust crates, behind Gymnasium's API::

    import gymnasium as gym
    import gridnav

    env = gym.make("gridnav/Detection-v0")
    obs, info = env.reset(seed=0)
    policy = gridnav.WeightedPolicy(theta=1.0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env))
        if terminated or truncated:
            break

Observations are the six network-input layers of the agent's mental map,
``[M_O, M_P, M_t1, M_t2, M_T, M_A]`` as ``float32 (6, rows, cols)``; actions are
``0`` up, ``1`` down, ``2`` left, ``3`` right.
"""

from __future__ import annotations

import gymnasium

from . import _gridnav
from ._controller import Controller, model_input
from ._env import GridNavEnv
from ._evaluate import evaluate
from ._labels import LabelStream
from ._policies import GreedyPolicy, OraclePolicy, WeightedPolicy, run_episode
from ._vector import VectorEnv

#: Names of the observation's layers, in order.
INPUT_LAYERS: tuple = tuple(_gridnav.INPUT_LAYERS)
#: Names of the actions, by index.
ACTIONS: tuple = tuple(_gridnav.ACTIONS)

__all__ = [
    "ACTIONS",
    "ENV_IDS",
    "Controller",
    "INPUT_LAYERS",
    "GreedyPolicy",
    "GridNavEnv",
    "LabelStream",
    "OraclePolicy",
    "VectorEnv",
    "WeightedPolicy",
    "evaluate",
    "model_input",
    "run_episode",
]


#: The registered Gymnasium ids and their scenarios: the paper's two and the ladder's rungs
#: (docs/ladder.md), smallest first. ``gym.make(ID, actions="waypoints")`` for waypoints.
ENV_IDS: dict = {
    "gridnav/Near16-v0": "near-16",
    "gridnav/Find16-v0": "find-16",
    "gridnav/Search16-v0": "search-16",
    "gridnav/Find32-v0": "find-32",
    "gridnav/Search32-v0": "search-32",
    "gridnav/Find64-v0": "find-64",
    "gridnav/Detection-v0": "detection",
    "gridnav/Sweep-v0": "sweep",
}


def _register() -> None:
    for env_id, scenario in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="gridnav._env:GridNavEnv",
                vector_entry_point="gridnav._vector:VectorEnv",
                kwargs={"scenario": scenario},
                # The environment truncates at its scenario's max_steps itself.
                max_episode_steps=None,
            )


_register()
