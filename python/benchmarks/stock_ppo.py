#!/usr/bin/env python3
"""Stock stable-baselines3 PPO on a rung, as a user tries it first: ``PPO("MlpPolicy",
gridnav.sb3.VecEnv(8, RUNG, observation=...), n_steps=256)``, SB3's defaults otherwise, then
the most likely action and sampled actions on the first ``--maps`` maps of the rung's held-out
suite. ``--window R`` keeps the ``(2R + 1) x (2R + 1)`` cells around the agent of the
``egocentric`` observation; ``--settings`` changes the scenario (its rewards, say). The
table of docs/ladder.md ("Stock PPO with step actions") is made with it:

    python python/benchmarks/stock_ppo.py --rung find-16 --observation egocentric --window 5 \\
        --settings '{"rewards": {"step": -0.01, "find_true_target": 1.0}}'
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

import gridnav
from gridnav.sb3 import VecEnv
from ladder_rllib import suite_seeds, teacher_episodes  # the same held-out maps and theta = 1 as RLlib's script



def crop(obs, side: int, radius: int):
    """The ``(2 radius + 1)`` square around the agent of an ``egocentric`` observation."""
    if not radius:
        return obs
    c = side - 1
    return obs[..., c - radius : c + radius + 1, c - radius : c + radius + 1]


class Window(VecEnvWrapper):
    """The egocentric observation cut to the window around the agent."""

    def __init__(self, venv, side: int, radius: int):
        self.side, self.radius = side, radius
        shape = (6, 2 * radius + 1, 2 * radius + 1)
        super().__init__(venv, observation_space=spaces.Box(0.0, 1.0, shape, np.float32))

    def reset(self):
        return crop(self.venv.reset(), self.side, self.radius)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = crop(info["terminal_observation"], self.side, self.radius)
        return crop(obs, self.side, self.radius), rewards, dones, infos


class Curve(BaseCallback):
    """The training episodes' mean length (SB3's last 100) after every rollout, against
    timesteps: the learning curve."""

    def __init__(self):
        super().__init__()
        self.points = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = self.model.ep_info_buffer
        if episodes:
            self.points.append({"timesteps": self.num_timesteps,
                                "episode_len_mean": float(np.mean([e["l"] for e in episodes]))})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rung", default="find-16")
    parser.add_argument("--observation", default="egocentric")
    parser.add_argument("--window", type=int, default=0, help="egocentric only: the radius kept (0: all)")
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--settings", default="{}", help="scenario settings as JSON")
    parser.add_argument("--maps", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--curve", type=pathlib.Path, default=None, help="write the learning curve (JSON) here")
    args = parser.parse_args(argv)
    if args.window and args.observation != "egocentric":
        parser.error("--window needs --observation egocentric")
    torch.set_num_threads(1)
    settings = json.loads(args.settings)
    env = VecEnv(8, scenario=args.rung, observation=args.observation, **settings)
    side = env.observation_space.shape[1] // 2 + 1
    if args.window:
        env = Window(env, side, args.window)
    env.seed(10**9)
    env = VecMonitor(env)  # the episodes' lengths for the curve; observations and rewards as they are
    start = time.time()
    curve = Curve()
    model = PPO("MlpPolicy", env, n_steps=256, seed=args.seed, verbose=0).learn(args.timesteps, callback=curve)
    training = time.time() - start
    seeds = suite_seeds(args.rung, args.maps)

    def evaluate(deterministic: bool) -> dict:
        single = gridnav.GridNavEnv(args.rung, observation=args.observation, **settings)
        met, steps = [], []
        for seed in seeds:
            obs, _ = single.reset(seed=seed)
            n = 0
            while True:
                action, _ = model.predict(crop(obs, side, args.window), deterministic=deterministic)
                obs, _, terminated, truncated, _ = single.step(action)
                n += 1
                if terminated or truncated:
                    break
            met.append(bool(terminated))
            steps.append(n)
        return {"success": float(np.mean(met)), "mean_steps": float(np.mean(steps))}

    if args.curve:
        args.curve.parent.mkdir(parents=True, exist_ok=True)
        args.curve.write_text(json.dumps(curve.points))
    print(json.dumps({**{k: str(v) if isinstance(v, pathlib.Path) else v for k, v in vars(args).items()},
                      "training_seconds": round(training, 1),
                      "most_likely": evaluate(True), "sampled": evaluate(False),
                      "theta_1": teacher_episodes({"scenario": args.rung, **settings}, seeds)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
