"""The one episode runner: training, evaluation, recording and the diagnosis all step envs here.

Torch-free and generic: any Gymnasium env, any policy. One loop (``run_batched``) steps N envs
in lockstep with one policy call per step for all live episodes; ``run_episode`` and
``run_episodes`` are its one-env form with a one-observation policy. What differs between the
callers is a hook::

    run_batched(envs, policy, seeds)                                  # evaluate: episode i reset with seeds[i]
    run_batched([env], policy, seeds)                                 # ... one after another: the same episodes
    run_episode(env, policy, seed=0)                                  # one episode
    run_episode(env, act, on_step=learn, stop=lambda: flag.set)       # train: store + update per step
    run_episode(env, policy, on_reset=frame, on_step=frame)           # record: one frame per step
    ep = run_episode(env, ActionReplay(actions), max_steps=k)         # diagnose: replay to step k ...
    run_episode(env, policy, start=(ep.obs, ep.info))                 # ... then branch from there
    for ep in run_episodes(env, policy, 1000, seed=0): ...            # the first reset seeded, the rest continue its RNG

Order per step: ``stop()`` and ``max_steps`` are checked, then the policy is called (on the
stacked observations of the live episodes in ``run_batched``, on the one observation in
``run_episode``), each env stepped, ``on_step`` called. An episode cut short by either is
returned with ``done == False`` (its outcome unknown).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

BatchPolicy = Callable[..., np.ndarray]
"""(N, obs_dim) observations -> (N, act_dim) actions; with ``with_info``, (observations, infos) -> actions."""


def outcome_of(info: dict[str, Any], terminated: bool, truncated: bool) -> str:
    """``info["outcome"]`` where the env gives one, else "terminated", "timeout" (truncated) or
    "running" (neither: an episode cut short)."""
    outcome = info.get("outcome")
    if outcome:
        return str(outcome)
    return "terminated" if terminated else "timeout" if truncated else "running"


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
    """What the runner returns: counters, how it ended, the last (obs, info)."""

    index: int = 0
    steps: int = 0
    episode_return: float = 0.0
    """Undiscounted return: float(reward) summed in step order."""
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
    seed: int | None = None
    """The seed of its reset (None: unseeded, or started from a given state)."""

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
        """``outcome_of`` its last info."""
        return outcome_of(self.info, self.terminated, self.truncated)

    @property
    def actions(self) -> list[np.ndarray]:
        """The actions taken (needs ``keep=True``)."""
        if self.transitions is None:
            raise ValueError("run_episode(..., keep=True) records the actions")
        return [t.action for t in self.transitions]


def batch_policy(policy: Callable[[np.ndarray], np.ndarray]) -> BatchPolicy:
    """A one-observation policy as a batch policy: called on each row alone, in row order, so it
    flies in ``run_batched`` exactly as one call per observation (a torch actor's batched rows may
    differ from its single calls in the last bits)."""
    return lambda obs: np.stack([policy(o) for o in obs])


def run_batched(envs: Sequence[Any], policy: BatchPolicy, seeds: Iterable[int | None], *,
                options: dict | None = None, with_info: bool = False, stop: Callable[[], bool] | None = None,
                max_steps: int | None = None, keep: bool = False, before_reset: Callable[[int], None] | None = None,
                on_reset: Callable[[Episode], None] | None = None,
                on_step: Callable[[Episode, Transition], None] | None = None,
                on_end: Callable[[Episode], None] | None = None) -> list[Episode]:
    """One episode per seed, episode i reset with ``seeds[i]`` on whichever of ``envs`` is free
    (so it depends on its seed only), the envs stepped in lockstep: every step stacks the live
    episodes' observations and calls ``policy`` once. An env whose episode ended starts the next
    one, and idles once none is left. With one env it is the sequential reference: the same
    episodes, one after another. Returns the episodes in seed order.

    Hooks: ``before_reset(i)`` before episode i's reset, ``on_reset(episode)`` after it,
    ``on_step(episode, transition)`` after each step (before the episode's counters move on),
    ``on_end(episode)`` when it ended or was cut short. ``stop()`` true cuts every live episode
    short and starts no other; an episode cut short at ``max_steps`` steps leaves its env to the
    next one. ``policy`` gets (observations, infos) with ``with_info``."""
    if with_info:
        decide = lambda obs, infos: np.asarray(policy(np.stack(obs), infos))  # noqa: E731
    else:
        decide = lambda obs, infos: np.asarray(policy(np.stack(obs)))  # noqa: E731
    jobs = [(i, None if s is None else int(s), options, None) for i, s in enumerate(seeds)]
    done = list(_lockstep(envs, decide, jobs, stop=stop, max_steps=max_steps, keep=keep, before_reset=before_reset,
                          on_reset=on_reset, on_step=on_step, on_end=on_end))
    return sorted(done, key=lambda ep: ep.index)


def run_episode(env: Any, policy: Callable[..., Any], *, seed: int | None = None, options: dict | None = None,
                start: tuple[Any, dict[str, Any]] | None = None, max_steps: int | None = None,
                stop: Callable[[], bool] | None = None, on_reset: Callable[[Any, dict[str, Any]], None] | None = None,
                on_step: Callable[[Transition], None] | None = None, keep: bool = False, with_info: bool = False,
                index: int = 0) -> Episode:
    """Reset ``env`` (``seed``, ``options``), or continue from ``start = (obs, info)`` without a
    reset, then step ``policy(obs)`` (``policy(obs, info)`` with ``with_info``) until the episode
    ends, ``max_steps`` steps were taken or ``stop()`` is true. ``on_reset(obs, info)`` runs after
    the reset (not with ``start``), ``on_step(transition)`` after each step."""
    (ep,) = _lockstep([env], _one_at_a_time(policy, with_info), [(index, seed, options, start)], stop=stop,
                      max_steps=max_steps, keep=keep, **_plain_hooks(on_reset, on_step))
    return ep


def run_episodes(env: Any, policy: Callable[..., Any], episodes: int, *, seed: int | None = None,
                 options: dict | None = None, max_steps: int | None = None, stop: Callable[[], bool] | None = None,
                 before_reset: Callable[[int], None] | None = None,
                 on_reset: Callable[[Any, dict[str, Any]], None] | None = None,
                 on_step: Callable[[Transition], None] | None = None, keep: bool = False,
                 with_info: bool = False) -> Iterator[Episode]:
    """Yield ``episodes`` episodes of ``run_episode`` on ``env``; the first reset is seeded with
    ``seed``, the rest continue its RNG (Gymnasium's convention; ``run_batched`` seeds each one).
    ``before_reset(i)`` runs before episode i's reset (e.g. to save the env's RNG state). Stops
    early after an episode that was cut short."""
    jobs = [(i, seed if i == 0 else None, options, None) for i in range(episodes)]
    for ep in _lockstep([env], _one_at_a_time(policy, with_info), jobs, stop=stop, max_steps=max_steps, keep=keep,
                        before_reset=before_reset, **_plain_hooks(on_reset, on_step)):
        yield ep
        if not ep.done:
            return


def _one_at_a_time(policy: Callable[..., Any], with_info: bool) -> Callable[[list, list], list]:
    """The one env's action as the policy returns it, from its one observation (and info)."""
    if with_info:
        return lambda obs, infos: [policy(obs[0], infos[0])]
    return lambda obs, infos: [policy(obs[0])]


def _plain_hooks(on_reset: Callable[[Any, dict[str, Any]], None] | None,
                 on_step: Callable[[Transition], None] | None) -> dict[str, Any]:
    """``run_episode``'s hooks, which see (obs, info) and the transition, as the runner's."""
    return {"on_reset": None if on_reset is None else (lambda ep: on_reset(ep.reset_obs, ep.reset_info)),
            "on_step": None if on_step is None else (lambda ep, t: on_step(t))}


def _lockstep(envs: Sequence[Any], decide: Callable[[list, list], Any],
              jobs: Sequence[tuple[int, int | None, dict | None, tuple[Any, dict[str, Any]] | None]], *,
              stop: Callable[[], bool] | None = None, max_steps: int | None = None, keep: bool = False,
              before_reset: Callable[[int], None] | None = None, on_reset: Callable[[Episode], None] | None = None,
              on_step: Callable[[Episode, Transition], None] | None = None,
              on_end: Callable[[Episode], None] | None = None) -> Iterator[Episode]:
    """The loop: ``jobs`` = [(index, seed, options, start), ...] on ``envs``; ``decide(observations,
    infos)`` gives the live episodes' actions. Yields each episode when it ends or is cut short,
    before its env starts the next one."""
    envs = list(envs)[:max(1, min(len(envs), len(jobs)))]
    pending = iter(jobs)
    running: list[Episode | None] = [None] * len(envs)

    def begin(slot: int) -> None:
        job = next(pending, None)
        if job is None:
            running[slot] = None
            return
        index, seed, options, start = job
        if start is not None:
            obs, info = start
        else:
            if before_reset is not None:
                before_reset(index)
            obs, info = envs[slot].reset(seed=seed, options=options)
        ep = running[slot] = Episode(index=index, obs=obs, info=info, reset_obs=obs, reset_info=info,
                                     transitions=[] if keep else None, seed=None if start is not None else seed)
        if start is None and on_reset is not None:
            on_reset(ep)

    def end(slot: int) -> Episode:
        ep = running[slot]
        if on_end is not None:
            on_end(ep)
        return ep

    if not jobs:
        return
    for slot in range(len(envs)):
        begin(slot)
    while True:
        live = [s for s in range(len(envs)) if running[s] is not None]
        if not live:
            return
        if stop is not None and stop():
            for slot in live:
                yield end(slot)
            return
        if max_steps is not None and any(running[s].steps >= max_steps for s in live):
            for slot in live:
                while running[slot] is not None and running[slot].steps >= max_steps:
                    yield end(slot)
                    begin(slot)
            continue
        actions = decide([running[s].obs for s in live], [running[s].info for s in live])
        for j, slot in enumerate(live):
            ep, action = running[slot], actions[j]
            next_obs, reward, terminated, truncated, info = envs[slot].step(action)
            t = Transition(ep.steps, ep.obs, action, reward, next_obs, bool(terminated), bool(truncated), info)
            if on_step is not None:
                on_step(ep, t)
            if keep:
                ep.transitions.append(t)
            ep.steps += 1
            ep.episode_return += float(reward)
            ep.terminated, ep.truncated, ep.obs, ep.info = t.terminated, t.truncated, next_obs, info
            if ep.done:
                yield end(slot)
                begin(slot)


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
