"""The observation variants: the mental map's six layers as they are, as ``uint8`` images,
scaled into [0, 1], scaled and centred on the agent, or the cells around the agent alone."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

#: The variants, by the name ``observation=`` takes.
KINDS = ("layers", "uint8", "normalized", "egocentric", "window")

#: The ``window`` variant's reach: the ``(2 WINDOW + 1) x (2 WINDOW + 1)`` cells around the
#: agent (Minigrid's agents see 7 x 7).
WINDOW = 3

# Layer indices (``gridnav.INPUT_LAYERS``): M_O, M_P, M_t1, M_t2, M_T, M_A.
_PATH, _TARGETS = 1, 4
_UNIT = (0, 2, 3, 5)
_AGENT = 5


def check(kind) -> str:
    """``kind`` if it is one of :data:`KINDS`, else a ``ValueError`` naming them."""
    if kind not in KINDS:
        raise ValueError(f"observation must be one of {', '.join(map(repr, KINDS))}, not {kind!r}")
    return kind


def space(kind: str, rows: int, cols: int, max_steps: int) -> spaces.Box:
    """The Box of one observation of variant ``kind``.

    - ``"layers"``: ``float32 (6, rows, cols)``, ``M_O``, ``M_t1``, ``M_t2``, ``M_A`` in
      [0, 1] (``M_O`` is 0.5 on unobserved cells), the visit counts ``M_P`` in
      [-1, max_steps + 1] (-1 on walls) and the detection counts ``M_T`` in
      [0, max_steps + 1]: the U-Net's input.
    - ``"uint8"``: ``uint8 (6, rows, cols)`` in [0, 255], a channel-first image that
      stable-baselines3's ``CnnPolicy`` takes as is: the [0, 1] layers times 255 (rounded;
      an unobserved cell is 128), the counts saturated at 255 (a wall's -1 is 0).
    - ``"normalized"``: ``float32 (6, rows, cols)`` in [0, 1]: the [0, 1] layers as they
      are, the counts ``c`` as ``log(1 + c) / log(2 + max_steps)`` (a wall's -1 is 0).
    - ``"egocentric"``: ``float32 (6, 2 rows - 1, 2 cols - 1)`` in [0, 1]: ``"normalized"``
      shifted so that the agent's cell is the centre, ``(rows - 1, cols - 1)``; the cells
      beyond the map are 0 in every layer, as a known wall is. A learner then sees every
      direction the same way wherever the agent stands (the view of Minigrid's agents).
    - ``"window"``: ``float32 (6, 7, 7)`` in [0, 1]: the 7 x 7 cells of ``"egocentric"`` around
      the agent (:data:`WINDOW` cells each way), what stock PPO's default MLP learns from
      where it learns nothing from the whole map (docs/ladder.md).
    """
    if kind == "window":
        side = 2 * WINDOW + 1
        return spaces.Box(low=0.0, high=1.0, shape=(6, side, side), dtype=np.float32)
    if kind == "egocentric":
        return spaces.Box(low=0.0, high=1.0, shape=(6, 2 * rows - 1, 2 * cols - 1), dtype=np.float32)
    shape = (6, rows, cols)
    if kind == "uint8":
        return spaces.Box(low=0, high=255, shape=shape, dtype=np.uint8)
    if kind == "normalized":
        return spaces.Box(low=0.0, high=1.0, shape=shape, dtype=np.float32)
    low = np.zeros(shape, dtype=np.float32)
    high = np.ones(shape, dtype=np.float32)
    low[_PATH] = -1.0
    high[_PATH] = max_steps + 1
    high[_TARGETS] = max_steps + 1
    return spaces.Box(low=low, high=high, dtype=np.float32)


def convert(kind: str, layers: np.ndarray, max_steps: int) -> np.ndarray:
    """``layers`` (``float32 (..., 6, rows, cols)``, one observation or a batch) as variant
    ``kind``: the same array for ``"layers"``, a new one otherwise (see :func:`space`).
    Layer by layer on views, so that a batch costs a few passes and no gathered copies."""
    if kind == "layers":
        return layers
    if kind == "egocentric":
        return _centred(convert("normalized", layers, max_steps))
    if kind == "window":
        return _window(convert("normalized", layers, max_steps))
    dtype = np.uint8 if kind == "uint8" else np.float32
    out = np.empty(layers.shape, dtype=dtype)
    # The counts are whole numbers of at most max_steps + 1: their logarithms from a table.
    table = None if kind == "uint8" else _log_table(max_steps)
    for k in range(layers.shape[-3]):
        x = layers[..., k, :, :]
        if k in _UNIT:
            if kind == "uint8":
                out[..., k, :, :] = np.rint(x * np.float32(255.0))
            else:
                out[..., k, :, :] = x
        elif kind == "uint8":
            out[..., k, :, :] = np.clip(x, 0.0, 255.0)
        else:
            out[..., k, :, :] = table[np.clip(x, 0, max_steps + 1).astype(np.intp)]
    return out


def _centred(layers: np.ndarray) -> np.ndarray:
    """``layers`` (``(..., 6, rows, cols)``) in a ``(2 rows - 1, 2 cols - 1)`` frame whose
    centre is the agent's cell (``M_A``'s one 1), zeros around: one slice copy per map."""
    batch = layers.reshape((-1,) + layers.shape[-3:])
    n, k, rows, cols = batch.shape
    out = np.zeros((n, k, 2 * rows - 1, 2 * cols - 1), dtype=np.float32)
    agent = batch[:, _AGENT].reshape(n, -1).argmax(axis=1)
    for b, (r, c) in enumerate(zip(agent // cols, agent % cols)):
        out[b, :, rows - 1 - r : 2 * rows - 1 - r, cols - 1 - c : 2 * cols - 1 - c] = batch[b]
    return out.reshape(layers.shape[:-2] + out.shape[-2:])


def _window(layers: np.ndarray) -> np.ndarray:
    """The ``(2 WINDOW + 1)`` square around the agent of ``layers`` (``(..., 6, rows, cols)``)
    as :func:`_centred` places it, zeros beyond the map."""
    rows, cols = layers.shape[-2:]
    r, c = rows - 1, cols - 1
    centred = _centred(layers)
    return np.ascontiguousarray(centred[..., r - WINDOW : r + WINDOW + 1, c - WINDOW : c + WINDOW + 1])


_LOG_TABLES: dict = {}


def _log_table(max_steps: int) -> np.ndarray:
    """``log(1 + c) / log(2 + max_steps)`` for every count ``c`` in ``0..=max_steps + 1``."""
    table = _LOG_TABLES.get(max_steps)
    if table is None:
        c = np.arange(max_steps + 2, dtype=np.float64)
        table = (np.log1p(c) / np.log(2.0 + max_steps)).astype(np.float32)
        _LOG_TABLES[max_steps] = table
    return table
