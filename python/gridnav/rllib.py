"""Ray RLlib on gridnav's environments.

RLlib builds its environments inside its environment-runner processes, which never ran
``import gridnav`` and so know no ``gridnav/...`` Gymnasium id, and its default models take
flat vectors or a few image sizes, not the mental map's ``(6, rows, cols)`` layers.
:func:`register` puts an environment creator under a name that does both: it imports
gridnav where the environment is made and flattens the observation::

    import gridnav.rllib
    from ray.rllib.algorithms.ppo import PPOConfig

    gridnav.rllib.register()                       # the name "gridnav"
    config = PPOConfig().environment("gridnav", env_config={"scenario": "find-16"})
    algo = config.env_runners(num_env_runners=2).build_algo()

``env_config`` takes :class:`gridnav.GridNavEnv`'s arguments (``scenario``, ``observation``,
``actions``) and scenario settings by name (``max_steps``, ``rewards``), and ``flatten``
(default true). Importing this module needs Ray (``pip install "ray[rllib]"``).
"""

from __future__ import annotations

#: The name :func:`register` uses by default.
NAME = "gridnav"


def make_env(env_config=None):
    """The environment of ``env_config`` (a dict, or RLlib's ``EnvContext``): a
    :class:`gridnav.GridNavEnv`, its observation flattened unless ``flatten`` is false."""
    import gymnasium

    import gridnav

    settings = dict(env_config or {})
    scenario = settings.pop("scenario", "find-16")
    observation = settings.pop("observation", "normalized")
    actions = settings.pop("actions", "steps")
    flatten = settings.pop("flatten", True)
    env = gridnav.GridNavEnv(scenario, observation=observation, actions=actions, **settings)
    return gymnasium.wrappers.FlattenObservation(env) if flatten else env


def register(name: str = NAME) -> str:
    """Registers :func:`make_env` with Ray's registry under ``name`` and returns it."""
    from ray.tune.registry import register_env

    register_env(name, make_env)
    return name
