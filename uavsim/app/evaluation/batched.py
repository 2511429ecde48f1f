"""Batched evaluation: many test episodes at once, one policy call per step for all live episodes.

    from agents import load_policy
    from agents.numpy_policy import NumpyPolicy
    policy = NumpyPolicy.from_policy(load_policy("models/mptd3-simple/actor.pt"))
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="complex")
    result = evaluate_batched(policy, make_env, episodes=1000, seed=0, progress=True)

Seeding: episode i is reset with ``seed + i``, whichever env runs it and whatever ran before it,
so an episode's outcome, steps and return depend only on (policy, env settings, seed + i).
The episodes are stepped by ``agents.rollout.run_batched``; this module adds what the UAV env
tells (the outcome, the pursuer's path length) and turns them into an ``EvaluationResult``.
``evaluate_sequential`` is the same path with one env: the reference, one episode after another,
the policy called on one observation at a time. For a policy whose batched rows equal its
single-observation results bit for bit (``agents.numpy_policy.NumpyPolicy`` guarantees it;
torch's batched matmul does not), both give identical episodes (tests/test_batch_eval.py).

``n_envs`` envs each run one episode at a time; an env whose episode ended starts the next
unstarted episode (its own seed), and idles once none is left, so episodes end at different
steps and the last ones run with a shrinking batch. ``workers`` > 1 splits the episodes into
chunks run in forked worker processes (each with its own ``n_envs`` envs): the results are the
same, the env stepping runs on several cores. Gymnasium's ``SyncVectorEnv`` does not fit: it
steps every sub-env each step (idle ones too), builds per-step vectorised info dicts the
evaluator does not need, and its autoreset cannot give the k-th episode of a sub-env the seed of
episode i.

torch-free: the policy is any callable (N, obs_dim) -> (N, act_dim).
"""
from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Sequence

from agents.rollout import BatchPolicy, Episode, Transition, run_batched
from uavsim.app.evaluation.results import OUTCOME_LETTERS, EvaluationResult, tracking_rate
from uavsim.params import OUTCOMES

@dataclass(frozen=True)
class EpisodeRecord:
    """One finished test episode."""

    index: int
    """Its position in the evaluation (0-based)."""
    seed: int
    """The seed its env was reset with."""
    outcome: str
    """info["outcome"] at the end; "terminated"/"timeout" for an env without outcomes."""
    success: bool
    steps: int
    ret: float
    """Undiscounted return (sum of rewards in step order, float64)."""
    path_length: float | None
    """Summed pursuer step lengths; None where info has no "pursuer"."""


def pursuer_xy(info: dict[str, Any]) -> tuple[float, float] | None:
    """The pursuer's position from ``info["pursuer"] = (x, y, v, theta)``; None where info has none."""
    pursuer = info.get("pursuer")
    if pursuer is None:
        return None
    return float(pursuer[0]), float(pursuer[1])


class _PathLengths:
    """Runner hooks summing each episode's pursuer step lengths |p_t - p_(t-1)| in step order
    (None once an info lacks ``info["pursuer"]``)."""

    def __init__(self) -> None:
        self.total: dict[int, float | None] = {}
        self._last: dict[int, tuple[float, float] | None] = {}

    def on_reset(self, ep: Episode) -> None:
        xy = self._last[ep.index] = pursuer_xy(ep.reset_info)
        self.total[ep.index] = 0.0 if xy is not None else None

    def on_step(self, ep: Episode, t: Transition) -> None:
        if self.total[ep.index] is None:
            return
        xy, last = pursuer_xy(t.info), self._last[ep.index]
        if xy is None:
            self.total[ep.index] = None
        else:
            self.total[ep.index] += math.hypot(xy[0] - last[0], xy[1] - last[1])
            self._last[ep.index] = xy


def record_of(ep: Episode, path_length: float | None) -> EpisodeRecord:
    """A finished ``agents.rollout.Episode`` as the evaluation records it."""
    outcome = ep.outcome
    success = bool(ep.info.get("is_success", outcome == "captured"))
    return EpisodeRecord(ep.index, ep.seed, outcome, success, ep.steps, ep.episode_return, path_length)


def episode_records(policy: BatchPolicy, envs: Sequence[Any], seeds: Iterable[int], *, with_info: bool = False,
                    on_reset: Callable[[Episode], None] | None = None,
                    on_done: Callable[[EpisodeRecord], None] | None = None) -> list[EpisodeRecord]:
    """The episodes of ``seeds`` on ``envs`` (reused), stepped by ``agents.rollout.run_batched``
    (episode i reset with ``seeds[i]``, one policy call per step for all live episodes), as
    records in seed order. One env: the sequential reference, the same records. ``on_reset``
    runs after each reset (the planner reads the new map there), ``on_done`` per record."""
    paths = _PathLengths()

    def reset(ep: Episode) -> None:
        if on_reset is not None:
            on_reset(ep)
        paths.on_reset(ep)

    def end(ep: Episode) -> None:
        if on_done is not None:
            on_done(record_of(ep, paths.total[ep.index]))

    eps = run_batched(envs, policy, seeds, with_info=with_info, on_reset=reset, on_step=paths.on_step, on_end=end)
    return [record_of(ep, paths.total[ep.index]) for ep in eps]


def _bar(total: int, progress: bool, desc: str | None):
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc=desc, dynamic_ncols=True, disable=not progress)


_WORKER: dict[str, Any] = {}
"""A worker process's policy, env factory and envs, built once and reused by every chunk it runs
(building an env loads and checks its scenario: about 25 ms for complex)."""


def _init_worker(policy: BatchPolicy, make_env: Callable[[], Any], n_envs: int) -> None:
    _WORKER.update(policy=policy, make_env=make_env, n_envs=n_envs, envs=[])


def _worker(chunk: tuple[int, Sequence[int]]) -> list[EpisodeRecord]:
    """The records of one chunk (its first episode's index, its seeds), indexed in the whole evaluation."""
    first, seeds = chunk
    envs = _WORKER["envs"]
    while len(envs) < min(_WORKER["n_envs"], len(seeds)):
        envs.append(_WORKER["make_env"]())
    return [replace(r, index=first + r.index) for r in episode_records(_WORKER["policy"], envs, seeds)]


def evaluate_seeds(policy: BatchPolicy, make_env: Callable[[], Any], seeds: Iterable[int], *, n_envs: int = 32,
                   workers: int = 1, progress: bool = False, desc: str | None = None) -> list[EpisodeRecord]:
    """``episode_records`` of one episode per seed (episode i reset with ``seeds[i]``) on envs
    of ``make_env``, ``n_envs`` at a time per process.

    ``policy``: batch callable (N, obs_dim) -> (N, act_dim); ``make_env``: zero-argument env
    factory (picklable when ``workers`` > 1, e.g. ``functools.partial(gym.make, ...)``).
    ``workers``: processes (forked; 1 = this process, 0 = one per CPU). With workers, pass a
    numpy policy (``NumpyPolicy``): a torch forward inside a forked child can hang on the
    parent's OpenMP state. Records come back in seed order.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        return []
    if n_envs < 1:
        raise ValueError(f"n_envs: must be >= 1, got {n_envs}")
    workers = (os.cpu_count() or 1) if workers == 0 else workers
    if not getattr(policy, "fork_safe", True):  # a torch policy (an SB3 model): this process only
        workers = 1
    workers = max(1, min(workers, math.ceil(len(seeds) / n_envs)))
    bar = _bar(len(seeds), progress, desc)
    try:
        if workers == 1:
            envs = [make_env() for _ in range(min(n_envs, len(seeds)))]
            try:
                return episode_records(policy, envs, seeds, on_done=lambda _r: bar.update(1))
            finally:
                for env in envs:
                    env.close()
        import multiprocessing

        # chunks of up to 4 * n_envs episodes, several per worker, so that the bar moves and the
        # cores stay busy; each worker builds its envs once
        size = max(1, min(n_envs * 4, math.ceil(len(seeds) / (workers * 4))))
        chunks = [(i, seeds[i:i + size]) for i in range(0, len(seeds), size)]
        records: list[EpisodeRecord] = []
        context = multiprocessing.get_context("fork")
        with context.Pool(workers, initializer=_init_worker, initargs=(policy, make_env, n_envs)) as pool:
            for part in pool.imap(_worker, chunks):
                records.extend(part)
                bar.update(len(part))
        return records
    finally:
        bar.close()


def summarize(records: Sequence[EpisodeRecord], seed: int, meta: dict[str, Any] | None = None) -> EvaluationResult:
    """The ``EvaluationResult`` of finished episodes (sums taken in episode order)."""
    n = len(records)
    if n < 1:
        raise ValueError("no episodes to summarize")
    outcomes: Counter[str] = Counter({o: 0 for o in OUTCOMES})
    for r in records:
        outcomes[r.outcome] += 1
    has_path = all(r.path_length is not None for r in records)
    captured = sum(r.success for r in records) / n
    return EvaluationResult(
        episodes=n, seed=seed, success_rate=captured, capture_rate=captured,
        tracking_rate=tracking_rate(outcomes, n),
        collision_rate=outcomes["collision"] / n, out_of_bounds_rate=outcomes["out_of_bounds"] / n,
        timeout_rate=outcomes["timeout"] / n, mean_steps=sum(r.steps for r in records) / n,
        mean_return=math.fsum(r.ret for r in records) / n,
        mean_path_length=math.fsum(r.path_length for r in records) / n if has_path else None,
        outcomes=dict(outcomes), meta=dict(meta or {}),
        per_episode={"outcomes": "".join(OUTCOME_LETTERS.get(r.outcome, "?") for r in records),
                     "steps": [int(r.steps) for r in records]},
    )


def evaluate_batched(policy: BatchPolicy, make_env: Callable[[], Any], episodes: int = 1000, seed: int = 0, *,
                     n_envs: int = 32, workers: int = 1, progress: bool = False,
                     meta: dict[str, Any] | None = None) -> EvaluationResult:
    """Evaluate ``episodes`` episodes (episode i reset with ``seed + i``) -> ``EvaluationResult``."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    records = evaluate_seeds(policy, make_env, range(seed, seed + episodes), n_envs=n_envs, workers=workers,
                             progress=progress, desc="evaluate")
    return summarize(records, seed, meta)


def evaluate_sequential(policy: BatchPolicy, env: Any, episodes: int = 1000, seed: int = 0, *,
                        progress: bool = False, meta: dict[str, Any] | None = None) -> EvaluationResult:
    """The reference path: ``evaluate_batched`` with one env (``env``), the episodes one after
    another, the policy called on one observation at a time (a (1, obs_dim) batch)."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    with _bar(episodes, progress, "evaluate") as bar:
        records = episode_records(policy, [env], range(seed, seed + episodes), on_done=lambda _r: bar.update(1))
    return summarize(records, seed, meta)
