"""Results across seeds, with the statistics of rliable (Agarwal et al. 2021).

Input: training run folders (``metrics.csv``, ``config.json``, and the ``eval-*.json`` files of
``uavsim evaluate``), grouped into *arms*: runs whose config is the same but for the seed. For
every arm and task it gives

- the interquartile mean (IQM, the 25 % trimmed mean over runs) and the mean of each rate,
  each with a stratified-bootstrap 95 % confidence interval;
- the probability of improvement P(X > Y) of every arm over every other (the Mann-Whitney
  statistic, with its bootstrap interval);
- learning curves: the IQM over runs of the trailing training success rate, with a 95 % band.

A *task* is one kind of score per run: ``test:MAP[-noise]-sSEED`` for each result file of
``uavsim evaluate`` beside the run's checkpoint or given separately (its capture rate, e.g.
``test:simple-s12345``), ``tracking:MAP[-noise]-sSEED`` (the same file's tracking rate, 1 -
collision - out of bounds, computed from its outcome counts so that older files have it too)
and ``train:last100`` (the training success over the run's last 100 episodes). With 3 runs an IQM trims nothing (it is the
mean) and the intervals are wide: that is the honest answer for 3 seeds.

rliable (the ``sweep`` extra) and matplotlib are imported inside the functions only.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

from agents.fileio import atomic_write_json, atomic_write_text

from uavsim.app.stats.runs import (
    DEFAULT_REPS,
    CONFIDENCE,
    TRAIN_TASK,
    TEST_PREFIX,
    TRACKING_PREFIX,
    LAST_EPISODES,
    find_run_dirs,
    find_eval_files,
    group_arms,
    tasks_of,
    score_matrices,
)
from uavsim.app.stats.intervals import (
    interval_estimates,
    probability_of_improvement,
    learning_curves,
)
from uavsim.app.plots.study import (
    plot_learning_curves,
    plot_intervals,
    plot_improvement,
)


# --------------------------------------------------------------------------- the report
def aggregate(paths: Iterable[str | os.PathLike], *, reps: int = DEFAULT_REPS, seed: int = 0,
              tasks: Iterable[str] | None = None) -> dict[str, Any]:
    """Everything the report shows, as plain data (what ``stats.json`` holds)."""
    if reps < 1:
        raise ValueError(f"--reps: must be >= 1, got {reps}")
    paths = list(paths)
    arms = group_arms(find_run_dirs(paths), find_eval_files(paths))
    chosen = list(tasks) if tasks else tasks_of(arms)
    stats, poi, counts = {}, {}, {}
    for task in chosen:
        scores = score_matrices(arms, task)
        if not scores:
            continue
        stats[task] = interval_estimates(scores, reps=reps, seed=seed)
        poi[task] = probability_of_improvement(scores, reps=reps, seed=seed)
        counts[task] = {arm: int(m.shape[0]) for arm, m in scores.items()}
    return {"arms": arms, "stats": stats, "poi": poi, "counts": counts, "reps": reps, "seed": seed}


def write_report(paths: Iterable[str | os.PathLike], out_dir: str | os.PathLike, *, reps: int = DEFAULT_REPS,
                 seed: int = 0, window: int = LAST_EPISODES, tasks: Iterable[str] | None = None) -> Path:
    """``report.md``, ``stats.json``, ``intervals.png``, ``improvement.png``, ``curves.png`` in ``out_dir``."""
    paths = list(paths)
    result = aggregate(paths, reps=reps, seed=seed, tasks=tasks)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arms = result["arms"]
    curves = learning_curves(arms, window=window, reps=reps, seed=seed)
    figures = []
    if result["stats"]:
        figures.append(plot_intervals(result["stats"], out / "intervals.png"))
        if any(result["poi"].values()):
            figures.append(plot_improvement(result["poi"], out / "improvement.png"))
    if curves:
        figures.append(plot_learning_curves(curves, out / "curves.png", window=window))

    data = {
        "reps": reps, "seed": seed, "confidence": CONFIDENCE, "window": window,
        "arms": {arm: [{"path": str(r.path), "seed": r.seed, "episodes": int(r.success.size), "tests": r.tests}
                       for r in runs] for arm, runs in arms.items()},
        "tasks": {task: {arm: {"runs": result["counts"][task][arm], **{k: e.to_dict() for k, e in est.items()}}
                         for arm, est in per_arm.items()} for task, per_arm in result["stats"].items()},
        "probability_of_improvement": {task: [{"x": x, "y": y, **e.to_dict()} for (x, y), e in pairs.items()]
                                       for task, pairs in result["poi"].items()},
    }
    atomic_write_json(out / "stats.json", data)
    atomic_write_text(out / "report.md", format_report(result, figures, paths))
    return out


def format_report(result: dict[str, Any], figures: list[Path], paths: list) -> str:
    reps = result["reps"]
    lines = ["# Results across seeds", "",
             f"Runs from {', '.join(str(p) for p in paths)}, grouped into arms by their config (all but the seed). "
             f"Rates in %; [low, high] is the 95 % stratified-bootstrap interval ({reps} replications, "
             "rliable). IQM: interquartile mean over runs (with 3 runs it equals the mean). "
             f"`{TRAIN_TASK}`: training success over each run's last {LAST_EPISODES} episodes; "
             f"`{TEST_PREFIX}*`: the capture rate of the eval files of `uavsim evaluate` (deterministic policy: "
             f"episodes that end captured); `{TRACKING_PREFIX}*`: their tracking rate (1 - collision - out of "
             "bounds: episodes that end without a failure, a timeout included).", ""]
    lines += ["## Arms", "", "| arm | runs (seed: episodes) |", "|---|---|"]
    for arm, runs in result["arms"].items():
        lines.append(f"| {arm} | " + ", ".join(f"{r.seed}: {r.success.size}" for r in runs) + " |")
    for task, per_arm in result["stats"].items():
        lines += ["", f"## {task}", "", "| arm | runs | IQM | 95 % CI | mean | 95 % CI |", "|---|---|---|---|---|---|"]
        for arm, est in per_arm.items():
            i, m = est["iqm"], est["mean"]
            lines.append(f"| {arm} | {result['counts'][task][arm]} | {100 * i.point:.1f} | "
                         f"[{100 * i.low:.1f}, {100 * i.high:.1f}] | {100 * m.point:.1f} | "
                         f"[{100 * m.low:.1f}, {100 * m.high:.1f}] |")
        arms = list(per_arm)
        pairs = {(x, y): e for (x, y), e in (result["poi"].get(task) or {}).items() if arms.index(x) > arms.index(y)}
        if pairs:
            lines += ["", "| probability of improvement | P | 95 % CI |", "|---|---|---|"]
            for (x, y), e in pairs.items():
                lines.append(f"| P({x} > {y}) | {e.point:.2f} | [{e.low:.2f}, {e.high:.2f}] |")
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures]
    return "\n".join(lines) + "\n"


def default_report_dir(paths: list[str | os.PathLike]) -> Path:
    """``DIR/report`` for one folder given, else ``runs/sweeps/report``."""
    return Path(paths[0]) / "report" if len(paths) == 1 else Path("runs") / "sweeps" / "report"


def sweep_report(paths: list[str | os.PathLike], out: str | os.PathLike | None = None, *, reps: int = DEFAULT_REPS,
                 window: int = LAST_EPISODES) -> Path:
    """``uavsim sweep --report``: ``write_report`` into ``out`` (default ``default_report_dir``);
    ``ValueError`` when rliable (the ``sweep`` extra) is not installed."""
    try:
        import rliable  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"rliable is not installed ({exc}); install the extra: pip install -e .[sweep]") from None
    return write_report(paths, Path(out) if out else default_report_dir(paths), reps=reps, window=window)
