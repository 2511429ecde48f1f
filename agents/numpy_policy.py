"""The deterministic actor pi(o) as a numpy float32 forward: fast for small batches, and row-exact.

``NumpyPolicy(obs)`` gives the same actions as ``agents.checkpoint.Policy`` up to float32
rounding (a different matmul library), at a fraction of its per-call cost for one observation
(no torch dispatch). Its property that batched evaluation relies on: **row i of a batch is
bit-identical to the same observation evaluated alone**. A plain (N, K) @ (K, H) GEMM does not
give that (BLAS blocks a batch differently from one row; measured on OpenBLAS: differences of
1e-5), so each layer is a stacked matmul (N, 1, K) @ (K, H), which numpy evaluates as N
identical one-row products, and bias, ReLU and tanh are elementwise.

Calling it needs numpy only; building it from a torch actor (``from_actor``, ``from_policy``)
needs torch.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np


class NumpyPolicy:
    """pi(o) = center + scale * tanh(... relu(o W_1 + b_1) ...), in the env's action units.

    ``layers``: [(W (in, out), b (out,)), ...] float32, ReLU between, tanh after the last.
    ``obs``: one observation (obs_dim,) -> (act_dim,), or a batch (N, obs_dim) -> (N, act_dim).
    """

    def __init__(self, layers: Sequence[tuple[np.ndarray, np.ndarray]], action_low: Any, action_high: Any) -> None:
        if not layers:
            raise ValueError("NumpyPolicy: needs at least one layer")
        self.layers = [(np.ascontiguousarray(w, np.float32), np.ascontiguousarray(b, np.float32).reshape(-1))
                       for w, b in layers]
        for (w, b), nxt in zip(self.layers, self.layers[1:] + [None]):
            if w.ndim != 2 or b.shape != (w.shape[1],):
                raise ValueError(f"NumpyPolicy: layer shapes {w.shape} / {b.shape} do not fit")
            if nxt is not None and nxt[0].shape[0] != w.shape[1]:
                raise ValueError(f"NumpyPolicy: layer widths {w.shape} -> {nxt[0].shape} do not chain")
        low = np.asarray(action_low, np.float32)
        high = np.asarray(action_high, np.float32)
        self.action_low, self.action_high = low, high
        self._center = (high + low) / 2
        self._scale = (high - low) / 2
        self.obs_dim = self.layers[0][0].shape[0]
        self.act_dim = self.layers[-1][0].shape[1]

    @classmethod
    def from_actor(cls, actor: Any, action_low: Any, action_high: Any) -> "NumpyPolicy":
        """From an ``agents.networks.Actor`` (any module whose Linear layers, in order, form the MLP)."""
        import torch

        linears = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            layers = [(m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy()) for m in linears]
        return cls(layers, action_low, action_high)

    @classmethod
    def from_policy(cls, policy: Any) -> "NumpyPolicy":
        """From ``agents.load_policy(path)``'s ``Policy`` (its actor and action bounds)."""
        out = cls.from_actor(policy.actor, policy.action_low, policy.action_high)
        for name in ("algo", "config", "run"):  # what callers read off a Policy
            if hasattr(policy, name):
                setattr(out, name, getattr(policy, name))
        return out

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float32)
        single = x.ndim == 1
        if x.shape[-1] != self.obs_dim or x.ndim not in (1, 2):
            raise ValueError(f"NumpyPolicy: expected observations of shape (obs_dim,) or (N, obs_dim) with "
                             f"obs_dim {self.obs_dim}, got {x.shape}")
        x = x.reshape(-1, 1, self.obs_dim)  # (N, 1, K): N one-row products, each row alone
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            x = np.matmul(x, w)
            x += b
            if i < last:
                np.maximum(x, 0.0, out=x)
        a = self._center + self._scale * np.tanh(x[:, 0, :])
        return a[0] if single else a
