"""stable-baselines3 on gridnav's Rust vector environment.

:class:`VecEnv` is stable-baselines3's ``VecEnv`` interface over the environments of
:class:`gridnav.VectorEnv`, stepped together in Rust on every core: what SB3's algorithms
take in place of a ``DummyVecEnv`` of Python-stepped copies::

    from stable_baselines3 import PPO
    from gridnav.sb3 import VecEnv

    env = VecEnv(16, scenario="sweep")              # uint8 observations: CnnPolicy takes them
    model = PPO("CnnPolicy", env).learn(10_000)

It follows SB3's conventions, not Gymnasium's: ``reset()`` returns the observations alone
(the seeds set by ``seed()`` are used once, as SB3's own vector environments do), ``step``
returns ``(observations, rewards, dones, infos)`` with ``infos`` a list of dicts, and an
episode that ends is reset on the same step: its last observation is in its info's
``"terminal_observation"``; ``"TimeLimit.truncated"`` says whether ``max_steps`` cut it.
Importing this module needs stable-baselines3 (``pip install stable-baselines3``).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _SB3VecEnv

from . import _checks, _gridnav, _observations
from ._env import observation_space
from gymnasium import spaces


class VecEnv(_SB3VecEnv):
    """``num_envs`` gridnav environments of one scenario behind SB3's ``VecEnv``.

    ``observation`` is one of :class:`gridnav.GridNavEnv`'s variants; the default here is
    ``"uint8"``, which SB3's ``CnnPolicy`` takes as a channel-first image (``"layers"`` and
    ``"normalized"`` suit ``MlpPolicy`` or a custom extractor). Keyword ``settings`` change
    the scenario (``max_steps=500``). Episode seeds: environment ``i`` starts on ``seed +
    i`` after ``seed(seed)`` (a random base without one), and each later episode of it on
    its seed plus ``num_envs``, as :class:`gridnav.VectorEnv`. The infos hold the single
    environment's keys: ``agent``, ``steps``, ``seed``, ``detections``, ``moved``,
    ``cleared``, ``found_true_target``, ``walked``. ``actions="waypoints"`` gives the
    environments :class:`gridnav.GridNavEnv`'s sixteen waypoint actions.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(
        self, num_envs: int, scenario="detection", observation="uint8", render_mode=None, actions="steps", **settings
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer, not {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.observation = _observations.check(observation)
        self.render_mode = render_mode
        spec = _checks.scenario_spec(scenario, settings)
        self.actions = _checks.actions(actions)
        self._core = _gridnav.VectorCore(int(num_envs), spec, self.actions)
        probe = _gridnav.Core(spec)
        rows, cols, self.max_steps = probe.rows, probe.cols, probe.max_steps
        n = int(num_envs)
        self._layers = np.zeros((n, 6, rows, cols), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._agents = np.zeros((n, 6), dtype=np.int64)
        self._actions = None
        self._base_seed = None
        count = _checks.ACTION_SETS[self.actions]
        super().__init__(n, observation_space(rows, cols, self.max_steps, observation), spaces.Discrete(count))

    def seed(self, seed=None):
        """Seeds of the next ``reset()``: environment ``i`` on ``seed + i``. Returns them."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**63))
        self._base_seed = _checks.seed(seed)
        return [(self._base_seed + i) % 2**64 for i in range(self.num_envs)]

    def reset(self):
        first = self._base_seed
        if first is None:
            first = int(np.random.default_rng().integers(0, 2**63))
        self._base_seed = None
        seeds = [(first + i) % 2**64 for i in range(self.num_envs)]
        self._core.reset(seeds, self._layers, self._agents)
        self.reset_infos = self._infos()
        return self._observed()

    def step_async(self, actions):
        actions = np.asarray(actions).reshape(-1)
        self._actions = _checks.action_batch(actions, self.num_envs, self.action_space.n)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async() before step_wait()")
        self._core.step(
            self._actions, self._layers, self._rewards, self._terminated, self._truncated, self._agents
        )
        self._actions = None
        dones = self._terminated | self._truncated
        infos = self._infos()
        for i, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(self._truncated[i] and not self._terminated[i])
        ended = np.flatnonzero(dones)
        if ended.size:
            # The ended rows alone, converted before the reset overwrites them.
            last = _observations.convert(self.observation, self._layers[ended], self.max_steps)
            for i, observation in zip(ended, last):
                infos[i]["terminal_observation"] = observation
            self._core.reset_ended(self._layers, self._agents)
        return self._observed(), self._rewards.astype(np.float32), dones, infos

    def close(self):
        pass

    def get_images(self):
        return [self._core.render(i) for i in range(self.num_envs)]

    def render(self, mode=None):
        """The scenes tiled into one ``uint8 (height, width, 3)`` picture (``"rgb_array"``)."""
        mode = mode or self.render_mode
        if mode != "rgb_array":
            raise ValueError(f"gridnav's SB3 VecEnv renders 'rgb_array' only, not {mode!r}")
        return super().render(mode="rgb_array")

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        raise AttributeError(f"the environments of gridnav's SB3 VecEnv have no settable {attr_name!r}")

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        raise AttributeError(f"the environments of gridnav's SB3 VecEnv have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def _observed(self):
        out = _observations.convert(self.observation, self._layers, self.max_steps)
        return out.copy() if out is self._layers else out

    def _infos(self):
        seeds, detections, cleared = zip(*self._core.events())
        a = self._agents
        return [
            {
                "agent": (int(a[i, 0]), int(a[i, 1])),
                "steps": int(a[i, 2]),
                "seed": int(seeds[i]),
                "detections": detections[i],
                "moved": bool(a[i, 4]),
                "cleared": cleared[i],
                "found_true_target": bool(a[i, 3]),
                "walked": int(a[i, 5]),
            }
            for i in range(self.num_envs)
        ]
