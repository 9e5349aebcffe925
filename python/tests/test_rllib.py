"""gridnav.rllib with Ray RLlib: the registered creator makes the environment inside Ray's
environment runners (which never imported gridnav) with a flat observation RLlib's default
model takes, and a local run with two runners as Ray workers collects and trains. Skipped
where Ray with RLlib is not installed: CI does not install it (Ray and torch are several
gigabytes and a local Ray takes tens of seconds to start); docs/scale.md runs it."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("torch")

import gridnav.rllib  # noqa: E402


def test_the_creator_flattens_the_layers_and_knows_the_rung():
    env = gridnav.rllib.make_env({"scenario": "find-16", "max_steps": 50})
    obs, info = env.reset(seed=300000)
    assert obs.shape == (6 * 16 * 16,) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert env.unwrapped.max_steps == 50
    layered = gridnav.rllib.make_env({"scenario": "find-16", "flatten": False})
    assert layered.observation_space.shape == (6, 16, 16)


def test_rllib_ppo_collects_and_trains_with_two_env_runners():
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        name = gridnav.rllib.register()
        config = (
            PPOConfig()
            .environment(name, env_config={"scenario": "find-16", "max_steps": 64})
            .env_runners(num_env_runners=2, num_envs_per_env_runner=1, rollout_fragment_length=64)
            .training(train_batch_size_per_learner=256, minibatch_size=64, num_epochs=1)
            .debugging(seed=0)
        )
        algo = config.build_algo()
        sampled = 0
        for _ in range(2):
            result = algo.train()
            sampled = result["num_env_steps_sampled_lifetime"]
        assert sampled >= 512
        assert result["env_runners"]["num_episodes_lifetime"] > 0
        algo.stop()
    finally:
        ray.shutdown()
