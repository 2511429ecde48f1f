"""Batched evaluation gives every episode exactly what the sequential path (the same runner with one env) gives."""
from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest

import uavsim  # noqa: F401  (registers the env)
from uavsim.app.evaluation import batched as be

torch = pytest.importorskip("torch")
from agents.numpy_policy import NumpyPolicy  # noqa: E402

MODEL = "models/mptd3-simple/actor.pt"


@pytest.fixture(scope="module")
def policy():
    from pathlib import Path

    from agents import load_policy

    path = Path(__file__).resolve().parents[1] / MODEL
    return NumpyPolicy.from_policy(load_policy(path))


class CountingPolicy:
    """Wraps a policy and records the batch size of every call."""

    def __init__(self, policy):
        self.policy, self.sizes = policy, []

    def __call__(self, obs):
        self.sizes.append(len(obs))
        return self.policy(obs)


@pytest.mark.parametrize("scenario, n_envs", [("complex", 4), ("complex", 5), ("simple", 16)])
def test_batched_episodes_identical_to_sequential(policy, scenario, n_envs):
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario=scenario)
    seeds = range(100, 109)
    sequential = be.episode_records(policy, [make_env()], seeds)
    counting = CountingPolicy(policy)
    batched = be.evaluate_seeds(counting, make_env, seeds, n_envs=n_envs)
    assert batched == sequential  # outcome, success, steps, return, path length: bit for bit
    assert [r.seed for r in batched] == list(seeds)
    # one policy call per step for all live episodes, and episodes end at different steps
    assert counting.sizes[0] == min(n_envs, len(seeds))
    assert sum(counting.sizes) == sum(r.steps for r in sequential)
    assert len(set(r.steps for r in sequential)) > 1
    assert len(set(counting.sizes)) > 1


def test_the_one_env_reference_is_a_plain_loop(policy):
    """The reference path against a loop written out here: one observation per policy call, the
    return and the path length summed in step order."""
    seeds = range(200, 206)
    expected = []
    env = gym.make("uavsim/Pursuit-v0", scenario="complex")
    for i, s in enumerate(seeds):
        obs, info = env.reset(seed=s)
        last, path, ret, steps, done = info["pursuer"][:2], 0.0, 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            ret += float(reward)
            steps += 1
            path += math.hypot(info["pursuer"][0] - last[0], info["pursuer"][1] - last[1])
            last, done = info["pursuer"][:2], terminated or truncated
        expected.append(be.EpisodeRecord(i, s, info["outcome"], bool(info["is_success"]), steps, ret, path))
    assert be.episode_records(policy, [gym.make("uavsim/Pursuit-v0", scenario="complex")], seeds) == expected
    assert len({r.outcome for r in expected}) > 1 or len({r.steps for r in expected}) > 1


def test_workers_give_the_records_of_one_env_with_their_indices(policy):
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="simple")
    seeds = range(30, 41)
    assert be.evaluate_seeds(policy, make_env, seeds, n_envs=2, workers=2) == be.episode_records(policy, [make_env()],
                                                                                                   seeds)


def test_evaluate_batched_equals_evaluate_sequential_and_workers(policy):
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="complex")
    seq = be.evaluate_sequential(policy, make_env(), episodes=10, seed=7, meta={"m": 1})
    one = be.evaluate_batched(policy, make_env, episodes=10, seed=7, n_envs=3, meta={"m": 1})
    two = be.evaluate_batched(policy, make_env, episodes=10, seed=7, n_envs=2, workers=2, meta={"m": 1})
    assert one == seq and two == seq
    assert seq.episodes == 10 and sum(seq.outcomes.values()) == 10
    assert seq.mean_path_length is not None and seq.mean_path_length > 0


def test_generic_env_without_outcomes():
    env_id = "Pendulum-v1"
    make_env = functools.partial(gym.make, env_id, max_episode_steps=30)

    def zero(obs):
        return np.zeros((len(obs), 1), np.float32)

    records = be.evaluate_seeds(zero, make_env, [0, 1, 2], n_envs=2)
    assert records == be.episode_records(zero, [make_env()], [0, 1, 2])
    assert all(r.outcome == "timeout" and r.steps == 30 and r.path_length is None for r in records)
    result = be.summarize(records, seed=0)
    assert result.timeout_rate == 1.0 and result.mean_path_length is None


def test_rejects_bad_arguments(policy):
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="simple")
    with pytest.raises(ValueError, match="episodes"):
        be.evaluate_batched(policy, make_env, episodes=0)
    with pytest.raises(ValueError, match="n_envs"):
        be.evaluate_seeds(policy, make_env, [0], n_envs=0)
    assert be.evaluate_seeds(policy, make_env, []) == []
