"""The single environment, a ``gymnasium.Env``."""

from __future__ import annotations

import gymnasium
from gymnasium import spaces

from . import _checks, _gridnav, _observations
from ._window import HAS_WINDOW, Window


def observation_space(rows: int, cols: int, max_steps: int, observation: str = "layers") -> spaces.Box:
    """The Box of one observation of the variant ``observation`` (``"layers"``: ``M_O``,
    ``M_t1``, ``M_t2``, ``M_A`` in [0, 1]; the visit counts ``M_P`` in [-1, max_steps + 1]
    (-1 on walls) and the detection counts ``M_T`` in [0, max_steps + 1]; ``"uint8"`` and
    ``"normalized"`` as :func:`gridnav._observations.space` says)."""
    return _observations.space(_observations.check(observation), rows, cols, max_steps)


class GridNavEnv(gymnasium.Env):
    """A gridnav episode: an agent in an unknown cave map searching for targets.

    Parameters
    ----------
    scenario:
        ``"detection"`` (the paper's target search), ``"sweep"`` (clear every target), a rung
        of the ladder (``"find-16"``, ``"search-16"``, ``"find-32"``, ``"search-32"``,
        ``"find-64"``: docs/ladder.md) or the path of a ``.toml``/``.json`` scenario file.
    actions:
        ``"steps"`` (default: 0 up, 1 down, 2 left, 3 right) or ``"waypoints"``: 16 actions,
        each the nearest unobserved cell (0-7) or detected cell (8-15) in one of eight compass
        sectors around the agent (0 north, clockwise); the environment walks the shortest
        known path there, observing on the way, and returns the summed reward
        (``info["walked"]`` says how many steps it took).
    render_mode:
        ``None``, ``"rgb_array"`` (:meth:`render` returns the picture of ``cargo xtask
        render`` for the current step, ``uint8 (height, width, 3)``), ``"ansi"`` (the text
        of ``cargo xtask map``: the true map and what the agent sees, as a string) or
        ``"human"`` (that picture in a window after every reset and step, at most
        ``metadata["render_fps"]`` a second, as Minigrid's; needs pygame).
    observation:
        ``"layers"`` (default: the U-Net's six input layers, ``float32``, counts as they
        are), ``"uint8"`` (a ``uint8`` image that stable-baselines3's ``CnnPolicy`` takes as
        is), ``"normalized"`` (``float32`` in [0, 1], the counts on a log scale) or
        ``"egocentric"`` (``"normalized"`` centred on the agent, ``(6, 2 rows - 1, 2 cols -
        1)``, every direction alike wherever the agent stands); see
        :func:`gridnav._observations.space` for each one's ``observation_space``.
    **settings:
        Scenario settings over the scenario's own, by their names in a scenario file:
        ``gym.make("gridnav/Detection-v0", max_steps=500)``, or a nested one such as
        ``detection={"false_alarm_rate": 0.1}``.

    ``reset(seed=N)`` starts the same map and episode as ``cargo xtask map --seed N``; a
    reset without a seed draws the episode seed from the environment's ``np_random``.
    ``terminated`` means the scenario's goal was met, ``truncated`` that ``max_steps`` was hit.
    ``info`` holds the agent's cell, the step count, this step's detections, the episode seed
    and, after a step, whether the agent moved, what it cleared and whether it found the true
    target.
    """

    # "human" only where pygame is installed, so that Gymnasium's checker (which opens every
    # listed mode) passes without it.
    metadata = {"render_modes": (["human"] if HAS_WINDOW else []) + ["rgb_array", "ansi"], "render_fps": 8}

    def __init__(self, scenario="detection", render_mode=None, observation="layers", actions="steps", **settings):
        if render_mode not in (None, "human", "rgb_array", "ansi"):
            raise ValueError(f"render_mode must be None, 'human', 'rgb_array' or 'ansi', not {render_mode!r}")
        self._window = Window("gridnav", self.metadata["render_fps"]) if render_mode == "human" else None
        self.observation = _observations.check(observation)
        self.actions = _checks.actions(actions)
        self._core = _gridnav.Core(_checks.scenario_spec(scenario, settings), self.actions)
        self.render_mode = render_mode
        self.rows = self._core.rows
        self.cols = self._core.cols
        self.max_steps = self._core.max_steps
        self.observation_space = observation_space(self.rows, self.cols, self.max_steps, observation)
        self.action_space = spaces.Discrete(self._core.action_count)
        self.episode_seed = None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seed = _checks.seed(seed)
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        self.episode_seed = seed
        observation = self._core.reset(seed)
        info = self._core.info()
        info["seed"] = seed
        if self._window is not None:
            self.render()
        return self._observe(observation), info

    def step(self, action):
        index = _checks.action(action, self._core.action_count)
        observation, reward, terminated, truncated, info = self._core.step(index)
        if self._window is not None:
            self.render()
        return self._observe(observation), reward, terminated, truncated, info

    def _observe(self, layers):
        return _observations.convert(self.observation, layers, self.max_steps)

    def render(self):
        if self.render_mode == "human":
            self._window.show(self._core.render())
            return None
        if self.render_mode == "rgb_array":
            return self._core.render()
        if self.render_mode == "ansi":
            return self._core.render_text()
        return None

    def close(self):
        if self._window is not None:
            self._window.close()
        super().close()

    def world(self) -> dict:
        """The episode's ground truth (cells, start, targets), as ``cargo xtask map --json``
        prints it. Policies that learn from observations must not read it."""
        return self._core.world()
