"""What the trainer and the checkpoint code need of an agent and of its experience storage.

``TD3`` and ``MPTD3`` follow ``Agent``; ``ReplayBuffer`` and ``ExperiencePools`` follow
``Buffer``. A new algorithm (say SAC, with a stochastic actor) implements ``Agent`` in one
module and registers itself in ``agents.registry``; the trainer, the checkpoints and
``load_policy`` then work unchanged. Actions cross this interface in the env's units;
buffers hold them normalised to [-1, 1].
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import torch

    from agents.buffers import Batch


@runtime_checkable
class Buffer(Protocol):
    """Experience storage behind one ``sample(B)`` (one pool, or several composed)."""

    def __len__(self) -> int:
        """Transitions that can be sampled."""

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
            terminated: bool) -> None:
        """One transition; ``terminated`` = o' is terminal (bootstrap masked)."""

    def end_episode(self, success: bool, timeout: bool) -> None:
        """The episode's outcome (MPTD3 routes its temporary pool by it; one pool ignores it)."""

    def discard_episode(self) -> None:
        """Drop what awaits an outcome (an episode abandoned by Ctrl-C); a no-op for one pool."""

    def can_sample(self, batch_size: int) -> bool: ...

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch: ...

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Everything stored, as numpy arrays (for the checkpoint's replay file)."""

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None: ...


@runtime_checkable
class Agent(Protocol):
    """An off-policy agent the trainer drives; ``state_dict()["actor"]`` holds the weights of
    ``policy_network``, which ``load_policy`` rebuilds without the rest of the agent."""

    algo: str
    config: Any
    seed: int
    obs_dim: int
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    replay: Buffer
    updates: int

    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray: ...

    def random_action(self) -> np.ndarray:
        """A warm-up action from the agent's own RNG."""

    def store(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
              terminated: bool, truncated: bool = False) -> None: ...

    def end_episode(self, success: bool, timeout: bool) -> None: ...

    def discard_episode(self) -> None: ...

    def can_update(self) -> bool: ...

    def update(self) -> None:
        """One gradient step."""

    def pop_losses(self) -> tuple[float | None, float | None]:
        """Mean (critic, actor) losses since the last call; None where no update ran."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    @classmethod
    def policy_network(cls, obs_dim: int, act_dim: int, config: Any) -> torch.nn.Module:
        """The deterministic policy o -> a in [-1, 1]^act_dim (an untrained one: weights come
        from a file)."""
