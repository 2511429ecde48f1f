"""Evaluate a deterministic policy on the pursuit env: outcome rates, mean steps, path length.

This module knows the UAV env's outcomes (``info["outcome"]``) and the pursuer's pose
(``info["pursuer"] = (x, y, v, theta)``); it also runs on any Gymnasium env, where an episode
without ``info["outcome"]`` counts as "timeout" when truncated and "terminated" otherwise, and
the path length is None. No torch here: the policy is any callable obs -> action, the episodes
are stepped by ``agents.rollout`` (torch-free).
"""
from __future__ import annotations

import math
from collections import Counter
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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate_policy(policy: Callable[[np.ndarray], np.ndarray], env, episodes: int = 1000, seed: int = 0,
                    progress: bool = False, meta: dict[str, Any] | None = None) -> EvaluationResult:
    """Run ``episodes`` episodes (``agents.rollout.run_episodes``): the first reset is seeded with
    ``seed``, the rest continue its RNG."""
    from agents.rollout import run_episodes

    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    outcomes: Counter[str] = Counter({o: 0 for o in OUTCOMES})
    steps_total, successes = 0, 0
    path = _PathLength()
    runs = run_episodes(env, policy, episodes, seed=seed, on_reset=path.reset, on_step=path.step)
    if progress:
        from tqdm import tqdm

        runs = tqdm(runs, total=episodes, unit="ep", dynamic_ncols=True)
    for ep in runs:
        steps_total += ep.steps
        outcomes[ep.outcome] += 1
        successes += bool(ep.info.get("is_success", ep.outcome == "captured"))
    n = episodes
    path_total, has_path, return_total = path.total, path.known, path.return_total
    return EvaluationResult(
        episodes=n, seed=seed, success_rate=successes / n, collision_rate=outcomes["collision"] / n,
        out_of_bounds_rate=outcomes["out_of_bounds"] / n, timeout_rate=outcomes["timeout"] / n,
        mean_steps=steps_total / n, mean_return=return_total / n,
        mean_path_length=path_total / n if has_path else None, outcomes=dict(outcomes), meta=dict(meta or {}),
    )


class _PathLength:
    """Sums the pursuer's step lengths from ``info["pursuer"]`` (unknown once an info lacks it),
    and the rewards of all episodes in step order (one running sum, as the mean return always was)."""

    def __init__(self) -> None:
        self.total, self.known, self._last, self.return_total = 0.0, True, None, 0.0

    def reset(self, obs, info: dict[str, Any]) -> None:
        self._last = _xy(info)
        self.known = self.known and self._last is not None

    def step(self, t) -> None:
        self.return_total += float(t.reward)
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
