"""Many environments stepped together inside Rust, on all cores."""

from __future__ import annotations

import numpy as np
import gymnasium
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import _checks, _gridnav
from ._env import observation_space

try:  # Gymnasium >= 1.1 names its autoreset modes
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP = AutoresetMode.NEXT_STEP
except ImportError:  # pragma: no cover - Gymnasium 1.0
    _NEXT_STEP = "NextStep"


class VectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` gridnav environments of one scenario, stepped in parallel in Rust.

    Observations of all environments are written straight into one ``float32
    (num_envs, 6, rows, cols)`` array, with no Python loop per environment. Autoreset follows
    Gymnasium 1.x's next-step mode: the step that ends an episode returns its last
    observation; the next step resets that environment (its action is ignored, its reward is
    0, ``terminated`` and ``truncated`` are False).

    ``reset(seed=S)`` starts environment ``i`` on episode seed ``S + i`` (the episode
    ``GridNavEnv.reset(seed=S + i)`` starts); its ``k``-th automatic reset uses
    ``S + i + k * num_envs``. With ``copy=False`` the returned observation array is the
    vector's own buffer, overwritten by the next step (faster; copy it to keep it).

    ``infos`` has ``agent`` (``int64 (num_envs, 2)``), ``steps`` (this episode's step
    count) and ``found_true_target``, each with Gymnasium's ``_key`` mask.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8, "autoreset_mode": _NEXT_STEP}

    def __init__(self, num_envs: int, scenario="detection", render_mode=None, copy: bool = True):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer, not {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self._core = _gridnav.VectorCore(int(num_envs), _checks.scenario_name(scenario))
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.copy = bool(copy)
        probe = _gridnav.Core(_checks.scenario_name(scenario))
        rows, cols, max_steps = probe.rows, probe.cols, probe.max_steps
        self.single_observation_space = observation_space(rows, cols, max_steps)
        self.single_action_space = spaces.Discrete(4)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self._observations = np.zeros((n, 6, rows, cols), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._agents = np.zeros((n, 4), dtype=np.int64)
        self._mask = np.ones(n, dtype=np.bool_)
        self._started = False

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        elif isinstance(seed, (list, tuple)):
            raise TypeError("seed must be one integer S (environment i gets S + i), not a list")
        else:
            seed = _checks.seed(seed)
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(seed)
        self._fresh_buffer()
        self._core.reset(seed, self._observations, self._agents)
        self._started = True
        return self._observations, self._infos()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if not np.issubdtype(actions.dtype, np.integer):
            raise TypeError(f"actions must be integers in 0..3, not {actions.dtype}")
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), not {actions.shape}")
        if actions.size and (actions.min() < 0 or actions.max() > 3):
            raise ValueError("actions must be 0 (up), 1 (down), 2 (left) or 3 (right)")
        self._fresh_buffer()
        self._core.step(
            np.ascontiguousarray(actions, dtype=np.int64),
            self._observations,
            self._rewards,
            self._terminated,
            self._truncated,
            self._agents,
        )
        return (
            self._observations,
            self._output(self._rewards),
            self._output(self._terminated),
            self._output(self._truncated),
            self._infos(),
        )

    def render(self):
        """The scenes of every environment (``render_mode="rgb_array"``), a tuple of
        ``uint8 (height, width, 3)`` pictures."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._core.render(i) for i in range(self.num_envs))

    def _fresh_buffer(self):
        # With copy=True every call writes into a new array (one write, no copy afterwards),
        # so that observations handed out earlier stay as they were.
        if self.copy:
            self._observations = np.empty_like(self._observations)

    def _output(self, array):
        return array.copy() if self.copy else array

    def _infos(self) -> dict:
        agents = self._agents
        return {
            "agent": agents[:, :2].copy(),
            "_agent": self._mask.copy(),
            "steps": agents[:, 2].copy(),
            "_steps": self._mask.copy(),
            "found_true_target": agents[:, 3].astype(np.bool_),
            "_found_true_target": self._mask.copy(),
        }
