"""The agents' defaults are the paper's: each Table 1 value (and each decision of the model's
MPTD3 section) written out as its literal number, then checked where it acts.

Table 1 (MPTD3 parameters): lr 0.0003, B 256, gamma 0.99, tau 0.005, d 2, sigma 0.1,
sigma~ 0.2, c 0.5, M_s = M_f = 1,000,000, M_t 200, beta 0.85, g_clip 0.5; Sec. 4.3: 400-300
ReLU networks, tanh actor. Decisions: g_clip clips each gradient element (value clipping) in
MPTD3; plain TD3 does not clip; a timeout is bootstrapped ("truncate") by default and its
temporary pool goes to the failure pool; one gradient step per env step.
"""
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

pytestmark = pytest.mark.usefixtures("one_torch_thread")

from agents import MPTD3, TD3, MPTD3Config, TD3Config

TABLE_1 = {
    "learning_rate": 0.0003,
    "batch_size": 256,
    "gamma": 0.99,
    "tau": 0.005,
    "policy_delay": 2,
    "exploration_noise": 0.1,
    "target_noise": 0.2,
    "target_noise_clip": 0.5,
    "hidden_sizes": (400, 300),
    "gradient_steps": 1,
}
MPTD3_TABLE_1 = {
    "grad_clip": 0.5,
    "temporary_pool_size": 200,
    "success_pool_size": 1_000_000,
    "failure_pool_size": 1_000_000,
    "success_ratio": 0.85,
    "timeout_pool": "failure",
}

# the pursuit env's spaces: 20 observations (11 + 9 rays), 2 actions in [-1, 1]
OBS = gym.spaces.Box(-1.0, 1.0, (20,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.mark.parametrize("config_class", [TD3Config, MPTD3Config])
def test_shared_defaults_are_table_1(config_class):
    config = config_class()
    for name, value in TABLE_1.items():
        assert getattr(config, name) == value, name


def test_mptd3_defaults_are_table_1():
    config = MPTD3Config()
    for name, value in MPTD3_TABLE_1.items():
        assert getattr(config, name) == value, name


def test_plain_td3_does_not_clip_gradients():
    assert TD3Config().grad_clip is None


def test_mptd3_clips_gradient_values_by_default():
    assert MPTD3Config().grad_clip_mode == "value"


@pytest.mark.parametrize("config_class", [TD3Config, MPTD3Config])
def test_timeouts_are_truncations_by_default(config_class):
    config = config_class()
    assert config.timeout_mode == "truncate" and config.timeout_penalty is None


@pytest.mark.parametrize("cls", [TD3, MPTD3])
def test_networks_are_400_300_with_adam_at_lr_3e_4(cls):
    agent = cls(OBS, ACT, seed=0)  # the default config
    # actor 20 -> 400 -> 300 -> 2: 20*400 + 400 + 400*300 + 300 + 300*2 + 2 weights and biases
    assert sum(p.numel() for p in agent.actor.parameters()) == 8400 + 120300 + 602 == 129302
    # two critics 22 -> 400 -> 300 -> 1: 2 * (22*400 + 400 + 400*300 + 300 + 300 + 1)
    assert sum(p.numel() for p in agent.critic.parameters()) == 2 * (9200 + 120300 + 301) == 259602
    widths = [m.out_features for m in agent.actor.modules() if isinstance(m, torch.nn.Linear)]
    assert widths == [400, 300, 2]
    with torch.no_grad():
        out = agent.actor(torch.full((3, 20), 50.0))
    assert float(out.abs().max()) <= 1.0  # tanh output
    for optimizer in (agent.actor_optimizer, agent.critic_optimizer):
        assert isinstance(optimizer, torch.optim.Adam)
        assert [g["lr"] for g in optimizer.param_groups] == [0.0003] * len(optimizer.param_groups)


def test_mptd3_builds_its_pools_from_table_1():
    pools = MPTD3(OBS, ACT, seed=0).replay
    assert pools.temporary_pool.capacity == 200
    assert pools.success_pool.capacity == 1_000_000 and pools.failure_pool.capacity == 1_000_000
    assert pools.success_ratio == 0.85


def _big_gradients(agent, n=300):
    rng = np.random.default_rng(0)
    for i in range(n):
        agent.store(rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 2), float(rng.normal() * 100), rng.uniform(-1, 1, 20),
                    i % 50 == 49)
        if i % 50 == 49:
            agent.end_episode(success=i % 100 == 99, timeout=False)
    for _ in range(2):  # update 2 also steps the actor (d = 2)
        agent.update()
    return [p.grad for p in agent.critic.parameters()], [p.grad for p in agent.actor.parameters()]


def _max_abs(grads):
    return max(float(g.abs().max()) for g in grads)


def _norm(grads):
    return math.sqrt(sum(float(g.pow(2).sum()) for g in grads))


def test_mptd3_default_clipping_truncates_each_gradient_element_at_0_5():
    agent = MPTD3(OBS, ACT, MPTD3Config(hidden_sizes=(32, 32), batch_size=64), seed=0)
    critic_grads, actor_grads = _big_gradients(agent)
    assert _max_abs(critic_grads) == pytest.approx(0.5, abs=1e-7)  # elements truncated at the bound
    assert _norm(critic_grads) > 0.5 + 1e-3  # not a total-norm clip
    assert _max_abs(actor_grads) <= 0.5 + 1e-7


def test_td3_default_leaves_gradients_unclipped():
    agent = TD3(OBS, ACT, TD3Config(hidden_sizes=(32, 32), batch_size=64), seed=0)
    critic_grads, _ = _big_gradients(agent)
    assert _max_abs(critic_grads) > 0.5
