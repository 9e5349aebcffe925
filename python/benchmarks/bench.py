"""Steps per second of gridnav from Python against Minigrid, measured back to back.

    python python/benchmarks/bench.py [--seconds 3] [--num-envs 64] [--json results/python-bench.json]

Single environments run pinned to one core with random actions (Gymnasium's `gym.make`,
wrappers included; Minigrid's observation is its default dict). `VectorEnv` runs on every
core with observations written for every environment at every step. Prints a Markdown table
and the CPU model; `--json` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def single(env_id: str, seconds: float) -> float:
    """Random-action steps per second of one environment made by `gym.make`."""
    import gymnasium as gym
    import numpy as np

    if env_id.startswith("MiniGrid"):
        import minigrid  # noqa: F401  (registers the environments)
    else:
        import gridnav  # noqa: F401
    env = gym.make(env_id)
    n_actions = int(env.action_space.n)
    actions = [int(a) for a in np.random.default_rng(0).integers(n_actions, size=1 << 16)]
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while True:
        for a in actions[:4096]:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += 4096
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed


def vector(num_envs: int, seconds: float, copy: bool) -> float:
    """Environment steps per second of `gridnav.VectorEnv` (all cores)."""
    import numpy as np

    import gridnav

    env = gridnav.VectorEnv(num_envs, "detection", copy=copy)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.integers(4, size=(64, num_envs), dtype=np.int64)
    calls, start = 0, time.perf_counter()
    while True:
        for a in actions:
            env.step(a)
        calls += len(actions)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * num_envs / elapsed


def child(args) -> None:
    if args.part == "single":
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        value = single(args.env, args.seconds)
    else:
        value = vector(args.num_envs, args.seconds, args.copy)
    print(json.dumps({"steps_per_second": value}))


def run_child(*extra: str, seconds: float) -> float:
    out = subprocess.run(
        [sys.executable, __file__, "--seconds", str(seconds), *extra],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["steps_per_second"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per row")
    parser.add_argument("--num-envs", type=int, default=64, help="environments of VectorEnv")
    parser.add_argument("--json", help="also write the results to this file")
    parser.add_argument("--part", choices=["single", "vector"], help=argparse.SUPPRESS)
    parser.add_argument("--env", help=argparse.SUPPRESS)
    parser.add_argument("--copy", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.part:
        child(args)
        return
    rows = []
    for env_id in ["MiniGrid-Empty-16x16-v0", "MiniGrid-FourRooms-v0", "gridnav/Detection-v0", "gridnav/Sweep-v0"]:
        rows.append((f"`{env_id}`, gym.make, one core", run_child("--part", "single", "--env", env_id, seconds=args.seconds)))
    for copy in (False, True):
        label = f"`gridnav.VectorEnv({args.num_envs}, copy={copy})`, {len(os.sched_getaffinity(0))} cores"
        extra = ["--part", "vector", "--num-envs", str(args.num_envs)] + (["--copy"] if copy else [])
        rows.append((label, run_child(*extra, seconds=args.seconds)))
    minigrid = rows[0][1]
    print(f"CPU: {cpu_model()}; Python {platform.python_version()}")
    print("| environment | steps per second | vs Minigrid Empty-16x16 |")
    print("|---|---|---|")
    for label, value in rows:
        print(f"| {label} | {value:,.0f} | {value / minigrid:.1f}x |")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        tmp = args.json + ".tmp"
        with open(tmp, "w") as f:
            json.dump({"cpu": cpu_model(), "rows": [{"environment": k, "steps_per_second": v} for k, v in rows]}, f, indent=1)
        os.replace(tmp, args.json)


if __name__ == "__main__":
    main()
