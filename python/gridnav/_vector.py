"""Many environments stepped together inside Rust, on all cores."""

from __future__ import annotations

import numpy as np
import gymnasium
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from . import _checks, _gridnav, _observations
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
    ``GridNavEnv.reset(seed=S + i)`` starts), ``reset(seed=[s_0, ..., s_n-1])`` on ``s_i``;
    its ``k``-th automatic reset then uses the first seed plus ``k * num_envs``. With
    ``copy=False`` the returned observation array is the vector's own buffer, overwritten by
    the next step (faster; copy it to keep it). ``observation`` picks the variant as
    :class:`GridNavEnv`'s does (``"layers"``, ``"uint8"``, ``"normalized"``; the last two
    are new arrays at every step whatever ``copy`` says). Keyword ``settings`` change the
    scenario as :class:`GridNavEnv`'s do (``max_steps=500``).

    ``infos`` has the single environment's keys, each with Gymnasium's ``_key`` mask:
    ``agent`` (``int64 (num_envs, 2)``), ``steps`` (this episode's step count), ``seed``
    (the episode's seed, ``uint64``), ``detections`` (each environment's list of detected
    cells this step), ``moved``, ``cleared`` (the cell cleared this step, or ``None``) and
    ``found_true_target``.
    """

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 8, "autoreset_mode": _NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        scenario="detection",
        render_mode=None,
        copy: bool = True,
        observation="layers",
        actions="steps",
        **settings,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer, not {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        if render_mode not in (None, "rgb_array", "ansi"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'ansi', not {render_mode!r}")
        self.observation = _observations.check(observation)
        spec = _checks.scenario_spec(scenario, settings)
        self.actions = _checks.actions(actions)
        self._core = _gridnav.VectorCore(int(num_envs), spec, self.actions)
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.copy = bool(copy)
        probe = _gridnav.Core(spec)
        rows, cols, max_steps = probe.rows, probe.cols, probe.max_steps
        self.max_steps = max_steps
        self.single_observation_space = observation_space(rows, cols, max_steps, observation)
        self.single_action_space = spaces.Discrete(_checks.ACTION_SETS[self.actions])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self._observations = np.zeros((n, 6, rows, cols), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._agents = np.zeros((n, 6), dtype=np.int64)
        self._mask = np.ones(n, dtype=np.bool_)
        self._started = False

    def reset(self, *, seed=None, options=None):
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [_checks.seed(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed lists one seed per environment ({self.num_envs}), not {len(seeds)}")
        else:
            first = int(self.np_random.integers(0, 2**63)) if seed is None else _checks.seed(seed)
            seeds = [(first + i) % 2**64 for i in range(self.num_envs)]
        if seed is not None:
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(seeds[0])
        self._fresh_buffer()
        self._core.reset(seeds, self._observations, self._agents)
        self._started = True
        return self._observed(), self._infos()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = _checks.action_batch(actions, self.num_envs, _checks.ACTION_SETS[self.actions])
        self._fresh_buffer()
        self._core.step(
            actions,
            self._observations,
            self._rewards,
            self._terminated,
            self._truncated,
            self._agents,
        )
        return (
            self._observed(),
            self._output(self._rewards),
            self._output(self._terminated),
            self._output(self._truncated),
            self._infos(),
        )

    def render(self):
        """The scenes of every environment: a tuple of ``uint8 (height, width, 3)`` pictures
        (``render_mode="rgb_array"``) or of texts (``"ansi"``)."""
        if self.render_mode == "rgb_array":
            return tuple(self._core.render(i) for i in range(self.num_envs))
        if self.render_mode == "ansi":
            return tuple(self._core.render_text(i) for i in range(self.num_envs))
        return None

    def _fresh_buffer(self):
        # With copy=True every call writes into a new array (one write, no copy afterwards),
        # so that observations handed out earlier stay as they were.
        if self.copy:
            self._observations = np.empty_like(self._observations)

    def _observed(self):
        return _observations.convert(self.observation, self._observations, self.max_steps)

    def _output(self, array):
        return array.copy() if self.copy else array

    def _infos(self) -> dict:
        agents = self._agents
        seeds, detections, cleared = zip(*self._core.events())
        lists = np.empty(self.num_envs, dtype=object)
        lists[:] = list(detections)
        cells = np.empty(self.num_envs, dtype=object)
        cells[:] = list(cleared)
        infos = {
            "agent": agents[:, :2].copy(),
            "steps": agents[:, 2].copy(),
            "seed": np.array(seeds, dtype=np.uint64),
            "detections": lists,
            "moved": agents[:, 4].astype(np.bool_),
            "cleared": cells,
            "found_true_target": agents[:, 3].astype(np.bool_),
            "walked": agents[:, 5].copy(),
        }
        for key in list(infos):
            infos["_" + key] = self._mask.copy()
        return infos
