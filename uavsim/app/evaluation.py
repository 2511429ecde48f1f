"""Evaluate a deterministic policy on the pursuit env: outcome rates, mean steps, path length.

This module knows the UAV env's outcomes (``info["outcome"]``) and the pursuer's pose
(``info["pursuer"] = (x, y, v, theta)``); it also runs on any Gymnasium env, where an episode
without ``info["outcome"]`` counts as "timeout" when truncated and "terminated" otherwise, and
the path length is None. No torch here: the policy is any callable obs -> action.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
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
    """Run ``episodes`` episodes; the first reset is seeded with ``seed``, the rest continue its RNG."""
    if episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {episodes}")
    outcomes: Counter[str] = Counter({o: 0 for o in OUTCOMES})
    steps_total, return_total, path_total, has_path, successes = 0, 0.0, 0.0, True, 0
    iterator = range(episodes)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, unit="ep", dynamic_ncols=True)
    for i in iterator:
        obs, info = env.reset(seed=seed if i == 0 else None)
        last_xy = _xy(info)
        has_path = has_path and last_xy is not None
        terminated = truncated = False
        while not (terminated or truncated):
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            steps_total += 1
            return_total += float(reward)
            xy = _xy(info) if has_path else None
            if xy is None:
                has_path = False
            else:
                path_total += math.hypot(xy[0] - last_xy[0], xy[1] - last_xy[1])
                last_xy = xy
        outcome = info.get("outcome") or ("terminated" if terminated else "timeout")
        outcomes[str(outcome)] += 1
        successes += bool(info.get("is_success", outcome == "captured"))
    n = episodes
    return EvaluationResult(
        episodes=n, seed=seed, success_rate=successes / n, collision_rate=outcomes["collision"] / n,
        out_of_bounds_rate=outcomes["out_of_bounds"] / n, timeout_rate=outcomes["timeout"] / n,
        mean_steps=steps_total / n, mean_return=return_total / n,
        mean_path_length=path_total / n if has_path else None, outcomes=dict(outcomes), meta=dict(meta or {}),
    )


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


def write_json(path: str | os.PathLike, data: dict[str, Any]) -> None:
    """Atomically: a temp file in the same directory, then os.replace."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


SENSOR_FIELDS = ("n_rays", "range", "fov_deg", "detect_walls")
"""Lidar settings an agent's observation depends on (noise is chosen per test, so not listed)."""


def sensor_mismatch(trained_on: Any, tested_on: Any) -> str | None:
    """What differs between the lidar a policy was trained with and the one it is tested with.

    ``trained_on`` is the training scenario as the run recorded it (a bundled name or a path, or
    None for a run that does not say); ``tested_on`` a loaded ``Scenario``. Returns a sentence for
    a warning, or None when they agree or the training scenario cannot be read from here (a path
    recorded relative to another directory): a missing check stays silent rather than failing.
    """
    if trained_on is None:
        return None
    from uavsim.scenario import load_scenario

    try:
        trained = load_scenario(trained_on).lidar
    except (ValueError, OSError):
        return None
    diffs = [f"{f} {getattr(trained, f)!r} -> {getattr(tested_on.lidar, f)!r}"
             for f in SENSOR_FIELDS if getattr(trained, f) != getattr(tested_on.lidar, f)]
    if not diffs:
        return None
    return (f"the test map's lidar differs from the one the agent was trained with ({trained_on}): "
            + ", ".join(diffs) + "; its observations mean something else here")


def warn_sensor_mismatch(trained_on: Any, tested_on: Any) -> None:
    """Print ``sensor_mismatch``'s sentence as a warning on stderr, if there is one."""
    import sys

    problem = sensor_mismatch(trained_on, tested_on)
    if problem:
        print(f"uavsim: warning: {problem}", file=sys.stderr)
