#!/usr/bin/env python3
"""PPO (stable-baselines3) on the rungs of gridnav's ladder, with step actions and with
waypoint actions, against random policies of both action sets on the rung's held-out suite
(datasets/ladder-RUNG.json; the ``detection`` rung's is the main job's detection-100.json). Writes, per rung and action set, the learning curve (success
rate and mean steps on the suite's first maps, every ``--eval-every`` timesteps) and the final
evaluation on the whole suite to ``OUT/ladder_ppo.json``, and the curves to
``OUT/ladder_ppo.png``. docs/ladder.md has the table this makes.

    python python/benchmarks/ladder_ppo.py --rungs find-16,search-16 --timesteps 200000

PPO sees the ``normalized`` observation through a small CNN; the training episodes' seeds start at 10**9 (every suite's seeds are far below);
PPO's seed is ``--seed``. Success counts the policy's sampled actions, as trained; the JSON
also has its most likely actions'. Needs stable-baselines3 (and so torch), matplotlib and the gridnav
package (``pip install ./python stable-baselines3 matplotlib``).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np
import torch
from torch import nn
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecNormalize

import gridnav
from gridnav.sb3 import VecEnv

ROOT = pathlib.Path(__file__).resolve().parents[2]
#: Where PPO's training episodes start: far from every suite's seeds.
TRAIN_SEED = 10**9


class GridCnn(BaseFeaturesExtractor):
    """A small CNN for the six map layers at any side from 16 (SB3's NatureCNN needs 36 x 36
    or more): a 3 x 3 convolution at full resolution, two with stride 2, then a linear layer."""

    def __init__(self, observation_space, features_dim: int = 256):
        super().__init__(observation_space, features_dim)
        channels, rows, cols = observation_space.shape
        self.cnn = nn.Sequential(
            nn.Conv2d(channels, 32, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, channels, rows, cols)).shape[1]
        self.linear = nn.Sequential(nn.Linear(flat, features_dim), nn.ReLU())

    def forward(self, observations):
        return self.linear(self.cnn(observations))


def suite_seeds(rung: str) -> list[int]:
    """The held-out seeds of the rung's suite file (``detection``: the main job's)."""
    name = "detection-100.json" if rung == "detection" else f"ladder-{rung}.json"
    suite = json.loads((ROOT / "datasets" / name).read_text())
    return [int(s) for s in suite["seeds"]]


def run_episodes(rung: str, actions: str, seeds, act, observation: str) -> dict:
    """Success (the goal met within the step limit) and steps of ``act(obs) -> action`` on
    ``seeds``; a truncated episode counts its step limit."""
    env = gridnav.GridNavEnv(rung, observation=observation, actions=actions)
    steps, met = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs))
            if terminated or truncated:
                steps.append(int(info["steps"]))
                met.append(bool(terminated))
                break
    return summary_of(steps, met)


def without_steps(result: dict) -> dict:
    """A result's figures without its per-episode lists (the curve's lines)."""
    return {k: v for k, v in result.items() if k not in ("steps", "met")}


def summary_of(steps, met) -> dict:
    """Success share and steps of a list of episodes (``steps``, whether each met its goal)."""
    return {
        "episodes": len(steps),
        "success": float(np.mean(met)),
        "mean_steps": float(np.mean(steps)),
        "median_steps": float(np.median(steps)),
        "steps": list(steps),
        "met": [bool(m) for m in met],
    }


def first(result: dict, count: int) -> dict:
    """The figures of a result's first ``count`` episodes (the curve's maps are the suite's
    first): what a run on those seeds alone gives, for a deterministic policy or a seeded
    random one that draws in the same order."""
    return without_steps(summary_of(result["steps"][:count], result["met"][:count]))


def ppo_episodes(model, rung, actions, seeds, observation, deterministic=False, seed=0) -> dict:
    """:func:`run_episodes` of the PPO policy: its actions sampled as in training (or the most
    likely with ``deterministic``), from torch's RNG seeded with ``seed`` for the evaluation
    and restored after it, so that evaluating does not change the training run."""
    state = torch.get_rng_state()
    torch.manual_seed(seed)
    try:
        return run_episodes(
            rung, actions, seeds, lambda obs: int(model.predict(obs, deterministic=deterministic)[0]), observation
        )
    finally:
        torch.set_rng_state(state)


def teacher_episodes(rung: str, seeds) -> dict:
    """The weighted policy (theta = 1, step actions) on ``seeds``: the teacher's line."""
    env = gridnav.GridNavEnv(rung)
    policy = gridnav.WeightedPolicy(1.0)
    runs = [gridnav.run_episode(env, policy, int(seed)) for seed in seeds]
    return summary_of([r["steps"] for r in runs], [r["terminated"] for r in runs])


def random_policy(count: int, seed: int):
    rng = np.random.default_rng(seed)
    return lambda obs: int(rng.integers(count))


class Curve(BaseCallback):
    """Every ``every`` timesteps, the policy (actions sampled) on the first held-out maps."""

    def __init__(self, rung, actions, seeds, every, observation):
        super().__init__()
        self.rung, self.actions, self.seeds, self.every = rung, actions, seeds, every
        self.observation = observation
        self.points, self._next = [], 0

    def _on_step(self):
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.points.append(self.evaluate())
            p = self.points[-1]
            print(
                f"  {self.rung} {self.actions} {p['timesteps']:>7}: success {100 * p['success']:.0f}%, "
                f"mean steps {p['mean_steps']:.1f}",
                flush=True,
            )
        return True

    def evaluate(self):
        result = ppo_episodes(self.model, self.rung, self.actions, self.seeds, self.observation)
        return {"timesteps": int(self.num_timesteps), "success": result["success"], "mean_steps": result["mean_steps"]}


def train(rung, actions, timesteps, seed, curve_seeds, eval_every, envs, observation):
    venv = VecEnv(envs, scenario=rung, observation=observation, actions=actions)
    venv.seed(TRAIN_SEED)
    # The reward is -1 a step: the return is minus the episode's steps, normalised for PPO.
    venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=0.99)
    model = PPO(
        "CnnPolicy",
        venv,
        policy_kwargs={"features_extractor_class": GridCnn, "normalize_images": False},
        n_steps=128,
        batch_size=256,
        n_epochs=4,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.01,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    curve = Curve(rung, actions, curve_seeds, eval_every, observation)
    start = time.perf_counter()
    model.learn(timesteps, callback=curve)
    seconds = time.perf_counter() - start
    curve.points.append(curve.evaluate())
    return model, curve.points, seconds


def plot(results, path):
    """Per rung, PPO's success (top) and mean steps (bottom, log scale) on the curve's maps
    along training, each action set against its random policy (dotted); the mean steps of
    theta = 1 on the same maps dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = list(gridnav.ENV_IDS.values())
    rungs = sorted({r["rung"] for r in results}, key=order.index)
    fig, axes = plt.subplots(2, len(rungs), figsize=(4.2 * len(rungs), 6.2), squeeze=False, sharex="col")
    for k, rung in enumerate(rungs):
        top, bottom = axes[0][k], axes[1][k]
        runs = [r for r in results if r["rung"] == rung]
        for r in runs:
            colour = {"steps": "tab:blue", "waypoints": "tab:orange"}[r["actions"]]
            t = [p["timesteps"] / 1e3 for p in r["curve"]]
            label = f"PPO, {r['actions']}"
            top.plot(t, [100 * p["success"] for p in r["curve"]], marker="o", markersize=3, color=colour, label=label)
            bottom.plot(t, [p["mean_steps"] for p in r["curve"]], marker="o", markersize=3, color=colour, label=label)
            top.axhline(100 * r["random_curve"]["success"], linestyle=":", linewidth=1, color=colour)
            bottom.axhline(r["random_curve"]["mean_steps"], linestyle=":", linewidth=1, color=colour)
        bottom.axhline(runs[0]["teacher_curve"]["mean_steps"], linestyle="--", linewidth=1, color="black", label="theta = 1")
        top.set_title(f"{rung} ({len(runs[0]['curve_seeds'])} held-out maps)")
        top.set_ylabel("episodes that find the target, %")
        top.set_ylim(-2, 102)
        bottom.set_ylabel("mean steps")
        bottom.set_yscale("log")
        bottom.set_xlabel("PPO timesteps (thousands)")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
        top.legend(loc="center right", fontsize=8, title="dotted: random actions", title_fontsize=8)
        bottom.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, path)


def write(summary: dict, out: pathlib.Path) -> None:
    """``ladder_ppo.json`` and ``ladder_ppo.png`` of ``summary`` in ``out``, each written whole."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "ladder_ppo.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, out / "ladder_ppo.json")
    plot(summary["runs"], out / "ladder_ppo.png")
    print(f"wrote {out / 'ladder_ppo.json'} and ladder_ppo.png")


def complete(run: dict) -> dict:
    """A run of an older file with the curve's random and teacher lines it lacks, from the
    same seeds and the same seeded random policy."""
    seeds = run["curve_seeds"]
    if "random_curve" not in run:
        count = 16 if run["actions"] == "waypoints" else 4
        rand = run_episodes(run["rung"], run["actions"], seeds, random_policy(count, run["seed"]), run.get("observation", "normalized"))
        run["random_curve"] = without_steps(rand)
    if "teacher_curve" not in run:
        run["teacher"] = teacher_episodes(run["rung"], suite_seeds(run["rung"]))
        run["teacher_curve"] = first(run["teacher"], len(seeds))
    return run


def merge(files, out: pathlib.Path) -> int:
    """The runs of several ``ladder_ppo.json`` files as one summary and one picture."""
    summaries = [json.loads(pathlib.Path(f).read_text()) for f in files]
    merged = dict(summaries[0])
    merged["command"] = [s["command"] for s in summaries]
    merged["runs"] = [complete(r) for s in summaries for r in s["runs"]]
    write(merged, out)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rungs", default="find-16,search-16", help="comma-separated ladder rungs")
    parser.add_argument("--actions", default="steps,waypoints", help="comma-separated action sets")
    parser.add_argument("--timesteps", type=int, default=200_000, help="PPO's budget per run (decisions)")
    parser.add_argument("--seed", type=int, default=0, help="PPO's seed (weights, sampling)")
    parser.add_argument("--envs", type=int, default=16, help="environments stepped together")
    parser.add_argument("--eval-every", type=int, default=20_000, help="timesteps between curve points")
    parser.add_argument("--curve-maps", type=int, default=20, help="held-out maps of each curve point")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument(
        "--observation", default="normalized", help="the observation variant PPO sees (python/README.md)"
    )
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "results" / "ladder")
    parser.add_argument(
        "--merge",
        type=pathlib.Path,
        nargs="+",
        help="train nothing: merge the runs of these ladder_ppo.json files into OUT's json and picture",
    )
    args = parser.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.out)
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for rung in args.rungs.split(","):
        seeds = suite_seeds(rung)
        curve_seeds = seeds[: args.curve_maps]
        teacher = teacher_episodes(rung, seeds)
        for actions in args.actions.split(","):
            count = 16 if actions == "waypoints" else 4
            model, curve, seconds = train(
                rung,
                actions,
                args.timesteps,
                args.seed,
                curve_seeds,
                args.eval_every,
                args.envs,
                args.observation,
            )
            final = ppo_episodes(model, rung, actions, seeds, args.observation)
            greedy = ppo_episodes(model, rung, actions, seeds, args.observation, deterministic=True)
            rand = run_episodes(rung, actions, seeds, random_policy(count, args.seed), args.observation)
            results.append(
                {
                    "rung": rung,
                    "actions": actions,
                    "timesteps": args.timesteps,
                    "seed": args.seed,
                    "observation": args.observation,
                    "train_seconds": seconds,
                    "curve_seeds": curve_seeds,
                    "curve": curve,
                    "ppo": final,
                    "ppo_deterministic": greedy,
                    "random": rand,
                    "random_curve": first(rand, len(curve_seeds)),
                    "teacher": teacher,
                    "teacher_curve": first(teacher, len(curve_seeds)),
                }
            )
            print(
                f"{rung:<10} {actions:<9} PPO {args.timesteps} timesteps in {seconds:.0f} s: "
                f"success {100 * final['success']:.0f}%, mean steps {final['mean_steps']:.1f} "
                f"(most likely actions: {100 * greedy['success']:.0f}%, {greedy['mean_steps']:.1f}); "
                f"random: {100 * rand['success']:.0f}%, {rand['mean_steps']:.1f}",
                flush=True,
            )
    summary = {
        "cpu": platform.processor() or platform.machine(),
        "torch": torch.__version__,
        "threads": args.threads,
        "command": " ".join([pathlib.Path(sys.argv[0]).name] + (argv if argv is not None else sys.argv[1:])),
        "runs": results,
    }
    write(summary, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
