#!/usr/bin/env python3
"""The learning curves of stock PPO on a rung, SB3's and RLlib's in one picture: the training
episodes' mean length against timesteps, theta = 1's mean steps on the held-out suite as a
line. The inputs are what the two scripts write: ``stock_ppo.py --curve SB3.json`` and
``ladder_rllib.py``'s ``OUT/ladder_rllib.json``. docs/ladder.md's picture of ``near-16``:

    python python/benchmarks/plot_ppo_curves.py --sb3 results/ppo/near16_curve.json \\
        --rllib results/rllib/near-16/ladder_rllib.json --out docs/near16_ppo.png

Needs matplotlib.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sb3", type=pathlib.Path, required=True, help="stock_ppo.py --curve's JSON")
    parser.add_argument("--rllib", type=pathlib.Path, required=True, help="ladder_rllib.py's JSON")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="the picture (PNG)")
    args = parser.parse_args(argv)
    sb3 = json.loads(args.sb3.read_text())
    rllib = json.loads(args.rllib.read_text())
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot([p["timesteps"] for p in sb3], [p["episode_len_mean"] for p in sb3], label="stable-baselines3 PPO")
    curve = [p for p in rllib["curve"] if p["episode_len_mean"] is not None]
    ax.plot([p["timesteps"] for p in curve], [p["episode_len_mean"] for p in curve], label="RLlib PPO")
    ax.axhline(rllib["theta_1"]["mean_steps"], ls="--", c="grey", label="theta = 1 (held-out maps)")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("training episodes' mean length")
    ax.set_title(f"{rllib['rung']}: step actions, the window observation")
    ax.legend()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
