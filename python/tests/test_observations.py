"""The observation variants: each inside its declared space, each a function of the layers,
the same in the single and the vector environment."""

from __future__ import annotations

import numpy as np
import pytest

import gridnav


def walked(observation: str, seed: int = 5, steps: int = 60):
    env = gridnav.GridNavEnv("detection", observation=observation)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    seen = [obs]
    for _ in range(steps):
        obs, *_ = env.step(int(rng.integers(4)))
        seen.append(obs)
    return env, seen


@pytest.mark.parametrize("kind", ["layers", "uint8", "normalized"])
def test_every_observation_lies_in_its_space(kind):
    env, seen = walked(kind)
    assert all(env.observation_space.contains(o) for o in seen)
    assert seen[0].dtype == env.observation_space.dtype


def test_uint8_and_normalized_are_the_layers_rescaled():
    _, layers = walked("layers")
    _, images = walked("uint8")
    _, scaled = walked("normalized")
    for x, img, s in zip(layers, images, scaled):
        assert img.dtype == np.uint8 and s.dtype == np.float32
        for k in (0, 2, 3, 5):  # the [0, 1] layers
            np.testing.assert_array_equal(img[k], np.rint(x[k] * 255).astype(np.uint8))
            np.testing.assert_array_equal(s[k], x[k])
        for k in (1, 4):  # the counts
            np.testing.assert_array_equal(img[k], np.clip(x[k], 0, 255).astype(np.uint8))
            np.testing.assert_allclose(s[k], np.log1p(np.maximum(x[k], 0)) / np.log(2 + 4000), rtol=1e-6)
    # An unobserved cell is grey, a wall black, the agent's cell bright.
    assert set(np.unique(images[0][0])) <= {0, 128, 255}
    assert images[-1][5].max() == 255 and (images[-1][5] == 255).sum() == 1


def test_the_vector_env_gives_the_single_envs_variant():
    single, seen = walked("uint8", seed=9, steps=0)
    vec = gridnav.VectorEnv(2, observation="uint8")
    obs, _ = vec.reset(seed=9)
    assert obs.dtype == np.uint8 and vec.single_observation_space == single.observation_space
    np.testing.assert_array_equal(obs[0], seen[0])


def test_an_unknown_variant_is_a_value_error():
    with pytest.raises(ValueError, match="observation must be one of"):
        gridnav.GridNavEnv("detection", observation="rgb")
    with pytest.raises(ValueError, match="observation must be one of"):
        gridnav.VectorEnv(2, observation="float16")
