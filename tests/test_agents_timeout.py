"""The timeout modes, timeout_mode "truncate" / "terminal" / "fail": what TD3 stores for a timeout and
the resulting target y = r + gamma (1 - done) min_i Q~_i, by hand with a constant target critic."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from agents import MPTD3, TD3, MPTD3Config, TD3Config
from agents.config import make_config

OBS = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
GAMMA, Q1, Q2, K_T = 0.99, 7.0, 5.0, 10.0


def _agent(mode, penalty=None, cls=TD3):
    config_cls = MPTD3Config if cls is MPTD3 else TD3Config
    agent = cls(OBS, ACT, config_cls(hidden_sizes=(3,), batch_size=1, gamma=GAMMA, timeout_mode=mode,
                                     timeout_penalty=penalty), seed=0)
    with torch.no_grad():  # Q~_1 = 7, Q~_2 = 5 everywhere: every weight 0, last biases 7 and 5
        for w in agent.critic_target.weights:
            w.zero_()
        for b in agent.critic_target.biases:
            b.zero_()
        agent.critic_target.biases[-1][0].fill_(Q1)
        agent.critic_target.biases[-1][1].fill_(Q2)
    return agent


def _store_timeout(agent, reward=-0.3):
    agent.store(np.zeros(2), np.zeros(1), reward, np.ones(2), terminated=False, truncated=True)


@pytest.mark.parametrize("mode, penalty, reward, done, target", [
    ("truncate", None, -0.3, 0.0, -0.3 + GAMMA * min(Q1, Q2)),   # bootstrapped: -0.3 + 0.99 * 5 = 4.65
    ("terminal", None, -0.3, 1.0, -0.3),
    ("fail", K_T, -10.3, 1.0, -10.3),
])
def test_a_timeout_is_stored_and_targeted_per_mode(mode, penalty, reward, done, target):
    agent = _agent(mode, penalty)
    _store_timeout(agent)
    replay = agent.replay
    assert replay.rew[0] == np.float32(reward) and replay.term[0] == done
    y = agent.target(replay.sample(1, agent.rng))
    assert float(y[0]) == pytest.approx(target, abs=1e-5)


@pytest.mark.parametrize("mode, penalty", [("truncate", None), ("terminal", None), ("fail", K_T)])
def test_other_transitions_are_stored_as_given(mode, penalty):
    agent = _agent(mode, penalty)
    agent.store(np.zeros(2), np.zeros(1), 10.1, np.ones(2), terminated=True, truncated=True)  # capture at the limit
    agent.store(np.zeros(2), np.zeros(1), -0.2, np.ones(2), terminated=False, truncated=False)
    agent.store(np.zeros(2), np.zeros(1), -10.0, np.ones(2), terminated=True)
    r = agent.replay
    assert r.rew[:3].tolist() == pytest.approx([10.1, -0.2, -10.0]) and r.term[:3].tolist() == [1.0, 0.0, 1.0]


def test_mptd3_pools_get_the_same_stored_reward():
    agent = _agent("fail", K_T, cls=MPTD3)
    _store_timeout(agent)
    agent.end_episode(success=False, timeout=True)
    pool = agent.replay.failure_pool
    assert pool.rew[0] == np.float32(-10.3) and pool.term[0] == 1.0


def test_fail_without_a_penalty_is_a_construction_error_naming_the_key():
    with pytest.raises(ValueError, match="timeout_penalty: must be set"):
        TD3Config(timeout_mode="fail")
    with pytest.raises(ValueError, match="^timeout_penalty: must be set"):
        make_config("mptd3", {"timeout_mode": "fail"})
    assert make_config("mptd3", {"timeout_mode": "fail", "timeout_penalty": 10}).timeout_penalty == 10.0


@pytest.mark.parametrize("values, match", [({"timeout_mode": "drop"}, "timeout_mode: must be"),
                                           ({"timeout_penalty": -1.0}, "timeout_penalty: must be >= 0")])
def test_bad_timeout_settings_are_refused(values, match):
    with pytest.raises(ValueError, match=match):
        make_config("td3", values)


def test_default_is_truncate():
    assert TD3Config().timeout_mode == "truncate" and MPTD3Config().timeout_penalty is None


@pytest.mark.parametrize("mode, done_at_limit", [("truncate", 0.0), ("terminal", 1.0)])
def test_the_trainer_passes_the_timeout_to_the_agent(tmp_path, mode, done_at_limit):
    from agents import train

    env = gym.make("Pendulum-v1", max_episode_steps=10)
    agent = TD3(env.observation_space, env.action_space,
                TD3Config(hidden_sizes=(4,), learning_starts=1000, timeout_mode=mode), seed=0)
    train(env, agent, tmp_path / "run", episodes=2, show_progress=False, tensorboard=False, save_replay=False)
    term = agent.replay.term[:20]
    assert term[[9, 19]].tolist() == [done_at_limit] * 2 and term.sum() == 2 * done_at_limit


def test_load_config_checks_the_penalty_on_the_merged_config(tmp_path):
    from agents.config import load_config

    assert load_config("mptd3", None, ['timeout_mode="fail"', "timeout_penalty=3"]).timeout_penalty == 3.0
    assert load_config("mptd3", None, ["timeout_mode=fail"], timeout_penalty=10.0).timeout_penalty == 10.0
    assert load_config("mptd3", None, ["timeout_mode=fail", "timeout_penalty=2"], timeout_penalty=10.0).timeout_penalty == 2.0
    assert load_config("mptd3", None, [], timeout_penalty=10.0).timeout_penalty is None  # only for "fail"
    f = tmp_path / "c.json"
    f.write_text('{"timeout_mode": "fail"}')
    with pytest.raises(ValueError, match="^timeout_penalty: must be set"):
        load_config("mptd3", f)
    assert load_config("mptd3", f, timeout_penalty=1).timeout_penalty == 1.0
    with pytest.raises(ValueError, match="^--set timeout_penalty: must be >= 0"):
        load_config("mptd3", None, ["timeout_mode=fail", "timeout_penalty=-1"])
