"""Algorithm 1's controller for predictions made anywhere: the NN policy of ``cargo xtask
eval`` with the network in Python (a PyTorch U-Net, say)."""

from __future__ import annotations

import numpy as np

from . import _gridnav
from ._policies import _core


class Controller:
    """The value-map controller (the paper's Algorithm 1; SPEC 9) of ``--controller SPEC``.

    Each step, :meth:`network_input` gives the model's input for the environment's current
    state, and :meth:`act` turns the model's prediction of the destination map ``D'`` (the
    sigmoid output, ``(rows, cols)``) into an action. With the shipped model's weights
    exported to smp (``cargo xtask export``) this is the ``nn`` policy of ``cargo xtask eval``
    step for step, up to float rounding in the network::

        controller = gridnav.Controller("paper/walk=128")
        obs, info = env.reset(seed=seed)
        while True:
            x = controller.network_input(env, input_scaling)           # (6, 64, 64) float32
            prediction = model(torch.from_numpy(x)[None])[0, 0].numpy()
            obs, reward, terminated, truncated, info = env.step(controller.act(env, prediction))
            if terminated or truncated:
                break

    The controller starts afresh at each new episode of the environment it is given (its
    random stream seeded by the episode's seed, as in the Rust evaluation).
    """

    def __init__(self, spec: str = "paper/walk=128"):
        if not isinstance(spec, str):
            raise TypeError(f"spec must be a string such as 'paper/walk=128', not {type(spec).__name__}")
        self._controller = _gridnav.Controller(spec)

    @property
    def spec(self) -> str:
        """The spec with every setting written out."""
        return self._controller.spec

    def network_input(self, env, input_scaling=None) -> np.ndarray:
        """The network's input for ``env``'s current step, ``float32 (6, rows, cols)``:
        the mental map's layers with ``M_P`` and ``M_T`` multiplied by ``input_scaling``
        (``{"path": p, "targets": t}`` as a checkpoint's manifest records it, or a pair;
        none: unscaled), and with ``belief=...`` only the detections the belief filter
        keeps."""
        if input_scaling is None:
            path, targets = 1.0, 1.0
        elif isinstance(input_scaling, dict):
            path, targets = input_scaling["path"], input_scaling["targets"]
        else:
            path, targets = input_scaling
        return self._controller.network_input(_core(env), float(path), float(targets))

    def teacher_prediction(self, env) -> np.ndarray:
        """The teacher's destination map ``D'`` (weighted theta = 1) for ``env``'s current
        step, ``float32 (rows, cols)``: what a flawless model predicts. Fed to :meth:`act`,
        the controller is ``cargo xtask eval``'s ``nn-perfect`` policy."""
        return self._controller.teacher_prediction(_core(env))

    def act(self, env, prediction) -> int:
        """The action for ``env``'s current step given the prediction of ``D'`` for the
        input of :meth:`network_input` (``(rows, cols)``, or ``(1, rows, cols)``)."""
        p = np.ascontiguousarray(np.asarray(prediction, dtype=np.float32))
        if p.ndim == 3 and p.shape[0] == 1:
            p = p[0]
        return self._controller.act(_core(env), p)
