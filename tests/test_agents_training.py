"""The generic trainer: outcome hook, metrics, determinism, resume, Ctrl-C."""
import csv
import os
import signal

import gymnasium as gym
import numpy as np
import pytest
import torch

pytestmark = pytest.mark.usefixtures("one_torch_thread")


from agents.config import make_config
from agents.mptd3 import MPTD3
from agents.td3 import TD3
from agents.metrics import METRICS_HEADER
from agents.training import resume_run, train

CONFIG = {"hidden_sizes": (16, 16), "batch_size": 16, "learning_starts": 30}


class TinyEnv(gym.Env):
    """A Box/Box env whose episodes end by termination (success or not) or by truncation."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)

    def __init__(self, sigint_at: int | None = None):
        self.sigint_at, self.total = sigint_at, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.length = 0, int(self.np_random.integers(4, 16))
        self.x = self.np_random.uniform(-1, 1, 3).astype(np.float32)
        return self.x, {}

    def step(self, action):
        self.t += 1
        self.total += 1
        if self.sigint_at is not None and self.total == self.sigint_at:
            os.kill(os.getpid(), signal.SIGINT)
        reward = -float(abs(action[0] / 2 - self.x[0]))
        self.x = np.clip(self.x + 0.1 * self.np_random.normal(size=3), -1, 1).astype(np.float32)
        terminated = self.t >= self.length
        truncated = not terminated and self.t >= 12
        info = {}
        if terminated or truncated:
            info["is_success"] = bool(terminated and self.np_random.random() < 0.5)
        return self.x, reward, terminated, truncated, info


def _run(out, episodes, algo="mptd3", seed=5, **kw):
    env = TinyEnv(kw.pop("sigint_at", None))
    agent = (MPTD3 if algo == "mptd3" else TD3)(env.observation_space, env.action_space,
                                               make_config(algo, CONFIG), seed=seed)
    return agent, train(env, agent, out, episodes=episodes, seed=seed, show_progress=False, tensorboard=False,
                        run={"env_id": "Tiny"}, **kw)


def _rows(out):
    with open(out / "metrics.csv", newline="") as f:
        return list(csv.reader(f))


def _without_wall_time(rows):
    return [r[:-1] for r in rows]


def test_metrics_and_outcome_hook(tmp_path):
    calls = []

    class Spy(MPTD3):
        def end_episode(self, success, timeout):
            calls.append((success, timeout))
            super().end_episode(success, timeout)

    env = TinyEnv()
    agent = Spy(env.observation_space, env.action_space, make_config("mptd3", CONFIG), seed=1)
    result = train(env, agent, tmp_path / "run", episodes=12, seed=1, show_progress=False, tensorboard=False)
    rows = _rows(tmp_path / "run")
    assert tuple(rows[0]) == METRICS_HEADER
    assert [int(r[0]) for r in rows[1:]] == list(range(1, 13)) and len(calls) == 12
    for row, (success, timeout) in zip(rows[1:], calls):
        assert row[5] == str(int(success))
        assert row[4] == ("timeout" if timeout else "terminated")
        assert not (success and timeout)
    assert int(rows[-1][2]) == result.total_steps == sum(int(r[1]) for r in rows[1:])
    assert float(rows[-1][6]) == pytest.approx(sum(int(r[5]) for r in rows[1:]) / 12)
    assert rows[-1][7] != "" and rows[1][7] == ""  # no losses during warm-up
    pools = agent.replay
    assert len(pools.temporary_pool) == 0 and len(pools) == result.total_steps
    files = set(os.listdir(tmp_path / "run"))
    assert {"config.json", "metrics.csv", "checkpoint.pt"} <= files
    assert len([f for f in files if f.startswith("checkpoint-replay-") and f.endswith(".npz")]) == 1


def test_refuses_to_overwrite_a_run(tmp_path):
    _run(tmp_path / "run", 1)
    with pytest.raises(ValueError, match="already holds a run"):
        _run(tmp_path / "run", 2)


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_same_seed_identical_run(tmp_path, algo):
    a, _ = _run(tmp_path / "a", 10, algo)
    b, _ = _run(tmp_path / "b", 10, algo)
    assert _without_wall_time(_rows(tmp_path / "a")) == _without_wall_time(_rows(tmp_path / "b"))
    assert all(torch.equal(p, q) for p, q in zip(a.actor.parameters(), b.actor.parameters()))
    c, _ = _run(tmp_path / "c", 10, algo, seed=6)
    assert _without_wall_time(_rows(tmp_path / "a")) != _without_wall_time(_rows(tmp_path / "c"))


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_resume_equals_uninterrupted_run(tmp_path, algo):
    full, _ = _run(tmp_path / "full", 10, algo)
    _run(tmp_path / "part", 4, algo)
    agent, data = resume_run(tmp_path / "part")
    assert data["progress"]["episode"] == 4
    train(TinyEnv(), agent, tmp_path / "part", episodes=10, seed=5, resume_data=data, show_progress=False,
          tensorboard=False)
    assert _without_wall_time(_rows(tmp_path / "full")) == _without_wall_time(_rows(tmp_path / "part"))
    assert all(torch.equal(p, q) for p, q in zip(full.actor.parameters(), agent.actor.parameters()))
    assert agent.updates == full.updates


def test_resume_drops_rows_after_the_checkpoint(tmp_path):
    _run(tmp_path / "run", 6, checkpoint_every=3)
    rows = _rows(tmp_path / "run")
    # simulate a crash after episode 7 was logged but before the next checkpoint
    (tmp_path / "run" / "metrics.csv").write_text("\n".join(",".join(r) for r in rows + [["7"] + rows[-1][1:]]) + "\n")
    agent, data = resume_run(tmp_path / "run")
    train(TinyEnv(), agent, tmp_path / "run", episodes=8, seed=5, resume_data=data, show_progress=False,
          tensorboard=False)
    assert [int(r[0]) for r in _rows(tmp_path / "run")[1:]] == list(range(1, 9))


def test_ctrl_c_saves_and_resume_continues(tmp_path):
    agent, result = _run(tmp_path / "run", 50, sigint_at=100)
    rows = _rows(tmp_path / "run")
    finished = sum(int(r[1]) for r in rows[1:])  # the cut episode's steps are not counted (issue 14)
    assert result.interrupted and result.total_steps == finished < 100 and result.episodes < 50
    assert int(rows[-1][2]) == finished and result.signal == signal.SIGINT
    assert len(agent.replay.temporary_pool) == 0  # the cut episode's pool dropped
    resumed, data = resume_run(tmp_path / "run")
    assert data["progress"]["total_steps"] == finished and data["progress"]["episode"] == result.episodes
    wall = float(_rows(tmp_path / "run")[-1][-1])
    result2 = train(TinyEnv(), resumed, tmp_path / "run", episodes=result.episodes + 3, seed=5, resume_data=data,
                    show_progress=False, tensorboard=False)
    rows = _rows(tmp_path / "run")
    assert not result2.interrupted and [int(r[0]) for r in rows[1:]] == list(range(1, result.episodes + 4))
    assert int(rows[-3][2]) > finished and float(rows[-1][-1]) >= wall


def test_max_total_steps_stops_and_saves(tmp_path):
    agent, result = _run(tmp_path / "run", 1000, max_total_steps=50)
    finished = sum(int(r[1]) for r in _rows(tmp_path / "run")[1:])  # the episode cut at step 50 is dropped
    assert result.total_steps == finished <= 50 and not result.interrupted
    _, data = resume_run(tmp_path / "run")
    assert data["progress"]["total_steps"] == finished
