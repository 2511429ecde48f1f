"""Checkpoints: round trip, actor export, and one clear error for every bad file."""
import os

import gymnasium as gym
import numpy as np
import pytest
import torch

pytestmark = pytest.mark.usefixtures("one_torch_thread")


from agents.checkpoint import CheckpointError, export_actor, load_checkpoint, load_policy, save_checkpoint
from agents.config import make_config
from agents.mptd3 import MPTD3
from agents.td3 import TD3

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)


def _trained(algo="mptd3"):
    cls = MPTD3 if algo == "mptd3" else TD3
    agent = cls(OBS, ACT, make_config(algo, {"hidden_sizes": (16, 16), "batch_size": 8, "temporary_pool_size": 5}
                                      if algo == "mptd3" else {"hidden_sizes": (16, 16), "batch_size": 8}), seed=3)
    rng = np.random.default_rng(0)
    for i in range(40):
        agent.store(rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 2), float(rng.normal()), rng.uniform(-1, 1, 3), i % 9 == 0)
        if i % 12 == 11:
            agent.end_episode(success=i % 24 == 23, timeout=False)
    for _ in range(5):
        agent.update()
    return agent


@pytest.fixture
def saved(tmp_path):
    agent = _trained()
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, agent, progress={"episode": 3}, run={"env_id": "Tiny"})
    return agent, path


def test_round_trip_identical_actions_and_updates(saved):
    agent, path = saved
    loaded, data = load_checkpoint(path)
    obs = np.random.default_rng(1).uniform(-1, 1, (10, 3)).astype(np.float32)
    for o in obs:
        np.testing.assert_array_equal(agent.act(o, explore=False), loaded.act(o, explore=False))
        np.testing.assert_array_equal(agent.act(o), loaded.act(o))  # exploration RNG restored too
    for name in ("temporary_pool", "success_pool", "failure_pool"):
        assert len(getattr(loaded.replay, name)) == len(getattr(agent.replay, name))
    agent.pop_losses()
    agent.update(); loaded.update()
    assert agent.pop_losses() == loaded.pop_losses()
    assert data["progress"] == {"episode": 3} and data["run"] == {"env_id": "Tiny"}
    assert {"python", "torch", "numpy", "gymnasium"} <= set(data["versions"])
    torch.load(path, weights_only=True)  # plain safe load works


def test_policy_from_checkpoint_and_exported_actor(saved, tmp_path):
    agent, path = saved
    export_actor(path, tmp_path / "actor.pt")
    assert os.path.getsize(tmp_path / "actor.pt") < os.path.getsize(path)
    obs = np.random.default_rng(2).uniform(-1, 1, (6, 3)).astype(np.float32)
    expected = np.stack([agent.act(o, explore=False) for o in obs])
    for file in (path, tmp_path / "actor.pt"):
        policy = load_policy(file)
        np.testing.assert_array_equal(np.stack([policy(o) for o in obs]), expected)
        np.testing.assert_allclose(policy(obs), expected, atol=1e-6)  # batched: another GEMM kernel
    with pytest.raises(CheckpointError, match="not a training checkpoint"):
        load_checkpoint(tmp_path / "actor.pt")


def test_truncated_file(saved):
    _, path = saved
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="checkpoint.pt: not a readable checkpoint"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError):
        load_policy(path)


def test_random_bytes_and_missing_file(tmp_path):
    path = tmp_path / "noise.pt"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(CheckpointError, match="noise.pt: not a readable checkpoint"):
        load_policy(path)
    with pytest.raises(CheckpointError, match="cannot read"):
        load_policy(tmp_path / "missing.pt")
    assert issubclass(CheckpointError, ValueError)


def test_foreign_and_pickled_code_files(tmp_path):
    torch.save({"state_dict": {}}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a uavsim.agents checkpoint"):
        load_policy(tmp_path / "foreign.pt")
    torch.save({"format": "uavsim.agents", "obj": gym.spaces.Discrete(2)}, tmp_path / "code.pt")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_policy(tmp_path / "code.pt")


def test_architecture_mismatch(saved, tmp_path):
    _, path = saved
    data = torch.load(path, weights_only=True)
    data["config"]["hidden_sizes"] = [32, 16]
    torch.save(data, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="mismatch.pt: weights do not match the architecture"):
        load_checkpoint(tmp_path / "mismatch.pt", load_replay=False)
    with pytest.raises(CheckpointError, match="mismatch.pt: actor weights do not match"):
        load_policy(tmp_path / "mismatch.pt")
    data["config"]["hidden_sizes"] = [16, 16]
    data["spaces"]["obs_dim"] = 4
    torch.save(data, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="architecture"):
        load_checkpoint(tmp_path / "mismatch.pt", load_replay=False)


def _replay_file(path):
    (replay,) = path.parent.glob("checkpoint-replay-*.npz")
    return replay


def test_replay_from_another_save_or_corrupt(saved, tmp_path):
    agent, path = saved
    old = _replay_file(path)
    data = old.read_bytes()
    save_checkpoint(path, agent)  # a new save with a new replay id
    new = _replay_file(path)
    assert new != old and not old.exists()  # the stale replay is gone
    new.write_bytes(data)
    with pytest.raises(CheckpointError, match=f"{new.name}: belongs to another save"):
        load_checkpoint(path)
    new.write_bytes(data[:100])
    with pytest.raises(CheckpointError, match=f"{new.name}: not a readable replay"):
        load_checkpoint(path)
    new.unlink()
    with pytest.raises(CheckpointError) as missing:
        load_checkpoint(path)
    message = str(missing.value)  # missing, not "corrupt"; and what one can do next
    assert message.startswith(f"{new}: missing: resuming training from checkpoint.pt needs this replay file")
    assert "corrupt" not in message and "beside it" not in message
    assert "start the run over" in message and "agents.load_policy" in message
    assert load_policy(path)(np.zeros(3, np.float32)).shape == (2,)  # as it says: the policy still loads
    old.write_bytes(data)  # a replay of another save lies beside it: named, and not taken for the missing one
    with pytest.raises(CheckpointError, match=f"{new.name}: missing: .*{old.name} beside it belongs to another save"):
        load_checkpoint(path)
    old.unlink()
    new.mkdir()
    with pytest.raises(CheckpointError, match=f"{new.name}: cannot read the replay file of checkpoint.pt: is a directory"):
        load_checkpoint(path)


def test_interrupted_save_keeps_the_previous_pair(saved, monkeypatch):
    agent, path = saved
    import agents.checkpoint as ck

    real = ck.atomic_write
    def fail_on_checkpoint(target, write):
        if str(target).endswith(".pt"):
            raise KeyboardInterrupt
        real(target, write)
    monkeypatch.setattr(ck, "atomic_write", fail_on_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, agent)
    monkeypatch.setattr(ck, "atomic_write", real)
    load_checkpoint(path)  # the old checkpoint still finds its own replay


def test_atomic_save_leaves_no_temp_files(saved):
    _, path = saved
    names = sorted(p.name for p in path.parent.iterdir())
    assert names[0] == "checkpoint-replay-" + names[0][18:] and names[1:] == ["checkpoint.pt"]
    assert not [n for n in names if n.endswith(".tmp")]
