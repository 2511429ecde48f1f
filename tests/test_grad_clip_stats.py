"""tools/grad_clip_stats.py on a tiny trained checkpoint: its norms are torch's total norm of
the same gradient, and the clipped fractions behave as their definitions say at the extremes."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from uavsim.app.cli import main

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("grad_clip_stats", ROOT / "tools" / "grad_clip_stats.py")
gcs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gcs)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("gcs") / "run"
    assert main(["train", "--algo", "mptd3", "--scenario", "simple", "--episodes", "3", "--max-steps", "40",
                 "--set", "hidden_sizes=[16,16]", "--set", "batch_size=16", "--set", "learning_starts=30",
                 "--no-progress", "--no-tensorboard", "--threads", "1", "--out", str(out)]) == 0
    return out


def test_the_norm_is_torchs_total_norm_of_the_critic_gradient(run):
    from agents.buffers import Batch
    from agents.checkpoint import load_checkpoint

    r = gcs.measure(run, transitions=60, batches=1, batch_size=16, clip=0.5, seed=3)
    agent, data = load_checkpoint(run / "checkpoint.pt", load_replay=False)
    arrays = gcs.collect(agent, data["run"], 60, 3)
    idx = np.random.default_rng(3).integers(0, 60, 16)
    batch = Batch(*(torch.from_numpy(a[idx]) for a in arrays))
    q = agent.critic(batch.observations, batch.actions)
    loss = (q - agent.target(batch)).pow(2).mean(dim=1).sum()
    agent.critic_optimizer.zero_grad()
    loss.backward()
    total = float(torch.nn.utils.clip_grad_norm_(agent.critic_params, 1e9))  # returns the norm before clipping
    assert r["critic"]["norm_median"] == pytest.approx(total, rel=1e-5)
    assert r["critic"]["norm_clip_factor_median"] == pytest.approx(min(1.0, 0.5 / total), rel=1e-5)


def test_fractions_at_the_extremes(run):
    tiny = gcs.measure(run, transitions=60, batches=2, batch_size=16, clip=1e-30, seed=0)
    huge = gcs.measure(run, transitions=60, batches=2, batch_size=16, clip=1e30, seed=0)
    for net in ("critic", "actor"):
        assert tiny[net]["batches_over_clip"] == 1.0 and huge[net]["batches_over_clip"] == 0.0
        assert huge[net]["entries_over_clip"] == 0.0 and huge[net]["norm_clip_factor_median"] == 1.0
        assert 0.3 < tiny[net]["entries_over_clip"] <= 1.0  # every non-zero entry (dead ReLUs give zeros)
