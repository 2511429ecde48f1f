"""Map variants as env ids: ``uavsim/Pursuit-simple-v0`` / ``-complex-v0`` with
``max_episode_steps`` in their spec, flying the very episodes ``uavsim/Pursuit-v0`` flies."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavsim
from uavsim.scenario import load_scenario


def _episode(env, seed: int, action) -> list:
    obs, info = env.reset(seed=seed)
    steps = [(obs.tobytes(), info.get("outcome"))]
    while True:
        obs, reward, terminated, truncated, info = env.step(action)
        steps.append((obs.tobytes(), float(reward), terminated, truncated, info.get("outcome")))
        if terminated or truncated:
            return steps


@pytest.mark.parametrize("name", uavsim.VARIANTS)
def test_variant_spec_has_the_maps_step_limit(name):
    spec = gym.spec(uavsim.variant_id(name))
    assert spec.max_episode_steps == load_scenario(name).episode.max_steps
    assert spec.kwargs == {"scenario": name}
    env = gym.make(uavsim.variant_id(name))
    assert env.unwrapped.scenario.name == name
    env.close()


@pytest.mark.parametrize("name", uavsim.VARIANTS)
def test_variant_episodes_equal_the_base_envs_timeouts_included(name):
    """A slow circling pursuer reaches the step limit: the TimeLimit of the spec truncates at the
    same step as the env itself (outcome 'timeout'), so nothing is cut short or doubled."""
    variant, base = gym.make(uavsim.variant_id(name)), gym.make(uavsim.ENV_ID, scenario=name)
    limit = load_scenario(name).episode.max_steps
    action = np.array([-1.0, 0.3], dtype=np.float32)  # slowest speed, turning: a timeout somewhere
    outcomes = []
    for seed in range(3):
        a, b = _episode(variant, seed, action), _episode(base, seed, action)
        assert a == b
        outcomes.append((a[-1][-1], len(a) - 1))
    assert all(steps <= limit for _, steps in outcomes)
    assert ("timeout", limit) in outcomes, outcomes
    variant.close(), base.close()


def test_a_longer_limit_needs_both_settings():
    env = gym.make(uavsim.variant_id("simple"), max_steps=40, max_episode_steps=40)
    base = gym.make(uavsim.ENV_ID, scenario="simple", max_steps=40)
    action = np.array([-1.0, 0.3], dtype=np.float32)
    assert _episode(env, 0, action) == _episode(base, 0, action)
    env.close(), base.close()
