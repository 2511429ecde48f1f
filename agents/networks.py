"""Actor and twin critics of TD3/MPTD3 (Sec. 4.3, Fig. 5): 400-300 ReLU MLPs, tanh actor."""
from __future__ import annotations

import math

import torch
from torch import nn


@torch.no_grad()
def polyak_update(targets: list[torch.Tensor], online: list[torch.Tensor], tau: float) -> None:
    """Soft target update target <- tau * online + (1 - tau) * target, every pair in one foreach op."""
    torch._foreach_lerp_(targets, online, tau)


class Actor(nn.Module):
    """pi(o | theta): observation -> action in [-1, 1]^act_dim (Fig. 5b)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: tuple[int, ...] = (400, 300)) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = obs_dim
        for h in hidden_sizes:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers += [nn.Linear(width, act_dim), nn.Tanh()]
        self.net = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class TwinCritic(nn.Module):
    """Q_1 and Q_2 (Fig. 5a) as one module: each layer's weights are stacked as (2, in, out),
    so both critics run in one batched matmul (``torch.baddbmm``) instead of two MLPs.

    Initialised like ``nn.Linear`` (U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases),
    each critic independently.
    """

    n_critics = 2

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: tuple[int, ...] = (400, 300)) -> None:
        super().__init__()
        widths = [obs_dim + act_dim, *hidden_sizes, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(widths[:-1], widths[1:]):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(torch.empty(self.n_critics, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(self.n_critics, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Both critics: (B, obs_dim), (B, act_dim) -> (2, B) state-action values."""
        x = torch.cat([obs, action], dim=-1).expand(self.n_critics, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = torch.relu(x)
        return x.squeeze(-1)

    def q1(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q_1 only (the actor's objective, Algorithm 1 step 9): -> (B,)."""
        x = torch.cat([obs, action], dim=-1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.addmm(b[0], x, w[0])
            if i < last:
                x = torch.relu(x)
        return x.squeeze(-1)
