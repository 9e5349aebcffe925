"""The hand-written baselines of the paper (Section III-C) and the oracle."""

from __future__ import annotations

import math

from . import _gridnav
from ._env import GridNavEnv


def _core(env):
    inner = getattr(env, "unwrapped", env)
    if not isinstance(inner, GridNavEnv):
        raise TypeError(f"a gridnav policy acts on a GridNavEnv, not {type(inner).__name__}")
    return inner._core


class _Baseline:
    """A policy computed in Rust from the environment's mental map."""

    def __init__(self, name: str):
        self._baseline = _gridnav.Baseline(name)

    @property
    def name(self) -> str:
        """The name ``cargo xtask`` uses for this policy."""
        return self._baseline.name

    def act(self, env) -> int:
        """The action for ``env``'s current step (a :class:`GridNavEnv`, wrapped or not)."""
        return self._baseline.act(_core(env))

    __call__ = act

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class WeightedPolicy(_Baseline):
    """The weighted policy (Eqs. 3-6): ``theta > 0`` favours known targets, ``theta < 0``
    unobserved cells; ``theta = 1`` is the teacher of the learned policy."""

    def __init__(self, theta: float = 1.0):
        if isinstance(theta, bool) or not isinstance(theta, (int, float)):
            raise TypeError(f"theta must be a number, not {type(theta).__name__}")
        if not math.isfinite(theta):
            raise ValueError(f"theta must be finite, not {theta}")
        super().__init__(f"weighted:{float(theta)!r}")


class GreedyPolicy(_Baseline):
    """Towards the nearest known target if there is one, else the nearest unobserved cell."""

    def __init__(self):
        super().__init__("greedy")


class OraclePolicy(_Baseline):
    """The lower bound: the shortest route on the true map (it reads the ground truth)."""

    def __init__(self):
        super().__init__("oracle")


def run_episode(env, policy, seed: int) -> dict:
    """Runs ``policy`` on ``env``'s episode ``seed`` to its end; returns what
    ``cargo xtask run --json`` prints: ``steps``, ``terminated``, ``truncated``, ``path`` (the
    agent's cell before the first step and after each) and ``cleared`` (targets in the order
    they were cleared, the true target last)."""
    _, info = env.reset(seed=seed)
    path = [list(info["agent"])]
    cleared = []
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(policy(env))
        total += reward
        path.append(list(info["agent"]))
        if info["cleared"] is not None:
            cleared.append(list(info["cleared"]))
        if info["found_true_target"]:
            cleared.append(list(info["agent"]))
        if terminated or truncated:
            return {
                "seed": seed,
                "steps": info["steps"],
                "terminated": terminated,
                "truncated": truncated,
                "total_reward": total,
                "path": path,
                "cleared": cleared,
            }
