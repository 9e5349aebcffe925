"""Algorithm 1's controller for predictions made anywhere: the NN policy of ``cargo xtask
eval`` with the network in Python (a PyTorch U-Net, say)."""

from __future__ import annotations

import json

import numpy as np

from . import _gridnav
from ._policies import _core


def model_input(manifest) -> dict:
    """The input block of a checkpoint's ``manifest.json`` (a path to the file or to its
    folder, or the parsed dict): which layers the model takes, in which order, how ``M_P``
    and ``M_T`` are scaled, and what its computed layers are computed with. Older manifests,
    which record only ``input_scaling`` and six channels, give the paper's six layers at that
    scaling."""
    if not isinstance(manifest, dict):
        path = str(manifest)
        if not path.endswith(".json"):
            path = path.rstrip("/") + "/manifest.json"
        with open(path) as f:
            manifest = json.load(f)
    if "input" in manifest:
        return manifest["input"]
    if "input_scaling" not in manifest:
        raise ValueError("the manifest has neither an `input` block nor `input_scaling`")
    return {"layers": "paper", "scaling": manifest["input_scaling"]}


class Controller:
    """The value-map controller (the paper's Algorithm 1; SPEC 9) of ``--controller SPEC``,
    feeding a model whose input is ``input`` (a checkpoint's :func:`model_input`; none: the
    paper's six layers, unscaled).

    Each step, :meth:`network_input` gives the model's input for the environment's current
    state, and :meth:`act` turns the model's prediction of the destination map ``D'`` (the
    model's output, ``(rows, cols)``) into an action. With a checkpoint's weights exported
    to smp (``cargo xtask export``) this is the ``nn`` policy of ``cargo xtask eval`` step for
    step, up to float rounding in the network::

        controller = gridnav.Controller(input=gridnav.model_input("checkpoints/unet"))
        obs, info = env.reset(seed=seed)
        while True:
            x = controller.network_input(env)                  # (channels, 64, 64) float32
            prediction = model(torch.from_numpy(x)[None])[0, 0].numpy()
            obs, reward, terminated, truncated, info = env.step(controller.act(env, prediction))
            if terminated or truncated:
                break

    The controller starts afresh at each new episode of the environment it is given (its
    random stream seeded by the episode's seed, as in the Rust evaluation; the evidence of
    the standing layer ``C_T`` and a teacher layer's teacher gathered from that episode's
    steps).
    """

    def __init__(self, spec: str = "paper/walk=128/ties=teacher", input: dict | None = None):
        if not isinstance(spec, str):
            raise TypeError(f"spec must be a string such as 'paper/walk=128', not {type(spec).__name__}")
        if input is not None and not isinstance(input, dict):
            raise TypeError(f"input must be a manifest's input block (a dict), not {type(input).__name__}")
        self._controller = _gridnav.Controller(spec, None if input is None else json.dumps(input))

    @property
    def spec(self) -> str:
        """The spec with every setting written out."""
        return self._controller.spec

    @property
    def channels(self) -> int:
        """The number of input layers :meth:`network_input` writes."""
        return self._controller.channels

    @property
    def layer_names(self) -> list[str]:
        """The input layers' names in order (``M_O`` ... ``M_A``, then ``C_T`` and a
        teacher's ``D'`` where the model takes them)."""
        return self._controller.layer_names

    def network_input(self, env, input_scaling=None) -> np.ndarray:
        """The network's input for ``env``'s current step, ``float32 (channels, rows, cols)``,
        of the map the controller acts on (with ``belief=...``, only the detections the belief
        filter keeps). ``input_scaling`` (``{"path": p, "targets": t}`` or a pair) scales
        ``M_P`` and ``M_T`` of a controller built without ``input``; a controller built with
        one scales as its model was trained."""
        if input_scaling is None:
            return self._controller.network_input(_core(env), None)
        if isinstance(input_scaling, dict):
            path, targets = input_scaling["path"], input_scaling["targets"]
        else:
            path, targets = input_scaling
        return self._controller.network_input(_core(env), (float(path), float(targets)))

    def teacher_prediction(self, env) -> np.ndarray:
        """The teacher's destination map ``D'`` (weighted theta = 1) for ``env``'s current
        step, ``float32 (rows, cols)``: what a flawless model predicts. Fed to :meth:`act`,
        the controller is ``cargo xtask eval``'s ``nn-perfect`` policy."""
        return self._controller.teacher_prediction(_core(env))

    def needs_prediction(self, env) -> bool:
        """Whether :meth:`act` needs the model's prediction for the input :meth:`network_input`
        wrote this step. False where that input is settled: a model whose input block has
        ``level_gate`` (a residual student of ``bayes:COST`` over ``belief:0.01``), where no
        candidate stands below the likeliest, so that its label is its teacher layer (the last
        input layer), on which :meth:`act` then decides without reading the prediction."""
        return self._controller.needs_prediction(_core(env))

    def act(self, env, prediction) -> int:
        """The action for ``env``'s current step given the prediction of ``D'`` for the
        input of :meth:`network_input` (``(rows, cols)``, or ``(1, rows, cols)``; read only
        where :meth:`needs_prediction` is true)."""
        p = np.ascontiguousarray(np.asarray(prediction, dtype=np.float32))
        if p.ndim == 3 and p.shape[0] == 1:
            p = p[0]
        return self._controller.act(_core(env), p)
