#!/usr/bin/env python3
"""PPO (stable-baselines3) on gridnav's Rust vector environment (`gridnav.sb3.VecEnv`), then
its episodes on held-out seeds against a random policy and the weighted baseline (theta = 1),
and the collection speed against SB3's DummyVecEnv of the same environment.

    python examples/ppo_sb3.py --scenario sweep --timesteps 100000 --policy CnnPolicy

Needs stable-baselines3 (and so torch) and the gridnav package (`pip install ./python`).
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import gridnav
from gridnav.sb3 import VecEnv


class CollectionClock(BaseCallback):
    """Seconds and environment steps spent collecting rollouts (not in the gradient steps)."""

    def __init__(self):
        super().__init__()
        self.seconds, self.steps, self._start = 0.0, 0, None

    def _on_rollout_start(self):
        self._start = time.perf_counter()

    def _on_rollout_end(self):
        self.seconds += time.perf_counter() - self._start
        self.steps += self.model.n_steps * self.model.n_envs

    def _on_step(self):
        return True


def episodes(env, act, seeds) -> list[tuple[int, bool]]:
    """Steps and whether the goal was met, per seed, of ``act(obs, env) -> action``."""
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs, env))
            if terminated or truncated:
                out.append((info["steps"], bool(terminated)))
                break
    return out


def describe(name, results):
    steps = [s for s, _ in results]
    met = sum(ok for _, ok in results)
    print(f"  {name:<22} mean {np.mean(steps):7.1f}  median {np.median(steps):7.1f} steps, goal met in {met}/{len(results)}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="sweep", help="detection, sweep or a scenario file")
    p.add_argument("--policy", default="CnnPolicy", choices=["CnnPolicy", "MlpPolicy"])
    p.add_argument("--timesteps", type=int, default=100_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--max-steps", type=int, default=500, help="the scenario's max_steps while training and evaluating")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--speed-steps", type=int, default=4096, help="environment steps per PPO collection timed against DummyVecEnv")
    args = p.parse_args()
    torch.manual_seed(args.seed)
    observation = "uint8" if args.policy == "CnnPolicy" else "normalized"
    settings = {"max_steps": args.max_steps}
    print(f"gridnav {args.scenario}, max_steps {args.max_steps}, {args.envs} environments, PPO {args.policy}, "
          f"observation {observation!r}, torch on {torch.get_num_threads()} threads")

    check_env(gridnav.GridNavEnv(args.scenario, observation=observation, **settings))
    print("SB3's check_env: passed on GridNavEnv")

    # Stepping speed without a policy: random actions, the Rust vector against DummyVecEnv.
    makers = (
        ("gridnav.sb3.VecEnv", lambda: VecEnv(args.envs, args.scenario, observation=observation, **settings)),
        ("DummyVecEnv", lambda: DummyVecEnv([lambda: gridnav.GridNavEnv(args.scenario, observation=observation, **settings)] * args.envs)),
    )
    for name, make in makers:
        env = make()
        env.seed(args.seed)
        env.reset()
        actions = np.random.default_rng(args.seed).integers(0, 4, (args.speed_steps // args.envs, args.envs))
        start = time.perf_counter()
        for a in actions:
            env.step(a)
        print(f"random stepping on {name:<19} {actions.size / (time.perf_counter() - start):8.0f} environment steps/s")

    # Collection speed: the same PPO, rollouts only timed, on the Rust vector and on DummyVecEnv.
    for name, make in (
        ("gridnav.sb3.VecEnv", lambda: VecEnv(args.envs, args.scenario, observation=observation, **settings)),
        ("DummyVecEnv", lambda: DummyVecEnv([lambda: gridnav.GridNavEnv(args.scenario, observation=observation, **settings)] * args.envs)),
    ):
        env = make()
        clock = CollectionClock()
        model = PPO(args.policy, env, n_steps=max(args.speed_steps // args.envs, 8), seed=args.seed, verbose=0)
        model.learn(total_timesteps=2 * model.n_steps * args.envs, callback=clock)
        print(f"PPO collection on {name:<19} {clock.steps / clock.seconds:8.0f} environment steps/s "
              f"({clock.steps} steps with the policy's forward passes)")

    env = VecEnv(args.envs, args.scenario, observation=observation, **settings)
    env.seed(args.seed)
    model = PPO(args.policy, env, seed=args.seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    print(f"trained {args.timesteps} steps in {time.perf_counter() - start:.0f} s")

    seeds = range(1_000_000, 1_000_000 + args.eval_episodes)
    test = gridnav.GridNavEnv(args.scenario, observation=observation, **settings)
    rng = np.random.default_rng(args.seed)
    weighted = gridnav.WeightedPolicy(theta=1.0)
    print(f"on {args.eval_episodes} held-out seeds ({seeds.start}...):")
    describe("PPO (deterministic)", episodes(test, lambda o, e: int(model.predict(o, deterministic=True)[0]), seeds))
    describe("random", episodes(test, lambda o, e: int(rng.integers(4)), seeds))
    describe("weighted theta = 1", episodes(test, lambda o, e: weighted(e), seeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
