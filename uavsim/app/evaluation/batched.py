"""Batched evaluation: many test episodes at once, one policy call per step for all live episodes.

    from agents import load_policy
    from agents.numpy_policy import NumpyPolicy
    policy = NumpyPolicy.from_policy(load_policy("models/mptd3-simple/actor.pt"))
    make_env = functools.partial(gym.make, "uavsim/Pursuit-v0", scenario="complex")
    result = evaluate_batched(policy, make_env, episodes=1000, seed=0, progress=True)

Seeding: episode i is reset with ``seed + i``, whichever env runs it and whatever ran before it,
so an episode's outcome, steps and return depend only on (policy, env settings, seed + i).
``evaluate_sequential`` is the reference path with the same seeding: one env, one episode after
another, the policy called on one observation at a time. For a policy whose batched rows equal
its single-observation results bit for bit (``agents.numpy_policy.NumpyPolicy`` guarantees it;
torch's batched matmul does not), both give identical episodes (tests/test_batch_eval.py).

How: ``n_envs`` envs each run one episode at a time; every step stacks the observations of the
live episodes, calls the policy once, steps each of those envs; an env whose episode ended
starts the next unstarted episode (its own seed), and idles once none is left, so episodes end
at different steps and the last ones run with a shrinking batch. ``workers`` > 1 splits the
episodes into chunks run in forked worker processes (each with its own ``n_envs`` envs): the
results are the same, the env stepping runs on several cores. Gymnasium's ``SyncVectorEnv``
was the first choice; it does not fit here: it steps every sub-env each step (idle ones too),
builds per-step vectorised info dicts the evaluator does not need, and its autoreset cannot
give the k-th episode of a sub-env the seed of episode i. So each sub-env is reset by hand.

torch-free: the policy is any callable (N, obs_dim) -> (N, act_dim).
"""
from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from uavsim.params import OUTCOMES

BatchPolicy = Callable[[np.ndarray], np.ndarray]
"""(N, obs_dim) float32 observations -> (N, act_dim) actions in env units."""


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


class _Episode:
    """A running episode's accumulators (the same sums, in the same order, as the sequential path)."""

    __slots__ = ("index", "seed", "steps", "ret", "path", "last_xy")

    def __init__(self, index: int, seed: int, info: dict[str, Any]) -> None:
        self.index, self.seed, self.steps, self.ret = index, seed, 0, 0.0
        self.last_xy = _xy(info)
        self.path: float | None = 0.0 if self.last_xy is not None else None

    def step(self, reward: float, info: dict[str, Any]) -> None:
        self.steps += 1
        self.ret += float(reward)
        if self.path is not None:
            xy = _xy(info)
            if xy is None:
                self.path = None
            else:
                self.path += math.hypot(xy[0] - self.last_xy[0], xy[1] - self.last_xy[1])
                self.last_xy = xy

    def finish(self, info: dict[str, Any], terminated: bool) -> EpisodeRecord:
        outcome = str(info.get("outcome") or ("terminated" if terminated else "timeout"))
        success = bool(info.get("is_success", outcome == "captured"))
        return EpisodeRecord(self.index, self.seed, outcome, success, self.steps, self.ret, self.path)


def _xy(info: dict[str, Any]) -> tuple[float, float] | None:
    pursuer = info.get("pursuer")
    if pursuer is None:
        return None
    return float(pursuer[0]), float(pursuer[1])


def _bar(total: int, progress: bool, desc: str | None):
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc=desc, dynamic_ncols=True, disable=not progress)


def _run_chunk(policy: BatchPolicy, envs: list[Any], jobs: Sequence[tuple[int, int]],
               on_done: Callable[[EpisodeRecord], None] | None = None) -> list[EpisodeRecord]:
    """Run the episodes ``jobs`` = [(index, seed), ...] on ``envs`` (reused); records in job order."""
    envs = envs[:max(1, min(len(envs), len(jobs)))]
    pending = iter(jobs)
    running: list[_Episode | None] = [None] * len(envs)
    obs: list[np.ndarray | None] = [None] * len(envs)
    done: list[EpisodeRecord] = []

    def start(slot: int) -> None:
        job = next(pending, None)
        if job is None:
            running[slot] = obs[slot] = None
            return
        index, seed = job
        o, info = envs[slot].reset(seed=seed)
        running[slot], obs[slot] = _Episode(index, seed, info), o

    for slot in range(len(envs)):
        start(slot)
    live = [s for s in range(len(envs)) if running[s] is not None]
    while live:
        actions = np.asarray(policy(np.stack([obs[s] for s in live])))
        ended = False
        for j, slot in enumerate(live):
            o, reward, terminated, truncated, info = envs[slot].step(actions[j])
            ep = running[slot]
            ep.step(reward, info)
            obs[slot] = o
            if terminated or truncated:
                record = ep.finish(info, terminated)
                done.append(record)
                if on_done is not None:
                    on_done(record)
                start(slot)
                ended = True
        if ended:
            live = [s for s in range(len(envs)) if running[s] is not None]
    order = {index: k for k, (index, _) in enumerate(jobs)}
    return sorted(done, key=lambda r: order[r.index])


_WORKER: dict[str, Any] = {}
"""A worker process's policy, env factory and envs, built once and reused by every chunk it runs
(building an env loads and checks its scenario: about 25 ms for complex)."""


def _init_worker(policy: BatchPolicy, make_env: Callable[[], Any], n_envs: int) -> None:
    _WORKER.update(policy=policy, make_env=make_env, n_envs=n_envs, envs=[])


def _worker(jobs: Sequence[tuple[int, int]]) -> list[EpisodeRecord]:
    envs = _WORKER["envs"]
    while len(envs) < min(_WORKER["n_envs"], len(jobs)):
        envs.append(_WORKER["make_env"]())
    return _run_chunk(_WORKER["policy"], envs, jobs)


def run_episodes(policy: BatchPolicy, make_env: Callable[[], Any], seeds: Iterable[int], *, n_envs: int = 32,
                 workers: int = 1, progress: bool = False, desc: str | None = None) -> list[EpisodeRecord]:
    """One episode per seed (episode i reset with ``seeds[i]``), ``n_envs`` at a time per process.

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
    jobs = list(enumerate(seeds))
    workers = (os.cpu_count() or 1) if workers == 0 else workers
    if not getattr(policy, "fork_safe", True):  # a torch policy (an SB3 model): this process only
        workers = 1
    workers = max(1, min(workers, math.ceil(len(jobs) / n_envs)))
    bar = _bar(len(jobs), progress, desc)
    try:
        if workers == 1:
            envs = [make_env() for _ in range(min(n_envs, len(jobs)))]
            try:
                return _run_chunk(policy, envs, jobs, on_done=lambda _r: bar.update(1))
            finally:
                for env in envs:
                    env.close()
        import multiprocessing

        # chunks of up to 4 * n_envs episodes, several per worker, so that the bar moves and the
        # cores stay busy; each worker builds its envs once
        size = max(1, min(n_envs * 4, math.ceil(len(jobs) / (workers * 4))))
        chunks = [jobs[i:i + size] for i in range(0, len(jobs), size)]
        records: list[EpisodeRecord] = []
        context = multiprocessing.get_context("fork")
        with context.Pool(workers, initializer=_init_worker, initargs=(policy, make_env, n_envs)) as pool:
            for part in pool.imap(_worker, chunks):
                records.extend(part)
                bar.update(len(part))
        return records
    finally:
        bar.close()


def summarize(records: Sequence[EpisodeRecord], seed: int, meta: dict[str, Any] | None = None):
    """The ``EvaluationResult`` of finished episodes (sums taken in episode order)."""
    from uavsim.app.evaluation.results import OUTCOME_LETTERS, EvaluationResult, tracking_rate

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
                     meta: dict[str, Any] | None = None):
    """Evaluate ``episodes`` episodes (episode i reset with ``seed + i``) -> ``EvaluationResult``."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    records = run_episodes(policy, make_env, range(seed, seed + episodes), n_envs=n_envs, workers=workers,
                           progress=progress, desc="evaluate")
    return summarize(records, seed, meta)


def run_sequential(policy: BatchPolicy, env: Any, seeds: Iterable[int]) -> list[EpisodeRecord]:
    """The reference path: one env, one episode after another, ``policy`` on (1, obs_dim) at a time."""
    records = []
    for index, s in enumerate(seeds):
        obs, info = env.reset(seed=int(s))
        ep = _Episode(index, int(s), info)
        terminated = truncated = False
        while not (terminated or truncated):
            action = np.asarray(policy(np.asarray(obs)[None]))[0]
            obs, reward, terminated, truncated, info = env.step(action)
            ep.step(reward, info)
        records.append(ep.finish(info, terminated))
    return records


def evaluate_sequential(policy: BatchPolicy, env: Any, episodes: int = 1000, seed: int = 0,
                        meta: dict[str, Any] | None = None):
    """``evaluate_batched``'s result computed one episode and one observation at a time."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    return summarize(run_sequential(policy, env, range(seed, seed + episodes)), seed, meta)
