"""The one episode runner: training, evaluation, recording and the diagnosis all step envs here.

Torch-free and generic: any Gymnasium env, any policy ``obs -> action`` (or ``(obs, info) ->
action`` with ``with_info=True``). What differs between the callers is a hook::

    run_episode(env, policy, seed=0)                                  # evaluate one episode
    run_episode(env, act, on_step=learn, stop=lambda: flag.set)       # train: store + update per step
    run_episode(env, policy, on_reset=frame, on_step=frame)           # record: one frame per step
    ep = run_episode(env, ActionReplay(actions), max_steps=k)         # diagnose: replay to step k ...
    run_episode(env, policy, start=(ep.obs, ep.info))                 # ... then branch from there
    for ep in run_episodes(env, policy, 1000, seed=0): ...            # the first reset seeded, the rest continue its RNG

Order per step: ``stop()`` and ``max_steps`` are checked, then ``action = policy(obs)``,
``env.step(action)``, ``on_step(transition)``. An episode cut short by either is returned with
``done == False`` (its outcome unknown).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Sequence

import numpy as np


@dataclass
class Transition:
    """One env step as the hooks see it."""

    index: int
    """0-based step number within the episode."""
    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    info: dict[str, Any]


@dataclass
class Episode:
    """What ``run_episode`` returns: counters, how it ended, the last (obs, info)."""

    index: int = 0
    steps: int = 0
    episode_return: float = 0.0
    terminated: bool = False
    truncated: bool = False
    obs: Any = None
    """The observation after the last step (the reset's if none was taken)."""
    info: dict[str, Any] = field(default_factory=dict)
    """The info after the last step (the reset's if none was taken)."""
    reset_obs: Any = None
    reset_info: dict[str, Any] = field(default_factory=dict)
    transitions: list[Transition] | None = None
    """Every step, when run with ``keep=True``."""

    @property
    def done(self) -> bool:
        """The episode ended (terminated or truncated) rather than being cut short."""
        return self.terminated or self.truncated

    @property
    def timeout(self) -> bool:
        return self.truncated and not self.terminated

    @property
    def success(self) -> bool:
        """``info["is_success"]`` (the SB3 convention; the UAV env sets it on capture)."""
        return bool(self.info.get("is_success", False))

    @property
    def outcome(self) -> str:
        """``info["outcome"]`` where the env gives one, else "terminated", "timeout" or "running"."""
        outcome = self.info.get("outcome")
        if outcome:
            return str(outcome)
        return "terminated" if self.terminated else "timeout" if self.truncated else "running"

    @property
    def actions(self) -> list[np.ndarray]:
        """The actions taken (needs ``keep=True``)."""
        if self.transitions is None:
            raise ValueError("run_episode(..., keep=True) records the actions")
        return [t.action for t in self.transitions]


def run_episode(env: Any, policy: Callable[..., Any], *, seed: int | None = None, options: dict | None = None,
                start: tuple[Any, dict[str, Any]] | None = None, max_steps: int | None = None,
                stop: Callable[[], bool] | None = None, on_reset: Callable[[Any, dict[str, Any]], None] | None = None,
                on_step: Callable[[Transition], None] | None = None, keep: bool = False, with_info: bool = False,
                index: int = 0) -> Episode:
    """Reset ``env`` (``seed``, ``options``), or continue from ``start = (obs, info)`` without a
    reset, then step ``policy`` until the episode ends, ``max_steps`` steps were taken or
    ``stop()`` is true. ``on_reset(obs, info)`` runs after the reset (not with ``start``)."""
    if start is None:
        obs, info = env.reset(seed=seed, options=options)
        if on_reset is not None:
            on_reset(obs, info)
    else:
        obs, info = start
    ep = Episode(index=index, obs=obs, info=info, reset_obs=obs, reset_info=info,
                 transitions=[] if keep else None)
    while not ep.done:
        if (stop is not None and stop()) or (max_steps is not None and ep.steps >= max_steps):
            break
        action = policy(obs, info) if with_info else policy(obs)
        next_obs, reward, terminated, truncated, info = env.step(action)
        t = Transition(ep.steps, obs, action, reward, next_obs, bool(terminated), bool(truncated), info)
        if on_step is not None:
            on_step(t)
        if keep:
            ep.transitions.append(t)
        obs = next_obs
        ep.steps += 1
        ep.episode_return += float(reward)
        ep.terminated, ep.truncated, ep.obs, ep.info = t.terminated, t.truncated, obs, info
    return ep


def run_episodes(env: Any, policy: Callable[..., Any], episodes: int, *, seed: int | None = None,
                 before_reset: Callable[[int], None] | None = None, **kwargs: Any) -> Iterator[Episode]:
    """Yield ``episodes`` episodes; the first reset is seeded with ``seed``, the rest continue
    its RNG (Gymnasium's convention). ``before_reset(i)`` runs before episode i's reset (e.g.
    to save the env's RNG state); other keywords go to ``run_episode``. Stops early after an
    episode that was cut short."""
    for i in range(episodes):
        if before_reset is not None:
            before_reset(i)
        ep = run_episode(env, policy, seed=seed if i == 0 else None, index=i, **kwargs)
        yield ep
        if not ep.done:
            return


class ActionReplay:
    """A policy that plays back recorded actions in order (to replay an episode to step k)."""

    def __init__(self, actions: Sequence[np.ndarray]) -> None:
        self.actions = list(actions)
        self.position = 0

    def __call__(self, obs: Any) -> np.ndarray:
        if self.position >= len(self.actions):
            raise IndexError(f"ActionReplay: all {len(self.actions)} recorded actions were played")
        action = self.actions[self.position]
        self.position += 1
        return action

    def __len__(self) -> int:
        return len(self.actions)


def env_rng_state(env: Any) -> dict[str, Any] | None:
    """A deep copy of the env's ``np_random`` bit-generator state (None before the first seeding)."""
    rng = getattr(env.unwrapped, "_np_random", None)
    return None if rng is None else copy.deepcopy(rng.bit_generator.state)


def set_env_rng_state(env: Any, state: dict[str, Any] | None) -> None:
    """Restore a state from ``env_rng_state``: the next ``reset()`` replays the same episode."""
    if state is None:
        return
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = copy.deepcopy(state)
    env.unwrapped.np_random = np.random.Generator(bit_generator)


def seeded_rng_state(seed: int) -> dict[str, Any]:
    """The ``np_random`` state that ``env.reset(seed=seed)`` starts from (Gymnasium's own seeding)."""
    from gymnasium.utils import seeding

    return copy.deepcopy(seeding.np_random(seed)[0].bit_generator.state)
