"""Argument checks shared by the classes: clear Python exceptions before Rust sees a value."""

from __future__ import annotations

import json
import os

import numpy as np

#: Episode seeds are unsigned 64-bit integers.
MAX_SEED = 2**64 - 1


def scenario_name(scenario) -> str:
    """A built-in scenario name or a scenario file's path, as a string."""
    if isinstance(scenario, os.PathLike):
        return os.fspath(scenario)
    if not isinstance(scenario, str):
        raise TypeError(
            f"scenario must be a built-in name ('detection', 'find-16', ...) or a path to a scenario file, not {type(scenario).__name__}"
        )
    return scenario


def scenario_spec(scenario, settings: dict) -> str:
    """What the Rust core takes for ``scenario`` with keyword ``settings`` over it: the name or
    path alone, or the whole scenario as JSON with the settings applied (a nested setting such
    as ``detection={"false_alarm_rate": 0.1}`` changes only the keys it names). An unknown
    setting is a ``TypeError`` naming the known ones; the values are checked in Rust, as a
    scenario file's are (``ValueError``)."""
    name = scenario_name(scenario)
    if not settings:
        return name
    from . import _gridnav

    base = json.loads(_gridnav.Core(name).scenario_json())
    for key, value in settings.items():
        if key not in base:
            known = ", ".join(sorted(base))
            raise TypeError(f"unknown scenario setting {key!r}; the settings are: {known}")
        if isinstance(base[key], dict) and isinstance(value, dict):
            for inner, v in value.items():
                if inner not in base[key]:
                    known = ", ".join(sorted(base[key]))
                    raise TypeError(f"unknown setting {key}.{inner}; {key} has: {known}")
                base[key][inner] = v
        else:
            base[key] = value
    return json.dumps(base)


def seed(value) -> int:
    """An episode seed: an integer in [0, 2**64)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"seed must be an integer, not {type(value).__name__}")
    value = int(value)
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"seed must be in [0, 2**64), not {value}")
    return value


#: The action sets and how many actions each has: the four steps, or the sixteen waypoints
#: (the nearest unobserved cell in each of eight compass sectors, 0-7, then the nearest
#: detected cell in each, 8-15; each walked to along the shortest known path).
ACTION_SETS = {"steps": 4, "waypoints": 16}


def actions(value) -> str:
    """An action set's name: ``"steps"`` or ``"waypoints"``."""
    if value not in ACTION_SETS:
        raise ValueError(f"actions must be 'steps' or 'waypoints', not {value!r}")
    return value


def action(value, count: int = 4) -> int:
    """An action index: an integer in ``0..count`` (4 steps, 16 waypoints)."""
    if isinstance(value, np.ndarray) and value.shape == () and np.issubdtype(value.dtype, np.integer):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"action must be an integer in 0..{count - 1}, not {type(value).__name__}")
    value = int(value)
    if not 0 <= value < count:
        if count == 4:
            raise ValueError(f"action must be 0 (up), 1 (down), 2 (left) or 3 (right), not {value}")
        raise ValueError(f"waypoint action must be in 0..{count - 1}, not {value}")
    return value


def action_batch(actions, num_envs: int, count: int):
    """A batch of action indices, ``int64 (num_envs,)``, each in ``0..count``."""
    actions = np.asarray(actions)
    if not np.issubdtype(actions.dtype, np.integer):
        raise TypeError(f"actions must be integers in 0..{count - 1}, not {actions.dtype}")
    if actions.shape != (num_envs,):
        raise ValueError(f"actions must have shape ({num_envs},), not {actions.shape}")
    if actions.size and (actions.min() < 0 or actions.max() >= count):
        if count == 4:
            raise ValueError("actions must be 0 (up), 1 (down), 2 (left) or 3 (right)")
        raise ValueError(f"waypoint actions must be in 0..{count - 1}")
    return np.ascontiguousarray(actions, dtype=np.int64)
