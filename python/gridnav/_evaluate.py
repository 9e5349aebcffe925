"""``gridnav.evaluate``: ``cargo xtask eval`` for the policies that need no trained model."""

from __future__ import annotations

import json
import os

from . import _gridnav

#: The hand-written rows of ``cargo xtask eval``'s default table.
DEFAULT_POLICIES = "nn-perfect,weighted:-1,weighted:0,weighted:1,greedy,oracle"


def evaluate(
    suite,
    policies: str = DEFAULT_POLICIES,
    episodes: int | None = None,
    reference: str | None = None,
    controller: str | None = None,
) -> dict:
    """Runs ``policies`` (comma-separated names as ``cargo xtask eval --policies`` takes them:
    ``greedy``, ``weighted:THETA``, ``belief:THRESHOLD``, ``nn-perfect[@CONTROLLER]``,
    ``oracle``) on the first ``episodes`` seeds of the suite file ``suite`` (all of them by
    default) on every core, in Rust, with the code of ``cargo xtask eval``.

    Returns ``eval --json``'s summary: ``suite``, ``episodes``, ``reference`` and one entry per
    policy in ``policies`` with ``mean``, ``median``, ``std``, ``min``, ``max``,
    ``truncated``, ``oracle_ratio``, ``steps`` (per episode, in suite order) and ``paired``
    (against ``reference``, default ``weighted:1`` where evaluated: ``geometric_mean_ratio``,
    ``ratio_interval`` (its 95% interval, a seeded bootstrap over maps), ``tail`` (the shares
    of maps over 1.5x and 2x the reference's steps), ``mean_difference``, ``difference_se``,
    ``better``, ``worse``).

    ``nn`` needs the trained model and burn, which this package does not build: use
    ``cargo xtask eval`` for it."""
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int)):
        raise TypeError(f"episodes must be an int, not {type(episodes).__name__}")
    if episodes is not None and episodes < 1:
        raise ValueError(f"episodes must be at least 1, not {episodes}")
    text = _gridnav.evaluate(os.fspath(suite), policies, episodes, reference, controller)
    return json.loads(text)
