#!/usr/bin/env python3
"""Sampling throughput of gridnav's environments on Ray against one plain process: random
step actions on ``--rung`` for ``--steps`` steps per worker, in this process, in one Ray
worker, and in ``--workers`` Ray workers at once (each its own environment and seeds).
Prints environment steps per second and each line's ratio to one worker (Ray's overhead and
its scaling over cores).

    python python/benchmarks/ray_throughput.py --rung find-16 --steps 200000 --workers 2
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def sample(rung: str, steps: int, seed: int) -> float:
    """Steps per second of random actions on ``rung`` for ``steps`` steps."""
    import gridnav

    env = gridnav.GridNavEnv(rung)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, env.action_space.n, size=steps)
    env.reset(seed=seed)
    episode = seed
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            episode += 1
            env.reset(seed=episode)
    return steps / (time.perf_counter() - start)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rung", default="find-16")
    parser.add_argument("--steps", type=int, default=200_000, help="steps per worker")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--address", default=None, help="a Ray cluster to join (default: a local Ray)")
    args = parser.parse_args(argv)

    import ray

    one_process = sample(args.rung, args.steps, 1_000_000)
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(sample)
    ray.get(remote.remote(args.rung, 1000, 0))  # start a worker before timing
    start = time.perf_counter()
    ray.get(remote.remote(args.rung, args.steps, 2_000_000))
    one_worker = args.steps / (time.perf_counter() - start)
    start = time.perf_counter()
    ray.get([remote.remote(args.rung, args.steps, 3_000_000 + k * 10**5) for k in range(args.workers)])
    many = args.workers * args.steps / (time.perf_counter() - start)
    ray.shutdown()
    rows = {"one process": one_process, "one Ray worker": one_worker, f"{args.workers} Ray workers": many}
    for name, rate in rows.items():
        print(f"{name:>16}: {rate:10.0f} steps/s, {rate / one_worker:.2f}x one worker")
    print(json.dumps({k: round(v) for k, v in rows.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
