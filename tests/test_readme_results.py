"""The README's results table and demo line are the committed trials' figures: each cell is
recomputed here from ``runs/sweeps/study*/*/eval-*.json`` (IQM over seeds, rliable's 95 %
stratified-bootstrap interval, capture and tracking rate from the outcome counts)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ARMS = {  # the README's row label (its start) -> the study's arm
    "TD3": "td3",
    "**MPTD3**, gradient clipped by value": "mptd3-value",
    "MPTD3, clipped by total norm": "mptd3-norm",
    "MPTD3, by value, a timeout learned as a failure": "mptd3-value-fail",
    "MPTD3, by value, a timeout learned as terminal": "mptd3-value-terminal",
    "MPTD3, by value, the lidar sees the arena walls": "mptd3-value-walls",
}


def _rates(path: Path) -> tuple[float, float]:
    e = json.loads(path.read_text())
    n, o = e["episodes"], e["outcomes"]
    return o["captured"] / n, 1 - (o["collision"] + o["out_of_bounds"]) / n


def _cell(est) -> str:
    i = est["iqm"]
    return f"{100 * i.point:.1f} % [{100 * i.low:.1f}, {100 * i.high:.1f}]"


def _trials() -> dict[str, list[Path]]:
    trials = {arm: sorted(d for folder in ("study", "study-extra") for d in (ROOT / "runs" / "sweeps" / folder).glob(
        f"{arm}-s[0-9]") if d.is_dir()) for arm in ARMS.values()}
    assert all(len(v) == 3 for v in trials.values()), trials
    return trials


def _readme_cells() -> dict[str, list[str]]:
    """Per arm: simple capture, simple tracking, complex capture, complex tracking, as printed."""
    readme = (ROOT / "README.md").read_text()
    out = {}
    for label, arm in ARMS.items():
        row = next(ln for ln in readme.splitlines() if ln.startswith(f"| {label}"))
        out[arm] = [c.strip().replace("**", "") for c in row.strip("|").split("|")][1:5]
    return out


def _scores(trials, scenario: str, k: int) -> dict[str, np.ndarray]:
    return {arm: np.array([_rates(d / f"eval-{scenario}-s12345.json")[k] for d in dirs]).reshape(-1, 1)
            for arm, dirs in trials.items()}


def test_the_readme_study_table_points_are_the_committed_trials():
    """The IQM of each cell (fast: no bootstrap), and an interval that holds it within the seeds' range."""
    metrics = pytest.importorskip("rliable.metrics")
    trials, cells = _trials(), _readme_cells()
    for j, (scenario, k) in enumerate((("simple", 0), ("simple", 1), ("complex", 0), ("complex", 1))):
        for arm, x in _scores(trials, scenario, k).items():
            m = re.fullmatch(r"(\d+\.\d) % \[(\d+\.\d), (\d+\.\d)\]", cells[arm][j])
            assert m, (arm, cells[arm][j])
            point, low, high = (float(g) for g in m.groups())
            assert point == round(100 * float(metrics.aggregate_iqm(x)), 1), (arm, scenario, k)
            assert round(100 * x.min(), 1) <= low <= point <= high <= round(100 * x.max(), 1), (arm, scenario, k)


@pytest.mark.slow  # four rliable bootstraps of 2000 replications: about a minute on a loaded 2-core box
def test_the_readme_study_table_is_the_committed_trials():
    pytest.importorskip("rliable")
    from uavsim.app.stats.intervals import interval_estimates

    trials, cells = _trials(), _readme_cells()
    for j, (scenario, k) in enumerate((("simple", 0), ("simple", 1), ("complex", 0), ("complex", 1))):
        est = interval_estimates(_scores(trials, scenario, k), reps=2000, seed=0)
        for arm in ARMS.values():
            assert cells[arm][j] == _cell(est[arm]), (arm, scenario, k)


def test_the_demo_line_is_the_default_agents_committed_test():
    capture, tracking = _rates(ROOT / "runs" / "sweeps" / "study" / "mptd3-value-s0" / "eval-complex-s12345.json")
    readme = (ROOT / "README.md").read_text()
    assert f"`capture rate {100 * capture:.1f} %  tracking rate {100 * tracking:.1f} %`" in readme
    assert re.search(r"bash tools/setup\.sh && \.venv/bin/uavsim demo", readme)
