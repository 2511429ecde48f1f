"""TD3/MPTD3 internals: config, networks, the TD3 target, gradient clipping."""
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

pytestmark = pytest.mark.usefixtures("one_torch_thread")


from agents.buffers import Batch, ExperiencePools, ReplayBuffer
from agents.config import MPTD3Config, TD3Config, load_config, make_config
from agents.mptd3 import MPTD3
from agents.networks import TwinCritic
from agents.td3 import TD3

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
SMALL = {"hidden_sizes": (16, 16), "batch_size": 8, "learning_starts": 0}


def small(algo="td3", **kw):
    return make_config(algo, {**SMALL, **kw})


def test_defaults_are_table_1():
    c = MPTD3Config()
    assert (c.learning_rate, c.batch_size, c.gamma, c.tau, c.policy_delay) == (3e-4, 256, 0.99, 0.005, 2)
    assert (c.exploration_noise, c.target_noise, c.target_noise_clip) == (0.1, 0.2, 0.5)
    assert (c.temporary_pool_size, c.success_pool_size, c.failure_pool_size) == (200, 1_000_000, 1_000_000)
    assert (c.success_ratio, c.grad_clip, c.grad_clip_mode, c.timeout_pool) == (0.85, 0.5, "value", "failure")
    assert (c.timeout_mode, c.timeout_penalty) == ("truncate", None)
    assert c.hidden_sizes == (400, 300) and TD3Config().grad_clip is None


def test_config_rejects_unknown_and_bad_values(tmp_path):
    with pytest.raises(ValueError, match="lerning_rate: unknown td3 config key"):
        make_config("td3", {"lerning_rate": 1e-3})
    with pytest.raises(ValueError, match="timeout_pool"):
        make_config("td3", {"timeout_pool": "success"})  # an MPTD3 key
    with pytest.raises(ValueError, match="batch_size: expected int"):
        load_config("td3", overrides=["batch_size=big"])
    with pytest.raises(ValueError, match="tau: must be in"):
        load_config("td3", overrides=["tau=2"])
    with pytest.raises(ValueError, match="algo"):
        make_config("ddpg")
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"batch_size": 64, "hidden_sizes": [64, 64], "grad_clip": None}))
    c = load_config("mptd3", f, ["success_ratio=0.5", "grad_clip_mode=value"])
    assert (c.batch_size, c.hidden_sizes, c.grad_clip, c.success_ratio, c.grad_clip_mode) == (64, (64, 64), None, 0.5, "value")
    f.write_text(json.dumps({"gamma": "high"}))
    with pytest.raises(ValueError, match=f"{f}: gamma"):
        load_config("td3", f)
    with pytest.raises(ValueError, match="key=value"):
        load_config("td3", overrides=["gamma"])


def test_twin_critic_matches_two_plain_mlps():
    torch.manual_seed(0)
    critic = TwinCritic(3, 2, (16, 8))
    obs, act = torch.randn(5, 3), torch.randn(5, 2)
    q = critic(obs, act)
    assert q.shape == (2, 5)
    x = torch.cat([obs, act], -1)
    for i in range(2):
        h = x
        for layer, (w, b) in enumerate(zip(critic.weights, critic.biases)):
            h = h @ w[i] + b[i]
            h = torch.relu(h) if layer < 2 else h
        torch.testing.assert_close(q[i], h.squeeze(-1))
    torch.testing.assert_close(critic.q1(obs, act), q[0])
    assert not torch.allclose(q[0], q[1])  # independently initialised


def test_actions_scaled_to_the_env_box():
    agent = TD3(OBS, ACT, small(), seed=0)
    for _ in range(20):
        a = agent.act(np.zeros(3, np.float32))
        assert a.shape == (2,) and np.all(np.abs(a) <= 2.0)
        assert np.all(np.abs(agent.random_action()) <= 2.0)
    np.testing.assert_allclose(agent.normalize_action(np.array([2.0, -1.0])), [1.0, -0.5])
    np.testing.assert_allclose(agent.normalize_action(np.array([9.0, -9.0])), [1.0, -1.0])


def test_rejects_non_box_spaces():
    with pytest.raises(ValueError, match="action_space"):
        TD3(OBS, gym.spaces.Discrete(3), small())


def test_td3_target_masks_terminated_but_bootstraps_truncated():
    agent = TD3(OBS, ACT, small(target_noise=0.0), seed=0)
    next_obs = torch.tensor([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]])
    batch = Batch(observations=torch.zeros(2, 3), actions=torch.zeros(2, 2), rewards=torch.tensor([1.0, 1.0]),
                  next_observations=next_obs,
                  terminated=torch.tensor([1.0, 0.0]))  # row 0 terminal; row 1 a timeout (truncated)
    y = agent.target(batch)
    with torch.no_grad():
        a_next = agent.actor_target(next_obs[1:])
        q1, q2 = agent.critic_target(next_obs[1:], a_next)[:, 0]
        expected_truncated = 1.0 + 0.99 * min(float(q1), float(q2))
    assert float(y[0]) == pytest.approx(1.0)
    assert float(y[1]) == pytest.approx(expected_truncated, rel=1e-6)


def test_target_smoothing_noise_is_clipped():
    # noise std 100 clipped to +-0.5: every smoothed action is pi~(o') + (+-0.5, +-0.5)
    agent = TD3(OBS, ACT, small(target_noise=100.0, target_noise_clip=0.5, gamma=1.0), seed=0)
    next_obs = torch.full((16, 3), 0.3)
    batch = Batch(torch.zeros(16, 3), torch.zeros(16, 2), torch.zeros(16), next_obs, torch.zeros(16))
    y = agent.target(batch)
    with torch.no_grad():
        base = agent.actor_target(next_obs[:1])
        corners = torch.tensor([[sx, sy] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)])
        candidates = agent.critic_target(next_obs[:4], (base + corners).clamp(-1, 1)).min(0).values
    for value in y:
        assert torch.isclose(value, candidates, rtol=1e-5, atol=1e-6).any()


def _fill(agent, n=64, reward_scale=100.0):
    rng = np.random.default_rng(0)
    for i in range(n):
        agent.store(rng.uniform(-1, 1, 3).astype(np.float32), rng.uniform(-2, 2, 2).astype(np.float32),
                    float(rng.normal() * reward_scale), rng.uniform(-1, 1, 3).astype(np.float32), bool(i % 7 == 0))
        if i % 10 == 9:
            agent.end_episode(success=i % 20 == 19, timeout=False)
    agent.end_episode(success=False, timeout=True)


def _grad_norm(params):
    return float(torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in params])))


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_gradient_norm_clipping_bound_holds(algo):
    unclipped = TD3(OBS, ACT, small(policy_delay=1), seed=0)
    _fill(unclipped)
    unclipped.update()
    assert _grad_norm(unclipped.critic_params) > 0.5  # so clipping has work to do
    agent = (MPTD3 if algo == "mptd3" else TD3)(OBS, ACT, small(algo, policy_delay=1, grad_clip=0.5, grad_clip_mode="norm"),
                                                       seed=0)
    _fill(agent)
    for _ in range(3):
        agent.update()
        assert _grad_norm(agent.critic_params) <= 0.5 + 1e-5
        assert _grad_norm(agent.actor_params) <= 0.5 + 1e-5


def test_gradient_value_clipping_bound_holds():
    agent = MPTD3(OBS, ACT, small("mptd3", policy_delay=1, grad_clip=0.01, grad_clip_mode="value"), seed=0)
    _fill(agent)
    agent.update()
    for p in agent.critic_params + agent.actor_params:
        assert float(p.grad.abs().max()) <= 0.01 + 1e-7


def test_mptd3_differs_only_in_its_pools():
    assert isinstance(MPTD3(OBS, ACT, small("mptd3"), seed=0).replay, ExperiencePools)
    assert isinstance(TD3(OBS, ACT, small(), seed=0).replay, ReplayBuffer)
    assert set(vars(MPTD3)) - {"__module__", "__doc__", "__annotations__", "__static_attributes__",
                               "__firstlineno__", "algo", "config_class"} == {"_make_replay"}
    with pytest.raises(ValueError, match="MPTD3Config"):
        MPTD3(OBS, ACT, small("td3"))


def test_policy_delay_and_soft_update():
    agent = TD3(OBS, ACT, small(policy_delay=2, tau=0.5), seed=0)
    _fill(agent)
    before = [p.clone() for p in agent.actor_target.parameters()]
    agent.update()  # critic only
    assert all(torch.equal(a, b) for a, b in zip(before, agent.actor_target.parameters()))
    agent.update()  # actor + targets
    assert not all(torch.equal(a, b) for a, b in zip(before, agent.actor_target.parameters()))
    critic_loss, actor_loss = agent.pop_losses()
    assert critic_loss is not None and actor_loss is not None
    assert agent.pop_losses() == (None, None)


def test_bf16_update_runs():
    agent = MPTD3(OBS, ACT, small("mptd3", bf16=True, policy_delay=1), seed=0)
    _fill(agent)
    for _ in range(3):
        agent.update()
    critic_loss, actor_loss = agent.pop_losses()
    assert np.isfinite(critic_loss) and np.isfinite(actor_loss)
    assert next(agent.actor.parameters()).dtype == torch.float32


def test_same_seed_same_updates():
    runs = []
    for _ in range(2):
        agent = MPTD3(OBS, ACT, small("mptd3"), seed=7)
        _fill(agent)
        for _ in range(4):
            agent.update()
        runs.append((agent.pop_losses(), [p.detach().clone() for p in agent.actor.parameters()]))
    assert runs[0][0] == runs[1][0]
    assert all(torch.equal(a, b) for a, b in zip(runs[0][1], runs[1][1]))


@pytest.mark.parametrize("timeout_pool, destination", [("failure", "failure_pool"), ("success", "success_pool")])
def test_mptd3_timeout_rule_is_configurable(timeout_pool, destination):
    agent = MPTD3(OBS, ACT, small("mptd3", timeout_pool=timeout_pool), seed=0)
    for _ in range(5):
        agent.store(np.zeros(3), np.zeros(2), 0.0, np.zeros(3), False)
    agent.end_episode(success=False, timeout=True)
    assert len(getattr(agent.replay, destination)) == 5 and len(agent.replay) == 5


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_actor_warmup_updates_leave_the_actor_and_targets_alone_then_hand_over(algo):
    agent = (TD3 if algo == "td3" else MPTD3)(OBS, ACT, small(algo, policy_delay=1, actor_warmup_updates=3), seed=0)
    _fill(agent)
    actor0 = [p.detach().clone() for p in agent.actor.parameters()]
    target0 = [p.detach().clone() for p in agent.actor_target.parameters()]
    critic0 = [p.detach().clone() for p in agent.critic.parameters()]
    for _ in range(3):  # critic-only: the critics move, the actor and its target do not
        agent.update()
    assert all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(target0, agent.actor_target.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(critic0, agent.critic.parameters()))
    agent.update()  # the 4th update is the first with an actor step (policy_delay 1)
    assert not all(torch.equal(a, b) for a, b in zip(actor0, agent.actor.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(target0, agent.actor_target.parameters()))
    with pytest.raises(ValueError, match="actor_warmup_updates: must be >= 0"):
        small(algo, actor_warmup_updates=-1)
    with pytest.raises(ValueError, match='warmup_actions: must be "random" or "policy"'):
        small(algo, warmup_actions="greedy")


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_bc_alpha_pulls_the_actor_to_the_replays_actions(algo):
    """TD3+BC: with a critic that does not depend on the action (Q = 1 everywhere, frozen), the
    Q term has no gradient, so the actor regresses on the batch's actions alone: every
    observation's action goes to the one action stored. TD3's own loss leaves the actor still."""
    target = np.array([1.0, -0.5], np.float32)  # env units (the box is [-2, 2])
    probe = np.random.default_rng(1).uniform(-1, 1, (20, 3)).astype(np.float32)
    moved = {}
    for alpha in (0.0, 2.5):
        agent = (TD3 if algo == "td3" else MPTD3)(
            OBS, ACT, small(algo, policy_delay=1, bc_alpha=alpha, learning_rate=1e-2), seed=0)
        rng = np.random.default_rng(0)
        for i in range(64):
            agent.store(rng.uniform(-1, 1, 3).astype(np.float32), target, 0.0, rng.uniform(-1, 1, 3).astype(np.float32), False)
            if i % 16 == 15:
                agent.end_episode(success=True, timeout=False)
        with torch.no_grad():
            for critic in (agent.critic, agent.critic_target):
                critic.weights[-1].zero_()
                critic.biases[-1].fill_(1.0)
        for group in agent.critic_optimizer.param_groups:
            group["lr"] = 0.0
        before = np.stack([agent.act(o, explore=False) for o in probe])
        for _ in range(400):
            agent.update()
        after = np.stack([agent.act(o, explore=False) for o in probe])
        moved[alpha] = (before, after)
    before, after = moved[0.0]
    assert np.array_equal(before, after)
    before, after = moved[2.5]
    assert np.abs(before - target).max() > 0.3
    assert np.abs(after - target).max() < 0.05
    with pytest.raises(ValueError, match="bc_alpha: must be >= 0"):
        small(algo, bc_alpha=-1.0)
