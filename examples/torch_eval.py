#!/usr/bin/env python3
"""The NN policy with its network in PyTorch: the shipped U-Net exported to
segmentation_models_pytorch (a residual model as smp's network plus the input map its output
corrects), fed the layers its manifest names, gridnav's Algorithm 1 controller (`gridnav.Controller`), every
episode of a suite advanced together with one batched forward pass per step, as `cargo xtask
eval` runs it; then, episode by episode, the steps against `cargo xtask eval`'s `nn` row.

    python examples/torch_eval.py --suite datasets/detection-val.json \
        --compare results/val/episodes.csv     # from: cargo xtask eval --suite ... --out-dir results/val

Needs torch, segmentation_models_pytorch, safetensors and the gridnav package
(`pip install ./python`); exports the checkpoint with `cargo xtask export` (or XTASK, a
built xtask binary).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np
import segmentation_models_pytorch as smp
import torch
from safetensors.torch import load_file

import gridnav


class ResidualUnet(torch.nn.Module):
    """A residual model: smp's network without the sigmoid, its output added to input
    channel ``channel`` (the teacher's ``D'``) and clamped to ``[0, 1]``, as gridnav's
    ``Unet::forward``."""

    def __init__(self, net: torch.nn.Module, channel: int):
        super().__init__()
        self.net, self.channel = net, channel

    def forward(self, x):
        return (x[:, self.channel : self.channel + 1] + self.net(x)).clamp(0.0, 1.0)


def load_model(checkpoint: str) -> tuple[torch.nn.Module, dict]:
    """The checkpoint in PyTorch in eval mode, and its input block (``gridnav.model_input``)."""
    xtask = shlex.split(os.environ.get("XTASK", "cargo xtask"))
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "unet.safetensors")
        subprocess.run(xtask + ["export", "--checkpoint", checkpoint, "--out", out], check=True, stdout=subprocess.DEVNULL)
        state = load_file(out)
    with open(os.path.join(checkpoint, "manifest.json")) as f:
        manifest = json.load(f)
    architecture = manifest.get("architecture", {})
    channels, residual = architecture.get("in_channels", 6), architecture.get("residual")
    activation = None if residual is not None else "sigmoid"
    net = smp.Unet("resnet34", encoder_weights=None, in_channels=channels, classes=1, activation=activation)
    net.load_state_dict(state, strict=True)
    model = net if residual is None else ResidualUnet(net, residual)
    return model.eval(), gridnav.model_input(manifest)


def run_suite(model, model_input: dict, scenario_file: str, seeds: list[int], controller: str) -> list[int]:
    """Every seed's episode in lockstep (one batch of the live episodes per step): steps."""
    envs = [gridnav.GridNavEnv(scenario_file) for _ in seeds]
    controllers = [gridnav.Controller(controller, model_input) for _ in seeds]
    for env, seed in zip(envs, seeds):
        env.reset(seed=seed)
    steps = [0] * len(seeds)
    live = list(range(len(seeds)))
    with torch.inference_mode():
        while live:
            x = np.stack([controllers[i].network_input(envs[i]) for i in live])
            # The model runs on the inputs whose decision needs it (a settled input's is
            # its teacher layer).
            need = [j for j, i in enumerate(live) if controllers[i].needs_prediction(envs[i])]
            prediction = x[:, -1].copy()
            if need:
                prediction[need] = model(torch.from_numpy(x[need]))[:, 0].numpy()
            still = []
            for j, i in enumerate(live):
                action = controllers[i].act(envs[i], prediction[j])
                _, _, terminated, truncated, info = envs[i].step(action)
                steps[i] = info["steps"]
                if not (terminated or truncated):
                    still.append(i)
            live = still
    return steps


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", default="checkpoints/unet")
    p.add_argument("--suite", default="datasets/detection-val.json")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--controller", default="paper/walk=128/ties=teacher", help="as `cargo xtask eval --controller` (its default)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    p.add_argument("--compare", help="an episodes.csv of `cargo xtask eval` with an `nn` row, same suite")
    p.add_argument("--policy", default="nn", help="the row of --compare to compare with")
    p.add_argument("--out", help="write the steps per seed here (CSV)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    with open(args.suite) as f:
        suite = json.load(f)
    seeds = suite["seeds"][: args.episodes]
    model, model_input = load_model(args.checkpoint)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(suite["scenario"], f)
        scenario_file = f.name
    try:
        start = time.perf_counter()
        steps = run_suite(model, model_input, scenario_file, seeds, args.controller)
        wall = time.perf_counter() - start
    finally:
        os.unlink(scenario_file)
    mean, median = float(np.mean(steps)), float(np.median(steps))
    print(f"{suite['name']}: {len(seeds)} episodes, PyTorch {torch.__version__} on {torch.get_num_threads()} threads, "
          f"{wall:.1f} s: mean {mean:.1f}, median {median:.1f} steps")
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["seed", "steps"])
            w.writerows(zip(seeds, steps))
    if args.compare:
        rust = {}
        with open(args.compare) as f:
            for row in csv.DictReader(f):
                if row["policy"] == args.policy:
                    rust[int(row["seed"])] = int(row["steps"])
        missing = [s for s in seeds if s not in rust]
        if missing:
            print(f"{args.compare} has no `{args.policy}` row for seeds {missing[:5]}...", file=sys.stderr)
            return 2
        same = sum(rust[s] == n for s, n in zip(seeds, steps))
        diffs = [(s, rust[s], n) for s, n in zip(seeds, steps) if rust[s] != n]
        print(f"against `cargo xtask eval`'s {args.policy}: {same} of {len(seeds)} episodes take the same steps "
              f"(Rust mean {np.mean([rust[s] for s in seeds]):.1f})")
        for s, r, n in diffs:
            print(f"  seed {s}: Rust {r} steps, PyTorch {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
