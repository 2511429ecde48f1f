"""How far each trial got (from its run folder), and the sweep's summary.csv and summary.md."""
from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from agents.fileio import atomic_write_text

from agents.metrics import SUCCESS_WINDOW
from uavsim.app.sweep.model import SPEC_FILE, SUMMARY_CSV, SUMMARY_MD, Sweep, trial_settings
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.evaluation.results import rates_of
from uavsim.app.sweep.trials import eval_files


def trial_finished(run_dir: Path, sweep: Sweep) -> bool:
    """Whether the trial in ``run_dir`` has trained all of ``sweep.episodes`` and written its tests:
    what a resumed sweep skips, what a card or the study counts."""
    if sweep.evaluate and (run_dir / "checkpoint.pt").exists():
        # the tests are written only after the last episode: with them there, metrics.csv's last row
        # is the end, whatever the files' times (a git checkout sets them in any order)
        tested = all(p.exists() for _, p in eval_files(run_dir, sweep.evaluate).values())
        rows = metric_rows(run_dir / "metrics.csv") if (run_dir / "metrics.csv").exists() else []
        if tested and rows and int(rows[-1]["episode"]) >= sweep.episodes:
            return True
    if _episodes_done(run_dir) < sweep.episodes:
        return False
    return not sweep.evaluate or all(p.exists() for _, p in eval_files(run_dir, sweep.evaluate).values())


def _episodes_done(run_dir: Path) -> int:
    """Episodes of the run that its checkpoint holds, as far as the folder shows without loading it:
    metrics.csv's last episode when the checkpoint was saved after that row, else 0 (unknown)."""
    metrics, ckpt = run_dir / "metrics.csv", run_dir / "checkpoint.pt"
    if not ckpt.exists() or not metrics.exists() or ckpt.stat().st_mtime_ns < metrics.stat().st_mtime_ns:
        return 0
    rows = metric_rows(metrics)
    return int(rows[-1]["episode"]) if rows else 0


def metric_rows(path: Path) -> list[dict[str, str]]:
    """A run's metrics.csv rows (as strings) whose ``episode`` is a number."""
    with path.open(newline="") as fh:
        return [r for r in csv.DictReader(fh) if r.get("episode", "").isdigit()]


# --------------------------------------------------------------------------- the summary table
SUMMARY_COLUMNS = ("trial", "arm", "algo", "seed", "scenario", "settings", "status", "episodes", "total_steps",
                   "success_last100", "wall_hours")


def summary_rows(sweep_dir: str | os.PathLike, sweep: Sweep | None = None) -> list[dict[str, Any]]:
    """One row per trial: settings, how far it got, its final training success and, per test file,
    its capture rate (``test_LABEL``) and tracking rate (``tracking_LABEL``, 1 - collision - out of
    bounds, from the file's outcome counts)."""
    sweep_dir = Path(sweep_dir)
    sweep = sweep or load_sweep(sweep_dir / SPEC_FILE)
    rows = []
    for t in sweep.trials:
        run_dir = sweep_dir / t.name
        metrics = metric_rows(run_dir / "metrics.csv") if (run_dir / "metrics.csv").exists() else []
        done = _episodes_done(run_dir) if metrics else 0
        status = ("done" if trial_finished(run_dir, sweep) else "training done, evaluating" if done >= sweep.episodes
                  else f"{len(metrics)}/{sweep.episodes} episodes" if metrics else "not started")
        last = metrics[-SUCCESS_WINDOW:]
        settings = {**trial_settings(t), **t.agent}
        row: dict[str, Any] = {
            "trial": t.name, "arm": t.arm, "algo": t.algo, "seed": t.seed,
            "scenario": Path(t.scenario).stem if t.scenario else t.env_id,
            "settings": " ".join(f"{k}={json.dumps(v)}" for k, v in settings.items()), "status": status,
            "episodes": len(metrics), "total_steps": int(metrics[-1]["total_steps"]) if metrics else 0,
            "success_last100": (sum(int(r["success"]) for r in last) / len(last)) if last else math.nan,
            "wall_hours": float(metrics[-1]["wall_time"]) / 3600 if metrics else 0.0,
        }
        for ev in sorted(run_dir.glob("eval-*.json")):
            try:
                capture, tracking = rates_of(json.loads(ev.read_text()))
            except (ValueError, KeyError, TypeError, OSError):
                continue
            row[f"test_{ev.stem[len('eval-'):]}"] = capture
            row[f"tracking_{ev.stem[len('eval-'):]}"] = tracking
        rows.append(row)
    return rows


def write_summary(sweep_dir: str | os.PathLike, sweep: Sweep | None = None) -> list[dict[str, Any]]:
    """``summary.csv`` and ``summary.md`` in the sweep folder (rewritten after every fit)."""
    sweep_dir = Path(sweep_dir)
    rows = summary_rows(sweep_dir, sweep)
    columns = list(SUMMARY_COLUMNS) + sorted({k for r in rows for k in r} - set(SUMMARY_COLUMNS))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _cell(r.get(k), csv_cell=True) for k in columns})
    atomic_write_text(sweep_dir / SUMMARY_CSV, buf.getvalue())
    unfinished = [r["trial"] for r in rows if r["status"] != "done"]
    lines = [f"# Sweep {sweep_dir.name}", "",
             f"{len(rows) - len(unfinished)} of {len(rows)} trials done. "
             "success_last100: training success over the trial's last 100 episodes; "
             "test_*: capture rate of `uavsim evaluate` files (deterministic policy, final checkpoint: episodes "
             "that end captured); tracking_*: their tracking rate (1 - collision - out of bounds: episodes that "
             "end without a failure).", ""]
    if unfinished:
        lines += [f"Unfinished: {', '.join(unfinished)}. Resume with:", "",
                  f"    uavsim sweep --resume {_shown_path(sweep_dir)}", ""]
    lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(r.get(k)) for k in columns) + " |" for r in rows]
    atomic_write_text(sweep_dir / SUMMARY_MD, "\n".join(lines) + "\n")
    return rows


def _shown_path(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(p)


def _cell(value: Any, csv_cell: bool = False) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return "" if csv_cell else "–"
        return repr(value) if csv_cell else f"{value:.3f}"
    return str(value)
