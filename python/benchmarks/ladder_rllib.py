#!/usr/bin/env python3
"""RLlib's PPO (Ray, new API stack) on a rung of gridnav's ladder through
:mod:`gridnav.rllib`, with ``--env-runners`` environment runners as Ray workers (a local Ray
by default, ``--address`` to join a cluster). Writes the learning curve (the runners'
episode return and length against sampled timesteps) and the evaluation on the rung's
held-out suite (success and mean steps, the most likely action and sampled, beside random
actions and theta = 1 in the same harness) to ``OUT/ladder_rllib.json``, the same summary as
``ladder_ppo.py``'s, and the curve to ``OUT/ladder_rllib.png``.

    python python/benchmarks/ladder_rllib.py --rung near-16 --observation window --timesteps 100000 --env-runners 2

PPO's batch is 2,048 steps, its minibatch 64 and 10 epochs a batch, learning rate 3e-4:
stable-baselines3's defaults with ``n_steps=256`` on 8 environments, so that the two scripts
compare at one budget.

Needs Ray with RLlib and torch (``pip install "ray[rllib]" torch matplotlib``) and the
gridnav package.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import time

import numpy as np

import gridnav
import gridnav.rllib

ROOT = pathlib.Path(__file__).resolve().parents[2]


def suite_seeds(rung: str, maps: int) -> list[int]:
    """The first ``maps`` seeds of the rung's held-out suite."""
    name = "detection-100" if rung == "detection" else f"ladder-{rung}"
    return json.loads((ROOT / "datasets" / f"{name}.json").read_text())["seeds"][:maps]


def episodes(env_config: dict, seeds, act) -> dict:
    """``act(observation, rng)``'s episodes on ``seeds``: success share and mean steps (a
    failure counts at the step limit)."""
    env = gridnav.rllib.make_env(env_config)
    rng = np.random.default_rng(0)
    steps, met = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs, rng))
            if terminated or truncated:
                steps.append(info["steps"])
                met.append(bool(terminated))
                break
    return {"success": float(np.mean(met)), "mean_steps": float(np.mean(steps)), "maps": len(seeds)}


def module_policy(module, deterministic: bool):
    """The RL module's action: its most likely one, or drawn from its distribution."""
    import torch

    def act(obs, rng):
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(obs[None], dtype=torch.float32)})
        logits = out["action_dist_inputs"][0].numpy().astype(np.float64)
        if deterministic:
            return int(np.argmax(logits))
        p = np.exp(logits - logits.max())
        return int(rng.choice(len(p), p=p / p.sum()))

    return act


def teacher_episodes(env_config: dict, seeds) -> dict:
    """Weighted theta = 1 on the same maps, through the gridnav package's baseline."""
    settings = {k: v for k, v in env_config.items() if k not in ("scenario", "observation", "actions", "flatten")}
    env = gridnav.GridNavEnv(env_config["scenario"], **settings)
    steps, met = [], []
    for seed in seeds:
        episode = gridnav.run_episode(env, gridnav.WeightedPolicy(theta=1.0), seed=int(seed))
        steps.append(episode["steps"])
        met.append(bool(episode["terminated"]))
    return {"success": float(np.mean(met)), "mean_steps": float(np.mean(steps)), "maps": len(seeds)}


def cpu_name() -> str:
    """The CPU's model name (``lscpu``'s), for the summary."""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rung", default="find-16", help="a ladder rung (docs/ladder.md)")
    parser.add_argument("--observation", default="normalized", help="an observation variant, flattened")
    parser.add_argument("--timesteps", type=int, default=100_000, help="PPO's budget (decisions)")
    parser.add_argument("--env-runners", type=int, default=2, help="environment runners (Ray workers)")
    parser.add_argument("--envs-per-runner", type=int, default=4, help="environments per runner")
    parser.add_argument("--seed", type=int, default=0, help="RLlib's seed")
    parser.add_argument("--minibatch", type=int, default=64, help="PPO's minibatch (SB3's default 64)")
    parser.add_argument("--epochs", type=int, default=10, help="PPO's epochs per batch (SB3's default 10)")
    parser.add_argument("--maps", type=int, default=100, help="held-out maps evaluated")
    parser.add_argument("--settings", default="{}", help="scenario settings as JSON (rewards, max_steps)")
    parser.add_argument("--address", default=None, help="a Ray cluster to join (default: a local Ray)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "results" / "rllib")
    args = parser.parse_args(argv)

    import ray
    from ray.rllib.algorithms.ppo import PPOConfig

    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    name = gridnav.rllib.register()
    env_config = {"scenario": args.rung, "observation": args.observation, **json.loads(args.settings)}
    config = (
        PPOConfig()
        .environment(name, env_config=env_config)
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .training(train_batch_size_per_learner=2048, minibatch_size=args.minibatch, num_epochs=args.epochs, lr=3e-4)
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    curve, start, sampled = [], time.time(), 0
    while sampled < args.timesteps:
        result = algo.train()
        runners = result.get("env_runners", {})
        sampled = int(result.get("num_env_steps_sampled_lifetime", runners.get("num_env_steps_sampled_lifetime", 0)))
        curve.append(
            {
                "timesteps": sampled,
                "seconds": time.time() - start,
                "episode_return_mean": runners.get("episode_return_mean"),
                "episode_len_mean": runners.get("episode_len_mean"),
            }
        )
        print(f"{sampled} timesteps, {curve[-1]['seconds']:.0f} s, episode length {curve[-1]['episode_len_mean']}", flush=True)
    wall = time.time() - start
    module = algo.get_module()
    seeds = suite_seeds(args.rung, args.maps)
    count = gridnav.rllib.make_env(env_config).action_space.n
    summary = {
        "rung": args.rung,
        "settings": env_config,
        "timesteps": sampled,
        "env_runners": args.env_runners,
        "wall_seconds": wall,
        "cpu": cpu_name(),
        "ppo_most_likely": episodes(env_config, seeds, module_policy(module, True)),
        "ppo_sampled": episodes(env_config, seeds, module_policy(module, False)),
        "random": episodes(env_config, seeds, lambda obs, rng: int(rng.integers(count))),
        "theta_1": teacher_episodes(env_config, seeds),
        "curve": curve,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ladder_rllib.json").write_text(json.dumps(summary, indent=2))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot([c["timesteps"] for c in curve], [c["episode_len_mean"] for c in curve], label="RLlib PPO (training episodes)")
        ax.axhline(summary["theta_1"]["mean_steps"], ls="--", c="grey", label="theta = 1")
        ax.set_xlabel("timesteps")
        ax.set_ylabel("mean episode length")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.out / "ladder_rllib.png", dpi=110)
    except ImportError:
        print("matplotlib is not installed: no curve picture")
    print(json.dumps({k: v for k, v in summary.items() if k != "curve"}, indent=2))
    algo.stop()
    ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
