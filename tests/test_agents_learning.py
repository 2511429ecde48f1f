"""TD3 and MPTD3 learn a task whose optimum is known in closed form, in seconds.

The task: a state-dependent bandit run as a continuing episode. The observation o is uniform
in [-1, 1]^2 and independent of the action; the reward is r = 1 - (a - a*(o))^2 with
a*(o) = o_0 / 2. So the optimal policy is a*(o) and, with discount gamma, the optimal value
is V* = 1 / (1 - gamma) and Q*(o, a) = 1 - (a - a*(o))^2 + gamma V*. Episodes end by
truncation only (a timeout is bootstrapped), so Q* depends on the target being right: no
bootstrap gives Q = 1, gamma = 1 diverges. With gamma = 0.5: Q*(o, a*) = 2, and Q* falls by
0.25 half a unit away from a*.

TD3's own fixed point sits a little below Q* (target smoothing evaluates pi~ + eps, which
costs E[eps^2] = 0.039 per step, and the min of two critics underestimates), so Q is asked to
be near 2 within 0.2, not equal.
"""
import gymnasium as gym
import numpy as np
import pytest
import torch

pytestmark = pytest.mark.usefixtures("one_torch_thread")

from agents import MPTD3, TD3, make_config, train

GAMMA = 0.5
Q_STAR = 1.0 + GAMMA / (1.0 - GAMMA)  # r(a*) + gamma V*, V* = 1 / (1 - gamma): 2.0


class QuadraticBandit(gym.Env):
    """r = 1 - (a - o_0 / 2)^2; o' ~ U[-1, 1]^2 whatever the action; truncated after 25 steps.
    ``is_success`` (episodes with mean reward > 0.97) only routes MPTD3's pools."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.total = 0, 0.0
        self.obs = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self.obs, {}

    def step(self, action):
        reward = 1.0 - float(action[0] - self.obs[0] / 2) ** 2
        self.t += 1
        self.total += reward
        self.obs = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        truncated = self.t == 25
        info = {"is_success": self.total / self.t > 0.97} if truncated else {}
        return self.obs, reward, False, truncated, info


CONFIG = {"hidden_sizes": (64, 64), "batch_size": 64, "learning_rate": 1e-3, "gamma": GAMMA, "tau": 0.05,
          "learning_starts": 100}


@pytest.mark.parametrize("algo", ["td3", "mptd3"])
def test_learns_the_optimal_action_and_its_value(tmp_path, algo):
    config = dict(CONFIG, temporary_pool_size=10) if algo == "mptd3" else CONFIG
    env = QuadraticBandit()
    agent = (MPTD3 if algo == "mptd3" else TD3)(env.observation_space, env.action_space,
                                               make_config(algo, config), seed=0)
    train(env, agent, tmp_path / "run", episodes=16, seed=0, show_progress=False, tensorboard=False,
          checkpoint_every=0, save_replay=False)
    assert agent.updates == 16 * 25 - 100  # 300 gradient steps

    grid = torch.tensor([[x, y] for x in np.linspace(-1, 1, 9) for y in (-0.5, 0.5)], dtype=torch.float32)
    best = grid[:, :1] / 2
    with torch.no_grad():
        policy = agent.actor(grid)
        q_best = agent.critic(grid, best)
        q_off = agent.critic(grid, best + 0.5)
    assert float((policy - best).abs().mean()) < 0.08, "the policy is not near a*(o) = o_0 / 2"
    assert float((q_best - Q_STAR).abs().mean()) < 0.2, f"Q(o, a*) = {q_best.mean():.3f}, Q* = {Q_STAR}"
    curvature = float((q_best - q_off).mean())  # Q*(a*) - Q*(a* + 0.5) = 0.25
    assert abs(curvature - 0.25) < 0.1, f"Q(a*) - Q(a* + 0.5) = {curvature:.3f}, should be 0.25"
