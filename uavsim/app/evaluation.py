"""Evaluate a deterministic policy on the pursuit env: outcome rates, mean steps, path length.

This module knows the UAV env's outcomes (``info["outcome"]``) and the pursuer's pose
(``info["pursuer"] = (x, y, v, theta)``); it also runs on any Gymnasium env, where an episode
without ``info["outcome"]`` counts as "timeout" when truncated and "terminated" otherwise, and
the path length is None. No torch here: the policy is any callable obs -> action.
``uavsim evaluate`` runs ``uavsim.app.batch_eval`` (many episodes at once); ``evaluate_policy``
is its sequential reference, with the same protocol (``SEEDING``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from uavsim.params import OUTCOMES


@dataclass
class EvaluationResult:
    episodes: int
    seed: int
    success_rate: float
    """captured (info["is_success"]) / episodes."""
    collision_rate: float
    out_of_bounds_rate: float
    timeout_rate: float
    mean_steps: float
    mean_return: float
    mean_path_length: float | None
    """Mean over episodes of the summed pursuer step lengths |p_t - p_(t-1)|; None without info["pursuer"]."""
    outcomes: dict[str, int] = field(default_factory=dict)
    """Episodes per outcome (UAV outcomes always listed, others as they occur)."""
    meta: dict[str, Any] = field(default_factory=dict)
    """What was evaluated (checkpoint, scenario, noise, env id)."""
    per_episode: dict[str, Any] | None = None
    """Each episode in episode order: ``{"outcomes": "ccxt...", "steps": [int, ...]}``, one letter
    per episode (``OUTCOME_LETTERS``), so that a re-run can say which episodes differ."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


OUTCOME_LETTERS = {"captured": "c", "collision": "x", "out_of_bounds": "o", "timeout": "t", "terminated": "e"}
"""The letter of each outcome in ``per_episode["outcomes"]`` ("terminated": a non-UAV env's
episode that ended before its time limit); any other outcome is written "?"."""
LETTER_OUTCOMES = {letter: outcome for outcome, letter in OUTCOME_LETTERS.items()}


SEEDING = "per-episode seed+i"
"""The evaluation protocol, recorded in every result: episode i is reset with ``seed + i``, so an
episode's outcome depends only on (policy, env settings, seed + i), whichever path ran it."""


def evaluate_policy(policy: Callable[[np.ndarray], np.ndarray], env, episodes: int = 1000, seed: int = 0,
                    progress: bool = False, meta: dict[str, Any] | None = None) -> EvaluationResult:
    """The sequential reference path: one episode after another on ``env``, stepped by
    ``agents.rollout``, episode i reset with ``seed + i`` (``SEEDING``). It gives the numbers of
    ``uavsim.app.batch_eval.evaluate_batched`` for a policy whose batched rows equal its single
    calls (``agents.numpy_policy.NumpyPolicy``)."""
    from agents.rollout import run_episode
    from uavsim.app.batch_eval import EpisodeRecord, summarize

    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    indices = range(episodes)
    if progress:
        from tqdm import tqdm

        indices = tqdm(indices, unit="ep", dynamic_ncols=True)
    records = []
    for i in indices:
        path = _PathLength()
        ep = run_episode(env, policy, seed=seed + i, index=i, on_reset=path.reset, on_step=path.step)
        success = bool(ep.info.get("is_success", ep.outcome == "captured"))
        records.append(EpisodeRecord(i, seed + i, ep.outcome, success, ep.steps, ep.episode_return,
                                     path.total if path.known else None))
    return summarize(records, seed, {"seeding": SEEDING, **(meta or {})})


def numpy_actor(policy):
    """``agents.load_policy``'s policy as ``agents.numpy_policy.NumpyPolicy``, whose batched rows
    equal its single calls, so the batched and the sequential path (and the diagnosis) fly the
    same episodes; a policy it cannot convert is returned as it is."""
    from agents.numpy_policy import NumpyPolicy

    try:
        return NumpyPolicy.from_policy(policy)
    except (AttributeError, TypeError, ValueError):
        return policy


class _PathLength:
    """Sums one episode's pursuer step lengths from ``info["pursuer"]`` (None once an info lacks it)."""

    def __init__(self) -> None:
        self.total, self.known, self._last = 0.0, True, None

    def reset(self, obs, info: dict[str, Any]) -> None:
        self._last = _xy(info)
        self.known = self._last is not None

    def step(self, t) -> None:
        xy = _xy(t.info) if self.known else None
        if xy is None:
            self.known = False
            return
        self.total += math.hypot(xy[0] - self._last[0], xy[1] - self._last[1])
        self._last = xy


def _xy(info: dict[str, Any]) -> tuple[float, float] | None:
    pursuer = info.get("pursuer")
    if pursuer is None:
        return None
    return float(pursuer[0]), float(pursuer[1])


def format_table(result: EvaluationResult) -> str:
    rows = [("episodes", f"{result.episodes}"), ("success rate", f"{result.success_rate:.2%}"),
            ("collision rate", f"{result.collision_rate:.2%}"), ("out-of-bounds rate", f"{result.out_of_bounds_rate:.2%}"),
            ("timeout rate", f"{result.timeout_rate:.2%}"), ("mean steps", f"{result.mean_steps:.1f}"),
            ("mean path length", "n/a" if result.mean_path_length is None else f"{result.mean_path_length:.1f}"),
            ("mean return", f"{result.mean_return:.2f}")]
    for outcome, count in result.outcomes.items():
        if outcome not in OUTCOMES:
            rows.append((f"outcome {outcome}", str(count)))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def write_json(path, data: dict[str, Any]) -> None:
    """Deprecated alias of ``agents.fileio.atomic_write_json`` (the one atomic writer)."""
    from agents.fileio import atomic_write_json

    atomic_write_json(path, data)
