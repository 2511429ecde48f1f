"""Reading run folders and eval files for ``uavsim.app.stats.report``: runs grouped into arms, scores per task."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np


DEFAULT_REPS = 2000
"""Bootstrap replications: at least 2000 for anything reported."""
CONFIDENCE = 0.95
TRAIN_TASK = "train:last100"
TEST_PREFIX, TRACKING_PREFIX = "test:", "tracking:"
"""A test task names its rate: ``test:LABEL`` the capture rate of eval-LABEL.json (its
``success_rate``), ``tracking:LABEL`` its tracking rate (1 - collision - out of bounds)."""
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
    """Task ``test:LABEL`` -> capture rate of eval-LABEL.json, ``tracking:LABEL`` -> its tracking rate."""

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


def tracking_task(task: str) -> str:
    """The tracking-rate task of a capture-rate task: ``test:simple-s12345`` -> ``tracking:simple-s12345``."""
    return TRACKING_PREFIX + task.removeprefix(TEST_PREFIX)


def _test_score(path: Path) -> tuple[str, float, float | None, Path | None] | None:
    """(task, capture rate, tracking rate or None, the run folder it tested or None) of a result
    file; None if unreadable. The task names the test map, noise and first seed as ``uavsim
    evaluate`` names the file. The tracking rate comes from the file's outcome counts (files
    written before it was recorded have them), else its failure rates; None without either."""
    from uavsim.app.evaluation.results import rates_of

    try:
        result = json.loads(path.read_text())
        rate = float(result["success_rate"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    try:
        tracking = rates_of(result)[1]
    except (KeyError, TypeError, ValueError):
        tracking = None
    meta = result.get("meta") if isinstance(result.get("meta"), dict) else {}
    if meta.get("scenario") and result.get("seed") is not None:
        task = f"test:{Path(str(meta['scenario'])).stem}{'-noise' if meta.get('noise') else ''}-s{result['seed']}"
    else:
        task = f"test:{path.stem.removeprefix('eval-')}"
    run = None
    if meta.get("checkpoint"):  # a sweep trial's file names it relative to its own folder, the run's
        ckpt = Path(str(meta["checkpoint"]))
        ckpt = path.parent / ckpt if not ckpt.is_absolute() and (path.parent / ckpt).is_file() else ckpt
        run = ckpt.resolve().parent
    return task, rate, tracking, run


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

    def add(score) -> None:
        task, capture, tracking, _ = score
        tests[task] = capture
        if tracking is not None:
            tests[tracking_task(task)] = tracking

    for path in sorted(run_dir.glob("eval-*.json")):
        score = _test_score(path)
        if score is not None:
            add(score)
    for path in eval_files:
        score = _test_score(path)
        if score is not None and score[3] == here:
            add(score)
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
    """The test tasks any run has (capture rates ``test:*``, then tracking rates ``tracking:*``),
    then the training task."""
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
