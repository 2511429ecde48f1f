"""Results across seeds, with the statistics of rliable (Agarwal et al. 2021).

Input: training run folders (``metrics.csv``, ``config.json``, and the ``eval-*.json`` files of
``uavsim evaluate``), grouped into *arms*: runs whose config is the same but for the seed. For
every arm and task it gives

- the interquartile mean (IQM, the 25 % trimmed mean over runs) and the mean of the success
  rate, each with a stratified-bootstrap 95 % confidence interval;
- the probability of improvement P(X > Y) of every arm over every other (the Mann-Whitney
  statistic, with its bootstrap interval);
- learning curves: the IQM over runs of the trailing training success rate, with a 95 % band.

A *task* is one kind of score per run: ``test:MAP[-noise]-sSEED`` for each result file of
``uavsim evaluate`` beside the run's checkpoint or given separately (the test success rate, e.g.
``test:simple-s12345``) and ``train:last100`` (the
training success over the run's last 100 episodes). With 3 runs an IQM trims nothing (it is the
mean) and the intervals are wide: that is the honest answer for 3 seeds.

rliable (the ``sweep`` extra) and matplotlib are imported inside the functions only.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from agents.fileio import atomic_write_json, atomic_write_text

DEFAULT_REPS = 2000
"""Bootstrap replications: at least 2000 for anything reported."""
CONFIDENCE = 0.95
TRAIN_TASK = "train:last100"
LAST_EPISODES = 100
NOT_ARM_KEYS = ("seed", "episodes", "checkpoint_every", "sweep")
"""config.json keys that differ between the seeds of one arm (or say nothing about the arm)."""


class AggregateError(ValueError):
    """Run folders that cannot be aggregated (none found, unreadable metrics)."""


@dataclass
class RunScores:
    """One training run: its arm, seed, per-episode success and test success rates."""

    path: Path
    arm: str
    seed: int | None
    config: dict[str, Any]
    success: np.ndarray
    """Per training episode, 0/1, in episode order."""
    tests: dict[str, float] = field(default_factory=dict)
    """Task ``test:LABEL`` -> success rate of eval-LABEL.json."""

    def score(self, task: str) -> float | None:
        if task == TRAIN_TASK:
            last = self.success[-LAST_EPISODES:]
            return float(last.mean()) if last.size else None
        return self.tests.get(task)


# --------------------------------------------------------------------------- reading runs
def find_run_dirs(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """Training run folders in ``paths``: each a run folder itself, or a folder (a sweep) holding them.
    Result files and folders of them (``find_eval_files``) are passed over here.

    A sweep folder's runs come in its file's trial order (so arms keep the file's order)."""
    paths = list(paths)
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / "metrics.csv").is_file():
            found.append(p)
        elif p.is_dir():
            found.extend(sorted((d.parent for d in p.glob("*/metrics.csv")), key=_sweep_order(p)))
        elif not p.is_file():
            raise AggregateError(f"{p}: no such file or folder")
    if not found:
        raise AggregateError(f"no training run folders (with metrics.csv) in {', '.join(map(str, paths))}")
    return found


def find_eval_files(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """``uavsim evaluate`` result files given apart from their runs: JSON files named in ``paths``,
    and the ``eval-*.json`` of folders in ``paths`` that are not run folders (e.g. ``results/``).
    Each is matched to its run by the checkpoint it names (``meta.checkpoint``)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_file() and p.suffix == ".json":
            out.append(p)
        elif p.is_dir() and not (p / "metrics.csv").is_file():
            out.extend(sorted(p.glob("eval-*.json")))
    return out


def _test_score(path: Path) -> tuple[str, float, Path | None] | None:
    """(task, success rate, the run folder it tested or None) of a result file; None if unreadable.
    The task names the test map, noise and first seed as ``uavsim evaluate`` names the file."""
    try:
        result = json.loads(path.read_text())
        rate = float(result["success_rate"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    meta = result.get("meta") if isinstance(result.get("meta"), dict) else {}
    if meta.get("scenario") and result.get("seed") is not None:
        task = f"test:{Path(str(meta['scenario'])).stem}{'-noise' if meta.get('noise') else ''}-s{result['seed']}"
    else:
        task = f"test:{path.stem.removeprefix('eval-')}"
    run = Path(meta["checkpoint"]).resolve().parent if meta.get("checkpoint") else None
    return task, rate, run


def _sweep_order(folder: Path):
    order: dict[str, int] = {}
    if (folder / "sweep.json").is_file():
        try:
            from uavsim.app.sweep import load_sweep

            order = {t.name: i for i, t in enumerate(load_sweep(folder / "sweep.json").trials)}
        except ValueError:
            order = {}
    return lambda d: (order.get(d.name, len(order)), d.name)


def arm_key(config: dict[str, Any]) -> str:
    """What identifies an arm: the run's config without the seed and the budget (canonical JSON);
    a sweep's arm name counts too (two arms of one sweep stay apart even if their configs agree)."""
    key = {k: v for k, v in config.items() if k not in NOT_ARM_KEYS}
    sweep = config.get("sweep")
    if isinstance(sweep, dict) and sweep.get("arm"):
        key["sweep_arm"] = sweep["arm"]
    return json.dumps(key, sort_keys=True)


def load_run(run_dir: str | os.PathLike, eval_files: Iterable[Path] = ()) -> RunScores:
    """A run folder's scores: its metrics, the eval files beside it, and those of ``eval_files``
    that name its checkpoint."""
    from agents.metrics import read_metrics

    run_dir = Path(run_dir)
    try:
        config = json.loads((run_dir / "config.json").read_text())
    except (OSError, ValueError):
        config = {}
    metrics = read_metrics(run_dir)
    order = np.argsort(metrics["episode"], kind="stable")
    tests: dict[str, float] = {}
    here = run_dir.resolve()
    for path in sorted(run_dir.glob("eval-*.json")):
        score = _test_score(path)
        if score is not None:
            tests[score[0]] = score[1]
    for path in eval_files:
        score = _test_score(path)
        if score is not None and score[2] == here:
            tests[score[0]] = score[1]
    seed = config.get("seed")
    return RunScores(path=run_dir, arm=arm_key(config), seed=int(seed) if isinstance(seed, int) else None,
                     config=config, success=np.nan_to_num(metrics["success"][order]).astype(float), tests=tests)


def group_arms(run_dirs: Iterable[str | os.PathLike],
               eval_files: Iterable[str | os.PathLike] = ()) -> dict[str, list[RunScores]]:
    """Runs grouped into arms (same config but for the seed), labelled readably, in first-seen order."""
    eval_files = [Path(p) for p in eval_files]
    runs = [load_run(d, eval_files) for d in run_dirs]
    by_key: dict[str, list[RunScores]] = {}
    for r in runs:
        by_key.setdefault(r.arm, []).append(r)
    labels = _arm_labels({k: v[0].config for k, v in by_key.items()})
    out: dict[str, list[RunScores]] = {}
    for key, members in by_key.items():
        for r in members:
            r.arm = labels[key]
        out[labels[key]] = sorted(members, key=lambda r: (r.seed is None, r.seed or 0, str(r.path)))
    return out


def _arm_labels(configs: dict[str, dict[str, Any]]) -> dict[str, str]:
    """A sweep's arm name when the runs have one; else algo, scenario and the settings that differ
    between arms of the same algorithm (the full map content is left to stats.json)."""
    labels: dict[str, str] = {}
    flat = {k: {n: v for n, v in _flatten(c).items() if not n.startswith(("scenario_dict.", "scenario_hash"))}
            for k, c in configs.items()}
    for key, config in configs.items():
        same_algo = [flat[k] for k, c in configs.items() if c.get("algo") == config.get("algo")]
        differing = {name for f in same_algo for name in f
                     if len({json.dumps(g.get(name), sort_keys=True) for g in same_algo}) > 1}
        sweep = config.get("sweep")
        if isinstance(sweep, dict) and sweep.get("arm"):
            labels[key] = str(sweep["arm"])
            continue
        parts = [str(config.get("algo", "run"))]
        scenario = config.get("scenario")
        if isinstance(scenario, str):
            parts.append(Path(scenario).stem)
        if config.get("noise"):
            parts.append("noise")
        for name in sorted(differing - {"algo", "scenario", "noise"}):
            if name in flat[key]:
                parts.append(f"{name.split('.')[-1]}={json.dumps(flat[key][name])}")
        labels[key] = " ".join(parts)
    seen: dict[str, int] = {}
    for key in labels:  # two arms with one label (e.g. the same arm name in two sweeps)
        seen[labels[key]] = seen.get(labels[key], 0) + 1
        if seen[labels[key]] > 1:
            labels[key] = f"{labels[key]} ({seen[labels[key]]})"
    return labels


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k in NOT_ARM_KEYS and not prefix:
            continue
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def tasks_of(arms: dict[str, list[RunScores]]) -> list[str]:
    """The test tasks any run has, then the training task."""
    tests = sorted({t for runs in arms.values() for r in runs for t in r.tests})
    return tests + [TRAIN_TASK]


def score_matrices(arms: dict[str, list[RunScores]], task: str) -> dict[str, np.ndarray]:
    """Per arm, the (runs, 1) matrix of the task's score over the runs that have it (arms without any left out)."""
    out = {}
    for arm, runs in arms.items():
        values = [s for s in (r.score(task) for r in runs) if s is not None]
        if values:
            out[arm] = np.asarray(values, dtype=float).reshape(-1, 1)
    return out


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
    c = np.concatenate([[0.0], np.cumsum(success)])
    idx = np.arange(1, success.size + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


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
    return _save(fig, out)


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
            ax.set_xlabel(f"{'IQM' if name == 'iqm' else 'mean'} success (%)")
            ax.set_title(task, fontsize=10)
            ax.grid(True, axis="x", alpha=0.3)
    fig.suptitle("Success per arm: point estimate (black) and 95 % stratified-bootstrap interval", fontsize=11)
    return _save(fig, out)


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
    return _save(fig, out)


def _save(fig, out: str | os.PathLike) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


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
             f"Success rates in %; [low, high] is the 95 % stratified-bootstrap interval ({reps} replications, "
             "rliable). IQM: interquartile mean over runs (with 3 runs it equals the mean). "
             f"`{TRAIN_TASK}`: training success over each run's last {LAST_EPISODES} episodes; "
             "`test:*`: the eval files of `uavsim evaluate` (deterministic policy).", ""]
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

