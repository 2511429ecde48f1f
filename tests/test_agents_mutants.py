"""TD3/MPTD3 checked against hand arithmetic: each test pins one rule of Algorithm 1 so that a
wrong sign, constant or pool shows up as a wrong number (see docs/MUTATION_TESTING.md).

The networks are programmed with known functions (a critic that is exactly affine in its
inputs, an actor with a constant output), so targets, Adam steps and soft updates can be
worked out by hand; no expected value here is read back from the code under test.
"""
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

pytestmark = pytest.mark.usefixtures("one_torch_thread")

from agents import MPTD3, TD3, MPTD3Config, make_config, resume_run, train
from agents.buffers import Batch

OBS = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)  # scale 2: normalised and env units differ
SMALL = {"hidden_sizes": (16, 16), "batch_size": 8, "learning_starts": 0}
SHIFT = 10.0
"""The programmed critic carries its affine form through the ReLUs shifted by +SHIFT."""


def small(algo="td3", **kw):
    return make_config(algo, {**SMALL, **kw})


def _twin_layers(critic):
    return list(zip(critic.weights, critic.biases))


@torch.no_grad()
def program_critic(critic, obs_coef, act_coef, const):
    """Make critic i compute exactly Q_i(o, a) = obs_coef[i] . o + act_coef[i] . a + const[i]
    (while that form stays above -SHIFT): hidden unit 0 of every layer carries it plus SHIFT,
    every other unit is dead (zero weights and bias)."""
    layers = _twin_layers(critic)
    obs_dim = len(obs_coef[0])
    for w, b in layers:
        w.zero_()
        b.zero_()
    for i in range(2):
        w0, b0 = layers[0]
        w0[i, :obs_dim, 0] = torch.tensor(obs_coef[i], dtype=torch.float32)
        w0[i, obs_dim:, 0] = torch.tensor(act_coef[i], dtype=torch.float32)
        b0[i, 0, 0] = SHIFT
        for w, _ in layers[1:-1]:
            w[i, 0, 0] = 1.0
        w_last, b_last = layers[-1]
        w_last[i, 0, 0] = 1.0
        b_last[i, 0, 0] = const[i] - SHIFT


@torch.no_grad()
def program_actor(actor, action, obs_coef=None):
    """Make the actor output a_j = tanh(atanh(action[j]) + obs_coef[j] . o): hidden unit j of
    every layer carries obs_coef[j] . o + SHIFT (exact while that stays positive)."""
    linears = [m for m in actor.modules() if isinstance(m, nn.Linear)]
    for layer in linears:
        layer.weight.zero_()
        layer.bias.zero_()
    pre = torch.atanh(torch.tensor(action, dtype=torch.float32))
    if obs_coef is None:
        linears[-1].bias.copy_(pre)
        return
    for j, coef in enumerate(obs_coef):
        linears[0].weight[j] = torch.tensor(coef, dtype=torch.float32)
        linears[0].bias[j] = SHIFT
        for layer in linears[1:-1]:
            layer.weight[j, j] = 1.0
        linears[-1].weight[j, j] = 1.0
        linears[-1].bias[j] = pre[j] - SHIFT


def last_linear(actor):
    return [m for m in actor.modules() if isinstance(m, nn.Linear)][-1]


def batch_of(obs, actions, rewards, next_obs, terminated):
    t = lambda x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    return Batch(t(obs), t(actions), t(rewards), t(next_obs), t(terminated))


def params(module):
    return [p.detach().clone() for p in module.parameters()]


def changed(before, module):
    return any(not torch.equal(a, b) for a, b in zip(before, module.parameters()))


def fill(agent, n=64, reward_scale=1.0, seed=0):
    """Random transitions; MPTD3's episodes end every 10 steps, alternating success/failure."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        agent.store(rng.uniform(-1, 1, 3).astype(np.float32), rng.uniform(-2, 2, 2).astype(np.float32),
                    float(rng.normal() * reward_scale), rng.uniform(-1, 1, 3).astype(np.float32), bool(i % 7 == 0))
        if i % 10 == 9:
            agent.end_episode(success=i % 20 == 19, timeout=False)
    agent.end_episode(success=False, timeout=True)


def test_programmed_networks_compute_what_the_other_tests_assume():
    agent = TD3(OBS, ACT, small(), seed=0)
    program_critic(agent.critic, [[1, 0, 0], [0, 2, 0]], [[1, -2], [0, 0]], [3.0, -1.0])
    program_actor(agent.actor, [0.4, -0.2])
    obs = torch.tensor([[0.5, -0.5, 0.9], [-1.0, 1.0, 0.0]])
    act = torch.tensor([[0.25, 0.5], [-1.0, -1.0]])
    q = agent.critic(obs, act)
    torch.testing.assert_close(q, torch.tensor([[0.5 + 0.25 - 1 + 3, -1 - 1 + 2 + 3], [-1 - 1, 2 - 1]]))
    torch.testing.assert_close(agent.critic.q1(obs, act), q[0])
    torch.testing.assert_close(agent.actor(obs), torch.tensor([[0.4, -0.2]] * 2))
    program_actor(agent.actor, [0.4, 0.0], obs_coef=[[0, 0, 0], [1, 0, 0]])
    torch.testing.assert_close(agent.actor(obs), torch.tensor([[0.4, math.tanh(0.5)], [0.4, math.tanh(-1.0)]]))


# -- the target, Algorithm 1 steps 5-6 --------------------------------------------------------
def test_target_is_reward_plus_discounted_min_of_the_target_critics_at_the_target_action():
    # gamma stays the default 0.99; no smoothing noise so the target action is exactly pi~(o')
    agent = TD3(OBS, ACT, small(target_noise=0.0), seed=0)
    # Q~_1 = 2 + o_0 + a_0 - 2 a_1, Q~_2 = 2 + 3 o_0 + a_0 - 2 a_1; pi~(o) = (0.4, tanh(o_0)).
    # Online nets differ, and o differs from o', so reading the wrong one shows.
    program_critic(agent.critic_target, [[1, 0, 0], [3, 0, 0]], [[1, -2], [1, -2]], [2.0, 2.0])
    program_actor(agent.actor_target, [0.4, 0.0], obs_coef=[[0, 0, 0], [1, 0, 0]])
    program_critic(agent.critic, [[0, 0, 0], [0, 0, 0]], [[0, 0], [0, 0]], [50.0, 60.0])
    program_actor(agent.actor, [-0.6, 0.7])
    batch = batch_of(obs=[[0.9, 0, 0]] * 4, actions=[[0.1, 0.1]] * 4, rewards=[1.0, -2.0, 0.5, 0.25],
                     next_obs=[[0.5, 0, 0], [-0.5, 0, 0], [0.5, 0, 0], [-0.5, 0, 0]],
                     terminated=[0, 0, 1, 0])
    # o'_0 = 0.5: Q~ = (2.9 - 2t, 3.9 - 2t), min Q~_1; o'_0 = -0.5: Q~ = (1.9 + 2t, 0.9 + 2t),
    # min Q~_2 (t = tanh 0.5); row 2 is terminal
    t = math.tanh(0.5)
    expected = [1.0 + 0.99 * (2.9 - 2 * t), -2.0 + 0.99 * (0.9 + 2 * t), 0.5, 0.25 + 0.99 * (0.9 + 2 * t)]
    np.testing.assert_allclose(agent.target(batch).numpy(), expected, rtol=1e-6, atol=1e-6)


def test_target_smoothing_noise_is_clipped_to_c_and_the_action_to_the_box():
    # sigma~ = 1e4 saturates every draw at +-c = 0.3; pi~ = (0, 0.9): a~_0 in {-0.3, 0.3},
    # a~_1 = clip(0.9 +- 0.3, -1, 1) in {0.6, 1.0}; Q~_1 = Q~_2 = a_0 + a_1, gamma = 1
    agent = TD3(OBS, ACT, small(target_noise=1e4, target_noise_clip=0.3, gamma=1.0), seed=0)
    program_critic(agent.critic_target, [[0, 0, 0]] * 2, [[1, 1]] * 2, [0.0, 0.0])
    program_actor(agent.actor_target, [0.0, 0.9])
    n = 400
    y = agent.target(batch_of([[0, 0, 0]] * n, [[0, 0]] * n, [0.0] * n, [[0.2, 0, 0]] * n, [0] * n)).numpy()
    values = np.unique(np.round(y, 5))
    np.testing.assert_allclose(values, [0.3, 0.7, 0.9, 1.3], atol=1e-5)


def test_target_smoothing_noise_has_std_sigma_tilde_clipped_at_c():
    # default sigma~ = 0.2, c = 0.5 (2.5 sigma~); Q~ = a_0, pi~ = 0, gamma = 1 -> y = clip(eps).
    # A normal clipped at k = 2.5 sigma has E[x^2] / sigma^2 = (1 - 2 Phi(-k)) - 2 k phi(k)
    # + 2 k^2 Phi(-k) = 0.98758 - 0.08765 + 0.07763 = 0.97756: std 0.2 * 0.98872 = 0.19774.
    agent = TD3(OBS, ACT, small(gamma=1.0), seed=0)
    program_critic(agent.critic_target, [[0, 0, 0]] * 2, [[1, 0]] * 2, [0.0, 0.0])
    program_actor(agent.actor_target, [0.0, 0.0])
    n = 20000
    y = agent.target(batch_of([[0, 0, 0]] * n, [[0, 0]] * n, [0.0] * n, [[0, 0, 0]] * n, [0] * n)).numpy()
    assert abs(y.mean()) < 0.006
    assert y.std() == pytest.approx(0.19774, abs=0.006)
    assert y.max() == pytest.approx(0.5, abs=1e-6) and y.min() == pytest.approx(-0.5, abs=1e-6)


# -- the actor, Algorithm 1 step 9; Adam's first step ----------------------------------------
@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_actor_ascends_q1_by_one_adam_step(algo):
    # Q_1 = a_0 - a_1, Q_2 = -a_0 + a_1: ascending Q_1 raises a_0 and lowers a_1; descending
    # it, or reading Q_2, does the opposite. pi = 0 with zero last-layer weights, so only the
    # last layer learns; Adam's first step moves every weight with a gradient by lr * sign(g).
    agent = (MPTD3 if algo == "mptd3" else TD3)(OBS, ACT, small(algo, policy_delay=1), seed=0)
    program_critic(agent.critic, [[0, 0, 0]] * 2, [[1, -1], [-1, 1]], [0.0, 0.0])
    program_actor(agent.actor, [0.0, 0.0])
    fill(agent)
    last = last_linear(agent.actor)
    bias_before = last.bias.detach().clone()
    agent.update()
    # dL/db_j = -mean_b dQ_1/da_j * tanh'(0) = (-1, +1) (to the 3 lr the critic step just moved
    # the slope); MPTD3 clips each element to +-0.5
    np.testing.assert_allclose(last.bias.grad.numpy(), [-1.0, 1.0] if algo == "td3" else [-0.5, 0.5], rtol=2e-3)
    np.testing.assert_allclose((last.bias.detach() - bias_before).numpy(), [3e-4, -3e-4], rtol=1e-3)
    a = agent.actor(torch.zeros(1, 3))[0].detach()
    assert float(a[0]) > 0 > float(a[1])


def test_adam_first_step_moves_each_critic_weight_by_the_learning_rate():
    agent = TD3(OBS, ACT, small(), seed=0)  # policy delay 2: update 1 is the critic's only
    fill(agent, reward_scale=10.0)
    critic_before, actor_before = params(agent.critic), params(agent.actor)
    agent.update()
    steps = torch.cat([(p.detach() - b).abs().flatten() for p, b in zip(agent.critic.parameters(), critic_before)])
    assert float(steps.max()) == pytest.approx(3e-4, rel=1e-3)
    assert float((steps > 0.999 * 3e-4).float().mean()) > 0.5  # most weights had |g| >> Adam's eps
    assert not changed(actor_before, agent.actor)


def test_both_critics_regress_on_the_target():
    # Q_1 = Q_2 = 0 everywhere; every transition terminal with reward 1, so y = 1: one step
    # must raise both critics (a loss on Q_1 alone leaves Q_2; a flipped residual lowers them)
    agent = TD3(OBS, ACT, small(), seed=0)
    program_critic(agent.critic, [[0, 0, 0]] * 2, [[0, 0]] * 2, [0.0, 0.0])
    rng = np.random.default_rng(0)
    for _ in range(32):
        agent.store(rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 2), 1.0, rng.uniform(-1, 1, 3), True)
    obs, act = torch.zeros(1, 3), torch.zeros(1, 2)
    agent.update()
    out_bias = _twin_layers(agent.critic)[-1][1]
    # d/db_i of sum_i mean_b (Q_i - y)^2 at Q_i = 0, y = 1: 2 (0 - 1) = -2 for each critic
    np.testing.assert_allclose(out_bias.grad.flatten().numpy(), [-2.0, -2.0], rtol=1e-6)
    q1, q2 = agent.critic(obs, act)[:, 0].tolist()
    assert q1 > 1e-3 and q2 > 1e-3


def test_adam_second_step_follows_the_closed_form():
    # Critic output bias b (programmed Q = 10, so b starts at 0): step 1 at y = 11 gives
    # g1 = 2 (10 - 11) = -2; step 2 at y = 9 gives g2 = 2 (q' - 9). Adam (beta1 0.9, beta2 0.999,
    # eps 1e-8) then moves b by -lr m2^ / (sqrt(v2^) + eps), with m2^ = (beta1 g1 + g2) / (1 + beta1)
    # and v2^ = (beta2 g1^2 + g2^2) / (1 + beta2).
    agent = TD3(OBS, ACT, small(), seed=0)
    program_critic(agent.critic, [[0, 0, 0]] * 2, [[0, 0]] * 2, [10.0, 10.0])
    o, a = np.full(3, 0.3, np.float32), np.full(2, 0.5, np.float32)
    for _ in range(8):
        agent.store(o, a, 11.0, o, True)
    agent.update()
    out_bias = _twin_layers(agent.critic)[-1][1]
    np.testing.assert_allclose(out_bias.grad.flatten().numpy(), [-2.0, -2.0], rtol=1e-6)
    agent.replay.clear()
    for _ in range(8):
        agent.store(o, a, 9.0, o, True)
    before = out_bias.detach().flatten().numpy().astype(np.float64)
    with torch.no_grad():
        q = agent.critic(torch.as_tensor(o)[None], torch.as_tensor(a / 2)[None])[:, 0].numpy().astype(np.float64)
    agent.update()
    g1, g2 = -2.0, 2.0 * (q - 9.0)
    m_hat = (0.9 * g1 + g2) / 1.9
    v_hat = (0.999 * g1 ** 2 + g2 ** 2) / 1.999
    expected = before - 3e-4 * m_hat / (np.sqrt(v_hat) + 1e-8)
    np.testing.assert_allclose(out_bias.detach().flatten().numpy(), expected, rtol=1e-4)


# -- policy delay and soft updates (Algorithm 1 steps 8, 10) -----------------------------------
@pytest.mark.parametrize("delay", [2, 3])
def test_actor_and_targets_update_every_d_critic_updates(delay):
    agent = TD3(OBS, ACT, small(policy_delay=delay), seed=0)
    fill(agent, reward_scale=10.0)
    pattern = []
    for _ in range(6):
        before = [params(m) for m in (agent.critic, agent.actor, agent.actor_target, agent.critic_target)]
        agent.update()
        pattern.append(tuple(changed(b, m) for b, m in
                             zip(before, (agent.critic, agent.actor, agent.actor_target, agent.critic_target))))
    expected = [(True,) + (k % delay == 0,) * 3 for k in range(1, 7)]
    assert pattern == expected


def test_soft_update_is_polyak_with_tau_0_005():
    agent = TD3(OBS, ACT, small(policy_delay=1), seed=0)  # tau the default 0.005
    fill(agent, reward_scale=10.0)
    with torch.no_grad():  # targets = online + 1 so the blend is visible in every weight
        for target, online in ((agent.actor_target, agent.actor), (agent.critic_target, agent.critic)):
            for t, o in zip(target.parameters(), online.parameters()):
                t.copy_(o + 1.0)
    old_targets = [params(agent.actor_target), params(agent.critic_target)]
    agent.update()
    for target, online, old in ((agent.actor_target, agent.actor, old_targets[0]),
                                (agent.critic_target, agent.critic, old_targets[1])):
        for t, o, t_old in zip(target.parameters(), online.parameters(), old):
            torch.testing.assert_close(t, 0.005 * o.detach() + 0.995 * t_old, rtol=0, atol=2e-6)


# -- acting -----------------------------------------------------------------------------------
def test_exploration_noise_is_sigma_0_1_in_normalised_units():
    agent = TD3(OBS, ACT, small(), seed=0)
    program_actor(agent.actor, [0.0, 0.5])
    obs = np.zeros(3, np.float32)
    np.testing.assert_allclose(agent.act(obs, explore=False), [0.0, 1.0], atol=1e-6)  # 2 * (0, 0.5)
    a = np.stack([agent.act(obs) for _ in range(4000)]) / 2.0  # back to normalised units
    assert np.abs(a.mean(axis=0) - [0.0, 0.5]).max() < 0.01
    np.testing.assert_allclose(a.std(axis=0), [0.1, 0.1], rtol=0.05)
    program_actor(agent.actor, [0.0, 0.99])
    a = np.stack([agent.act(obs) for _ in range(200)])
    assert a[:, 1].max() == 2.0 and a[:, 1].min() < 2.0  # clipped into the box, not past it


def test_random_warm_up_action_is_uniform_over_the_box():
    agent = TD3(OBS, ACT, small(), seed=0)
    a = np.stack([agent.random_action() for _ in range(4000)])
    assert a.min() >= -2.0 and a.max() <= 2.0 and a.min() < -1.95 and a.max() > 1.95
    np.testing.assert_allclose(a.std(axis=0), [4 / math.sqrt(12)] * 2, rtol=0.05)


# -- MPTD3's pools with the real config (Table 1) ----------------------------------------------
def _store_tagged(agent, tags, terminated=False):
    for t in tags:
        agent.store(np.full(3, 0.1, np.float32), np.zeros(2, np.float32), float(t), np.full(3, 0.2, np.float32),
                    terminated)


def _rewards(buffer):
    return [int(round(float(r))) for r in buffer.ordered()[2]]


def test_temporary_pool_overflows_at_exactly_200_with_the_default_config():
    agent = MPTD3(OBS, ACT, MPTD3Config(), seed=0)
    pools = agent.replay
    _store_tagged(agent, range(200))
    assert len(pools.success_pool) == 0 and len(pools.temporary_pool) == 200
    _store_tagged(agent, [200])
    assert _rewards(pools.success_pool) == [0]
    _store_tagged(agent, [201])
    assert _rewards(pools.success_pool) == [0, 1]
    agent.end_episode(success=False, timeout=False)
    assert _rewards(pools.failure_pool) == list(range(2, 202)) and len(pools.temporary_pool) == 0


@pytest.mark.parametrize("success_ratio, b1", [(None, 218), (0.6, 154)])  # round(0.85 * 256), round(0.6 * 256)
def test_batches_split_by_beta_of_the_config(success_ratio, b1):
    config = MPTD3Config() if success_ratio is None else MPTD3Config(success_ratio=success_ratio)
    agent = MPTD3(OBS, ACT, config, seed=0)
    _store_tagged(agent, [1] * 1000)  # 800 overflow + 200 at the end: 1000 success transitions
    agent.end_episode(success=True, timeout=False)
    for _ in range(5):  # 5 x 200 failure transitions (no overflow at exactly 200)
        _store_tagged(agent, [-1] * 200)
        agent.end_episode(success=False, timeout=False)
    assert (len(agent.replay.success_pool), len(agent.replay.failure_pool)) == (1000, 1000)
    batch = agent.replay.sample(256, np.random.default_rng(0))
    assert int((batch.rewards == 1).sum()) == b1 and int((batch.rewards == -1).sum()) == 256 - b1


def test_eq22_short_failure_pool_is_topped_up_from_the_success_pool():
    agent = MPTD3(OBS, ACT, MPTD3Config(), seed=0)
    _store_tagged(agent, [1] * 600)
    agent.end_episode(success=True, timeout=False)
    _store_tagged(agent, [-1] * 5)
    agent.end_episode(success=False, timeout=False)
    assert agent.can_update()
    batch = agent.replay.sample(256, np.random.default_rng(0))
    assert int((batch.rewards == 1).sum()) == 251 and int((batch.rewards == -1).sum()) == 5


def test_update_samples_a_batch_of_the_configured_size():
    agent = MPTD3(OBS, ACT, small("mptd3", batch_size=24, temporary_pool_size=5), seed=0)
    fill(agent)
    sizes = []
    real_sample = agent.replay.sample
    agent.replay.sample = lambda batch_size, rng: sizes.append(batch_size) or real_sample(batch_size, rng)
    agent.update()
    assert sizes == [24]


@pytest.mark.parametrize("timeout_pool", ["failure", "success"])
def test_each_outcome_routes_the_temporary_pool(timeout_pool):
    agent = MPTD3(OBS, ACT, MPTD3Config(timeout_pool=timeout_pool), seed=0)
    outcomes = [("captured", True, False), ("collision", False, False), ("out_of_bounds", False, False),
                ("timeout", False, True)]
    for k, (_, success, timeout) in enumerate(outcomes):
        _store_tagged(agent, [10 * k + 1, 10 * k + 2])
        agent.end_episode(success=success, timeout=timeout)
    expected_success = [1, 2] + ([31, 32] if timeout_pool == "success" else [])
    expected_failure = [11, 12, 21, 22] + ([31, 32] if timeout_pool == "failure" else [])
    assert _rewards(agent.replay.success_pool) == expected_success
    assert _rewards(agent.replay.failure_pool) == expected_failure


# -- timeout_mode: how a timeout is learned from ------------------------------------------------
def _stored(agent):
    if isinstance(agent, MPTD3):
        agent.end_episode(success=False, timeout=True)
        return _tags_and_done(agent.replay.failure_pool, digits=1)
    return _tags_and_done(agent.replay, digits=1)


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
@pytest.mark.parametrize("mode, penalty, timeout_row", [
    ("truncate", None, (1.5, 0)),   # the reward as given, bootstrapped
    ("terminal", None, (1.5, 1)),   # done = 1, the reward as given
    ("fail", 10.0, (-8.5, 1)),      # done = 1 and 1.5 - 10
])
def test_timeout_mode_sets_what_a_timeout_stores(algo, mode, penalty, timeout_row):
    agent = (MPTD3 if algo == "mptd3" else TD3)(OBS, ACT, small(algo, timeout_mode=mode, timeout_penalty=penalty),
                                               seed=0)
    o, a = np.zeros(3, np.float32), np.zeros(2, np.float32)
    agent.store(o, a, 1.5, o, False, False)  # an ordinary step
    agent.store(o, a, 1.5, o, False, True)   # the time limit
    agent.store(o, a, 1.5, o, True, True)    # a capture on the last step: terminal, never a timeout
    rewards, done = _stored(agent)
    assert list(zip(rewards, done)) == [(1.5, 0), timeout_row, (1.5, 1)]


def test_fail_mode_needs_a_penalty():
    with pytest.raises(ValueError, match="timeout_penalty"):
        small(timeout_mode="fail")


# -- the trainer ------------------------------------------------------------------------------
class ScriptedEnv(gym.Env):
    """Episode k lasts 3 steps and ends as SCRIPT[k % 4]; rewards tag (episode, step) as
    100 k + step. Only captures report is_success (collisions omit the key, the SB3 way)."""

    SCRIPT = ("captured", "collision", "out_of_bounds", "timeout")
    observation_space = OBS
    action_space = ACT

    def __init__(self):
        self.episode, self.actions = -1, []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        self.actions.append(np.array(action, np.float32))
        self.t += 1
        outcome = self.SCRIPT[self.episode % 4]
        end = self.t == 3
        terminated = end and outcome != "timeout"
        truncated = end and outcome == "timeout"
        info = {"outcome": outcome} if end else {}
        if end and outcome != "collision":
            info["is_success"] = outcome == "captured"
        return np.full(3, 0.1 * self.t, np.float32), float(100 * self.episode + self.t), terminated, truncated, info


def _train(tmp_path, agent, episodes=8):
    env = ScriptedEnv()
    train(env, agent, tmp_path / "run", episodes=episodes, seed=0, show_progress=False, tensorboard=False,
          checkpoint_every=0, save_replay=False)
    return env


def _tags_and_done(buffer, digits=None):
    _, _, rew, _, term = buffer.ordered()
    return [round(float(r), digits) if digits else int(round(float(r))) for r in rew], [int(t) for t in term]


def test_trainer_routes_every_outcome_and_stores_terminated_not_truncated(tmp_path):
    agent = MPTD3(OBS, ACT, small("mptd3", learning_starts=10_000, temporary_pool_size=50), seed=0)
    _train(tmp_path, agent)
    success, success_done = _tags_and_done(agent.replay.success_pool)
    failure, failure_done = _tags_and_done(agent.replay.failure_pool)
    assert success == [1, 2, 3, 401, 402, 403]
    assert failure == [101, 102, 103, 201, 202, 203, 301, 302, 303, 501, 502, 503, 601, 602, 603, 701, 702, 703]
    assert success_done == [0, 0, 1] * 2
    # collision and out of bounds terminate; a timeout is truncated: bootstrapped (done 0)
    assert failure_done == [0, 0, 1, 0, 0, 1, 0, 0, 0] * 2


@pytest.mark.parametrize("mode, last", [("terminal", (303, 1)), ("fail", (293, 1)), ("truncate", (303, 0))])
def test_trainer_hands_timeouts_to_the_agent(tmp_path, mode, last):
    agent = TD3(OBS, ACT, small(learning_starts=10_000, timeout_mode=mode,
                                timeout_penalty=10.0 if mode == "fail" else None), seed=0)
    _train(tmp_path, agent, episodes=4)
    tags, done = _tags_and_done(agent.replay)
    assert list(zip(tags, done))[-3:] == [(301, 0), (302, 0), last]  # episode 3 timed out
    assert done[:9] == [0, 0, 1] * 3  # the terminated episodes as they were


def test_trainer_stores_timeouts_as_not_done_for_td3(tmp_path):
    agent = TD3(OBS, ACT, small(learning_starts=10_000), seed=0)
    _train(tmp_path, agent, episodes=4)
    tags, done = _tags_and_done(agent.replay)
    assert tags == [1, 2, 3, 101, 102, 103, 201, 202, 203, 301, 302, 303]
    assert done == [0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 0]


def test_trainer_warms_up_with_random_actions_then_updates_every_step(tmp_path):
    agent = TD3(OBS, ACT, small(learning_starts=12, batch_size=4), seed=0)
    program_actor(agent.actor, [0.0, 0.0])  # pi = 0: its actions stay within a few sigma of 0
    random_calls = []
    real_random = agent.random_action
    agent.random_action = lambda: random_calls.append(1) or real_random()
    env = _train(tmp_path, agent, episodes=8)
    assert len(random_calls) == 12  # exactly learning_starts uniformly random actions
    warm, acting = np.stack(env.actions[:12]), np.stack(env.actions[12:])
    assert np.abs(warm).max() > 1.0  # uniform over [-2, 2]^2
    assert agent.updates == 24 - 12  # one gradient step per env step after the warm-up
    assert np.abs(acting[:1]).max() < 1.0  # the first acting step is pi(o) + N(0, 0.1)


def test_trainer_takes_gradient_steps_per_env_step(tmp_path):
    agent = TD3(OBS, ACT, small(learning_starts=12, batch_size=4, gradient_steps=3), seed=0)
    _train(tmp_path, agent, episodes=8)
    assert agent.updates == 3 * (24 - 12)


# -- resume on the pursuit env ----------------------------------------------------------------
@pytest.mark.parametrize("algo", ["mptd3", "td3"])
def test_resume_is_bit_exact_on_the_pursuit_env(tmp_path, algo):
    import uavsim  # noqa: F401  (registers the env)

    config = {"hidden_sizes": (16, 16), "batch_size": 16, "learning_starts": 40}
    if algo == "mptd3":
        config["temporary_pool_size"] = 15

    def make():
        env = gym.make("uavsim/Pursuit-v0", scenario="simple", max_steps=30)
        agent = (MPTD3 if algo == "mptd3" else TD3)(env.observation_space, env.action_space,
                                                   make_config(algo, config), seed=3)
        return env, agent

    def rows(out):
        return [line.split(",")[:-1] for line in (out / "metrics.csv").read_text().splitlines()]  # no wall time

    kw = dict(seed=11, show_progress=False, tensorboard=False)
    env, full = make()
    train(env, full, tmp_path / "full", episodes=6, **kw)
    env, part = make()
    train(env, part, tmp_path / "part", episodes=2, **kw)
    resumed, data = resume_run(tmp_path / "part")
    env, _ = make()
    train(env, resumed, tmp_path / "part", episodes=6, resume_data=data, **kw)
    assert rows(tmp_path / "part") == rows(tmp_path / "full") and len(rows(tmp_path / "full")) == 7
    assert resumed.updates == full.updates > 0
    for name in ("actor", "critic", "actor_target", "critic_target"):
        assert all(torch.equal(a, b) for a, b in zip(getattr(full, name).parameters(),
                                                    getattr(resumed, name).parameters())), name
    obs = np.linspace(0, 1, 20, dtype=np.float32)
    np.testing.assert_array_equal(full.act(obs), resumed.act(obs))  # exploration RNG too
