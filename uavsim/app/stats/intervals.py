"""The statistics of ``uavsim.app.stats.report`` (rliable, imported inside the functions): interval estimates,
probability of improvement, learning curves."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.metrics import trailing_mean
from uavsim.app.stats.runs import DEFAULT_REPS, CONFIDENCE, LAST_EPISODES, RunScores


# --------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class Estimate:
    point: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.point:.3f} [{self.low:.3f}, {self.high:.3f}]"

    def to_dict(self) -> dict[str, float]:
        return {"point": self.point, "low": self.low, "high": self.high}


def _rng(seed: int) -> np.random.RandomState:
    return np.random.RandomState(seed)


def _bootstrap(rly, *args, seed: int, **kwargs):
    """rliable's interval estimates, reproducible for ``seed``.

    rliable 1.2's stratified resampling draws from numpy's global generator whatever
    ``random_state`` says, so that is seeded here (and restored after); ``random_state`` is still
    passed for the resamplers that do use it, and arch's FutureWarning about it is silenced.
    """
    import warnings

    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=FutureWarning, module="arch")
            return rly.get_interval_estimates(*args, random_state=_rng(seed), **kwargs)
    finally:
        np.random.set_state(saved)


def interval_estimates(scores: dict[str, np.ndarray], reps: int = DEFAULT_REPS,
                       seed: int = 0) -> dict[str, dict[str, Estimate]]:
    """Per arm: {"iqm": Estimate, "mean": Estimate}, 95 % stratified-bootstrap intervals.

    ``scores``: arm -> (runs, tasks) matrix (rliable's layout).
    """
    from rliable import library as rly, metrics

    def aggregate(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    point, interval = _bootstrap(rly, dict(scores), aggregate, reps=reps,
                                                 confidence_interval_size=CONFIDENCE, seed=seed)
    return {arm: {name: Estimate(float(point[arm][i]), float(interval[arm][0][i]), float(interval[arm][1][i]))
                  for i, name in enumerate(("iqm", "mean"))} for arm in scores}


def probability_of_improvement(scores: dict[str, np.ndarray], reps: int = DEFAULT_REPS,
                               seed: int = 0) -> dict[tuple[str, str], Estimate]:
    """P(X > Y) for every ordered pair of arms (X, Y), with its 95 % bootstrap interval.

    Bootstrapped once per unordered pair: the Mann-Whitney statistic counts ties half, so
    P(Y > X) = 1 - P(X > Y) on every resample, and Y over X's interval is X's mirrored."""
    from rliable import library as rly, metrics

    arms = list(scores)
    pairs = [(x, y) for i, x in enumerate(arms) for y in arms[:i]]
    if not pairs:
        return {}
    keyed = {f"{i}": (scores[x], scores[y]) for i, (x, y) in enumerate(pairs)}
    point, interval = _bootstrap(rly, keyed, metrics.probability_of_improvement, reps=reps,
                                 confidence_interval_size=CONFIDENCE, seed=seed)
    out: dict[tuple[str, str], Estimate] = {}
    for k, (x, y) in zip(keyed, pairs):
        e = Estimate(float(np.squeeze(point[k])), float(np.squeeze(interval[k][0])), float(np.squeeze(interval[k][1])))
        out[(x, y)] = e
        out[(y, x)] = Estimate(1.0 - e.point, 1.0 - e.high, 1.0 - e.low)
    return {pair: out[pair] for pair in ((x, y) for x in arms for y in arms if x != y)}


@dataclass(frozen=True)
class Curve:
    """An arm's learning curve: IQM over runs of the trailing success rate, with a 95 % band."""

    episodes: np.ndarray
    iqm: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: int


def trailing_success(success: np.ndarray, window: int) -> np.ndarray:
    """Success rate over the last ``window`` episodes (fewer at the start), per episode."""
    return trailing_mean(success, window)


def learning_curves(arms: dict[str, list[RunScores]], window: int = LAST_EPISODES, points: int = 40,
                    reps: int = DEFAULT_REPS, seed: int = 0) -> dict[str, Curve]:
    """Per arm, at ``points`` episodes up to the shortest run's length (unfinished runs cut the curve)."""
    import scipy.stats
    from rliable import library as rly

    if window < 1 or points < 1:
        raise ValueError(f"window and points must be >= 1, got {window}, {points}")
    curves: dict[str, Curve] = {}
    for arm, runs in arms.items():
        length = min(r.success.size for r in runs)
        if length == 0:
            continue
        at = np.unique(np.linspace(min(window, length), length, num=min(points, length)).round().astype(int))
        frames = np.stack([trailing_success(r.success[:length], window)[at - 1] for r in runs])[:, None, :]

        def iqm_per_frame(x: np.ndarray) -> np.ndarray:  # = metrics.aggregate_iqm(x[..., j]) for each j, at once
            return scipy.stats.trim_mean(x.reshape(-1, x.shape[-1]), proportiontocut=0.25, axis=0)

        point, interval = _bootstrap(rly, {arm: frames}, iqm_per_frame, reps=reps,
                                                     confidence_interval_size=CONFIDENCE, seed=seed)
        curves[arm] = Curve(episodes=at, iqm=np.asarray(point[arm]), low=np.asarray(interval[arm][0]),
                            high=np.asarray(interval[arm][1]), runs=len(runs))
    return curves
