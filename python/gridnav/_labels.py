"""The teacher's label stream, for training a model in Python."""

from __future__ import annotations

import numpy as np

from . import _checks, _gridnav


class LabelStream:
    """An endless iterator of training batches ``(input, target, mask)`` (SPEC 8):

    - ``input``: ``float32 (batch, 6, 64, 64)``, the mental map's six layers;
    - ``target``: ``float32 (batch, 1, 64, 64)``, the weighted policy's destination map
      ``D'`` (Eq. 7, theta = 1), which the paper's U-Net learns;
    - ``mask``: ``float32 (batch, 1, 64, 64)``, 1 where the loss counts (``M_O != 0``).

    Made by worker threads in Rust on fresh ``detection`` episodes and shuffled with a seeded
    buffer: the same ``seed`` and ``workers`` give the same samples, in the order
    ``cargo xtask generate --seed SEED`` writes them.
    """

    def __init__(self, seed: int = 0, batch: int = 32, workers: int = 2):
        seed = _checks.seed(seed)
        for name, value in (("batch", batch), ("workers", workers)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise TypeError(f"{name} must be an integer, not {type(value).__name__}")
            if value < 1:
                raise ValueError(f"{name} must be at least 1, not {value}")
        self._stream = _gridnav.LabelStream(seed, int(batch), int(workers))
        self.seed = seed
        self.batch = int(batch)
        self.workers = int(workers)

    @property
    def position(self) -> int:
        """Samples handed out so far."""
        return self._stream.position

    def __iter__(self):
        return self

    def __next__(self):
        return self._stream.next_batch()

    def __repr__(self) -> str:
        return f"LabelStream(seed={self.seed}, batch={self.batch}, workers={self.workers})"
