"""A sweep's arms across seeds, as the study reads them: each arm's finished trials and their
test files, its rate over seeds for a table cell, and where an interval lies against the paper's
figure. Shared by a shipped trial's card (``ship``) and the study's section of docs/RESULTS.md,
so both say the same about an arm.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from uavsim.app.evaluation.results import rates_of
from uavsim.app.stats.runs import tracking_task
from uavsim.app.sweep.model import SPEC_FILE
from uavsim.app.sweep.spec import load_sweep
from uavsim.app.sweep.summary import trial_finished
from uavsim.app.evaluation.results import pct

TASKS = (("simple", "test:simple-s12345"), ("complex", "test:complex-s12345"))
"""(map, task) of the capture rates."""
TRACKING_TASKS = tuple((scenario, tracking_task(task)) for scenario, task in TASKS)
"""(map, task) of the tracking rates."""
READINGS = (("capture", TASKS), ("tracking", TRACKING_TASKS))
"""The two readings of the paper's success rate, each with its tasks."""
MIN_SEEDS = 3
"""Seeds per arm before an arm's figures count as a result (fewer: provisional)."""

PAPER = {
    ("td3", "simple", False): "> 97 %",
    ("mptd3", "simple", False): "> 99 %",
    ("mptd3-noise", "simple", True): "99.8 %",
    ("td3", "complex", False): "> 94 %",
    ("mptd3", "complex", False): "> 98 %",
    ("mptd3-noise", "complex", True): "> 98 %",
}
"""The paper's reported test success rates (docs/MODEL.md, last section) by (agent, test map,
lidar noise): TD3 and MPTD3 trained without lidar noise, ``mptd3-noise`` with it; a missing key
is a figure the paper does not report."""


def paper_figure(algo: str, scenario: str) -> str:
    """The paper's figure for ``algo`` trained and tested without noise on ``scenario``; "–" if none."""
    return PAPER.get((algo, scenario, False)) or "–"


def paper_threshold(figure: str) -> float | None:
    """The paper's success rate as a fraction: "> 99 %" -> 0.99, "99.8 %" -> 0.998; None for "–"."""
    m = re.search(r"(\d+(?:\.\d+)?)\s*%", figure)
    return float(m.group(1)) / 100 if m else None


def interval_against(low: float, high: float, threshold: float) -> str:
    """Where a 95 % interval lies against a figure: above it, below it, or across it."""
    if low >= threshold:
        return "lies above it"
    if high < threshold:
        return "lies below it"
    return "spans it"


def improvement_order(low: float, high: float) -> str:
    """What a P(X > Y) interval says: X better (above 0.5), worse (below), or not separated."""
    if low > 0.5:
        return "better"
    if high < 0.5:
        return "worse"
    return "not separated"


def arm_settings(trial: Any) -> str:
    """The arm's settings, from one of its trials (all but the seed are the arm's): the algorithm,
    then its agent and env settings as ``key=json``."""
    parts = [trial.algo] + [f"{k}={json.dumps(v)}" for k, v in sorted(trial.agent.items())]
    parts += [f"{k}={json.dumps(v)}" for k, v in sorted(trial.env.items())]
    return " ".join(parts)


def load_eval(run_dir: Path, scenario: str, seed: int) -> dict[str, Any] | None:
    """A trial's test file on ``scenario`` (``eval-SCENARIO-sSEED.json``), or None before it is written."""
    path = run_dir / f"eval-{scenario}-s{seed}.json"
    return json.loads(path.read_text()) if path.exists() else None


def finished_trials(folder: Path):
    """(the sweep, its finished trials), or (None, []) when ``folder`` is no sweep folder."""
    if not (folder / SPEC_FILE).exists():
        return None, []
    sweep = load_sweep(folder / SPEC_FILE)
    return sweep, [t for t in sweep.trials if trial_finished(folder / t.name, sweep)]


def arm_evals(folder: Path, trials: list, scenario: str, seed: int) -> list[dict[str, Any]]:
    """The test files of ``trials`` on ``scenario`` (those that have one), in the trials' order."""
    return [e for t in trials if (e := load_eval(folder / t.name, scenario, seed))]


def capture(e: dict[str, Any]) -> float:
    """An eval file's capture rate."""
    return rates_of(e)[0]


def tracking(e: dict[str, Any]) -> float:
    """An eval file's tracking rate, from its outcome counts (older files too)."""
    return rates_of(e)[1]


def arm_cell(est: dict | None, rates: list[float], *, bold: bool = False) -> str:
    """One arm's test rate on one map, for a table cell: the IQM over its seeds with the 95 %
    interval; with one seed the rate alone (no interval); without rliable (``est`` None) the plain
    mean of ``rates``, the seeds' own rates."""
    if est is None:
        return f"mean {pct(sum(rates) / len(rates))}" if rates else "–"
    i = est["iqm"]
    if len(rates) == 1:
        return f"{100 * i.point:.1f} % (one seed)"
    point = f"**{100 * i.point:.1f} %**" if bold else f"{100 * i.point:.1f} %"
    return f"{point} [{100 * i.low:.1f}, {100 * i.high:.1f}]"
