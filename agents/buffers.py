"""Experience storage: a preallocated replay buffer (TD3) and the MPTD3 pools (Sec. 4.2).

Both expose the same small interface the agents use, Tianshou-style, so TD3 and MPTD3 differ
only in which one they build:

    add(obs, action, reward, next_obs, terminated)   one transition (actions normalised to [-1, 1])
    end_episode(success, timeout)                    the episode's outcome (a no-op for TD3)
    discard_episode()                                drop what awaits an outcome (a no-op for TD3)
    can_sample(batch_size) -> bool
    sample(batch_size, rng) -> Batch                 uniform (TD3: with replacement, as SB3/CleanRL)
    state_arrays() / load_state_arrays(arrays)       for resume (numpy arrays only)

(``agents.protocols.Buffer`` states it as a Protocol.) A ``Batch`` holds torch tensors that are views of arrays preallocated once per batch size: the
next ``sample`` overwrites them, so use a batch before sampling again.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    """B transitions (o, a, r, o', terminated) as float32 tensors."""

    observations: torch.Tensor
    """(B, obs_dim)"""
    actions: torch.Tensor
    """(B, act_dim), normalised to [-1, 1]"""
    rewards: torch.Tensor
    """(B,)"""
    next_observations: torch.Tensor
    """(B, obs_dim)"""
    terminated: torch.Tensor
    """(B,) 1.0 where o' is terminal (bootstrap masked); 0.0 for ongoing or truncated (timeout)"""


class _BatchArrays:
    """Preallocated numpy arrays for one batch size, with torch views sharing their memory."""

    def __init__(self, batch_size: int, obs_dim: int, act_dim: int) -> None:
        self.obs = np.zeros((batch_size, obs_dim), np.float32)
        self.act = np.zeros((batch_size, act_dim), np.float32)
        self.rew = np.zeros(batch_size, np.float32)
        self.next_obs = np.zeros((batch_size, obs_dim), np.float32)
        self.term = np.zeros(batch_size, np.float32)
        self.batch = Batch(*(torch.from_numpy(a) for a in (self.obs, self.act, self.rew, self.next_obs, self.term)))


_FIELDS = ("obs", "act", "rew", "next_obs", "term")


class ReplayBuffer:
    """A ring buffer of ``capacity`` transitions in preallocated numpy arrays (oldest overwritten)."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int) -> None:
        self.capacity, self.obs_dim, self.act_dim = int(capacity), int(obs_dim), int(act_dim)
        # np.zeros maps pages lazily: a 1e6 buffer costs memory only as it fills
        self.obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.act = np.zeros((self.capacity, act_dim), np.float32)
        self.rew = np.zeros(self.capacity, np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.term = np.zeros(self.capacity, np.float32)
        self.pos = 0
        self.size = 0
        self._out: _BatchArrays | None = None

    def __len__(self) -> int:
        return self.size

    @property
    def full(self) -> bool:
        return self.size == self.capacity

    def oldest(self) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
        """The oldest transition (the next to be overwritten when full), as views."""
        if self.size == 0:
            raise ValueError("an empty buffer has no oldest transition")
        i = self.pos if self.full else 0
        return self.obs[i], self.act[i], self.rew[i], self.next_obs[i], bool(self.term[i])

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        i = self.pos
        self.obs[i] = obs
        self.act[i] = action
        self.rew[i] = reward
        self.next_obs[i] = next_obs
        self.term[i] = float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def extend(self, obs: np.ndarray, act: np.ndarray, rew: np.ndarray, next_obs: np.ndarray, term: np.ndarray) -> None:
        """Append many transitions in order (a block move from the temporary pool)."""
        n = len(rew)
        if n > self.capacity:  # only the newest capacity fit
            obs, act, rew, next_obs, term = (a[n - self.capacity:] for a in (obs, act, rew, next_obs, term))
            n = self.capacity
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.act[idx], self.rew[idx] = obs, act, rew
        self.next_obs[idx], self.term[idx] = next_obs, term
        self.pos = (self.pos + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def end_episode(self, success: bool, timeout: bool) -> None:
        """One pool keeps everything: the outcome does not matter to TD3."""

    def discard_episode(self) -> None:
        """Nothing awaits an outcome in one pool."""

    def can_sample(self, batch_size: int) -> bool:
        return self.size >= batch_size

    def batch_arrays(self, batch_size: int) -> _BatchArrays:
        if self._out is None or len(self._out.rew) != batch_size:
            self._out = _BatchArrays(batch_size, self.obs_dim, self.act_dim)
        return self._out

    def gather(self, indices: np.ndarray, out: _BatchArrays, start: int) -> None:
        """Copy the transitions at ``indices`` into rows start.. of ``out`` (no allocation)."""
        stop = start + len(indices)
        for name in _FIELDS:
            np.take(getattr(self, name), indices, axis=0, out=getattr(out, name)[start:stop])

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        if self.size < 1:
            raise ValueError("cannot sample from an empty replay buffer")
        out = self.batch_arrays(batch_size)
        self.gather(rng.integers(0, self.size, size=batch_size), out, 0)
        return out.batch

    def ordered(self) -> tuple[np.ndarray, ...]:
        """All stored transitions, oldest first (copies)."""
        if self.size < self.capacity:
            return tuple(getattr(self, n)[: self.size].copy() for n in _FIELDS)
        order = (self.pos + np.arange(self.capacity)) % self.capacity
        return tuple(getattr(self, n)[order] for n in _FIELDS)

    def clear(self) -> None:
        self.pos = self.size = 0

    def state_arrays(self, prefix: str = "replay") -> dict[str, np.ndarray]:
        arrays = dict(zip((f"{prefix}.{n}" for n in _FIELDS), self.ordered()))
        arrays[f"{prefix}.capacity"] = np.array(self.capacity)
        return arrays

    def load_state_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "replay") -> None:
        stored = int(arrays[f"{prefix}.capacity"])
        if stored != self.capacity:
            raise ValueError(f"{prefix}: capacity {stored} in the file, {self.capacity} configured")
        data = [arrays[f"{prefix}.{n}"] for n in _FIELDS]
        if data[0].shape[1:] != (self.obs_dim,) or data[1].shape[1:] != (self.act_dim,):
            raise ValueError(f"{prefix}: stored transitions have shapes {data[0].shape}/{data[1].shape}, "
                             f"expected (*, {self.obs_dim})/(*, {self.act_dim})")
        self.clear()
        self.extend(*data)


def eq22_counts(batch_size: int, n_success: int, n_failure: int, success_ratio: float) -> tuple[int, int]:
    """Eq. 22: (b1, b2) transitions to draw from the success pool (D_s held) and the failure pool (D_f).

    b1 = min(D_s, round(beta * B)), b2 = B - b1; if the failure pool holds fewer than b2, the
    rest comes from the success pool as far as it holds them. Neither count exceeds what its
    pool holds, so b1 + b2 = min(B, D_s + D_f): always B once both pools hold B together.
    """
    b1 = min(n_success, round(success_ratio * batch_size))
    b2 = batch_size - b1
    if n_failure < b2:
        b2 = n_failure
        b1 = min(n_success, batch_size - n_failure)
    return b1, b2


class ExperiencePools:
    """MPTD3's three pools behind one ``sample(B)`` (Sec. 4.2, Algorithm 1 steps 3, 4, 13).

    New transitions enter the temporary pool P_t (FIFO, ``temporary_size``); when it is full
    its oldest transition moves to the success pool P_s (the paper: a pursuer that survived
    200 steps made valuable decisions). At episode end P_t empties at once: into P_s on
    success, into the failure pool P_f otherwise; a timeout goes to P_f unless
    ``timeout_to_success``. Batches come from P_s and P_f only, split per Eq. 22, each pool sampled uniformly
    without replacement; transitions still in P_t are not sampled.
    """

    def __init__(self, obs_dim: int, act_dim: int, temporary_size: int = 200, success_size: int = 1_000_000,
                 failure_size: int = 1_000_000, success_ratio: float = 0.85, timeout_to_success: bool = False) -> None:
        self.temporary_pool = ReplayBuffer(temporary_size, obs_dim, act_dim)
        self.success_pool = ReplayBuffer(success_size, obs_dim, act_dim)
        self.failure_pool = ReplayBuffer(failure_size, obs_dim, act_dim)
        self.success_ratio = float(success_ratio)
        self.timeout_to_success = bool(timeout_to_success)
        self._out: _BatchArrays | None = None

    def __len__(self) -> int:
        return len(self.success_pool) + len(self.failure_pool)

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        if self.temporary_pool.full:  # overflow: its oldest (about to be overwritten) -> P_s
            self.success_pool.add(*self.temporary_pool.oldest())
        self.temporary_pool.add(obs, action, reward, next_obs, terminated)

    def end_episode(self, success: bool, timeout: bool) -> None:
        """Algorithm 1 step 13: move P_t's contents to P_s on success, to P_f on failure."""
        to_success = success or (timeout and self.timeout_to_success)
        destination = self.success_pool if to_success else self.failure_pool
        if self.temporary_pool.size:
            destination.extend(*self.temporary_pool.ordered())
        self.temporary_pool.clear()

    def discard_episode(self) -> None:
        """Drop P_t (an episode interrupted before its outcome was known)."""
        self.temporary_pool.clear()

    def can_sample(self, batch_size: int) -> bool:
        """True once P_s and P_f hold ``batch_size`` together (a full Eq. 22 batch)."""
        return len(self) >= batch_size

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        b1, b2 = eq22_counts(batch_size, len(self.success_pool), len(self.failure_pool), self.success_ratio)
        if b1 + b2 < batch_size:
            raise ValueError(f"cannot sample {batch_size}: the success and failure pools hold only {b1 + b2}")
        if self._out is None or len(self._out.rew) != batch_size:
            self._out = _BatchArrays(batch_size, self.success_pool.obs_dim, self.success_pool.act_dim)
        out = self._out
        # without replacement inside each pool: b1 = D_s means every success transition once
        if b1:
            self.success_pool.gather(rng.choice(len(self.success_pool), size=b1, replace=False), out, 0)
        if b2:
            self.failure_pool.gather(rng.choice(len(self.failure_pool), size=b2, replace=False), out, b1)
        return out.batch

    def state_arrays(self, prefix: str = "pools") -> dict[str, np.ndarray]:
        arrays: dict[str, np.ndarray] = {}
        for name in ("temporary", "success", "failure"):
            arrays.update(getattr(self, f"{name}_pool").state_arrays(f"{prefix}.{name}"))
        return arrays

    def load_state_arrays(self, arrays: dict[str, np.ndarray], prefix: str = "pools") -> None:
        for name in ("temporary", "success", "failure"):
            getattr(self, f"{name}_pool").load_state_arrays(arrays, f"{prefix}.{name}")
