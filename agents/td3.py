"""TD3 (Fujimoto et al. 2018) in the CleanRL style: the update reads like Algorithm 1 of the paper.

The agent works on any env with Box observation and action spaces. Internally actions are
normalised to [-1, 1] (the tanh actor's range); ``act``/``random_action`` return and ``store``
takes actions in the env's own units.

Speed (see docs/BENCHMARK_TRAIN.md): both critics run as one batched module, Adam is fused,
the actor loss back-propagates into the actor's parameters only, target updates are one
foreach lerp, batches are views of preallocated arrays, and losses are summed as tensors
(read once per episode with ``pop_losses``) rather than converted per step.
"""
from __future__ import annotations

import contextlib
import copy
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from agents.buffers import Batch, ReplayBuffer
from agents.config import TD3Config
from agents.cpu import resolve_bf16
from agents.protocols import Buffer
from agents.networks import Actor, TwinCritic, polyak_update


def _adam(params: list[torch.nn.Parameter], lr: float) -> torch.optim.Adam:
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # a build without fused CPU Adam
        return torch.optim.Adam(params, lr=lr, foreach=True)


class TD3:
    """Twin Delayed DDPG: twin critics, target policy smoothing, delayed actor and target updates."""

    algo = "td3"
    config_class = TD3Config

    def __init__(self, observation_space: gym.spaces.Space, action_space: gym.spaces.Space,
                 config: TD3Config | None = None, seed: int = 0) -> None:
        config = self.config_class() if config is None else config
        if not isinstance(config, self.config_class):
            raise ValueError(f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}")
        for name, space in (("observation_space", observation_space), ("action_space", action_space)):
            if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
                raise ValueError(f"{name}: {type(self).__name__} needs a 1-D Box space, got {space}")
        if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
            raise ValueError(f"action_space: bounds must be finite, got {action_space}")
        self.config = config
        self.bf16_active = resolve_bf16(config.bf16)
        """bf16 autocast in the update: config.bf16 on a CPU that computes bf16 natively (agents.cpu;
        elsewhere a warning, and float32)."""
        self.seed = int(seed)
        self.obs_dim = int(observation_space.shape[0])
        self.act_dim = int(action_space.shape[0])
        self.action_low = action_space.low.astype(np.float32)
        self.action_high = action_space.high.astype(np.float32)
        self._action_center = (self.action_high + self.action_low) / 2
        self._action_scale = (self.action_high - self.action_low) / 2

        self.rng = np.random.default_rng(seed)  # exploration, warm-up actions, batch indices
        self.torch_rng = torch.Generator().manual_seed(seed)  # target policy smoothing noise
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.actor = self.policy_network(self.obs_dim, self.act_dim, config)
            self.critic = TwinCritic(self.obs_dim, self.act_dim, config.hidden_sizes)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self._online = self.actor_params + self.critic_params
        self._targets = list(self.actor_target.parameters()) + list(self.critic_target.parameters())
        self.actor_optimizer = _adam(self.actor_params, config.learning_rate)
        self.critic_optimizer = _adam(self.critic_params, config.learning_rate)
        self.replay = self._make_replay()
        self.updates = 0
        self._loss_sums = torch.zeros(2)  # critic, actor
        self._loss_counts = [0, 0]

    # -- experience: the part MPTD3 overrides --------------------------------------------
    @classmethod
    def policy_network(cls, obs_dim: int, act_dim: int, config: TD3Config) -> torch.nn.Module:
        """The deterministic actor pi(o) that ``state_dict()["actor"]`` holds (for load_policy)."""
        return Actor(obs_dim, act_dim, config.hidden_sizes)

    def _make_replay(self) -> Buffer:
        return ReplayBuffer(self.config.buffer_size, self.obs_dim, self.act_dim)

    def store(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool,
              truncated: bool = False) -> None:
        """Store one transition; ``action`` in env units, ``terminated``/``truncated`` per Gymnasium."""
        reward, done = self.learned_outcome(reward, terminated, truncated)
        self.replay.add(obs, self.normalize_action(action), reward, next_obs, done)

    def learned_outcome(self, reward: float, terminated: bool, truncated: bool) -> tuple[float, bool]:
        """(reward, done) as the target sees them: a timeout per ``config.timeout_mode``."""
        if terminated or not truncated or self.config.timeout_mode == "truncate":
            return reward, terminated
        if self.config.timeout_mode == "terminal":
            return reward, True
        return reward - self.config.timeout_penalty, True  # "fail": Eq. 10's failure at the time limit

    def end_episode(self, success: bool, timeout: bool) -> None:
        """The outcome hook: call once when an episode ends.

        ``success``: the task succeeded (the trainer passes ``info.get("is_success", False)``,
        the SB3 convention); ``timeout``: it ended by truncation, not termination. TD3 ignores
        both; MPTD3 routes its temporary pool by them (Algorithm 1 step 13).
        """
        self.replay.end_episode(success=bool(success), timeout=bool(timeout))

    def discard_episode(self) -> None:
        """An episode was abandoned before its outcome was known (Ctrl-C): drop what awaits one."""
        self.replay.discard_episode()

    # -- acting ----------------------------------------------------------------------------
    def normalize_action(self, action: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(action, np.float32) - self._action_center) / self._action_scale, -1.0, 1.0)

    def unnormalize_action(self, action: np.ndarray) -> np.ndarray:
        return (self._action_center + self._action_scale * action).astype(np.float32)

    def random_action(self) -> np.ndarray:
        """A uniformly random action in env units (warm-up), from the agent's own RNG."""
        return self.unnormalize_action(self.rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32))

    @torch.inference_mode()
    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray:
        """pi(o) (+ N(0, sigma) clipped to the action range when ``explore``), in env units."""
        a = self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()
        if explore and self.config.exploration_noise > 0:
            a = np.clip(a + self.rng.normal(0.0, self.config.exploration_noise, self.act_dim), -1.0, 1.0)
        return self.unnormalize_action(a)

    # -- learning --------------------------------------------------------------------------
    def can_update(self) -> bool:
        return self.replay.can_sample(self.config.batch_size)

    def _autocast(self) -> contextlib.AbstractContextManager:
        if self.bf16_active:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def _clip_gradients(self, params: list[torch.nn.Parameter]) -> None:
        clip = self.config.grad_clip
        if clip is None:
            return
        if self.config.grad_clip_mode == "norm":
            torch.nn.utils.clip_grad_norm_(params, clip, foreach=True)
        else:
            torch.nn.utils.clip_grad_value_(params, clip, foreach=True)

    def _gradient_step(self, optimizer: torch.optim.Optimizer, loss: torch.Tensor,
                       params: list[torch.nn.Parameter]) -> None:
        optimizer.zero_grad(set_to_none=True)
        loss.backward(inputs=params)  # the actor loss leaves the critic's gradients alone
        self._clip_gradients(params)
        optimizer.step()

    def target(self, batch: Batch) -> torch.Tensor:
        """Algorithm 1 steps 5-6: y = r + gamma * (1 - terminated) * min_i Q~_i(o', pi~(o') + eps)."""
        cfg = self.config
        with torch.no_grad(), self._autocast():
            eps = torch.randn(batch.actions.shape, generator=self.torch_rng).mul_(cfg.target_noise)
            eps = eps.clamp_(-cfg.target_noise_clip, cfg.target_noise_clip)
            next_action = (self.actor_target(batch.next_observations) + eps).clamp_(-1.0, 1.0)
            next_q = self.critic_target(batch.next_observations, next_action).min(dim=0).values.float()
            return batch.rewards + cfg.gamma * (1.0 - batch.terminated) * next_q

    def update(self) -> None:
        """One gradient step (Algorithm 1 steps 4-11)."""
        cfg = self.config
        batch = self.replay.sample(cfg.batch_size, self.rng)  # 4
        y = self.target(batch)  # 5-6

        with self._autocast():  # 7: both critics regress on y
            q = self.critic(batch.observations, batch.actions).float()
        critic_loss = (q - y).pow(2).mean(dim=1).sum()
        self._gradient_step(self.critic_optimizer, critic_loss, self.critic_params)
        self.updates += 1
        self._loss_sums[0] += critic_loss.detach()
        self._loss_counts[0] += 1

        if self.updates % cfg.policy_delay == 0 and self.updates > cfg.actor_warmup_updates:  # 8
            with self._autocast():  # 9: ascend Q_1(o, pi(o))
                pi = self.actor(batch.observations)
                q_pi = self.critic.q1(batch.observations, pi).float()
                if cfg.bc_alpha > 0:  # TD3+BC: the Q term scaled to alpha / mean |Q|, plus the pull to the batch's actions
                    lam = cfg.bc_alpha / q_pi.abs().mean().detach().clamp_min(1e-6)
                    actor_loss = -lam * q_pi.mean() + (pi.float() - batch.actions).pow(2).mean()
                else:
                    actor_loss = -q_pi.mean()
            self._gradient_step(self.actor_optimizer, actor_loss, self.actor_params)
            polyak_update(self._targets, self._online, cfg.tau)  # 10: w~ <- tau w + (1 - tau) w~, theta~ likewise
            self._loss_sums[1] += actor_loss.detach()
            self._loss_counts[1] += 1

    def pop_losses(self) -> tuple[float | None, float | None]:
        """Mean critic and actor loss since the last call (None where no update ran)."""
        sums = self._loss_sums.tolist()
        means = tuple(s / n if n else None for s, n in zip(sums, self._loss_counts))
        self._loss_sums.zero_()
        self._loss_counts = [0, 0]
        return means  # type: ignore[return-value]

    # -- state for checkpoints (file handling lives in agents.checkpoint) --------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "numpy_rng": self.rng.bit_generator.state,
            "torch_rng": self.torch_rng.get_state(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Strict; call it on a fresh agent only (``agents.checkpoint`` does), as a failure midway
        leaves the agent partly loaded."""
        for name in ("actor", "critic", "actor_target", "critic_target"):
            getattr(self, name).load_state_dict(state[name], strict=True)
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.rng.bit_generator.state = state["numpy_rng"]
        self.torch_rng.set_state(state["torch_rng"])
        self.updates = int(state["updates"])
