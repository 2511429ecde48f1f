"""The figures of ``uavsim.app.stats.report`` (matplotlib, imported inside the functions)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from agents.fileio import atomic_save_figure
from uavsim.app.stats.runs import DEFAULT_REPS, LAST_EPISODES, TRACKING_PREFIX, find_run_dirs, group_arms
from uavsim.app.stats.intervals import Estimate, Curve, learning_curves


# --------------------------------------------------------------------------- pictures
def plot_learning_curves(curves: dict[str, Curve] | Iterable[str | os.PathLike], out: str | os.PathLike, *,
                         window: int = LAST_EPISODES, reps: int = DEFAULT_REPS) -> Path:
    """Training success against episode, one line (IQM over seeds) and 95 % band per arm.

    ``curves``: from ``learning_curves``, or run folders / sweep folders (grouped into arms here).
    """
    if not isinstance(curves, dict):
        curves = learning_curves(group_arms(find_run_dirs(curves)), window=window, reps=reps)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.8), dpi=110, layout="constrained")
    ax = fig.subplots()
    for k, (arm, c) in enumerate(curves.items()):
        colour = f"C{k % 10}"
        ax.fill_between(c.episodes, 100 * c.low, 100 * c.high, color=colour, alpha=0.2, lw=0)
        ax.plot(c.episodes, 100 * c.iqm, color=colour, lw=2, label=f"{arm} (n={c.runs})",
                marker="o" if len(c.episodes) <= 20 else None, ms=3)
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"training success, last {window} episodes (%)")
    ax.set_ylim(-2, 102)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=9, framealpha=0.9)
    ax.set_title("Learning curves: IQM over seeds, 95 % stratified-bootstrap band", fontsize=11)
    return atomic_save_figure(fig, out)


def plot_intervals(stats: dict[str, dict[str, dict[str, Estimate]]], out: str | os.PathLike) -> Path:
    """IQM and mean with 95 % intervals, one row per arm, one pair of panels per task."""
    from matplotlib.figure import Figure

    tasks = list(stats)
    arms = list(dict.fromkeys(a for t in tasks for a in stats[t]))
    fig = Figure(figsize=(4.2 * 2, 0.9 + 0.45 * len(arms) * len(tasks) + 0.6 * len(tasks)), dpi=110,
                 layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(tasks), 2, squeeze=False))
    for row, task in enumerate(tasks):
        for col, name in enumerate(("iqm", "mean")):
            ax = axes[row, col]
            for i, arm in enumerate(arms):
                e = stats[task].get(arm, {}).get(name)
                if e is None:
                    continue
                colour = f"C{i % 10}"
                ax.barh(i, 100 * (e.high - e.low), left=100 * e.low, height=0.6, color=colour, alpha=0.6)
                ax.plot([100 * e.point], [i], marker="D", color="k", ms=5)  # visible when the interval has no width
            ax.set_yticks(range(len(arms)), arms if col == 0 else [""] * len(arms))
            ax.invert_yaxis()
            rate = "tracking rate" if task.startswith(TRACKING_PREFIX) else "success (capture) rate"
            ax.set_xlabel(f"{'IQM' if name == 'iqm' else 'mean'} {rate} (%)")
            ax.set_title(task, fontsize=10)
            ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle("Rates per arm: point estimate (black) and 95 % stratified-bootstrap interval", fontsize=11)
    return atomic_save_figure(fig, out)


def plot_improvement(poi: dict[str, dict[tuple[str, str], Estimate]], out: str | os.PathLike) -> Path:
    """P(X > Y) with 95 % intervals, each later arm X against each earlier Y, one panel per task."""
    from matplotlib.figure import Figure

    tasks = list(poi)
    arms = list(dict.fromkeys(a for t in tasks for pair in poi[t] for a in pair))
    pairs = [(x, y) for i, x in enumerate(arms) for y in arms[:i]]  # later arms against earlier (baselines first)
    fig = Figure(figsize=(7, 0.9 + 0.4 * max(1, len(pairs)) * len(tasks) + 0.6 * len(tasks)), dpi=110,
                 layout="constrained")
    axes = fig.subplots(len(tasks), 1, squeeze=False)[:, 0]
    for ax, task in zip(axes, tasks):
        for i, pair in enumerate(pairs):
            e = poi[task].get(pair)
            if e is None:
                continue
            ax.barh(i, e.high - e.low, left=e.low, height=0.6, color="C0", alpha=0.5)
            ax.plot([e.point], [i], marker="D", color="k", ms=5)
        ax.axvline(0.5, color="0.4", ls="--", lw=1)
        ax.set_xlim(-0.03, 1.03)
        ax.set_yticks(range(len(pairs)), [f"P({x} > {y})" for x, y in pairs])
        ax.invert_yaxis()
        ax.set_title(task, fontsize=10)
        ax.grid(True, axis="x", alpha=0.3)
    axes[-1].set_xlabel("probability of improvement: point (black), 95 % interval (bar)")
    return atomic_save_figure(fig, out)
