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
    finished = sum(int(r[1]) for r in rows[1:])  # the cut episode's steps are not counted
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


# -- the progress bar's time left (plain numbers: no clock in these tests) ------------------------
from agents.callbacks import EpisodeSummary, ProgressBar, training_eta  # noqa: E402


def test_eta_is_the_steps_left_at_the_rate_since_the_warm_up():
    # 1000 training steps in 100 s: 10 steps/s; 5 episodes left of mean length 150 -> 750 steps -> 75 s
    assert training_eta(elapsed=100.0, steps=1000, episodes_left=5, recent_lengths=[200, 200, 100, 100]) == 75.0
    assert training_eta(elapsed=100.0, steps=1000, episodes_left=5, recent_lengths=[150], steps_cap=300) == 30.0
    assert training_eta(elapsed=100.0, steps=1000, episodes_left=0, recent_lengths=[150]) == 0.0
    assert training_eta(elapsed=0.0, steps=0, episodes_left=5, recent_lengths=[150]) is None  # no rate yet
    assert training_eta(elapsed=5.0, steps=100, episodes_left=5, recent_lengths=[]) is None
    assert training_eta(elapsed=5.0, steps=100, episodes_left=5, recent_lengths=[10], min_steps=500) is None


def _summary(episode, steps, total_steps, wall_time):
    return EpisodeSummary(episode, steps, total_steps, 0.0, "timeout", False, 0.0, None, None, wall_time, 0.0)


def test_progress_bar_eta_ignores_the_fast_warm_up():
    """Warm-up episodes of 200 steps take 0.1 s, training ones 10 s; 100 episodes in all. After
    the warm-up (1000 steps) the estimate is 10 s an episode, not the 2 s an episode an average
    since the start gives."""
    bar = ProgressBar(100, 0, enabled=False, learning_starts=1000)
    wall, total, etas = 0.0, 0, []
    for episode in range(1, 11):
        total += 200
        wall += 0.1 if total <= 1000 else 10.0
        etas.append(bar.eta(_summary(episode, 200, total, wall)))
    assert etas[:5] == [None] * 5  # warming up: no rate to go by
    assert etas[5] is not None and etas[9] == pytest.approx(90 * 10.0)
    naive = wall / 10 * 90  # what extrapolating from all episodes so far says
    assert naive < 0.55 * etas[9]
    bar.close()


def test_progress_bar_eta_follows_the_recent_episode_length():
    bar = ProgressBar(50, 0, enabled=False, learning_starts=0)
    wall, total = 0.0, 0
    for episode, steps in enumerate([500] * 10 + [100] * 20, start=1):  # 50 steps/s throughout
        total += steps
        wall += steps / 50
        eta = bar.eta(_summary(episode, steps, total, wall))
    assert eta == pytest.approx(20 * 100 / 50)  # 20 episodes left of the recent 100 steps


def test_progress_bar_shows_eta_warm_up_and_the_last_evaluation():
    bar = ProgressBar(10, 0, enabled=True, learning_starts=300)
    bar.on_episode_end(_summary(1, 200, 200, 1.0))
    assert bar.bar.postfix.startswith("eta=warm-up")
    bar.note("eval", "0.50*")
    bar.on_episode_end(_summary(2, 200, 400, 2.0))  # the mark: the rate starts here
    bar.on_episode_end(_summary(3, 200, 600, 12.0))  # 200 steps in 10 s, 7 episodes of 200 left: 70 s
    assert bar.bar.postfix.startswith("eta=01:10") and "eval=0.50*" in bar.bar.postfix
    bar.close()


def test_a_policy_warmup_flies_the_agents_own_actions(tmp_path):
    """warmup_actions="policy": the warm-up's steps are pi(o) (no exploration noise here), not uniform draws."""
    env = TinyEnv()
    cfg = make_config("td3", {**CONFIG, "learning_starts": 10_000, "warmup_actions": "policy", "exploration_noise": 0.0})
    agent = TD3(env.observation_space, env.action_space, cfg, seed=5)
    train(env, agent, tmp_path / "run", episodes=3, seed=5, show_progress=False, tensorboard=False, run={"env_id": "Tiny"})
    n = agent.replay.size if hasattr(agent.replay, "size") else len(agent.replay)
    stored = agent.replay.sample(n, np.random.default_rng(0))
    with torch.no_grad():
        expected = agent.actor(stored.observations)
    assert n > 10 and torch.allclose(stored.actions, expected, atol=1e-6)
    random_agent = TD3(env.observation_space, env.action_space,
                       make_config("td3", {**CONFIG, "learning_starts": 10_000, "exploration_noise": 0.0}), seed=5)
    train(TinyEnv(), random_agent, tmp_path / "random", episodes=3, seed=5, show_progress=False, tensorboard=False,
          run={"env_id": "Tiny"})
    batch = random_agent.replay.sample(n, np.random.default_rng(0))
    with torch.no_grad():
        assert not torch.allclose(batch.actions, random_agent.actor(batch.observations), atol=1e-2)
