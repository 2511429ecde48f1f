"""tools/told_way.py: the clearance of a straight way, and what a failed flight's last steps say."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from told_way import flight_marks, main, segment_clearance  # noqa: E402

CIRCLE = np.array([[10.0, 0.0, 2.0]])


def test_segment_clearance_is_the_distance_to_the_nearest_surface():
    # a segment passing 5 above the centre of a radius-2 circle: 3 from its surface
    assert segment_clearance(np.array([0.0, 5.0]), np.array([20.0, 5.0]), CIRCLE) == pytest.approx(3.0)
    # stopping short of it: the end point's distance, sqrt(6^2 + 0) - 2
    assert segment_clearance(np.array([0.0, 0.0]), np.array([4.0, 0.0]), CIRCLE) == pytest.approx(4.0)
    # through it: negative, the centre's depth
    assert segment_clearance(np.array([0.0, 0.0]), np.array([20.0, 0.0]), CIRCLE) == pytest.approx(-2.0)
    # diagonal: the distance of (10, 0) from the line y = x is 10 / sqrt(2)
    got = segment_clearance(np.array([0.0, 0.0]), np.array([20.0, 20.0]), CIRCLE)
    assert got == pytest.approx(10 / math.sqrt(2) - 2)
    assert segment_clearance(np.zeros(2), np.ones(2), np.zeros((0, 3))) == math.inf


def test_flight_marks_judge_the_last_steps():
    steps = 200
    # circling in one spot at the origin, told a waypoint 20 ahead: through the circle for the
    # first half of the judged steps, passing it by more than 1 (clear) for the second half
    angle = np.linspace(0, 40 * math.pi, steps + 1)
    track = np.stack([np.cos(angle), np.sin(angle)], 1)
    told = np.tile([20.0, 0.0], (steps, 1))
    told[150:] = [20.0, 10.0]
    evader = np.tile([50.0, 50.0], (steps + 1, 1))
    evader[1 + 190:] = told[190:]  # the waypoint is the evader for the last 10 steps
    flight = {"seed": 7, "track": track, "evader": evader, "told": told}
    m = flight_marks(flight, CIRCLE, last=100, margin=1.0, spot=8.0)
    # judged steps 100, 105, ..., 195: 10 before step 150, 10 from it on
    assert m["clear"] == pytest.approx(0.5) and m["evader"] == pytest.approx(0.1)
    assert m["in_one_spot"] and m["seed"] == 7 and 19 <= m["ahead"] <= 23
    far = dict(flight, track=track + np.linspace(0, 30, steps + 1)[:, None])
    assert not flight_marks(far, CIRCLE, last=100, margin=1.0, spot=8.0)["in_one_spot"]


def test_bad_arguments_are_named(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["m", "--suite", str(tmp_path / "none.json")])
    assert "--suite" in capsys.readouterr().err
    (tmp_path / "x.json").write_text('{"kind": "other"}')
    with pytest.raises(SystemExit):
        main(["m", "--suite", str(tmp_path / "x.json")])
    assert "not a uavsim maps benchmark result" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["m", "--suite", str(tmp_path / "x.json"), "--most", "0"])
    assert "--most: must be at least 1" in capsys.readouterr().err
