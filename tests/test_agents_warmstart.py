"""agents.warmstart: a new run starts from a checkpoint's networks, and nothing else of it."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from agents.checkpoint import CheckpointError, export_actor, save_checkpoint
from agents.config import make_config
from agents.registry import agent_class
from agents.warmstart import NETWORKS, init_from

OBS = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


def _agent(algo="mptd3", seed=0, hidden=(16, 16), obs=OBS, **cfg):
    config = make_config(algo, {"hidden_sizes": list(hidden), "batch_size": 8, "learning_starts": 0, **cfg})
    return agent_class(algo)(obs, ACT, config, seed=seed)


def _trained(tmp_path, algo="mptd3", hidden=(16, 16)):
    """A source agent whose networks moved away from their initial values, saved as a checkpoint."""
    src = _agent(algo, seed=1, hidden=hidden)
    rng = np.random.default_rng(0)
    for _ in range(40):
        o = rng.normal(size=5).astype(np.float32)
        src.store(o, rng.uniform(-1, 1, 2).astype(np.float32), float(rng.normal()), o + 0.1, False, False)
    src.end_episode(True, False)
    for _ in range(6):
        src.update()
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, src, progress={"episode": 7, "total_steps": 40})
    return src, path


def test_the_networks_carry_over_and_the_rest_starts_fresh(tmp_path):
    src, path = _trained(tmp_path)
    new = _agent(seed=5, learning_rate=1e-4)
    fresh_rng = np.random.default_rng(5).random()
    record = init_from(new, path)
    for name in NETWORKS:
        a, b = getattr(src, name).state_dict(), getattr(new, name).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    obs = np.ones(5, np.float32)
    assert np.array_equal(new.act(obs, explore=False), src.act(obs, explore=False))
    assert new.updates == 0 and len(new.replay) == 0
    assert new.actor_optimizer.state_dict()["state"] == {}  # no Adam moments of the source
    assert new.config.learning_rate == 1e-4  # the new run's config, not the source's
    assert new.rng.random() == fresh_rng  # exploration seeded by the new run's seed
    assert record == {"init_from": str(path), "algo": "mptd3", "episodes": 7, "total_steps": 40}


def test_an_actor_file_is_refused_because_the_critics_are_missing(tmp_path):
    _, path = _trained(tmp_path)
    actor = tmp_path / "actor.pt"
    export_actor(path, actor)
    with pytest.raises(CheckpointError, match="actor only.*critics"):
        init_from(_agent(), actor)


@pytest.mark.parametrize("kwargs, match", [
    ({"algo": "td3"}, "was trained by mptd3.*--algo mptd3"),
    ({"hidden": (32, 16)}, r"actor does not fit.*hidden_sizes \[16, 16\]"),
    ({"obs": gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)}, "observes 5 entries.*7"),
])
def test_a_source_that_does_not_fit_is_refused_naming_the_file(tmp_path, kwargs, match):
    _, path = _trained(tmp_path)
    with pytest.raises(CheckpointError, match=match) as info:
        init_from(_agent(**kwargs), path)
    assert str(path) in str(info.value)


def test_non_finite_weights_are_refused(tmp_path):
    src, _ = _trained(tmp_path)
    with torch.no_grad():
        next(src.critic.parameters()).fill_(float("nan"))
    path = tmp_path / "nan.pt"
    save_checkpoint(path, src)
    with pytest.raises(CheckpointError, match="NaN"):
        init_from(_agent(), path)
