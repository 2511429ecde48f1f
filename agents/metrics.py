"""The one schema of a training run's ``metrics.csv`` (one row per episode) and its reader.

Torch-free: the trainer writes rows with ``format_row``, ``uavsim plot`` reads them with
``read_metrics``. Adding a column here is the whole change.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

METRICS_HEADER = ("episode", "steps", "total_steps", "return", "outcome", "success", "success_rate",
                  "critic_loss", "actor_loss", "wall_time")
"""The exact header of ``metrics.csv``."""
NUMERIC_COLUMNS = tuple(c for c in METRICS_HEADER if c != "outcome")
METRICS_FILE = "metrics.csv"
SUCCESS_WINDOW = 100
"""Episodes in the moving success rate (the ``success_rate`` column, the progress bar)."""


class MetricsError(ValueError):
    """A run directory whose metrics cannot be read (no metrics.csv, wrong header, bad rows)."""


def header_line() -> str:
    return ",".join(METRICS_HEADER) + "\n"


def _fmt(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def format_row(*, episode: int, steps: int, total_steps: int, episode_return: float, outcome: str,
               success: bool, success_rate: float, critic_loss: float | None, actor_loss: float | None,
               wall_time: float) -> str:
    """One CSV line (with newline) in METRICS_HEADER order; floats as repr, so rows round-trip."""
    cells = [str(episode), str(steps), str(total_steps), repr(episode_return), outcome, str(int(success)),
             repr(success_rate), _fmt(critic_loss), _fmt(actor_loss), f"{wall_time:.3f}"]
    return ",".join(cells) + "\n"


def kept_rows(path: str | Path, last_episode: int) -> list[list[str]]:
    """The well-formed rows of ``path`` with episode <= ``last_episode`` (for a resume)."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    return [r for r in rows[1:] if len(r) == len(METRICS_HEADER) and r[0].isdigit() and int(r[0]) <= last_episode]


def read_metrics(run_dir: str | Path) -> dict[str, np.ndarray]:
    """``RUN_DIR/metrics.csv`` as columns: float arrays (NaN for empty cells), ``outcome`` as str."""
    run_dir = Path(run_dir)
    path = run_dir / METRICS_FILE
    if not run_dir.is_dir():
        raise MetricsError(f"{run_dir}: not a directory")
    if not path.is_file():
        raise MetricsError(f"{run_dir}: no metrics.csv (is this a training run directory?)")
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise MetricsError(f"{path}: empty file")
        if tuple(h.strip() for h in header) != METRICS_HEADER:
            raise MetricsError(f"{path}: header must be exactly {','.join(METRICS_HEADER)}; got {','.join(header)}")
        rows = [row for row in reader if row]
    cols: dict[str, list[Any]] = {name: [] for name in METRICS_HEADER}
    for lineno, row in enumerate(rows, start=2):
        if len(row) != len(METRICS_HEADER):
            raise MetricsError(f"{path}:{lineno}: expected {len(METRICS_HEADER)} fields, got {len(row)}")
        for name, cell in zip(METRICS_HEADER, row):
            if name == "outcome":
                cols[name].append(cell)
                continue
            try:
                cols[name].append(float(cell) if cell.strip() not in ("", "nan", "None") else math.nan)
            except ValueError:
                raise MetricsError(f"{path}:{lineno}: {name}: not a number: {cell!r}") from None
    out = {name: np.asarray(cols[name], dtype=float) for name in NUMERIC_COLUMNS}
    out["outcome"] = np.asarray(cols["outcome"], dtype=str)
    return out


def trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Per point, the mean of the last ``window`` values up to it (fewer at the start), NaNs
    skipped (NaN where all of them are); ``window <= 1`` gives the values themselves. Used for the
    plotted curves and for the studies' trailing success rate."""
    values = np.asarray(values, dtype=float)
    if window <= 1 or values.size == 0:
        return values.copy()
    ok = ~np.isnan(values)
    csum = np.concatenate([[0.0], np.cumsum(np.where(ok, values, 0.0))])
    ccount = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(values.size)
    lo = np.maximum(0, idx + 1 - window)
    n = ccount[idx + 1] - ccount[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (csum[idx + 1] - csum[lo]) / np.maximum(n, 1), np.nan)
